"""The experiment engine's executors survive what a long sweep meets: a worker SIGKILLed mid-run
(the OOM killer, a preempted node), a run that never ends, a SIGTERM, bad flags. Each test uses
a real process and a real signal; the runs are short (0.4 s of simulated time)."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from quadmj.experiments.engine import execute_runs
from quadmj.experiments.executors import LocalPool
from quadmj.experiments.plan import plan
from quadmj.experiments.records import TIMING_COLUMNS
from quadmj.experiments.spec import load_sweep

REPO = Path(__file__).resolve().parent.parent
SCENARIOS = REPO / "scenarios"

LOST = """\
name: lost
scenarios: [{s}]
set: [duration=0.4]
axes:
  plant.mass_scale: [0.9, 1.0, 1.1]
seeds: 4
"""


def _compare(a, b) -> None:
    """Two results tables are equal row for row and value for value, timing columns aside."""
    cols = [c for c in a.column_names if c not in TIMING_COLUMNS]
    assert cols == [c for c in b.column_names if c not in TIMING_COLUMNS]
    assert a.select(cols).to_pylist() == b.select(cols).to_pylist()


def _lines(path: Path) -> int:
    return path.read_text().count("\n") if path.exists() else 0


def _descendants(pid: int) -> list[int]:
    """Every process below ``pid`` (Linux /proc)."""
    out, todo = [], [pid]
    while todo:
        p = todo.pop()
        try:
            kids = Path(f"/proc/{p}/task/{p}/children").read_text().split()
        except OSError:
            continue
        out += [int(k) for k in kids]
        todo += [int(k) for k in kids]
    return out


def _cmdline(pid: int) -> bytes:
    try:
        return Path(f"/proc/{pid}/cmdline").read_bytes()
    except OSError:
        return b""


def _journal_is_whole(path: Path) -> None:
    text = path.read_text()
    assert text.endswith("\n")
    for line in text.splitlines():
        json.loads(line)


def _wait_for(pred, timeout: float = 90.0, what: str = "") -> object:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        got = pred()
        if got:
            return got
        time.sleep(0.02)
    raise AssertionError(f"timed out waiting for {what}")


@pytest.fixture(scope="module")
def lost(tmp_path_factory):
    """The sweep file and its table from an undisturbed run with one job in this process."""
    from quadmj.sweep import main

    d = tmp_path_factory.mktemp("lost")
    path = d / "lost.yaml"
    path.write_text(LOST.format(s=SCENARIOS / "noise_mocap.yaml"))
    out = d / "reference"
    assert main([str(path), "--out", str(out), "--jobs", "1", "--no-progress", "--no-plots"]) == 0
    return path, out / "results.parquet"


def _sweep(path: Path, out: Path, *flags: str) -> subprocess.Popen:
    cmd = [sys.executable, "-m", "quadmj.sweep", str(path), "--out", str(out), "--no-plots"]
    return subprocess.Popen(
        [*cmd, *flags], stdout=subprocess.PIPE, stderr=subprocess.PIPE, cwd=REPO
    )


def test_a_sigkilled_pool_worker_costs_nothing(lost, tmp_path):
    import pyarrow.parquet as pq

    path, reference = lost
    out = tmp_path / "killed"
    proc = _sweep(path, out, "--jobs", "2", "--no-progress")
    _wait_for(lambda: _lines(out / "journal.jsonl") >= 2, what="two finished runs")
    workers = [p for p in _descendants(proc.pid) if b"spawn_main" in _cmdline(p)]
    assert len(workers) == 2, workers
    os.kill(workers[0], signal.SIGKILL)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 0, err.decode()
    assert b"warning: a worker was lost (killed by SIGKILL)" in err  # almost always mid-run
    _compare(pq.read_table(reference), pq.read_table(out / "results.parquet"))


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="PR_SET_PDEATHSIG is Linux's")
def test_no_worker_outlives_a_sigkilled_sweep(tmp_path):
    """Killed in the middle of runs of minutes, the sweep takes its workers with it at once."""
    path = tmp_path / "long.yaml"
    path.write_text(
        f"name: long\nscenarios: [{SCENARIOS / 'noise_mocap.yaml'}]\n"
        "axes: {duration: [0.2, 600, 601]}\n"
    )
    out = tmp_path / "parent_killed"
    proc = _sweep(path, out, "--jobs", "2", "--no-progress")
    _wait_for(lambda: _lines(out / "journal.jsonl") >= 1, what="a finished run")
    time.sleep(0.5)  # both workers are in a long run now
    workers = [p for p in _descendants(proc.pid) if b"spawn_main" in _cmdline(p)]
    assert len(workers) == 2
    proc.kill()
    proc.communicate(timeout=30)
    _wait_for(
        lambda: not [p for p in workers if b"spawn_main" in _cmdline(p)],
        timeout=10,
        what="the workers of a killed sweep to end",
    )


def test_a_run_lost_more_often_than_the_retries_is_an_error_row(lost, tmp_path):
    """Through the Python API: a worker 0.1 s into a run is SIGKILLed, with no retry allowed."""
    import threading

    path, _ = lost
    runs = plan(load_sweep(path))[:4]
    warnings: list[str] = []
    with LocalPool(2, retries=0, warn=warnings.append) as pool:
        killed: list[int] = []

        def kill_a_busy_worker() -> None:
            deadline = time.monotonic() + 60
            while not killed and time.monotonic() < deadline:
                for w in list(pool._workers):
                    began = w.started
                    if began is not None and time.monotonic() - began > 0.1 and w.process.pid:
                        os.kill(w.process.pid, signal.SIGKILL)
                        killed.append(w.process.pid)
                        return
                time.sleep(0.005)

        killer = threading.Thread(target=kill_a_busy_worker, daemon=True)
        killer.start()
        records = execute_runs(runs, tmp_path, executor=pool)
        killer.join()
        assert len(killed) == 1
        errors = [r for r in records if r["status"] == "error"]
        assert len(errors) == 1 and len(warnings) == 1
        assert "its worker was lost 1 time(s), the last killed by SIGKILL" in errors[0]["message"]
        assert "--retries 0" in errors[0]["message"]
        assert all(r["status"] in ("pass", "fail") for r in records if r is not errors[0])
        # the pool replaced the worker and stays warm for the next call; the journal keeps
        # the error row, and a second call runs that run again (errors are not results)
        pids = {w.process.pid for w in pool._workers}
        again = execute_runs(runs, tmp_path, executor=pool)
        assert [r["status"] for r in again if r["key"] == errors[0]["key"]] != ["error"]
        assert {w.process.pid for w in pool._workers} == pids
        assert [r for r in again if r["key"] != errors[0]["key"]] == [
            r for r in records if r["key"] != errors[0]["key"]
        ]


def test_groups_of_runs_give_the_records_of_single_runs(lost):
    path, _ = lost
    runs = plan(load_sweep(path))[:5]
    with LocalPool(2) as pool:
        one = execute_runs(runs, None, executor=pool)
        three = execute_runs(runs, None, executor=pool, group_size=3)
    timing = set(TIMING_COLUMNS)

    def strip(r):
        return {**r, "wall_s": None, "startup_s": None} | {
            "metrics": {k: v for k, v in r["metrics"].items() if k not in timing}
        }

    assert [strip(r) for r in one] == [strip(r) for r in three]


def test_a_run_past_the_timeout_is_stopped_and_recorded(tmp_path):
    import pyarrow.parquet as pq

    path = tmp_path / "slow.yaml"
    path.write_text(
        f"name: slow\nscenarios: [{SCENARIOS / 'noise_mocap.yaml'}]\n"
        "axes: {duration: [0.2, 600]}\n"
    )
    out = tmp_path / "out"
    t0 = time.monotonic()
    proc = _sweep(path, out, "--jobs", "1", "--run-timeout", "3", "--no-progress")
    _, err = proc.communicate(timeout=120)
    assert time.monotonic() - t0 < 60
    assert proc.returncode == 3, err.decode()
    rows = pq.read_table(out / "results.parquet").to_pylist()
    assert len(rows) == 2 and rows[0]["status"] in ("pass", "fail")
    assert rows[1]["status"] == "error"
    assert rows[1]["message"] == "error: stopped at the run time limit of 3 s (--run-timeout)"


def test_one_sigterm_ends_a_pool_sweep_at_once_and_it_resumes(lost, tmp_path):
    import pyarrow.parquet as pq

    path, reference = lost
    out = tmp_path / "term"
    proc = _sweep(path, out, "--jobs", "2", "--no-progress")
    _wait_for(lambda: _lines(out / "journal.jsonl") >= 2, what="two finished runs")
    workers = [p for p in _descendants(proc.pid) if b"spawn_main" in _cmdline(p)]
    os.kill(workers[0], signal.SIGKILL)  # a lost worker does not keep the sweep alive either
    time.sleep(0.2)
    t0 = time.monotonic()
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=30)
    assert time.monotonic() - t0 < 10
    assert proc.returncode == 143 and b"rerun the same command to resume" in err
    assert not [p for p in workers if Path(f"/proc/{p}").exists() and b"spawn" in _cmdline(p)]
    done = _lines(out / "journal.jsonl")
    assert done < 12, "the sweep finished before the SIGTERM: make it longer"
    _journal_is_whole(out / "journal.jsonl")
    again = _sweep(path, out, "--jobs", "2", "--no-progress")
    _, err = again.communicate(timeout=120)
    assert again.returncode == 0, err.decode()
    _compare(pq.read_table(reference), pq.read_table(out / "results.parquet"))


def test_a_sigkilled_ray_worker_costs_nothing(lost, tmp_path):
    pytest.importorskip("ray", reason="ray is not installed (pip install 'quadmj[ray]')")
    import pyarrow.parquet as pq

    path, reference = lost
    out = tmp_path / "ray"
    proc = _sweep(path, out, "--jobs", "2", "--ray", "--no-progress")

    def a_busy_ray_worker() -> list[int]:
        if _lines(out / "journal.jsonl") < 1:
            return []
        return [p for p in _descendants(proc.pid) if _cmdline(p).startswith(b"ray::run_group")]

    busy = _wait_for(a_busy_ray_worker, timeout=120, what="a Ray worker running a group")
    assert isinstance(busy, list)
    os.kill(busy[0], signal.SIGKILL)
    _, err = proc.communicate(timeout=180)
    assert proc.returncode == 0, err.decode()
    _compare(pq.read_table(reference), pq.read_table(out / "results.parquet"))


def test_one_sigterm_ends_a_ray_sweep_at_once(lost, tmp_path):
    """Ray's core installs its own SIGTERM handler; the sweep's must still be the one that runs."""
    pytest.importorskip("ray", reason="ray is not installed (pip install 'quadmj[ray]')")
    path, _ = lost
    out = tmp_path / "ray_term"
    proc = _sweep(path, out, "--jobs", "2", "--ray", "--no-progress")
    _wait_for(lambda: _lines(out / "journal.jsonl") >= 1, timeout=120, what="a finished run")
    t0 = time.monotonic()
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=60)
    assert time.monotonic() - t0 < 15
    assert proc.returncode == 143 and b"rerun the same command to resume" in err, err.decode()
    _journal_is_whole(out / "journal.jsonl")


@pytest.mark.parametrize(
    ("flags", "expected"),
    [
        (["--retries", "-1"], "error: --retries: expected an integer >= 0, got '-1'"),
        (["--retries", "two"], "error: --retries: expected an integer >= 0, got 'two'"),
        (["--run-timeout", "0"], "error: --run-timeout: expected a positive number of seconds"),
        (["--run-timeout", "-5"], "error: --run-timeout: expected a positive number of seconds"),
        (["--run-timeout", "nan"], "error: --run-timeout: expected a positive number of seconds"),
        (["--run-timeout", "soon"], "error: --run-timeout: expected a positive number of"),
    ],
)
def test_bad_retries_and_run_timeout_are_one_line_exit_2(lost, tmp_path, capsys, flags, expected):
    from quadmj.bench import main as bench_main
    from quadmj.sweep import main

    path, _ = lost
    out = tmp_path / "o"
    assert main([str(path), "--out", str(out), "--no-progress", *flags]) == 2
    err = capsys.readouterr().err
    assert err.startswith(expected) and err.count("\n") == 1, err
    assert not out.exists()
    assert bench_main(["--scenarios", str(SCENARIOS / "wind_1n.yaml"), *flags]) == 2
    err = capsys.readouterr().err
    assert err.startswith(expected) and err.count("\n") == 1, err


def test_a_bench_cell_past_the_timeout_is_an_error_cell(tmp_path, capsys):
    from quadmj.bench import main as bench_main

    out = tmp_path / "bench"
    argv = ["--scenarios", str(SCENARIOS / "yaw_drift_120s.yaml"), "--controllers", "scenario"]
    code = bench_main([*argv, "--run-timeout", "2", "--no-plots", "--quiet", "--out", str(out)])
    err = capsys.readouterr().err
    assert code == 3 and err.count("\n") == 1, err
    assert "yaw_drift_120s x scenario: error: stopped at the run time limit of 2 s" in err
    md = (out / "results.md").read_text()
    assert "**ERROR** (stopped at the run time limit of 2 s (--run-timeout))" in md
