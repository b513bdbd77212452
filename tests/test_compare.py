"""Tests of ``python -m quadmj.compare``: tolerances, exit codes and input formats."""

from __future__ import annotations

import copy
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import quadmj
from quadmj.compare import is_informational, main
from quadmj.episode import Episode
from quadmj.recording import write_recording

BASE = {
    "scenario": "hover_yaw",
    "passed": True,
    "termination": {"reason": "complete", "t": 10.0},
    "metrics": {
        "rmse_position": 0.0123,
        "max_abs_error_z": 0.004,
        "max_tilt": [0.1, 0.2],
        "barrier_respected": True,
        "settling_time": None,
        "zero_offset": 0.0,
        "controller_step_us_mean": 3.2,
        "realtime_factor": 150.0,
        "wall_time_s": 0.4,
    },
    "thresholds": {"rmse_position": 0.05},
    "violations": [],
    "versions": {"quadmj": "0.1.0"},
}


def write_metrics(path: Path, doc: dict) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(doc), encoding="utf-8")
    return path


def changed(**metrics) -> dict:
    doc = copy.deepcopy(BASE)
    doc["metrics"].update(metrics)
    return doc


@pytest.fixture
def base_file(tmp_path: Path) -> Path:
    return write_metrics(tmp_path / "base" / "hover_yaw.metrics.json", BASE)


def run(*args: object) -> int:
    return main([str(a) for a in args])


def test_identical_runs_pass(base_file, capsys):
    assert run(base_file, base_file) == 0
    out = capsys.readouterr().out
    assert "rmse_position" in out and "REGRESSED" not in out
    assert out.rstrip().endswith("OK")


def test_within_tolerance_passes(base_file, tmp_path):
    new = write_metrics(tmp_path / "new.metrics.json", changed(rmse_position=0.0123 * 1.04))
    assert run(base_file, new) == 0


@pytest.mark.parametrize("factor", [1.06, 0.94])  # both directions count
def test_outside_tolerance_regresses(base_file, tmp_path, capsys, factor):
    new = write_metrics(tmp_path / "new.metrics.json", changed(rmse_position=0.0123 * factor))
    assert run(base_file, new) == 1
    line = next(x for x in capsys.readouterr().out.splitlines() if x.startswith("rmse_position"))
    assert line.split()[-1] == "REGRESSED"


def test_rtol_and_atol_flags(base_file, tmp_path):
    new = write_metrics(tmp_path / "new.metrics.json", changed(rmse_position=0.0123 * 1.2))
    assert run(base_file, new) == 1
    assert run(base_file, new, "--rtol", "0.25") == 0
    assert run(base_file, new, "--rtol", "0", "--atol", "0.01") == 0
    zero = write_metrics(tmp_path / "zero.metrics.json", changed(zero_offset=1e-10))
    assert run(base_file, zero) == 0  # atol covers a zero baseline
    assert run(base_file, zero, "--atol", "0") == 1


@pytest.mark.parametrize(
    "metrics",
    [
        {"barrier_respected": False},
        {"max_tilt": [0.1, 0.3]},
        {"max_tilt": [0.1, 0.2, 0.3]},
        {"settling_time": 1.5},
        {"rmse_position": None},
        {"rmse_position": float("nan")},
    ],
    ids=["bool", "list-element", "list-length", "null-to-number", "number-to-null", "nan"],
)
def test_other_changes_regress(base_file, tmp_path, metrics):
    new = write_metrics(tmp_path / "new.metrics.json", changed(**metrics))
    assert run(base_file, new) == 1


def test_timing_metrics_are_informational(base_file, tmp_path, capsys):
    new = write_metrics(
        tmp_path / "new.metrics.json",
        changed(controller_step_us_mean=30.0, realtime_factor=1.0, wall_time_s=99.0),
    )
    assert run(base_file, new) == 0
    out = capsys.readouterr().out
    assert all(
        line.split()[-1] == "INFO"
        for line in out.splitlines()
        if line.startswith(("controller_step_us", "realtime", "wall"))
    )
    assert is_informational("controller_step_us_p99")
    assert is_informational("episode_wall_time")
    assert not is_informational("rmse_position")


