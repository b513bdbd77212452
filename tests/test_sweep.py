"""Sweeps (quadmj.sweep): the file format, the plan, the executors, the journal, the outputs."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from quadmj import sweep as sw
from quadmj.errors import ConfigError

REPO = Path(__file__).resolve().parent.parent
SCENARIOS = REPO / "scenarios"


def _write(path: Path, text: str) -> Path:
    path.write_text(text)
    return path


def _sweep(tmp_path: Path, body: str, name: str = "s.yaml") -> Path:
    return _write(tmp_path / name, body)


def _compare(a, b) -> None:
    """Two results tables are equal row for row and value for value, timing columns aside."""
    cols = [c for c in a.column_names if c not in sw.TIMING_COLUMNS]
    assert cols == [c for c in b.column_names if c not in sw.TIMING_COLUMNS]
    assert a.select(cols).to_pylist() == b.select(cols).to_pylist()


# ----------------------------------------------------------------------------------------------
# The file format
# ----------------------------------------------------------------------------------------------


ISSUE_FORM = """\
name: mass_noise
description: Mass error under motion-capture noise.
scenarios: [{scenario}]
set: [duration=10]
axes:
  plant.mass_scale: [0.8, 0.9, 1.0, 1.1, 1.2]
  {controller}
seeds: 100
"""


def test_the_minimal_form_of_the_issue_plans_its_runs(tmp_path):
    path = _sweep(
        tmp_path,
        ISSUE_FORM.format(
            scenario=SCENARIOS / "noise_mocap.yaml",
            controller="controller.name: [hierarchical_blf, lee_estimated]",
        ),
    )
    s = sw.load_sweep(path)
    assert (s.name, s.n_cells, s.n_runs) == ("mass_noise", 10, 1000)
    runs = sw.plan(s)
    assert len(runs) == 1000 and len({r.key for r in runs}) == 1000
    first, last = runs[0], runs[-1]
    assert first.axes == {"plant.mass_scale": 0.8, "controller.name": "hierarchical_blf"}
    assert first.scenario.seed == 0 and first.scenario.duration == 10.0
    assert last.axes == {"plant.mass_scale": 1.2, "controller.name": "lee_estimated"}
    assert last.scenario.seed == 99 and last.scenario.plant.mass_scale == 1.2


def test_an_oracle_controller_on_a_value_axis_must_enable_its_channel(tmp_path):
    """The issue's lee_oracle needs controller.oracle; a zip group sets both per point."""
    bad = _sweep(
        tmp_path,
        ISSUE_FORM.format(
            scenario=SCENARIOS / "noise_mocap.yaml",
            controller="controller.name: [hierarchical_blf, lee_oracle]",
        ),
    )
    with pytest.raises(ConfigError) as err:
        sw.plan(sw.load_sweep(bad))
    text = str(err.value)
    assert text.startswith("s.yaml: axes: at plant.mass_scale=0.8, controller.name=lee_oracle:")
    assert "controller.oracle: [velocity]" in text and "\n" not in text
    good = _sweep(
        tmp_path,
        ISSUE_FORM.format(
            scenario=SCENARIOS / "noise_mocap.yaml",
            controller="zip: {controller.name: [hierarchical_blf, lee_oracle], "
            "controller.oracle: [[], [velocity]]}",
        ),
        "good.yaml",
    )
    runs = sw.plan(sw.load_sweep(good))
    assert len(runs) == 1000
    assert runs[-1].scenario.controller.oracle == ("velocity",)
    assert runs[-1].axes["controller.oracle"] == '["velocity"]'


