"""Executors: where the runs run. Each is handed a list of run **groups** (today groups of one
task) and calls ``on_record`` once per task with its record, in any order.

* :class:`Serial`: in this process, one group after the other (``--jobs 1``).
* :class:`LocalPool`: persistent worker processes (``spawn``), one pipe each. A worker imports
  quadmj once and keeps its compiled models for its whole life. A worker that dies (SIGKILL, the
  OOM killer) is replaced and its group run again, at most ``retries`` times, then recorded as
  ``error`` rows with the reason; a group past its time limit (``run_timeout`` seconds per run)
  is stopped with its worker and recorded the same way (not retried: it would time out again).
* :class:`RayExecutor`: Ray tasks, one per group, with Ray's own retries of tasks whose worker or
  node died (``max_retries``); a task still failing after them, or past its time limit
  (cancelled), becomes ``error`` rows.

An executor is a context manager and may be reused for many ``run`` calls (a tuner's batches):
the pool keeps its warm workers, Ray stays initialised, until :meth:`close`.

A group runner is a picklable module-level function ``(tasks) -> records`` (one record per task,
in order; :func:`quadmj.experiments.worker.run_group` by default). A batched loop that advances
many vehicles per process is one more group runner, not another executor.
"""

from __future__ import annotations

import contextlib
import math
import os
import signal
import sys
import threading
import time
from collections import deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

from quadmj.errors import ConfigError
from quadmj.experiments.records import unfinished_record
from quadmj.experiments.worker import Task, run_group, warm_up

if TYPE_CHECKING:
    from multiprocessing.connection import Connection
    from multiprocessing.process import BaseProcess

Record = dict[str, Any]
GroupRunner = Callable[[Sequence[Task]], list[Record]]
OnRecord = Callable[[Record], None]

DEFAULT_RETRIES = 2
"""How often a run lost with its worker is run again before it is recorded as an error."""

START_FAILURES = 3
"""Worker processes that may die in a row before they start a run: then the pool gives up."""


def check_retries(retries: Any, flag: str = "--retries") -> int:
    """``retries`` as an integer >= 0 (text from a command line is parsed).

    Raises:
      ConfigError: naming ``flag``.
    """
    try:
        n = int(retries) if isinstance(retries, str) else retries
    except ValueError:
        n = None
    if not isinstance(n, int) or isinstance(n, bool) or n < 0:
        raise ConfigError(flag, f"expected an integer >= 0, got {retries!r}")
    return n


def check_run_timeout(seconds: Any, flag: str = "--run-timeout") -> float | None:
    """``seconds`` as a positive finite number of seconds, or None (no limit).

    Raises:
      ConfigError: naming ``flag``.
    """
    if seconds is None:
        return None
    try:
        s = float(seconds) if isinstance(seconds, str) else seconds
    except ValueError:
        s = None
    if not isinstance(s, int | float) or isinstance(s, bool) or not math.isfinite(s) or not s > 0:
        raise ConfigError(flag, f"expected a positive number of seconds, got {seconds!r}")
    return float(s)


def _stderr(line: str) -> None:
    if sys.stderr is not None:
        print(line, file=sys.stderr, flush=True)


def _timeout_message(seconds: float) -> str:
    return f"error: stopped at the run time limit of {seconds:g} s (--run-timeout)"


class Executor:
    """The interface of every executor (and a do-nothing context manager around it)."""

    def run(self, groups: Sequence[Sequence[Task]], on_record: OnRecord) -> None:
        """Runs every group; calls ``on_record`` once per task, in any order."""
        raise NotImplementedError

    def close(self) -> None:
        """Releases the workers (idempotent)."""

    def describe(self) -> str:
        """How the summary names it, e.g. ``2 local job(s)``."""
        return type(self).__name__

    def __enter__(self) -> Executor:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class Serial(Executor):
    """In this process, one group after the other: nothing to lose but the sweep itself, so no
    retries and no time limit."""

    def __init__(self, group_runner: GroupRunner = run_group):
        self.group_runner = group_runner

    def run(self, groups: Sequence[Sequence[Task]], on_record: OnRecord) -> None:
        for group in groups:
            for rec in self.group_runner(group):
                on_record(rec)

    def describe(self) -> str:
        return "1 local job(s)"


