"""Live viewing (--spawn / --connect): headless, against a real gRPC server started in the test
(`rerun --serve-grpc --save FILE`, which writes what it receives to FILE)."""

from __future__ import annotations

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
        self.proc = subprocess.Popen(
            [
                *(sys.executable, "-m", "rerun", "--serve-grpc", "--bind", "127.0.0.1"),
                *("--port", str(self.port), "--save", str(self.save)),
            ],
            stdout=subprocess.DEVNULL,
            stderr=subprocess.PIPE,
        )
        deadline = time.monotonic() + 30
        while not live._reachable("127.0.0.1", self.port, timeout=0.2):
            if self.proc.poll() is not None or time.monotonic() > deadline:
                self.stop()
                pytest.fail(f"rerun --serve-grpc did not start: {self.proc.stderr.read()!r}")
            time.sleep(0.1)

    def stop(self) -> None:
        if self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(10)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait(10)
        if self.proc.stderr is not None:
            self.proc.stderr.close()

    def received(self) -> RrdReader:
        self.stop()
        assert self.save.is_file(), "the server saved nothing"
        with warnings.catch_warnings():  # the server's file has no footer (a stream, not a save)
            warnings.simplefilter("ignore", RerunWarning)
            return RrdReader(self.save)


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
    sent, got = RrdReader(path), server.received()
    np.testing.assert_array_equal(_rows(got, "/a/b"), _rows(sent, "/a/b"))
    assert len(_rows(got, "/a/b")) == 50
    assert [s.recording_id for s in got.recordings()] == ["r1"]
    assert len(got.blueprints()) == 1 == len(sent.blueprints())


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
