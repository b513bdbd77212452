"""Live viewing (--spawn / --connect): headless, against a real gRPC server started in the test
(`rerun --serve-grpc --save FILE`, which writes what it receives to FILE)."""

from __future__ import annotations

import contextlib
import os
import signal
import socket
import subprocess
import sys
import time
import warnings
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
import rerun as rr
import rerun.blueprint as rrb
from rerun.chunk import RrdReader
from rerun.error_utils import RerunWarning

from quadmj.errors import ConfigError
from quadmj.recording import live


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


class Server:
    """A ``rerun --serve-grpc`` process that saves everything it receives."""

    def __init__(self, tmp: Path):
        self.port = _free_port()
        self.url = f"rerun+http://127.0.0.1:{self.port}/proxy"
        self.save = tmp / "received.rrd"
        # The server binary itself (not the `rerun` Python wrapper, whose child would outlive a
        # terminate()), in its own session so that stop() can end the whole group.
        exe = live._rerun_binary()
        assert exe is not None, "rerun-sdk ships no rerun binary"
        self.proc = subprocess.Popen(
            [
                *(exe, "--serve-grpc", "--bind", "127.0.0.1"),
                *("--port", str(self.port), "--save", str(self.save)),
            ],
            stdout=subprocess.DEVNULL,
            stderr=subprocess.PIPE,
            start_new_session=True,
        )
        deadline = time.monotonic() + 30
        while not live._reachable("127.0.0.1", self.port, timeout=0.2):
            if self.proc.poll() is not None or time.monotonic() > deadline:
                self.stop()
                pytest.fail(f"rerun --serve-grpc did not start: {self.proc.stderr.read()!r}")
            time.sleep(0.1)

    def stop(self) -> None:
        # Ctrl-C first: the server then finishes writing what it received to --save; then
        # harder signals to the whole process group (its own session), never leaving a child.
        for sig, wait in ((signal.SIGINT, 10), (signal.SIGTERM, 5), (signal.SIGKILL, 5)):
            if self.proc.poll() is not None:
                break
            os.killpg(self.proc.pid, sig)
            try:
                self.proc.wait(wait)
            except subprocess.TimeoutExpired:
                continue
        with contextlib.suppress(ProcessLookupError):
            os.killpg(self.proc.pid, signal.SIGKILL)  # anything left in the group
        if self.proc.stderr is not None:
            self.proc.stderr.close()

    def received(self, entity: str, rows: int) -> RrdReader:
        """What the server saved, once ``entity`` has ``rows`` rows and the file has stopped
        growing (the server writes asynchronously; waits up to 30 s); then the server stops."""
        deadline = time.monotonic() + 30
        size = -1
        while True:
            now = self.save.stat().st_size if self.save.is_file() else -1
            if now == size and self._count(entity) >= rows:
                break
            if time.monotonic() > deadline or self.proc.poll() is not None:
                break
            size = now
            time.sleep(0.5)
        self.stop()
        reader = self._read()
        assert reader is not None, "the server saved no recording"
        return reader

    def _count(self, entity: str) -> int:
        reader = self._read()
        try:
            return -1 if reader is None else len(_rows(reader, entity))
        except RuntimeError:  # a frame still being written
            return -1

    def _read(self) -> RrdReader | None:
        if not self.save.is_file():
            return None
        with warnings.catch_warnings():  # the server's file has no footer (a stream, not a save)
            warnings.simplefilter("ignore", RerunWarning)
            try:
                reader = RrdReader(self.save)
                reader.recordings()
                return reader
            except (ValueError, OSError, RuntimeError):  # nothing complete written yet
                return None


@pytest.fixture
def server(tmp_path) -> Iterator[Server]:
    srv = Server(tmp_path)
    yield srv
    srv.stop()


def _rows(reader: RrdReader, entity: str) -> np.ndarray:
    out = []
    for chunk in reader.stream():
        if chunk.entity_path == entity and not chunk.is_static:
            batch = chunk.to_record_batch()
            col = next(c for c in batch.column_names if c.endswith("Scalars:scalars"))
            times = batch.column("sim_time").to_numpy()
            vals = batch.column(col).to_pylist()
            out += [(int(t), *v) for t, v in zip(times, vals, strict=True)]
    return np.array(sorted(out))


