"""Live viewing: the recording stream also goes to a Rerun viewer while the run goes on.

``quadmj SCENARIO --spawn`` starts a viewer (the one that ships with rerun-sdk) and
``quadmj SCENARIO --connect [ADDR]`` streams to a viewer or a ``rerun --serve-grpc`` server that is
already running. Either way the ``.rrd`` file is still written: the stream gets two sinks, the file
and the gRPC connection, and the same default blueprint goes to both
(``RecordingStream.set_sinks(FileSink, GrpcSink, default_blueprint=...)``), so the live view is
laid out exactly like the file.

``ADDR`` is a gRPC URL (``rerun+http://127.0.0.1:9876/proxy``; schemes ``rerun://``,
``rerun+http://``, ``rerun+https://``, path ``/proxy``), ``HOST:PORT``, or a port.
"""

from __future__ import annotations

import importlib.util
import os
import re
import shutil
import socket
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import rerun as rr

from quadmj.errors import ConfigError

__all__ = ["DEFAULT_PORT", "LiveView", "grpc_url", "live_view", "open_sinks", "spawn_viewer"]

DEFAULT_PORT = 9876
"""Rerun's default gRPC port (viewer and server)."""

SPAWN_TIMEOUT_S = 15.0
SPAWN_SETTLE_S = 1.5  # how long a viewer that listens is watched before it counts as running
"""How long ``--spawn`` waits for the new viewer to listen."""

CONNECT_TIMEOUT_S = 2.0
"""How long the pre-flight check waits for the viewer's port to accept a connection."""

_URL = re.compile(r"^(rerun|rerun\+http|rerun\+https)://(\[[^\]]+\]|[^/:\s]+)(?::(\d+))?/proxy$")
_HOST_PORT = re.compile(r"^(\[[^\]]+\]|[^/:\s]+):(\d+)$")


@dataclass(frozen=True)
class LiveView:
    """Where the live stream goes.

    Attributes:
      url: the gRPC URL of the viewer or server.
      spawned: quadmj started that viewer (``--spawn``).
    """

    url: str
    spawned: bool = False

    @property
    def host_port(self) -> tuple[str, int]:
        m = _URL.match(self.url)
        assert m is not None  # built by grpc_url
        default = 443 if m.group(1) == "rerun+https" else DEFAULT_PORT
        return m.group(2).strip("[]"), int(m.group(3) or default)


def grpc_url(addr: str | int | None) -> str:
    """The gRPC URL for ``--connect ADDR`` (see the module docstring); None: the default viewer.

    Raises:
      ConfigError: (key ``--connect``) not a URL, HOST:PORT or port.
    """
    if addr is None or (isinstance(addr, str) and addr.strip() == ""):
        return f"rerun+http://127.0.0.1:{DEFAULT_PORT}/proxy"
    text = str(addr).strip()
    if text.isdigit():
        port = int(text)
        if not 0 < port < 65536:
            raise ConfigError("--connect", f"port {port} out of range 1..65535")
        return f"rerun+http://127.0.0.1:{port}/proxy"
    m = _HOST_PORT.match(text)
    if m:
        return f"rerun+http://{m.group(1)}:{int(m.group(2))}/proxy"
    if _URL.match(text):
        return text
    raise ConfigError(
        "--connect",
        f"expected a gRPC URL like rerun+http://127.0.0.1:{DEFAULT_PORT}/proxy, HOST:PORT or a "
        f"port, got {text!r}",
    )


def _reachable(host: str, port: int, timeout: float = CONNECT_TIMEOUT_S) -> bool:
    try:
        with socket.create_connection((host, port), timeout=timeout):
            return True
    except OSError:
        return False


def _rerun_binary() -> str | None:
    """The viewer/server binary that ships inside rerun-sdk (``rerun_cli/rerun``), if any."""
    spec = importlib.util.find_spec("rerun_cli")
    if spec is None or spec.origin is None:
        return None
    exe = Path(spec.origin).parent / "rerun"
    return str(exe) if exe.is_file() and os.access(exe, os.X_OK) else None


def _rerun_executable() -> str | None:
    """The viewer to spawn: rerun-sdk's own binary, else ``rerun`` on PATH."""
    return _rerun_binary() or shutil.which("rerun")