def test_ranges_samples_zips_vector_components_and_seeds(tmp_path):
    path = _sweep(
        tmp_path,
        f"""
scenarios: [{SCENARIOS / "wind_1n.yaml"}]
axes:
  initial.attitude[1]: {{start: -0.2, stop: 0.2, num: 5}}
  plant.motor_time_constant: {{start: 0, stop: 0.03, step: 0.01}}
  zip:
    plant.mass_scale: {{uniform: [0.9, 1.1], n: 3}}
    initial.attitude[0]: [0.05, 0.1, 0.15]
seeds: [3, 7]
""",
    )
    s = sw.load_sweep(path)
    pitch, tau, (mass, _roll) = (d if len(d) > 1 else d[0] for d in s.dims)
    assert pitch.labels == (-0.2, -0.1, 0.0, 0.1, 0.2)
    assert tau.labels == (0.0, 0.01, 0.02, 0.03)  # stop included, no 0.030000000000000002
    assert all(0.9 <= m <= 1.1 for m in mass.labels) and len(set(mass.labels)) == 3
    assert sw.load_sweep(path).dims[2][0].labels == mass.labels  # seeded: the same draws
    other = _sweep(tmp_path, path.read_text() + "sample_seed: 1\n", "other.yaml")
    assert sw.load_sweep(other).dims[2][0].labels != mass.labels
    runs = sw.plan(s)
    assert len(runs) == 5 * 4 * 3 * 2
    r = runs[-1]
    assert r.scenario.initial.attitude == (0.15, 0.2, 0.0)
    assert r.scenario.plant.motor_time_constant == 0.03
    assert r.scenario.plant.mass_scale == mass.labels[2]
    assert r.scenario.seed == 7 and runs[-2].scenario.seed == 3
    # the vector component kept the reference origin at the initial position (raw overrides)
    assert r.scenario.reference_origin == r.scenario.initial.position


def test_a_cases_axis_is_a_column_of_labels(tmp_path):
    path = _sweep(
        tmp_path,
        f"scenarios: [{SCENARIOS / 'wind_1n.yaml'}]\n"
        "axes:\n  form:\n    cases:\n      paper: ['controller.gains={}']\n"
        "      bounded: ['controller.gains={xy_levels: true}']\n",
    )
    runs = sw.plan(sw.load_sweep(path))
    assert [r.axes for r in runs] == [{"form": "paper"}, {"form": "bounded"}]
    assert [r.scenario.controller.gains["xy_levels"] for r in runs] == [False, True]


def test_an_item_of_a_list_can_be_an_axis(tmp_path):
    """disturbances.force[0].value[0]: the x component of the first force of the scenario."""
    path = _sweep(
        tmp_path,
        f"scenarios: [{SCENARIOS / 'wind_1n.yaml'}]\n"
        "axes:\n  disturbances.force[0].value[0]: {start: 0.5, stop: 1.5, step: 0.5}\n",
    )
    runs = sw.plan(sw.load_sweep(path))
    assert [r.scenario.disturbances["force"][0]["value"][0] for r in runs] == [0.5, 1.0, 1.5]
    bad = _sweep(
        tmp_path,
        f"scenarios: [{SCENARIOS / 'wind_1n.yaml'}]\naxes:\n  disturbances.force[2].time: [1]\n",
        "bad.yaml",
    )
    with pytest.raises(ConfigError, match=r"bad.yaml: axes.disturbances.force\[2\].time: value 1"):
        sw.plan(sw.load_sweep(bad))


def test_a_vector_component_override_works_on_the_command_line_too():
    from quadmj.scenario import load_scenario

    s = load_scenario(SCENARIOS / "wind_1n.yaml", ["initial.attitude[1]=0.2"])
    assert s.initial.attitude == (0.0, 0.2, 0.0)  # from the default (0, 0, 0)
    with pytest.raises(ConfigError, match=r"--set: initial.attitude: has 3 components"):
        load_scenario(SCENARIOS / "wind_1n.yaml", ["initial.attitude[3]=0.2"])
    with pytest.raises(ConfigError, match=r"--set: duration: is 10.0, not a list"):
        load_scenario(SCENARIOS / "wind_1n.yaml", ["duration[0]=1"])


