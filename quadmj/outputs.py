"""The output pair of a run, ``<name>.rrd`` + ``<name>.metrics.json``: atomic, paired, safe to
write concurrently, and cleaned up when a run fails or is interrupted.

How a run writes (:class:`RunOutputs`):

1. The ``.rrd`` is streamed during the run to a unique temporary name in the output directory,
   ``.<name>.<host>.<pid>.<random>.rrd.tmp`` (hidden, never matching ``*.rrd``); the metrics
   document goes to ``.<name>.<host>.<pid>.<random>.metrics.json.tmp`` at the end.
2. :meth:`RunOutputs.commit` takes an exclusive ``flock`` on ``.<name>.lock`` in the output
   directory, renames the ``.rrd`` into place, then the ``metrics.json``, and releases the lock.
   Renames within one directory are atomic, so each file is always either the previous complete
   file or the new complete one, never a partial one.
3. On an exception, an interrupt (SIGINT/SIGTERM, see :func:`stop_signals`) or a failed write,
   the temporaries are removed and the previous pair is left untouched.

What a reader can observe: every ``<name>.rrd`` and ``<name>.metrics.json`` it opens is
complete. Because the metrics are renamed last, a ``metrics.json`` is never newer than its
``.rrd``; between the two renames of one commit (microseconds) the new ``.rrd`` sits beside the
previous ``metrics.json``. Both files carry the run's ``run_id`` (``metrics.json`` top level,
``.rrd`` meta property), so a reader can check that it holds a pair; a reader that takes a
shared ``flock`` on ``.<name>.lock`` while it opens both files always gets one (:func:`open_pair`).
Concurrent runs of the same scenario into the same directory commit one after the other under
the lock: the last to finish wins both files. The lock file stays (removing it would race).
Atomic against readers, interrupts and failed writes; not made durable against a power loss
(no fsync).

A process killed outright (SIGKILL, the OOM killer) cannot clean up: its temporaries stay. The
next run of the same name into the same directory removes them (:func:`remove_stale_temporaries`):
the temporaries of a process of *this host* (the ``<host>`` tag) that no longer exists. Files of
other hosts (a directory shared by a cluster) and of live processes are never touched.
"""

from __future__ import annotations

import fcntl
import json
import os
import re
import signal
import threading
import uuid
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from types import FrameType
from typing import IO, Any

from quadmj.errors import Interrupted

SIGNAL_NAMES: dict[int, str] = {signal.SIGINT: "SIGINT", signal.SIGTERM: "SIGTERM"}

__all__ = [
    "RunInterrupted",
    "RunOutputs",
    "StopSignals",
    "new_run_id",
    "open_pair",
    "process_tag",
    "remove_stale_temporaries",
    "stop_signals",
]


def new_run_id() -> str:
    """A fresh random id for one run (stored in both of its files)."""
    return uuid.uuid4().hex


def _host() -> str:
    """This host's name as one file-name field (letters, digits and ``-``; at most 32)."""
    import socket

    return re.sub(r"[^A-Za-z0-9-]", "-", socket.gethostname())[:32] or "host"


def process_tag() -> str:
    """``<host>.<pid>``: who writes a temporary (see :func:`remove_stale_temporaries`)."""
    return f"{_host()}.{os.getpid()}"


def _alive(pid: int) -> bool:
    if pid == os.getpid():
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # exists, another user's
        return True
    return True


def remove_stale_temporaries(directory: Path, prefix: str | None) -> list[Path]:
    """Removes the hidden temporaries ``.<prefix>.<host>.<pid>[...].tmp`` in ``directory`` (and
    those a writer made beside them, ``..<prefix>.<host>.<pid>...tmp``) whose process, on this
    host, no longer exists: what a SIGKILLed run leaves. ``prefix`` None: any name. Returns the
    removed paths.

    Only names with this host's tag are considered, so files written by other machines into a
    shared directory stay; a live process (or a reused pid) keeps its files.
    """
    name = ".+" if prefix is None else re.escape(prefix)
    pattern = re.compile(rf"^\.\.?{name}\.{re.escape(_host())}\.(\d+)(\..*)?\.tmp$")
    removed: list[Path] = []
    try:
        entries = list(os.scandir(directory))
    except OSError:
        return removed
    for entry in entries:
        m = pattern.match(entry.name)
        if m is None or _alive(int(m.group(1))):
            continue
        try:
            if entry.is_file(follow_symlinks=False):
                os.unlink(entry.path)
                removed.append(Path(entry.path))
        except OSError:  # gone already (another run cleaned it), or not ours to remove
            pass
    return removed