# ----------------------------------------------------------------------------------------------
# The local pool
# ----------------------------------------------------------------------------------------------


def _die_with(parent: int) -> None:
    """Linux: this worker gets SIGKILL when the process that started it dies, even by SIGKILL
    (no worker outlives a killed sweep, running on for minutes); elsewhere it ends at its next
    message (the pipe closes)."""
    if not sys.platform.startswith("linux"):
        return
    import ctypes

    pr_set_pdeathsig = 1
    with contextlib.suppress(OSError, AttributeError):
        ctypes.CDLL(None, use_errno=True).prctl(pr_set_pdeathsig, signal.SIGKILL)
    if os.getppid() != parent:  # it died before prctl took effect
        os._exit(1)


def _pool_worker(conn: Connection, group_runner: GroupRunner, parent: int) -> None:
    """A pool worker's life: warm up once, then ``(gid, tasks)`` in, ``("start", gid)`` and
    ``("done", gid, records)`` out, until ``None`` or the parent's end closes."""
    _die_with(parent)
    warm_up()
    while True:
        try:
            msg = conn.recv()
        except (EOFError, OSError):
            return
        if msg is None:
            return
        gid, tasks = msg
        try:
            conn.send(("start", gid))
            records = group_runner(tasks)
            conn.send(("done", gid, records))
        except (BrokenPipeError, OSError):  # the parent is gone
            return


@dataclass
class _Worker:
    process: BaseProcess
    conn: Connection
    gid: int | None = None  # the group it holds
    started: float | None = None  # when it began that group (monotonic)
    ever_started: bool = False


@dataclass
class _Batch:
    """One ``run`` call of a pool: the groups, which wait, how often each was lost."""

    groups: Sequence[Sequence[Task]]
    on_record: OnRecord
    pending: deque[int] = field(default_factory=deque)
    attempts: list[int] = field(default_factory=list)
    start_failures: int = 0  # workers in a row that died before beginning a group

    def __post_init__(self) -> None:
        self.pending.extend(range(len(self.groups)))
        self.attempts = [0] * len(self.groups)


def _exit_reason(process: BaseProcess) -> str:
    process.join(timeout=2.0)
    code = process.exitcode
    if code is None:
        return "did not answer"
    if code < 0:
        try:
            return f"killed by {signal.Signals(-code).name}"
        except ValueError:
            return f"killed by signal {-code}"
    return f"exited with code {code}"