BAD = [
    ("scenarios: [nope.yaml]\n", "scenarios[0]: file not found"),
    ("axes: {{}}\n", "scenarios: required key missing"),
    ("scenarios: [{s}]\nfoo: 1\n", "foo: unknown key"),
    ("scenarios: [{s}]\naxes: {{plant.mass_scale: []}}\n", "axes.plant.mass_scale: expected at"),
    (
        "scenarios: [{s}]\naxes: {{plant.mass_scale: {{start: 1, stop: 2}}}}\n",
        "axes.plant.mass_scale: a range takes exactly one of num",
    ),
    (
        "scenarios: [{s}]\naxes: {{plant.mass_scale: {{start: 1, stop: 2, step: -1}}}}\n",
        "axes.plant.mass_scale.step: expected a non-zero number",
    ),
    (
        "scenarios: [{s}]\naxes: {{plant.mass_scale: {{uniform: [2, 1], n: 3}}}}\n",
        "axes.plant.mass_scale.uniform: expected [lo, hi]",
    ),
    (
        "scenarios: [{s}]\naxes: {{zip: {{plant.mass_scale: [1, 2], duration: [1]}}}}\n",
        "axes.zip: zipped axes must have equal lengths, got plant.mass_scale: 2, duration: 1",
    ),
    ("scenarios: [{s}]\nseeds: 0\n", "seeds: expected a count"),
    ("scenarios: [{s}]\nseeds: [1, 1]\n", "seeds: the seeds repeat"),
    ("scenarios: [{s}]\naxes: {{'bad key!': [1]}}\n", "axes.bad key!: expected a scenario key"),
    ("scenarios: [{s}]\naxes: {{seed: [1, 2]}}\n", "axes.seed: the name of a fixed results"),
    (
        "scenarios: [{s}]\naxes: {{plant.mass_scale: [1.0, -2.0]}}\n",
        "axes.plant.mass_scale: value -2.0: plant.mass_scale:",
    ),
    ("scenarios: [{s}]\nset: [durationn=1]\n", "set: durationn: unknown key"),
    ("scenarios: [{s}]\naxes: [1, 2\n", "could not parse YAML"),
]


@pytest.mark.parametrize(("body", "expected"), BAD)
def test_bad_sweep_files_are_one_line_naming_file_key_and_problem(tmp_path, capsys, body, expected):
    path = _sweep(tmp_path, body.format(s=SCENARIOS / "wind_1n.yaml"), "bad.yaml")
    code = sw.main([str(path), "--out", str(tmp_path / "out"), "--no-progress"])
    err = capsys.readouterr().err
    assert code == 2
    assert err.startswith("error: bad.yaml: ") and err.count("\n") == 1, err
    assert expected in err
    assert "Traceback" not in err
    assert not (tmp_path / "out" / "results.parquet").exists()


# ----------------------------------------------------------------------------------------------
# Executors, the table and the summary
# ----------------------------------------------------------------------------------------------

TINY = """\
name: tiny
scenarios: [{s}]
set: [duration=0.3]
axes:
  plant.mass_scale: [0.9, 1.1]
  initial.attitude[1]: [0.0, 0.1]
seeds: 2
"""


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    """A tiny sweep, run once with one job in this process: (sweep file, output directory)."""
    d = tmp_path_factory.mktemp("tiny")
    path = _write(d / "tiny.yaml", TINY.format(s=SCENARIOS / "noise_mocap.yaml"))
    out = d / "jobs1"
    assert sw.main([str(path), "--out", str(out), "--jobs", "1", "--no-progress"]) == 0
    return path, out


