"""Atomic, paired, concurrency-safe outputs (quadmj.outputs): fault injection, signals, races.

The runs are short (``--set duration=...``); the subprocess tests pay mostly for start-up.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from quadmj import run as cli
from quadmj.outputs import RunOutputs, open_pair
from quadmj.recording import read_recording, read_recording_meta

REPO = Path(__file__).resolve().parent.parent
STEP_X = REPO / "scenarios" / "step_x.yaml"


def _pair(out: Path, name: str = "step_x") -> tuple[bytes, bytes]:
    return (out / f"{name}.metrics.json").read_bytes(), (out / f"{name}.rrd").read_bytes()


def _temporaries(out: Path) -> list[Path]:
    return sorted(out.glob(".*.tmp"))


def _consistent(out: Path, name: str = "step_x") -> dict:
    """The pair in ``out`` is complete and from one run; returns the metrics document."""
    doc = json.loads((out / f"{name}.metrics.json").read_text())
    meta = read_recording_meta(out / f"{name}.rrd")
    assert meta["run_id"] == doc["run_id"]
    episode = read_recording(out / f"{name}.rrd")  # every chunk decodes (CRC-checked)
    assert len(episode) == round(doc["metrics"]["simulated_time_s"] / 0.001)
    assert episode.meta["metrics"]["position_error_max_m"] == doc["metrics"]["position_error_max_m"]
    return doc


def test_commit_moves_both_files_and_discard_keeps_the_previous_pair(tmp_path):
    with RunOutputs(tmp_path, "x") as o:
        o.rrd_tmp.write_bytes(b"new rrd")
        o.commit({"a": 1})
    assert (tmp_path / "x.rrd").read_bytes() == b"new rrd"
    doc = json.loads((tmp_path / "x.metrics.json").read_text())
    assert doc == {"a": 1, "run_id": o.run_id}
    before = _pair(tmp_path, "x")
    with pytest.raises(RuntimeError), RunOutputs(tmp_path, "x") as o2:
        o2.rrd_tmp.write_bytes(b"half")
        raise RuntimeError("the run failed")
    assert _pair(tmp_path, "x") == before and not _temporaries(tmp_path)
    assert o2.rrd_tmp.name.startswith(".x.") and o2.rrd_tmp.name.endswith(".rrd.tmp")


def test_a_failed_metrics_write_leaves_the_previous_pair(tmp_path, monkeypatch):
    with RunOutputs(tmp_path, "x") as o:
        o.rrd_tmp.write_bytes(b"old")
        o.commit({"v": 1})
    before = _pair(tmp_path, "x")
    real = Path.write_text

    def full_disk(self, *args, **kwargs):
        if self.name.endswith(".metrics.json.tmp"):
            real(self, "{ half", encoding="utf-8")
            raise OSError(28, "No space left on device", str(self))
        return real(self, *args, **kwargs)

    monkeypatch.setattr(Path, "write_text", full_disk)
    with pytest.raises(OSError), RunOutputs(tmp_path, "x") as o:
        o.rrd_tmp.write_bytes(b"new")
        o.commit({"v": 2})
    assert _pair(tmp_path, "x") == before and not _temporaries(tmp_path)


def test_open_pair_holds_the_lock_while_opening(tmp_path):
    with RunOutputs(tmp_path, "x") as o:
        o.rrd_tmp.write_bytes(b"rrd")
        o.commit({"v": 1})
    m, r = open_pair(tmp_path, "x")
    with m, r:
        with RunOutputs(tmp_path, "x") as o2:  # a later commit does not change open files
            o2.rrd_tmp.write_bytes(b"rrd 2")
            o2.commit({"v": 2})
        assert json.loads(m.read())["v"] == 1 and r.read() == b"rrd"


def test_a_write_failing_midway_keeps_the_previous_outputs(tmp_path, monkeypatch, capsys):
    from quadmj.recording.writer import RecordingWriter

    out = tmp_path / "out"
    assert cli.main([str(STEP_X), "--set", "duration=1", "--out", str(out), "--no-progress"]) == 1
    before = _pair(out)
    real = RecordingWriter.write
    calls = []

    def failing(self, start, t, series):
        calls.append(start)
        if len(calls) == 2:
            raise OSError(28, "No space left on device", str(self.path))
        return real(self, start, t, series)

    monkeypatch.setattr(RecordingWriter, "write", failing)
    capsys.readouterr()
    code = cli.main([str(STEP_X), "--set", "duration=6", "--out", str(out), "--no-progress"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 3 and len(err) == 1 and "No space left on device" in err[0], err
    assert _pair(out) == before and not _temporaries(out)
    _consistent(out)


def test_a_recording_that_does_not_read_back_is_not_moved_into_place(tmp_path, monkeypatch):
    import quadmj.recording.writer as writer

    out = tmp_path / "out"
    assert cli.main([str(STEP_X), "--set", "duration=1", "--out", str(out), "--no-progress"]) == 1
    before = _pair(out)
    real_verify = writer._verify

    def truncate_then_verify(path):  # e.g. a short write on a full disk that rerun did not report
        data = path.read_bytes()
        path.write_bytes(data[: len(data) // 2])
        real_verify(path)

    monkeypatch.setattr(writer, "_verify", truncate_then_verify)
    code = cli.main([str(STEP_X), "--set", "duration=1.5", "--out", str(out), "--no-progress"])
    assert code == 3
    assert _pair(out) == before and not _temporaries(out)


def test_an_early_stop_still_writes_its_whole_pair(tmp_path):
    out = tmp_path / "out"
    diverge = "initial.angular_velocity=[1.0e+12, 0, 0]"
    code = cli.main([str(STEP_X), "--out", str(out), "--no-progress", "--set", diverge])
    assert code == 1
    doc = _consistent(out)
    assert doc["termination"]["reason"] == "non_finite" and not _temporaries(out)


def _spawn(out: Path, duration: float, *extra: str) -> subprocess.Popen:
    args = [sys.executable, "-m", "quadmj.run", str(STEP_X), "--out", str(out), "--no-progress"]
    args += ["--set", f"duration={duration}", *extra]
    return subprocess.Popen(
        args, cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
    )


@pytest.mark.parametrize("sig, code", [(signal.SIGTERM, 143), (signal.SIGINT, 130)])
def test_a_signal_stops_the_run_and_keeps_the_previous_outputs(tmp_path, sig, code):
    out = tmp_path / "out"
    assert cli.main([str(STEP_X), "--set", "duration=1", "--out", str(out), "--no-progress"]) == 1
    before = _pair(out)
    proc = _spawn(out, 600.0)
    deadline = time.monotonic() + 60
    while not _temporaries(out):  # the run is streaming its recording
        assert proc.poll() is None and time.monotonic() < deadline, proc.communicate()
        time.sleep(0.05)
    proc.send_signal(sig)
    _, stderr = proc.communicate(timeout=60)
    assert proc.returncode == code, stderr
    lines = stderr.strip().splitlines()
    assert len(lines) == 1 and "interrupted by" in lines[0] and "Traceback" not in stderr
    assert _pair(out) == before and not _temporaries(out)


def test_two_concurrent_runs_into_one_out_leave_one_valid_pair(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    procs = [_spawn(out, d) for d in (1.5, 2.0)]
    for p in procs:
        _, stderr = p.communicate(timeout=120)
        assert p.returncode in (0, 1), stderr
    doc = _consistent(out)
    assert doc["metrics"]["simulated_time_s"] in (1.5, 2.0)
    assert not _temporaries(out)
    assert sorted(p.name for p in out.iterdir()) == [
        ".step_x.lock",
        "step_x.metrics.json",
        "step_x.rrd",
    ]


def test_outputs_do_not_depend_on_the_working_directory(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert cli.main([str(STEP_X), "--set", "duration=0.5", "--out", "rel", "--no-progress"]) == 1
    _consistent(tmp_path / "rel")
    assert os.listdir(tmp_path) == ["rel"]


def _dead_pid() -> int:
    proc = subprocess.Popen([sys.executable, "-c", "pass"])
    proc.wait()
    return proc.pid


def test_stale_temporaries_of_dead_processes_of_this_host_are_removed(tmp_path):
    from quadmj.outputs import process_tag, remove_stale_temporaries

    host, pid = process_tag().rsplit(".", 1)
    assert pid == str(os.getpid()) and "." not in host
    dead = _dead_pid()
    files = {
        "stale_rrd": f".step_x.{host}.{dead}.0123456789ab.rrd.tmp",
        "stale_metrics": f".step_x.{host}.{dead}.0123456789ab.metrics.json.tmp",
        "stale_nested": f"..step_x.{host}.{dead}.0123456789ab.rrd.tmp.{dead}.abcdef012345.tmp",
        "live": f".step_x.{host}.{os.getpid()}.0123456789ab.rrd.tmp",
        "other_host": f".step_x.{host}x.{dead}.0123456789ab.rrd.tmp",
        "other_name": f".step_xy.{host}.{dead}.0123456789ab.rrd.tmp",
        "final": "step_x.rrd",
    }
    for name in files.values():
        (tmp_path / name).write_bytes(b"x")
    removed = remove_stale_temporaries(tmp_path, "step_x")
    stale = {files[k] for k in ("stale_rrd", "stale_metrics", "stale_nested")}
    assert {p.name for p in removed} == stale
    assert {p.name for p in tmp_path.iterdir()} == set(files.values()) - stale
    # any name (the sweep's runs/ folder)
    assert {p.name for p in remove_stale_temporaries(tmp_path, None)} == {files["other_name"]}


def test_a_sigkilled_run_leaves_temporaries_that_the_next_run_removes(tmp_path):
    """SIGKILL cannot be handled: the hidden .rrd.tmp stays, until the next run of the same name
    into the same directory; the pair of that run is whole."""
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "quadmj.run",
            str(STEP_X),
            "--set",
            "duration=60",
            "--out",
            str(tmp_path),
            "--no-progress",
        ],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    try:
        deadline = time.monotonic() + 60
        while not _temporaries(tmp_path) and time.monotonic() < deadline:
            time.sleep(0.05)
        time.sleep(0.3)
    finally:
        proc.kill()
        proc.wait()
    left = _temporaries(tmp_path)
    assert left, "the killed run left no temporary to clean (it should have been streaming)"
    assert cli.main(
        [str(STEP_X), "--set", "duration=0.05", "--out", str(tmp_path), "--no-progress"]
    ) in (0, 1)
    assert _temporaries(tmp_path) == []
    _consistent(tmp_path)