class RunOutputs:
    """The temporaries and the final names of one run's output pair (a context manager).

    Args:
      out: the output directory (created if missing).
      name: the scenario name.
      run_id: the id stored in both files (default: a fresh one).

    Use::

        with RunOutputs(out, name) as o:
            result = run(scenario, recording=o.rrd_tmp, keep_episode=False)
            o.commit(result.to_json())

    Leaving the block without :meth:`commit` (an exception, an interrupt) removes the
    temporaries.
    """

    def __init__(self, out: Path, name: str, run_id: str | None = None):
        self.out = Path(out)
        self.name = name
        self.run_id = run_id or new_run_id()
        self.rrd = self.out / f"{name}.rrd"
        self.metrics = self.out / f"{name}.metrics.json"
        self.lock = self.out / f".{name}.lock"
        tag = f"{process_tag()}.{self.run_id[:12]}"
        self.rrd_tmp = self.out / f".{name}.{tag}.rrd.tmp"
        self.metrics_tmp = self.out / f".{name}.{tag}.metrics.json.tmp"
        self.committed = False

    def __enter__(self) -> RunOutputs:
        self.out.mkdir(parents=True, exist_ok=True)
        remove_stale_temporaries(self.out, self.name)
        return self

    def __exit__(self, *exc: object) -> None:
        if not self.committed:
            self.discard()

    def discard(self) -> None:
        """Removes the temporaries (the previous outputs stay)."""
        for p in (self.rrd_tmp, self.metrics_tmp):
            p.unlink(missing_ok=True)

    def commit(self, doc: dict[str, Any]) -> tuple[Path, Path]:
        """Writes the metrics document and moves both files into place (``.rrd`` first).

        Raises:
          OSError: a write or rename failed; the temporaries are removed and the previous
            pair stays as it was (a failure between the two renames leaves the new ``.rrd``
            beside the previous metrics, whose ``run_id`` then differs).
        """
        if not self.rrd_tmp.is_file():
            raise FileNotFoundError(f"{self.rrd_tmp}: the recording was not written")
        text = json.dumps({**doc, "run_id": self.run_id}, indent=2, allow_nan=False) + "\n"
        try:
            self.metrics_tmp.write_text(text, encoding="utf-8")
            with _locked(self.lock, fcntl.LOCK_EX):
                os.replace(self.rrd_tmp, self.rrd)
                os.replace(self.metrics_tmp, self.metrics)
        except BaseException:
            self.discard()
            raise
        self.committed = True
        return self.metrics, self.rrd


def open_pair(out: Path, name: str) -> tuple[IO[bytes], IO[bytes]]:
    """Opens ``<name>.metrics.json`` and ``<name>.rrd`` of one and the same run (binary file
    objects; the caller closes them). Holds the pair's shared lock while opening, so no commit
    can come between the two opens; reading afterwards is safe (a later rename does not change
    an open file)."""
    out = Path(out)
    with _locked(out / f".{name}.lock", fcntl.LOCK_SH):
        metrics = open(out / f"{name}.metrics.json", "rb")  # noqa: SIM115
        try:
            rrd = open(out / f"{name}.rrd", "rb")  # noqa: SIM115
        except BaseException:
            metrics.close()
            raise
    return metrics, rrd


@contextmanager
def _locked(path: Path, how: int) -> Iterator[None]:
    fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
    try:
        fcntl.flock(fd, how)
        yield
    finally:
        os.close(fd)  # releases the lock


# --------------------------------------------------------------------------------------------
# SIGINT / SIGTERM
# --------------------------------------------------------------------------------------------


class RunInterrupted(Interrupted):
    """The run was asked to stop (SIGINT/SIGTERM in the CLI): nothing of it is kept.

    Attributes:
      signum: the signal number; exit_code: 128 + signum (130 for SIGINT, 143 for SIGTERM).
      time_s: the simulated time reached [s] (None: not known).
    """

    def __init__(self, signum: int, time_s: float | None = None):
        at = "" if time_s is None else f" at t = {time_s:.3f} s"
        name = SIGNAL_NAMES.get(signum, f"signal {signum}")
        super().__init__(
            signum, f"interrupted by {name}{at}: outputs not written, previous ones kept"
        )
        self.time_s = time_s


class StopSignals:
    """Records the first SIGINT/SIGTERM; the run loop polls it once per chunk (call it: the
    signal number, or None). A second signal raises :class:`RunInterrupted` at once."""

    def __init__(self) -> None:
        self.signum: int | None = None

    def __call__(self) -> int | None:
        return self.signum

    def handle(self, signum: int, frame: FrameType | None) -> None:
        if self.signum is not None:
            raise RunInterrupted(signum)
        self.signum = signum


@contextmanager
def stop_signals() -> Iterator[StopSignals]:
    """Installs SIGINT and SIGTERM handlers that ask the run to stop (CLI only; restores the
    previous handlers on exit). Outside the main thread it installs nothing."""
    stop = StopSignals()
    if threading.current_thread() is not threading.main_thread():
        yield stop
        return
    previous = {s: signal.signal(s, stop.handle) for s in SIGNAL_NAMES}
    try:
        yield stop
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)
