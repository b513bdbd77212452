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


# ----------------------------------------------------------------------------------------------
# The vehicle axis (issue 20): --vehicles, each vehicle's default gains and tuned sets
# ----------------------------------------------------------------------------------------------


def test_vehicle_axis_flies_each_vehicles_default_gains():
    from quadmj.controllers.gains import blf_gains
    from quadmj.controllers.hierarchical_blf import HierarchicalBLF
    from quadmj.experiments.bench import as_sweep, tuned_columns
    from quadmj.experiments.plan import plan
    from quadmj.resources import bundled_vehicles, default_scene
    from quadmj.vehicle_models import nominal_vehicle, reference_vehicle

    files = [SCENARIOS / "step_x.yaml"]
    wanted = ["paper", "lee_oracle_stiff", "paper_tuned"]
    runs = plan(as_sweep(files, wanted, 0.2, ["paper", "crazyflie"]), invalid="refuse")
    points = [(r.axes["plant.vehicle"], r.axes["controller"]) for r in runs]
    cf_tuned = "paper_tuned" in tuned_columns("crazyflie")  # vehtune may store one
    assert points == [
        ("paper", "paper"),
        ("paper", "lee_oracle_stiff"),
        ("paper", "paper_tuned"),
        ("crazyflie", "paper"),
        *([("crazyflie", "paper_tuned")] if cf_tuned else []),
    ]
    # the `paper` column on each vehicle flies that vehicle's derived gains (the printed ones on
    # the paper's vehicle), computed here from the vehicle files directly
    reference = reference_vehicle()
    for run in runs[:1] + runs[3:4]:
        name = run.axes["plant.vehicle"]
        assert f"plant.vehicle={name}" in run.overrides
        nominal = nominal_vehicle(default_scene(), bundled_vehicles()[name])
        expected = blf_gains(nominal, HierarchicalBLF.GAINS, reference)
        gains = run.scenario.controller.gains
        assert gains["K_e"] == tuple(expected["K_e"])
        assert gains["kp"] == tuple(expected["kp"])
    assert runs[0].scenario.controller.gains["K_e"] == tuple(HierarchicalBLF.GAINS["K_e"])
    assert runs[3].scenario.controller.gains["K_e"] != runs[0].scenario.controller.gains["K_e"]

    cells = bench.run_matrix(files, ["paper"], quick=0.2, vehicles=["crazyflie"])
    (cell,) = cells
    assert cell["vehicle"] == "crazyflie" and cell["controller"] == "paper"
    from quadmj.scenario import load_scenario
    from quadmj.simulate import run as simulate

    direct = simulate(
        load_scenario(
            files[0], ["plant.vehicle=crazyflie", *bench.CONTROLLERS["paper"], "duration=0.2"]
        ),
        keep_episode=False,
    )
    assert cell["metrics"]["position_error_max_m"] == direct.metrics["position_error_max_m"]


def test_vehicle_axis_reads_the_vehicles_own_tuned_sets(tmp_path, monkeypatch):
    import shutil

    from quadmj import resources
    from quadmj.experiments.bench import vehicle_columns

    tunes = tmp_path / "tunes"
    shutil.copytree(resources.tune_dir() / "tuned" / "paper", tunes / "tuned" / "paper")
    (tunes / "tuned" / "hummingbird").mkdir()
    (tunes / "tuned" / "hummingbird" / "lee_oracle.yaml").write_text(
        "# Made by: python -m quadmj.tune x.yaml\nkx: 9.5\n"
    )
    monkeypatch.setattr(resources, "tune_dir", lambda: tunes)
    paper, hb = vehicle_columns(["paper", "hummingbird"], ["lee_oracle_tuned", "paper_tuned"])
    assert set(paper.columns) == {"lee_oracle_tuned", "paper_tuned"} and not paper.left_out
    assert hb.columns == {
        "lee_oracle_tuned": (
            "controller.name=lee_oracle",
            'controller.gains={"kx": 9.5}',
            "controller.oracle=[velocity]",
        )
    }
    assert "tuned/hummingbird/lee_oracle.yaml" in hb.descriptions["lee_oracle_tuned"]
    (note,) = hb.left_out
    assert note.startswith("paper_tuned: left out") and "tunes/tuned/hummingbird/" in note


def test_vehicle_axis_cli(tmp_path, capsys):
    out = tmp_path / "o"
    step = str(SCENARIOS / "step_x.yaml")
    assert bench.main(["--scenarios", step, "--vehicles", "paper", "nope", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err
    assert "'nope'" in err and "crazyflie, hummingbird, paper, px4_quadx" in err
    assert not out.exists()
    assert bench.main(["--scenarios", step, "--vehicles", "paper,paper", "--out", str(out)]) == 2
    assert "twice" in capsys.readouterr().err
    noise = str(SCENARIOS / "noise_gnss.yaml")
    code = bench.main(
        [
            "--scenarios", step, noise,
            "--vehicles", "paper", "crazyflie",
            "--controllers", "scenario,lee_oracle_stiff",
            "--quick", "0.2", "--no-plots", "--quiet", "--out", str(out),
        ]
    )  # fmt: skip
    assert code == 0
    assert sorted(p.name for p in out.iterdir()) == ["crazyflie", "paper", "results.md"]
    index = (out / "results.md").read_text()
    assert "[`crazyflie`](crazyflie/results.md)" in index
    assert "`crazyflie`: lee_oracle_stiff: left out" in index
    cf = (out / "crazyflie" / "results.md").read_text()
    assert "on the `crazyflie` vehicle" in cf and "`--set plant.vehicle=crazyflie`" in cf
    assert "lee_oracle_stiff" not in cf.split("## Verdict")[1]
    # the scenario's own controller: the gains it sets, and whose defaults the rest are
    assert "`hierarchical_blf` (default gains for crazyflie)" in cf
    assert (
        "`hierarchical_blf {A: 4, B: 3, kp: 4, kd: 4}` (other gains: defaults for crazyflie)"
        in (cf)
    )
    paper = (out / "paper" / "results.md").read_text()
    assert "`hierarchical_blf` (default gains for paper)" in paper
    assert "| `step_x` |" in paper.split("## Verdict")[1]
    doc = json.loads((out / "crazyflie" / "results.json").read_text())
    assert {c["vehicle"] for c in doc["cells"]} == {"crazyflie"}
    assert doc["meta"]["vehicle"] == "crazyflie"
    assert all(set(c) == CELL_KEYS | {"vehicle"} for c in doc["cells"])