def spawn_viewer(port: int = DEFAULT_PORT) -> LiveView:
    """Starts a Rerun viewer listening on ``port`` (or reuses one already listening there).

    Raises:
      ConnectionError: no viewer executable, or the viewer did not start listening.
    """
    exe = _rerun_executable()
    if exe is None:
        raise ConnectionError("--spawn: no Rerun viewer executable (rerun) found")
    view = LiveView(f"rerun+http://127.0.0.1:{port}/proxy", spawned=True)
    if _reachable("127.0.0.1", port, timeout=0.2):
        return view  # a viewer (or server) already listens there: use it
    proc = _start_viewer(exe, port)
    deadline = time.monotonic() + SPAWN_TIMEOUT_S
    while not _reachable("127.0.0.1", port, timeout=0.2):
        if proc.poll() is not None:
            raise _exited(proc)
        if time.monotonic() > deadline:
            raise ConnectionError(
                f"--spawn: the Rerun viewer did not listen on port {port} within "
                f"{SPAWN_TIMEOUT_S:g} s; use --connect to a running viewer or server"
            )
        time.sleep(0.1)
    # A viewer with no display starts its server first and dies a moment later, when it opens
    # its window: listening is not yet living. Watch it for a moment before saying it runs.
    settle = time.monotonic() + SPAWN_SETTLE_S
    while time.monotonic() < settle:
        if proc.poll() is not None:
            raise _exited(proc)
        time.sleep(0.1)
    return view


def _exited(proc: subprocess.Popen) -> ConnectionError:
    return ConnectionError(
        f"--spawn: the Rerun viewer exited at once (status {proc.returncode}; no display?);"
        " use --connect to a running viewer or server"
    )


def _start_viewer(exe: str, port: int) -> subprocess.Popen:
    """Starts ``rerun --port PORT`` detached: its own session, so it outlives the run (the user
    closes it), and silent, so its log lines do not mix with quadmj's output."""
    env = {**os.environ, "RERUN_APP_ONLY": "true"}  # as rr.spawn: no analytics prompt
    return subprocess.Popen(
        [exe, "--port", str(port)],
        stdin=subprocess.DEVNULL,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        env=env,
        start_new_session=True,
    )


def live_view(spawn: bool, connect: str | None, connect_given: bool) -> LiveView | None:
    """The live target of the command-line flags ``--spawn`` / ``--connect [ADDR]`` (None: off).

    ``--connect`` is checked before the run: nothing listening there is an environment problem
    (``ConnectionError``), reported before any simulation time is spent.

    Raises:
      ConfigError: a malformed address. ConnectionError: nothing listens at the address.
    """
    if spawn:
        return spawn_viewer(DEFAULT_PORT if connect is None else _port_of(grpc_url(connect)))
    if not connect_given:
        return None
    view = LiveView(grpc_url(connect))
    host, port = view.host_port
    if not _reachable(host, port):
        raise ConnectionError(f"--connect: no Rerun viewer or server is listening at {view.url}")
    return view


def _port_of(url: str) -> int:
    return LiveView(url).host_port[1]


def open_sinks(rec: rr.RecordingStream, path: Path, blueprint: Any, live: LiveView | None) -> None:
    """Points ``rec`` at the ``.rrd`` file and, when live, also at the viewer (same blueprint)."""
    if live is None:
        rec.save(path, default_blueprint=blueprint)
        return
    rec.set_sinks(rr.FileSink(str(path)), rr.GrpcSink(live.url), default_blueprint=blueprint)


FLUSH_WINDOW_S = 10.0
"""A file flush gives up when this long passes without the file growing (see :func:`flush`)."""


def flush(rec: rr.RecordingStream, live: LiveView | None, path: Path | None = None) -> None:
    """Flushes ``rec``; a live viewer that went away is a warning, not a lost ``.rrd``.

    The file sink has received everything when the gRPC sink fails to flush (checked in
    ``tests/test_live.py``), so the run's recording is complete either way.

    Rerun's own flush waits forever by default, and on a full disk its file writer can stall
    without ever reporting: so the file is flushed in windows of :data:`FLUSH_WINDOW_S`, going on
    while ``path`` keeps growing and raising RuntimeError once a whole window wrote nothing.
    """
    if live is None:
        size = -1
        while True:
            try:
                rec.flush(timeout_sec=FLUSH_WINDOW_S)
                return
            except RuntimeError:
                now = path.stat().st_size if path is not None and path.exists() else -1
                if path is None or now == size:
                    raise
                size = now
    try:
        rec.flush(timeout_sec=10.0)
    except RuntimeError as exc:  # the gRPC sink could not deliver (viewer closed, network)
        print(f"warning: live view {live.url}: {exc}; the .rrd file is complete", file=sys.stderr)