@pytest.mark.parametrize(
    "addr, url",
    [
        (None, "rerun+http://127.0.0.1:9876/proxy"),
        ("9877", "rerun+http://127.0.0.1:9877/proxy"),
        ("localhost:1234", "rerun+http://localhost:1234/proxy"),
        ("rerun+http://10.0.0.2:9876/proxy", "rerun+http://10.0.0.2:9876/proxy"),
        ("rerun+https://viewer.example:443/proxy", "rerun+https://viewer.example:443/proxy"),
    ],
)
def test_connect_addresses(addr, url):
    assert live.grpc_url(addr) == url


@pytest.mark.parametrize("addr", ["http://127.0.0.1:9876", "rerun+http://h:1/other", "0", "a b"])
def test_bad_connect_addresses_are_one_line_errors(addr):
    with pytest.raises(ConfigError, match=r"^--connect: ") as info:
        live.grpc_url(addr)
    assert "\n" not in str(info.value)


def test_nothing_listening_is_found_before_the_run():
    port = _free_port()
    with pytest.raises(
        ConnectionError, match=f"no Rerun viewer or server is listening at .*{port}"
    ):
        live.live_view(spawn=False, connect=str(port), connect_given=True)
    assert live.live_view(spawn=False, connect=None, connect_given=False) is None


def test_the_stream_reaches_the_server_and_the_file_with_one_blueprint(server, tmp_path):
    path = tmp_path / "run.rrd"
    view = live.live_view(spawn=False, connect=server.url, connect_given=True)
    rec = rr.RecordingStream("quadmj-live-test", recording_id="r1")
    bp = rrb.Blueprint(rrb.TimeSeriesView(origin="/a", name="a view"))
    live.open_sinks(rec, path, bp, view)
    t = np.arange(50) * 0.01
    rec.send_columns(
        "a/b",
        indexes=[rr.TimeColumn("sim_time", duration=t)],
        columns=rr.Scalars.columns(scalars=np.sin(t)),
    )
    live.flush(rec, view)
    rec.disconnect()
    sent, got = RrdReader(path), server.received("/a/b", 50)
    np.testing.assert_array_equal(_rows(got, "/a/b"), _rows(sent, "/a/b"))
    assert len(_rows(got, "/a/b")) == 50
    assert [s.recording_id for s in got.recordings()] == ["r1"]
    assert len(got.blueprints()) == 1 == len(sent.blueprints())


def test_spawn_without_a_display_is_one_line_and_leaves_no_viewer(tmp_path, monkeypatch):
    """The real viewer binary, headless: it exits at once; quadmj says so (exit 3)."""
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    port = _free_port()
    started = []
    real_start = live._start_viewer

    def start(exe, p):
        started.append(real_start(exe, p))
        return started[-1]

    monkeypatch.setattr(live, "DEFAULT_PORT", port)
    monkeypatch.setattr(live, "_start_viewer", start)
    try:
        with pytest.raises(ConnectionError, match=r"^--spawn: the Rerun viewer "):
            live.live_view(spawn=True, connect=None, connect_given=False)
    finally:
        for proc in started:  # never leave a viewer behind, whatever happened
            if proc.poll() is None:
                os.killpg(proc.pid, signal.SIGKILL)
            proc.wait(10)


def test_the_server_process_ends_with_the_test(tmp_path):
    srv = Server(tmp_path)
    pid = srv.proc.pid
    srv.stop()
    assert srv.proc.poll() is not None
    with pytest.raises(ProcessLookupError):
        os.killpg(pid, 0)  # nothing of its process group is left


def test_a_viewer_that_goes_away_leaves_the_file_complete(server, tmp_path, capsys):
    path = tmp_path / "run.rrd"
    view = live.live_view(spawn=False, connect=server.url, connect_given=True)
    rec = rr.RecordingStream("quadmj-live-test", recording_id="r2")
    live.open_sinks(rec, path, rrb.Blueprint(rrb.TimeSeriesView(origin="/a")), view)
    rec.set_time("sim_time", duration=0.0)
    rec.log("a/b", rr.Scalars([1.0]))
    live.flush(rec, view)
    server.stop()  # the viewer is closed mid-run
    t = np.arange(1, 200) * 0.01
    rec.send_columns(
        "a/b",
        indexes=[rr.TimeColumn("sim_time", duration=t)],
        columns=rr.Scalars.columns(scalars=t),
    )
    live.flush(rec, view)  # a warning at most, never an exception
    rec.disconnect()
    assert len(_rows(RrdReader(path), "/a/b")) == 200


# ------------------------------------------------------------------------------------------------
# The command line: quadmj SCENARIO --connect / --spawn


def _cli(*args: str, cwd: Path) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "quadmj.run", *args],
        capture_output=True,
        text=True,
        cwd=cwd,
        timeout=180,
        check=False,
    )