def test_missing_metric_regresses_added_does_not(base_file, tmp_path, capsys):
    doc = copy.deepcopy(BASE)
    del doc["metrics"]["max_abs_error_z"]
    new = write_metrics(tmp_path / "new.metrics.json", doc)
    assert run(base_file, new) == 1
    assert "MISSING" in capsys.readouterr().out
    added = write_metrics(tmp_path / "added.metrics.json", changed(new_metric=1.0))
    assert run(base_file, added) == 0
    assert "ADDED" in capsys.readouterr().out


def test_termination_change_regresses(base_file, tmp_path, capsys):
    doc = copy.deepcopy(BASE)
    doc["termination"] = {"reason": "diverged", "t": 10.0}
    new = write_metrics(tmp_path / "new.metrics.json", doc)
    assert run(base_file, new) == 1
    assert "complete -> diverged" in capsys.readouterr().out


def test_metric_selection(base_file, tmp_path):
    new = write_metrics(tmp_path / "new.metrics.json", changed(rmse_position=1.0))
    assert run(base_file, new) == 1
    assert run(base_file, new, "--metric", "max_tilt", "barrier_*") == 0
    assert run(base_file, new, "--metric", "max_tilt", "--metric", "rmse_position") == 1
    assert run(base_file, new, "--metric", "no_such_metric") == 2


def test_directories_pair_files_by_name(tmp_path, capsys):
    other = copy.deepcopy(BASE)
    other["scenario"] = "circle"
    for d in ("a", "b"):
        write_metrics(tmp_path / d / "hover_yaw.metrics.json", BASE)
        write_metrics(tmp_path / d / "circle.metrics.json", other)
    assert run(tmp_path / "a", tmp_path / "b") == 0
    out = capsys.readouterr().out
    assert "== circle" in out and "== hover_yaw" in out
    bad = copy.deepcopy(other)
    bad["metrics"]["rmse_position"] = 1.0
    write_metrics(tmp_path / "b" / "circle.metrics.json", bad)
    assert run(tmp_path / "a", tmp_path / "b") == 1
    (tmp_path / "b" / "circle.metrics.json").unlink()
    assert run(tmp_path / "a", tmp_path / "b") == 1  # a baseline scenario missing from NEW


@pytest.mark.parametrize(
    ("content", "message"),
    [
        (None, "no such file"),
        ("{not json", "not valid JSON"),
        ("[1, 2]", "expected a JSON object"),
        ('{"scenario": "x"}', "no 'metrics' object"),
        ('{"metrics": {"a": "text"}}', "not a number"),
    ],
    ids=["missing", "bad-json", "not-object", "no-metrics", "bad-value"],
)
def test_bad_input_exits_2_with_one_line(base_file, tmp_path, capsys, content, message):
    new = tmp_path / "new.metrics.json"
    if content is not None:
        new.write_text(content, encoding="utf-8")
    assert run(base_file, new) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1
    assert str(new) in err and message in err
    assert "Traceback" not in err


def test_directory_against_file_is_bad_input(base_file):
    assert run(base_file.parent, base_file) == 2


def test_negative_tolerance_is_bad_input(base_file):
    assert run(base_file, base_file, "--rtol", "-1") == 2


def _recording(path: Path, metrics: dict, reason: str = "complete") -> Path:
    n = 50
    t = np.arange(n) * 1e-3
    series = {"truth/position": np.zeros((n, 3))}
    meta = {
        "scenario": {"name": "hover_yaw", "seed": 1},
        "metrics": metrics,
        "termination": {"reason": reason, "t": 0.05},
        "passed": True,
    }
    write_recording(path, Episode("hover_yaw", t, series, meta))
    return path


def test_rrd_inputs(tmp_path, base_file, capsys):
    a = _recording(tmp_path / "a" / "hover_yaw.rrd", BASE["metrics"])
    b = _recording(tmp_path / "b" / "hover_yaw.rrd", BASE["metrics"])
    assert run(a, b) == 0
    assert "== hover_yaw" in capsys.readouterr().out
    assert run(base_file, b) == 0  # .metrics.json against .rrd
    worse = _recording(tmp_path / "c" / "hover_yaw.rrd", changed(rmse_position=1.0)["metrics"])
    assert run(a, worse) == 1
    stopped = _recording(tmp_path / "d" / "hover_yaw.rrd", BASE["metrics"], reason="crashed")
    assert run(a, stopped) == 1
    assert run(tmp_path / "a", tmp_path / "b") == 0  # directories of recordings