class LocalPool(Executor):
    """Persistent worker processes on this machine, replaced when they die.

    Args:
      jobs: worker processes (started when first needed, at most one per group).
      retries: how often a group lost with its worker is run again.
      run_timeout: seconds one run may take (a group of n runs: n times that); None: no limit.
      group_runner: what a worker does with a group.
      warn: where a lost worker is reported (a line on stderr by default).

    On Linux the workers die with the thread that started them (``PR_SET_PDEATHSIG``): use a pool
    from a thread that outlives it (the main thread of a driver).
    """

    def __init__(
        self,
        jobs: int,
        *,
        retries: int = DEFAULT_RETRIES,
        run_timeout: float | None = None,
        group_runner: GroupRunner = run_group,
        warn: Callable[[str], None] = _stderr,
    ):
        self.jobs = max(1, int(jobs))
        self.retries = check_retries(retries, "retries")
        self.run_timeout = check_run_timeout(run_timeout, "run_timeout")
        self.group_runner = group_runner
        self.warn = warn
        self._workers: list[_Worker] = []

    def describe(self) -> str:
        return f"{self.jobs} local job(s)"

    def _spawn(self) -> _Worker:
        import multiprocessing as mp

        # spawn: a clean interpreter per worker (no inherited threads or MuJoCo state)
        ctx = mp.get_context("spawn")
        parent, child = ctx.Pipe(duplex=True)
        proc = ctx.Process(
            target=_pool_worker,
            args=(child, self.group_runner, os.getpid()),
            name="quadmj-worker",
            daemon=True,
        )
        proc.start()
        child.close()
        return _Worker(proc, parent)

    def _discard(self, w: _Worker, kill: bool = False) -> None:
        if kill and w.process.is_alive():
            w.process.kill()
        w.process.join(timeout=2.0)
        w.conn.close()
        if w in self._workers:
            self._workers.remove(w)

    def run(self, groups: Sequence[Sequence[Task]], on_record: OnRecord) -> None:
        batch = _Batch(groups, on_record)
        try:
            while batch.pending or self._busy():
                self._replace_dead_idle_workers()
                self._hand_out(batch)
                self._wait_and_collect(batch)
        except BaseException:
            self._kill_all()  # interrupted (SIGINT, SIGTERM) or broken: stop every run now
            raise

    def _busy(self) -> list[_Worker]:
        return [w for w in self._workers if w.gid is not None]

    def _replace_dead_idle_workers(self) -> None:
        for w in [w for w in self._workers if w.gid is None and not w.process.is_alive()]:
            self.warn(f"warning: a worker was lost ({_exit_reason(w.process)}) between runs")
            self._discard(w)  # a new one is started when there is work for it

    def _hand_out(self, batch: _Batch) -> None:
        """Starts workers up to ``jobs`` while groups wait, and gives each idle one a group."""
        idle = sum(1 for w in self._workers if w.gid is None)
        while idle < len(batch.pending) and len(self._workers) < self.jobs:
            self._workers.append(self._spawn())
            idle += 1
        for w in list(self._workers):
            if w.gid is None and batch.pending:
                gid = batch.pending.popleft()
                try:
                    w.conn.send((gid, list(batch.groups[gid])))
                except (BrokenPipeError, OSError):  # it died idle: the group goes back
                    batch.pending.appendleft(gid)
                    self._discard(w, kill=True)
                    continue
                w.gid, w.started = gid, None

    def _limit(self, batch: _Batch, w: _Worker) -> float | None:
        """When ``w``'s group runs out of time (monotonic); None: no limit, or not begun."""
        if self.run_timeout is None or w.started is None or w.gid is None:
            return None
        return w.started + self.run_timeout * len(batch.groups[w.gid])

    def _wait_and_collect(self, batch: _Batch) -> None:
        """Waits (at most a second: signals are handled between two waits) for a message, a
        death or a time limit, and deals with each."""
        from multiprocessing.connection import wait

        busy = self._busy()
        now = time.monotonic()
        limits = [t for w in busy if (t := self._limit(batch, w)) is not None]
        timeout = min([1.0, *(max(0.0, t - now) for t in limits)])
        ready = set(wait([x for w in busy for x in (w.conn, w.process.sentinel)], timeout))
        now = time.monotonic()
        for w in busy:
            if w.conn in ready or w.process.sentinel in ready:
                try:
                    msg = w.conn.recv() if w.conn.poll() else None
                except (EOFError, OSError):
                    msg = None
                if msg is None:
                    self._lost(batch, w)
                elif msg[0] == "start":
                    w.started, w.ever_started = now, True
                    batch.start_failures = 0
                else:
                    w.gid, w.started = None, None
                    for rec in msg[2]:
                        batch.on_record(rec)
            elif (limit := self._limit(batch, w)) is not None and now > limit:
                self._out_of_time(batch, w)

    def _lost(self, batch: _Batch, w: _Worker) -> None:
        """``w`` died: its group runs again (or, past the retries, is error rows)."""
        gid, began = w.gid, w.started is not None
        reason = _exit_reason(w.process)
        self._discard(w, kill=True)
        if gid is None:
            return
        keys = ", ".join(t.key[:16] for t in batch.groups[gid])
        if not began:  # it died before it began the group (e.g. importing): not the run's fault
            batch.start_failures = 0 if w.ever_started else batch.start_failures + 1
            if batch.start_failures >= START_FAILURES:
                raise RuntimeError(
                    f"{START_FAILURES} worker processes in a row died before starting a run "
                    f"(the last {reason})"
                )
            self.warn(
                f"warning: a worker was lost ({reason}) before it began run {keys}; running it "
                "again (not counted as a retry)"
            )
            batch.pending.appendleft(gid)
            return
        batch.attempts[gid] += 1
        n = batch.attempts[gid]
        if n <= self.retries:
            self.warn(
                f"warning: a worker was lost ({reason}) during run {keys}; running it again "
                f"({n} of {self.retries} retries)"
            )
            batch.pending.appendleft(gid)
            return
        self.warn(f"warning: a worker was lost ({reason}) during run {keys}; no retry left")
        message = (
            f"error: its worker was lost {n} time(s), the last {reason} "
            f"(retries exhausted: --retries {self.retries})"
        )
        for t in batch.groups[gid]:
            batch.on_record(unfinished_record(t.key, "error", message))

    def _out_of_time(self, batch: _Batch, w: _Worker) -> None:
        """``w``'s group ran past its limit: the worker is killed, the runs are error rows."""
        assert w.gid is not None and self.run_timeout is not None
        group = batch.groups[w.gid]
        self._discard(w, kill=True)
        message = _timeout_message(self.run_timeout)
        for t in group:
            batch.on_record(unfinished_record(t.key, "error", message, self.run_timeout))

    def _kill_all(self) -> None:
        for w in self._workers:
            if w.process.is_alive():
                w.process.kill()
        for w in list(self._workers):
            self._discard(w)

    def close(self) -> None:
        for w in self._workers:
            with contextlib.suppress(BrokenPipeError, OSError):
                w.conn.send(None)
        deadline = time.monotonic() + 5.0
        for w in self._workers:
            w.process.join(timeout=max(0.0, deadline - time.monotonic()))
        self._kill_all()


