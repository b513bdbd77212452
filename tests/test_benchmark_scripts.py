"""The benchmark script runs (a smoke test: nothing here asserts on timings)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent


def test_perf_quick_runs_and_reports_every_part(tmp_path):
    out = tmp_path / "perf.json"
    proc = subprocess.run(
        [sys.executable, str(REPO / "benchmarks" / "perf.py"), "--quick", "--out", str(out)],
        capture_output=True,
        text=True,
        timeout=300,
        check=False,
    )
    assert proc.returncode == 0, proc.stderr
    doc = json.loads(out.read_text())
    assert {
        "a_bare_mj_step",
        "b_plant_step",
        "c_sensors_ideal",
        "d_controller",
        "e_reference_sample",
        "f_write_recording",
        "g_closed_loop_with_files",
    } <= set(doc["parts"])
    assert doc["termination"] == "completed"
    assert "startup" in doc and "target" in doc
    inter = doc["interleaved"]
    for key in ("loop_cpu", "recording_wall", "recording_cpu"):
        r = inter[key]
        assert len(r["per_alternation"]) == inter["alternations"]
        assert r["min"] <= r["median"] <= r["max"] and r["median"] > 1.0
    assert (
        doc["target"]["closed_loop_with_recording_ratio_wall"] == inter["recording_wall"]["median"]
    )
    assert "closed loop with recording" in proc.stdout


def test_memory_quick_runs(tmp_path):
    out = tmp_path / "memory.json"
    proc = subprocess.run(
        [sys.executable, str(REPO / "benchmarks" / "memory.py"), "--durations", "1", "--rates",
         "full", "100", "--out", str(out)],
        capture_output=True,
        text=True,
        timeout=300,
        check=False,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    rows = json.loads(out.read_text())
    assert [r["record_rate"] for r in rows] == ["full", "100"]
    assert all(r["peak_rss_mb"] > 0 and r["exit_code"] in (0, 1) for r in rows)
    assert rows[1]["rrd_mb"] < rows[0]["rrd_mb"]  # the decimated file is smaller
