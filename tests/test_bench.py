"""The benchmark matrix (quadmj.bench): cells, files, JSON schema, oracle marks, exit codes."""

from __future__ import annotations

import json
from pathlib import Path

from quadmj import bench

SCENARIOS = Path(__file__).resolve().parent.parent / "scenarios"

CELL_KEYS = {
    "scenario",
    "scenario_file",
    "controller",
    "overrides",
    "controller_name",
    "status",
    "passed",
    "termination",
    "termination_time_s",
    "message",
    "refused_reason",
    "uses_velocity",
    "summary",
    "violations",
    "thresholds",
    "metrics",
    "wall_s",
}
SUMMARY_KEYS = {
    "position_rms_mm",
    "position_max_mm",
    "attitude_max_mrad",
    "barrier_margin_min",
    "rotor_saturation_pct",
}


def test_matrix_writes_table_json_and_plots(tmp_path):
    files = [SCENARIOS / "hover_yaw.yaml", SCENARIOS / "wind_1n.yaml"]
    cells = bench.run_matrix(files, ["paper", "lee_oracle"], quick=1.0)
    assert [(c["scenario"], c["controller"]) for c in cells] == [
        ("hover_yaw", "paper"),
        ("hover_yaw", "lee_oracle"),
        ("wind_1n", "paper"),
        ("wind_1n", "lee_oracle"),
    ]
    for c in cells:
        assert c["status"] in ("pass", "fail")
        assert c["metrics"]["simulated_time_s"] == 1.0  # --quick capped the duration
        assert c["overrides"][-1] == "duration=1.0"
        assert c["uses_velocity"] is (c["controller"] == "lee_oracle")
        assert c["controller_name"] == ("lee_oracle" if c["uses_velocity"] else "hierarchical_blf")
    meta = {
        "command": "python -m quadmj.bench --quick 1",
        "date": "today",
        "machine": bench.machine(),
        "versions": {"quadmj": "0"},
        "wall_s": 1.0,
        "jobs": 1,
        "quick": 1.0,
        "controllers": {c: list(bench.CONTROLLERS[c]) for c in ("paper", "lee_oracle")},
    }
    written = bench.write_results(cells, tmp_path, meta)
    names = {p.name for p in written}
    assert names == {
        "results.md",
        "results.json",
        "position_error_heatmap.png",
        "position_error_vs_time.png",
    }
    for p in written:
        assert p.stat().st_size > 0

    md = (tmp_path / "results.md").read_text()
    assert "lee_oracle†" in md
    assert "pass†" in md or "**FAIL**†" in md
    assert "python -m quadmj.bench --quick 1" in md
    for c in cells:
        row = next(line for line in md.splitlines() if line.startswith(f"| `{c['scenario']}` |"))
        assert row.count("|") == 2 + 2 + 1  # scenario, 2 controllers, the scenario's controller
        assert bench._verdict(c) in row
    rms_rows = md.split("## Position error RMS / max [mm]")[1].split("##")[0]
    for c in cells:
        s = c["summary"]
        assert f"{bench._num(s['position_rms_mm'])} / {bench._num(s['position_max_mm'])}" in (
            rms_rows
        )

    doc = json.loads((tmp_path / "results.json").read_text())
    assert set(doc) == {"meta", "cells"}
    assert doc["meta"]["command"] == meta["command"]
    assert len(doc["cells"]) == 4
    for jc, c in zip(doc["cells"], cells, strict=True):
        assert set(jc) == CELL_KEYS
        assert set(jc["summary"]) == SUMMARY_KEYS
        assert jc["uses_velocity"] is c["uses_velocity"]
        assert jc["metrics"]["uses_velocity"] is c["uses_velocity"]
        assert jc["summary"]["position_max_mm"] == 1e3 * c["metrics"]["position_error_max_m"]
    paper = [c for c in doc["cells"] if c["controller"] == "paper"]
    assert all(c["summary"]["barrier_margin_min"] is not None for c in paper)
    lee = [c for c in doc["cells"] if c["controller"] == "lee_oracle"]
    assert all(c["summary"]["barrier_margin_min"] is None for c in lee)


def test_matrix_is_deterministic():
    files = [SCENARIOS / "gyro_noise_bias.yaml"]
    a = bench.run_matrix(files, ["lee_estimated"], quick=0.3)
    b = bench.run_matrix(files, ["lee_estimated"], quick=0.3)
    strip = ("realtime_factor", "controller_step_us_mean", "controller_step_us_p99")
    ma = {k: v for k, v in a[0]["metrics"].items() if k not in strip}
    mb = {k: v for k, v in b[0]["metrics"].items() if k not in strip}
    assert ma == mb
    assert a[0]["series"] == b[0]["series"]


def test_a_refusing_controller_is_a_result_not_an_error(tmp_path):
    sc = tmp_path / "tilted.yaml"
    sc.write_text(
        "name: tilted\nduration: 0.2\ninitial: {position: [0, 0, 2], attitude: [1.0, 0, 0]}\n"
        "reference: {type: hover}\ncontroller: {name: lee_estimated}\n"
    )
    cells = bench.run_matrix([sc], ["paper", "lee_estimated"])
    paper, lee = cells
    assert paper["status"] == "refused"
    assert "barrier" in paper["refused_reason"]
    assert paper["message"].startswith("refused: ")
    assert lee["status"] in ("pass", "fail")
    md = bench.markdown(cells, {**_META, "controllers": {}})
    assert "refused: " in md and "## Refused cells" in md


_META = {
    "command": "x",
    "date": "d",
    "machine": "m",
    "versions": {},
    "wall_s": 0.0,
    "jobs": 1,
    "quick": None,
}


def test_cli_exit_codes(tmp_path, capsys):
    out = tmp_path / "o"
    assert bench.main(["--scenarios", str(tmp_path / "missing.yaml"), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "missing.yaml" in err and "Traceback" not in err
    assert not out.exists()
    here = ["--scenarios", str(SCENARIOS / "step_x.yaml"), "--out", str(out)]
    assert bench.main([*here, "--controllers", "paper,nope"]) == 2
    assert "nope" in capsys.readouterr().err
    assert bench.main([*here, "--quick", "0"]) == 2
    bad = tmp_path / "bad.yaml"
    bad.write_text("name: bad\nduration: -1\nreference: {type: hover}\n")
    assert bench.main(["--scenarios", str(bad), "--out", str(out)]) == 2
    assert "bad.yaml: duration" in capsys.readouterr().err
    # a run of the matrix exits 0 even when cells fail
    code = bench.main(
        [
            "--scenarios",
            str(SCENARIOS / "step_x.yaml"),
            "--controllers",
            "scenario,lee_estimated",
            "--quick",
            "0.2",
            "--no-plots",
            "--quiet",
            "--out",
            str(out),
        ]
    )
    assert code == 0
    assert sorted(p.name for p in out.iterdir()) == ["results.json", "results.md"]