def test_unreadable_rrd_is_bad_input(tmp_path, base_file, capsys):
    junk = tmp_path / "junk.rrd"
    junk.write_bytes(b"\x00" * 10)
    assert run(base_file, junk) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and str(junk) in err


def test_module_entry_point(base_file, tmp_path):
    missing = tmp_path / "missing.metrics.json"
    root = str(Path(quadmj.__file__).resolve().parent.parent)
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([root, os.environ.get("PYTHONPATH", "")])}
    cmd = [sys.executable, "-m", "quadmj.compare", str(base_file), str(missing)]
    proc = subprocess.run(cmd, capture_output=True, text=True, check=False, env=env)
    assert proc.returncode == 2
    assert proc.stderr.strip().count("\n") == 0 and str(missing) in proc.stderr
    cmd[-1] = str(base_file)
    proc = subprocess.run(cmd, capture_output=True, text=True, check=False, env=env)
    assert proc.returncode == 0, proc.stderr


def test_directories_end_with_one_table_of_what_moved(tmp_path, capsys):
    other = copy.deepcopy(BASE)
    other["scenario"] = "circle"
    for d in ("a", "b"):
        write_metrics(tmp_path / d / "hover_yaw.metrics.json", BASE)
    write_metrics(tmp_path / "a" / "circle.metrics.json", other)
    moved = copy.deepcopy(other)
    moved["metrics"]["rmse_position"] = 0.0123 * 1.5
    moved["metrics"]["realtime_factor"] = 1.0  # a timing: never listed
    write_metrics(tmp_path / "b" / "circle.metrics.json", moved)
    assert run(tmp_path / "a", tmp_path / "b") == 1
    out = capsys.readouterr().out
    table = out[out.index("== all scenarios: 1 metric(s) moved") :].splitlines()
    assert table[1].split() == ["scenario", "metric", "baseline", "new", "delta", "rel", "status"]
    assert table[3].split() == [
        "circle", "rmse_position", "0.0123", "0.01845", "+0.00615", "+50.00%", "REGRESSED"
    ]  # fmt: skip
    assert len([line for line in table if line.startswith(("circle", "hover_yaw"))]) == 1


def test_update_rewrites_what_moved_and_lists_it(tmp_path, capsys):
    base, new = tmp_path / "base", tmp_path / "new"
    other = copy.deepcopy(BASE)
    other["scenario"] = "circle"
    write_metrics(base / "hover_yaw.metrics.json", BASE)
    write_metrics(base / "circle.metrics.json", other)
    write_metrics(base / "kept.metrics.json", {**BASE, "scenario": "kept"})
    same = {**BASE, "versions": {"quadmj": "9.9"}}  # within tolerance: left as it is
    write_metrics(new / "hover_yaw.metrics.json", same)
    moved = copy.deepcopy(other)
    moved["metrics"]["max_abs_error_z"] = 0.008
    write_metrics(new / "circle.metrics.json", moved)
    write_metrics(new / "fresh.metrics.json", {**BASE, "scenario": "fresh"})
    before = (base / "hover_yaw.metrics.json").read_bytes()
    assert run(base, new, "--update") == 0
    out = capsys.readouterr().out
    assert f"updated {base / 'circle.metrics.json'} (1 metric(s) moved)" in out
    assert f"updated {base / 'fresh.metrics.json'} (new baseline)" in out
    assert "2 baseline(s) rewritten, 2 unchanged" in out
    assert (base / "circle.metrics.json").read_bytes() == (new / "circle.metrics.json").read_bytes()
    assert (base / "fresh.metrics.json").exists() and (base / "kept.metrics.json").exists()
    assert (base / "hover_yaw.metrics.json").read_bytes() == before
    capsys.readouterr()
    assert run(base, new) == 1  # kept.metrics.json has no run in NEW: still reported missing
    (base / "kept.metrics.json").unlink()
    assert run(base, new) == 0


def test_update_needs_two_directories(base_file, capsys):
    assert run(base_file, base_file, "--update") == 2
    assert "--update needs two directories" in capsys.readouterr().err