def test_the_results_table_has_a_row_per_run_and_a_column_per_axis_and_metric(tiny):
    import pyarrow.parquet as pq

    _path, out = tiny
    table = pq.read_table(out / "results.parquet")
    assert table.num_rows == 8
    cols = table.column_names
    for c in ("scenario", "plant.mass_scale", "initial.attitude[1]", "seed", "passed"):
        assert c in cols
    for c in ("termination", "wall_s", "position_error_max_m", "position_error_max_m_x"):
        assert c in cols
    assert "attitude_error_max_rad_pitch" in cols
    rows = table.to_pylist()
    assert [r["seed"] for r in rows] == [0, 1] * 4
    assert [r["plant.mass_scale"] for r in rows] == [0.9] * 4 + [1.1] * 4
    assert rows[0]["position_error_max_m"] != rows[1]["position_error_max_m"]  # seeds differ
    import csv

    with open(out / "results.csv") as fh:
        csv_rows = list(csv.DictReader(fh))
    assert len(csv_rows) == 8 and float(csv_rows[3]["position_error_max_m"]) == pytest.approx(
        rows[3]["position_error_max_m"], rel=1e-15
    )
    doc = json.loads((out / "summary.json").read_text())
    assert len(doc["cells"]) == 4
    cell = doc["cells"][0]
    assert cell["runs"] == 2 and cell["wilson95"][0] <= cell["success_rate"] <= cell["wilson95"][1]
    m = cell["metrics"]["position_error_max_m"]
    assert m["p5"] <= m["median"] <= m["p95"] and m["n"] == 2
    md = (out / "summary.md").read_text()
    assert "| `noise_mocap` | 0.9 | 0 | 2 |" in md
    assert (out / "heatmap.png").stat().st_size > 0


def test_the_model_cache_gives_the_results_of_a_fresh_compile():
    from quadmj.scenario import load_scenario
    from quadmj.simulate import run

    s = load_scenario(SCENARIOS / "motor_lag.yaml", ["duration=0.3"])
    fresh = run(s, progress=False).metrics
    cache: dict = {}
    for _ in range(2):
        again = run(s, progress=False, models=cache).metrics
        timing = set(sw.TIMING_COLUMNS)
        assert {k: v for k, v in again.items() if k not in timing} == {
            k: v for k, v in fresh.items() if k not in timing
        }
    assert len(cache) == 1


def test_two_jobs_give_the_table_of_one(tiny, tmp_path):
    import pyarrow.parquet as pq

    path, out1 = tiny
    out2 = tmp_path / "jobs2"
    assert sw.main([str(path), "--out", str(out2), "--jobs", "2", "--no-progress"]) == 0
    _compare(pq.read_table(out1 / "results.parquet"), pq.read_table(out2 / "results.parquet"))


def test_ray_gives_the_table_of_one_job(tiny, tmp_path):
    pytest.importorskip("ray", reason="ray is not installed (pip install 'quadmj[ray]')")
    import pyarrow.parquet as pq

    path, out1 = tiny
    out = tmp_path / "ray"
    assert sw.main([str(path), "--out", str(out), "--jobs", "2", "--ray", "--no-progress"]) == 0
    _compare(pq.read_table(out1 / "results.parquet"), pq.read_table(out / "results.parquet"))


def test_wilson_interval():
    assert sw.wilson(0, 0) is None
    lo, hi = sw.wilson(8, 10)
    assert lo == pytest.approx(0.4902, abs=1e-4) and hi == pytest.approx(0.9433, abs=1e-4)
    lo, hi = sw.wilson(0, 100)
    assert lo == 0.0 and hi == pytest.approx(0.0370, abs=1e-4)


# ----------------------------------------------------------------------------------------------
# Resuming and recording
# ----------------------------------------------------------------------------------------------

RESUME = """\
name: resume
scenarios: [{s}]
set: [duration=0.6]
axes:
  plant.mass_scale: [0.9, 1.0, 1.1]
seeds: 4
"""


def _lines(path: Path) -> int:
    return path.read_text().count("\n") if path.exists() else 0


