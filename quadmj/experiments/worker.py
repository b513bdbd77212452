"""One run in a worker: the picklable :class:`Task`, :func:`execute` (one task -> its record) and
:func:`run_group` (a group of tasks -> their records, the unit an executor hands a worker).

A worker process keeps the compiled MuJoCo models of the plants it has seen (``_MODELS``) for
its whole life, so a long sweep compiles each plant once per worker. A batched loop that
advances many vehicles in one process plugs in as another group runner (a function with the
signature of :func:`run_group`) without another executor.
"""

from __future__ import annotations

import math
import os
import signal
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from quadmj.errors import ConfigError
from quadmj.outputs import process_tag

SERIES_POINTS = 1500
"""Points kept per run for the bench's error-vs-time plot."""


def error_series(result) -> dict[str, list[float]]:
    """The position-error norm over time, at most :data:`SERIES_POINTS` points (the max of each
    window, so a plot shows the peaks)."""
    import numpy as np

    ep = result.episode
    n = len(ep)
    if n == 0:
        return {"t": [], "position_error_m": []}
    stride = max(1, math.ceil(n / SERIES_POINTS))
    e = np.linalg.norm(ep["error/position"], axis=1)
    m = (n // stride) * stride
    t = ep.t[:m:stride].tolist()
    emax = e[:m].reshape(-1, stride).max(axis=1).tolist()
    if m < n:
        t.append(float(ep.t[m]))
        emax.append(float(e[m:].max()))
    return {"t": t, "position_error_m": emax}


@dataclass(frozen=True)
class Task:
    """What a worker needs to do one run (picklable; the scenario travels as its document)."""

    index: int
    key: str
    doc: Any
    source: str
    base_dir: str
    overrides: tuple[str, ...]
    record: str = "none"
    record_dir: str | None = None
    series: bool = False


_MODELS: dict[Any, Any] = {}  # compiled models of this worker process, reused across runs


def warm_up() -> None:
    """A worker process's start: import once, and leave Ctrl-C to the parent (it stops the
    workers)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    import quadmj.simulate  # noqa: F401  (the expensive import, done once per worker)


def _prepare(task: Task):
    """The task's scenario and, when it records, (final path, temporary path) of its ``.rrd``."""
    from quadmj.scenario import load_scenario_dict

    scenario = load_scenario_dict(task.doc, task.source, Path(task.base_dir), task.overrides)
    rpath: Path | None = None
    tmp: Path | None = None
    if task.record != "none":
        assert task.record_dir is not None
        rdir = Path(task.record_dir)
        rdir.mkdir(parents=True, exist_ok=True)
        rpath = rdir / f"{scenario.name}-{task.key[:16]}.rrd"
        tmp = rdir / f".{rpath.name}.{process_tag()}.tmp"
    return scenario, rpath, tmp


def _failed_record(rec: dict[str, Any], exc: BaseException, t0: float) -> dict[str, Any]:
    from quadmj.errors import InitialStateError
    from quadmj.plant import ModelError

    if not isinstance(exc, ConfigError | InitialStateError | ModelError):
        # a bug (e.g. an exception in a controller): a result of status "error", retried
        # on resume; the sweep exits 3
        rec["status"] = "error"
        message = f"error: {type(exc).__name__}: {' '.join(str(exc).split())}"
    else:
        reason = exc.message if isinstance(exc, ConfigError) else str(exc)
        if isinstance(exc, ConfigError) and exc.key:
            reason = f"{exc.key}: {reason}"
        message = f"refused: {' '.join(reason.split())}"
    rec.update(
        termination=None,
        message=message,
        metrics={},
        violations=[],
        wall_s=time.perf_counter() - t0,
        startup_s=None,
        recording=None,
    )
    return rec


def _result_record(
    task: Task, rec: dict[str, Any], result, rpath: Path | None, tmp: Path | None, t0: float
) -> dict[str, Any]:
    rec.update(
        status="pass" if result.passed else "fail",
        passed=result.passed,
        termination=result.termination.value,
        message=result.message,
        metrics=result.metrics,
        violations=result.violations,
        wall_s=result.wall_s,
        startup_s=result.startup_s,
        recording=None,
    )
    if tmp is not None and rpath is not None:
        if task.record == "all" or not result.passed:
            os.replace(tmp, rpath)
            rec["recording"] = str(rpath)
        else:
            tmp.unlink(missing_ok=True)
    if task.series:
        rec["series"] = error_series(result)
    rec["wall_s"] = time.perf_counter() - t0
    return rec


def _new_record(task: Task) -> dict[str, Any]:
    return {"key": task.key, "status": "refused", "passed": False}


def execute(task: Task) -> dict[str, Any]:
    """Runs one task; returns its record (a plain JSON-able dict, see :func:`_record`)."""
    from quadmj.simulate import run

    t0 = time.perf_counter()
    rec = _new_record(task)
    tmp: Path | None = None
    try:
        scenario, rpath, tmp = _prepare(task)
        result = run(
            scenario, progress=False, models=_MODELS, keep_episode=task.series, recording=tmp
        )
    except Exception as exc:
        if tmp is not None:
            tmp.unlink(missing_ok=True)
        return _failed_record(rec, exc, t0)
    return _result_record(task, rec, result, rpath, tmp, t0)


def run_group(tasks: Sequence[Task]) -> list[dict[str, Any]]:
    """The default group runner: the tasks one after the other, one record each, in order."""
    return [execute(t) for t in tasks]


def run_group_batched(tasks: Sequence[Task]) -> list[dict[str, Any]]:
    """The batched group runner (``--batch N``): the group's runs in this process by
    :func:`quadmj.batch.run_batch` (one batch of the whole group): those that form an array group
    advance together, the others run each alone in the single path's loop (``lockstep=False``:
    faster than the per-vehicle lockstep today); one record each, in order, equal to
    :func:`execute`'s of each task (timing columns aside)."""
    from quadmj.batch import run_batch

    t0 = time.perf_counter()
    recs = [_new_record(t) for t in tasks]
    out: list[dict[str, Any] | None] = [None] * len(tasks)
    ready: list[tuple[int, Any, Path | None, Path | None]] = []
    for k, task in enumerate(tasks):
        tmp: Path | None = None
        try:
            scenario, rpath, tmp = _prepare(task)
        except Exception as exc:
            if tmp is not None:
                tmp.unlink(missing_ok=True)
            out[k] = _failed_record(recs[k], exc, t0)
            continue
        ready.append((k, scenario, rpath, tmp))
    if ready:
        series = any(tasks[k].series for k, *_ in ready)
        results = run_batch(
            [sc for _, sc, _, _ in ready],
            batch=len(ready),
            models=_MODELS,
            keep_episode=series,
            recordings=[tmp for *_, tmp in ready],
            errors="return",
            lockstep=False,
        )
        for (k, _, rpath, tmp), result in zip(ready, results, strict=True):
            if isinstance(result, BaseException):
                if tmp is not None:
                    tmp.unlink(missing_ok=True)
                out[k] = _failed_record(recs[k], result, t0)
            else:
                out[k] = _result_record(tasks[k], recs[k], result, rpath, tmp, t0)
    # each record's wall time: its share of the group's
    share = (time.perf_counter() - t0) / max(len(tasks), 1)
    for rec in out:
        assert rec is not None
        rec["wall_s"] = share
    return out  # type: ignore[return-value]