# ----------------------------------------------------------------------------------------------
# Ray
# ----------------------------------------------------------------------------------------------


class RayExecutor(Executor):
    """One Ray task per group (1 CPU each), retried by Ray when its worker or node dies.

    Args:
      address: a Ray cluster (``auto``, ``ray://head:10001``); None: a local Ray instance with
        ``cpus`` CPUs (started on first use, shut down by :meth:`close`).
      retries: Ray's ``max_retries`` (system failures only: a worker or node lost).
      run_timeout: seconds one run may take, counted from its submission; with a limit, at
        most as many groups are in flight as the cluster has CPUs, so that a task starts soon
        after it is submitted. A task past it is cancelled (its worker killed).
    """

    def __init__(
        self,
        address: str | None = None,
        *,
        cpus: int = 1,
        retries: int = DEFAULT_RETRIES,
        run_timeout: float | None = None,
        group_runner: GroupRunner = run_group,
    ):
        self.address = address or None
        self.cpus = max(1, int(cpus))
        self.retries = check_retries(retries, "retries")
        self.run_timeout = check_run_timeout(run_timeout, "run_timeout")
        self.group_runner = group_runner
        self._started = False
        self._remote: Any = None

    def describe(self) -> str:
        return f"Ray ({self.address or 'local'})"

    def _ray(self) -> Any:
        try:
            import ray
        except ImportError:
            raise ConfigError("--ray", "ray is not installed: pip install 'quadmj[ray]'") from None
        if not ray.is_initialized():
            main = threading.current_thread() is threading.main_thread()
            previous = signal.getsignal(signal.SIGTERM) if main else None
            if self.address:
                ray.init(address=self.address, log_to_driver=False)
            else:
                ray.init(num_cpus=self.cpus, include_dashboard=False, log_to_driver=False)
            self._started = True
            if previous is not None:
                # Ray's core installs its own SIGTERM handler (it ends the process at once):
                # give SIGTERM back to the caller's handler, so the sweep unwinds and says so
                signal.signal(signal.SIGTERM, previous)
        if self._remote is None:
            self._remote = ray.remote(num_cpus=1, max_retries=self.retries)(self.group_runner)
        return ray

    def run(self, groups: Sequence[Sequence[Task]], on_record: OnRecord) -> None:
        ray = self._ray()
        pending = deque(range(len(groups)))
        inflight: dict[Any, tuple[int, float]] = {}
        cancelled: set[Any] = set()
        limit = len(groups)
        if self.run_timeout is not None:
            limit = max(1, int(ray.cluster_resources().get("CPU", self.cpus)))
        try:
            while pending or inflight:
                while pending and len(inflight) < limit:
                    gid = pending.popleft()
                    inflight[self._remote.remote(list(groups[gid]))] = (gid, time.monotonic())
                # a short wait: a signal (SIGTERM) is handled between two
                done, _ = ray.wait(list(inflight), num_returns=1, timeout=0.5)
                for ref in done:
                    gid, _t = inflight.pop(ref)
                    try:
                        records = ray.get(ref)
                    except ray.exceptions.RayError as exc:
                        if ref in cancelled:
                            assert self.run_timeout is not None
                            message = _timeout_message(self.run_timeout)
                        else:
                            message = (
                                f"error: lost on Ray after {self.retries} retries "
                                f"({type(exc).__name__}: {' '.join(str(exc).split())[:200]})"
                            )
                        records = [unfinished_record(t.key, "error", message) for t in groups[gid]]
                    for rec in records:
                        on_record(rec)
                if self.run_timeout is not None:
                    now = time.monotonic()
                    late = [
                        ref
                        for ref, (gid, t0) in inflight.items()
                        if ref not in cancelled and now - t0 > self.run_timeout * len(groups[gid])
                    ]
                    for ref in _still_running(ray, late):
                        ray.cancel(ref, force=True)
                        cancelled.add(ref)
        except BaseException:
            # Interrupted: stop what runs. A local instance goes down whole in close(), which
            # kills its workers; cancelling one by one there would only race Ray's own
            # bookkeeping (a task that finishes as it is cancelled aborts the driver: Ray's
            # "Tried to complete task that was not pending", ray-project/ray#54846).
            if self.address:
                for ref in _still_running(ray, list(inflight)):
                    with contextlib.suppress(Exception):  # Ray may be half gone already
                        ray.cancel(ref, force=True)
            raise

    def close(self) -> None:
        if self._started:
            import ray

            ray.shutdown()
            self._started = False
        self._remote = None