@pytest.mark.parametrize(
    ("sig", "jobs"), [(signal.SIGKILL, "1"), (signal.SIGTERM, "1"), (signal.SIGTERM, "2")]
)
def test_a_killed_sweep_resumes_to_the_table_of_an_uninterrupted_one(tmp_path, sig, jobs):
    import pyarrow.parquet as pq

    path = _write(tmp_path / "resume.yaml", RESUME.format(s=SCENARIOS / "gusts.yaml"))
    out = tmp_path / "killed"
    cmd = [sys.executable, "-m", "quadmj.sweep", str(path), "--out", str(out), "--jobs", jobs]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    journal = out / "journal.jsonl"
    deadline = time.monotonic() + 60
    while _lines(journal) < 3 and proc.poll() is None and time.monotonic() < deadline:
        time.sleep(0.02)
    os.kill(proc.pid, sig)
    _, err = proc.communicate(timeout=30)
    done = _lines(journal)
    assert 3 <= done < 12, "the sweep finished before it could be killed: make it longer"
    if sig == signal.SIGTERM:
        assert proc.returncode == 143 and b"rerun the same command to resume" in err
    lines = journal.read_text().splitlines(keepends=True)
    first = json.loads(lines[0])
    lines[0] = json.dumps({"key": first["key"], "record": {"status": "pass"}}) + "\n"
    # a record without its fields (hand-edited, another version): dropped and run again;
    # and a write cut short by the kill
    journal.write_text("".join(lines) + '{"key": "abc", "rec')
    assert sw.main([str(path), "--out", str(out), "--jobs", "1", "--no-progress"]) == 0
    summary = json.loads((out / "summary.json").read_text())["meta"]
    assert summary["resumed"] == done - 1 and summary["executed"] == 12 - done + 1
    assert _lines(journal) == 12
    ref = tmp_path / "reference"
    assert sw.main([str(path), "--out", str(ref), "--jobs", "1", "--no-progress"]) == 0
    _compare(pq.read_table(ref / "results.parquet"), pq.read_table(out / "results.parquet"))


def test_record_failures_writes_recordings_of_the_failed_runs_only(tmp_path):
    import pyarrow.parquet as pq

    path = _sweep(
        tmp_path,
        f"scenarios: [{SCENARIOS / 'wind_1n.yaml'}]\nset: [duration=1.5]\n"
        "axes: {disturbances.force: [[], [{type: step, value: [3.0, 0, 0], time: 0.5}]]}\n",
    )
    out = tmp_path / "out"
    assert sw.main([str(path), "--out", str(out), "--record", "failures", "--no-plots"]) == 0
    rows = pq.read_table(out / "results.parquet").to_pylist()
    assert [r["passed"] for r in rows] == [True, False]
    assert rows[0]["recording"] is None
    rrd = Path(rows[1]["recording"])
    assert rrd.parent == out / "runs" and rrd.stat().st_size > 0
    assert sorted(p.name for p in (out / "runs").iterdir()) == [rrd.name]
    # a recording half-written by a SIGKILLed sweep of this host is removed when it resumes
    from quadmj.outputs import process_tag

    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    host = process_tag().rsplit(".", 1)[0]
    stale = out / "runs" / f".{rrd.name}.{host}.{dead.pid}.tmp"
    stale.write_bytes(b"half a recording")
    assert sw.main([str(path), "--out", str(out), "--record", "failures", "--no-plots"]) == 0
    assert sorted(p.name for p in (out / "runs").iterdir()) == [rrd.name]


def test_a_bad_out_is_one_line_before_any_run(tmp_path, capsys):
    path = _sweep(tmp_path, TINY.format(s=SCENARIOS / "noise_mocap.yaml"))
    afile = _write(tmp_path / "afile", "")
    assert sw.main([str(path), "--out", str(afile), "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--out" in err and "not a directory" in err


def test_a_bundled_scenario_can_be_named(tmp_path):
    path = _sweep(tmp_path, "scenarios: [wind_1n]\nset: [duration=0.1]\n")
    runs = sw.plan(sw.load_sweep(path))
    assert [r.scenario.name for r in runs] == ["wind_1n"]


def test_cli_version_help_and_dry_run(tmp_path, capsys):
    with pytest.raises(SystemExit):
        sw.build_parser().parse_args(["--version"])
    assert "quadmj" in capsys.readouterr().out
    helps = {a.dest: a.help for a in sw.build_parser()._actions}
    assert all(helps.values()), helps
    path = _sweep(tmp_path, TINY.format(s=SCENARIOS / "noise_mocap.yaml"))
    assert sw.main([str(path), "--out", str(tmp_path / "o"), "--dry-run"]) == 0
    assert "= 8 runs (8 distinct)" in capsys.readouterr().out
    assert not (tmp_path / "o").exists()