def _scalar_entities(reader: RrdReader) -> dict[str, np.ndarray]:
    names = {c.entity_path for c in reader.stream() if not c.is_static}
    out = {}
    for name in sorted(names):
        if name.startswith(("/truth/", "/measurement/", "/reference/")):
            rows = _rows(reader, name)
            if rows.size:
                out[name] = rows
    return out


def test_connect_streams_the_run_as_the_file_has_it(server, tmp_path):
    proc = _cli(
        "step_x", "--set", "duration=0.3", "--connect", server.url, "--out", "out", cwd=tmp_path
    )
    assert proc.returncode in (0, 1), proc.stderr
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RerunWarning)
        sent = RrdReader(tmp_path / "out" / "step_x.rrd")
    got = server.received("/truth/position", len(_rows(sent, "/truth/position")))
    a, b = _scalar_entities(sent), _scalar_entities(got)
    assert "/truth/position" in a and a.keys() == b.keys()
    for key in a:
        np.testing.assert_array_equal(b[key], a[key], err_msg=key)
    assert [r.recording_id for r in got.recordings()] == [r.recording_id for r in sent.recordings()]
    # the same default blueprints: the layout saved at open and the one refined at close
    assert len(got.blueprints()) == 2 == len(sent.blueprints())


def test_connect_to_nothing_fails_before_the_run(tmp_path):
    port = _free_port()
    proc = _cli("step_x", "--connect", str(port), "--out", "out", cwd=tmp_path)
    assert proc.returncode == 3
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and f"127.0.0.1:{port}" in lines[0], proc.stderr
    assert not (tmp_path / "out" / "step_x.rrd").exists()
    bad = _cli("step_x", "--connect", "http://x:1", "--out", "out", cwd=tmp_path)
    assert bad.returncode == 2 and "--connect" in bad.stderr
    norec = _cli("step_x", "--spawn", "--no-record", cwd=tmp_path)
    assert norec.returncode == 2 and "drop --no-record" in norec.stderr


def test_spawn_starts_a_viewer_then_streams_to_it(server, tmp_path, monkeypatch):
    """--spawn: the viewer process is replaced by the test's server (no display here)."""
    from quadmj import run as cli

    calls = []

    def fake_start(exe, port):
        calls.append((exe, port))
        return server.proc  # "the viewer": the test's server, already listening

    monkeypatch.setattr(live, "DEFAULT_PORT", server.port)
    monkeypatch.setattr(live, "_start_viewer", fake_start)
    monkeypatch.setattr(live, "_reachable", _reachable_after(calls, live._reachable))
    code = cli.main(["step_x", "--set", "duration=0.2", "--spawn", "--out", str(tmp_path / "o")])
    assert code in (0, 1)
    assert calls == [(live._rerun_executable(), server.port)]
    got = _scalar_entities(server.received("/truth/position", 200))
    assert "/truth/position" in got and len(got["/truth/position"]) == 200


def _reachable_after(calls, real):
    """Reports the port closed until the (fake) spawn has been called, then asks for real."""

    def reachable(host, port, timeout=live.CONNECT_TIMEOUT_S):
        return bool(calls) and real(host, port, timeout)

    return reachable


def test_a_failing_live_view_is_one_warning_line(tmp_path):
    """An endpoint that accepts TCP but is no Rerun server: one warning, no Rust log lines."""
    port = _free_port()
    http = subprocess.Popen(
        [sys.executable, "-m", "http.server", str(port), "--bind", "127.0.0.1"],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,
    )
    try:
        deadline = time.monotonic() + 20
        while not live._reachable("127.0.0.1", port, timeout=0.2):
            assert time.monotonic() < deadline and http.poll() is None, "http.server did not start"
            time.sleep(0.1)
        env = {k: v for k, v in os.environ.items() if k != "RUST_LOG"}
        proc = subprocess.run(
            [
                *(sys.executable, "-m", "quadmj.run", "step_x", "--set", "duration=0.2"),
                *("--connect", f"127.0.0.1:{port}", "--out", "out"),
            ],
            capture_output=True,
            text=True,
            cwd=tmp_path,
            env=env,
            timeout=180,
            check=False,
        )
    finally:
        os.killpg(http.pid, signal.SIGTERM)
        http.wait(10)
    assert proc.returncode in (0, 1), proc.stderr
    lines = [line for line in proc.stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith("warning: live view "), proc.stderr
    assert (tmp_path / "out" / "step_x.rrd").stat().st_size > 0  # the file is complete