def _still_running(ray: Any, refs: list[Any]) -> list[Any]:
    """The refs of ``refs`` whose task has not finished: only those are worth a cancel."""
    if not refs:
        return []
    with contextlib.suppress(Exception):
        _, running = ray.wait(refs, num_returns=len(refs), timeout=0)
        return list(running)
    return refs


def make_executor(
    jobs: int = 1,
    ray: str | bool | None = None,
    *,
    retries: int = DEFAULT_RETRIES,
    run_timeout: float | None = None,
    group_runner: GroupRunner = run_group,
) -> Executor:
    """The executor the sweep's flags name.

    Args:
      jobs: worker processes; 1 runs in this process (unless there is a ``run_timeout``: a run
        can only be stopped in a process of its own); with ``ray``, the CPUs of a local Ray.
      ray: None/False: local; True or "": a local Ray instance; an address: that Ray cluster.
    """
    retries = check_retries(retries, "retries")
    run_timeout = check_run_timeout(run_timeout, "run_timeout")
    if ray is not None and ray is not False:
        address = ray if isinstance(ray, str) and ray else None
        return RayExecutor(
            address, cpus=jobs, retries=retries, run_timeout=run_timeout, group_runner=group_runner
        )
    if jobs <= 1 and run_timeout is None:
        return Serial(group_runner)
    return LocalPool(jobs, retries=retries, run_timeout=run_timeout, group_runner=group_runner)
