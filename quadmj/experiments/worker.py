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


def execute(task: Task) -> dict[str, Any]:
    """Runs one task; returns its record (a plain JSON-able dict, see :func:`_record`)."""
    from quadmj.errors import InitialStateError
    from quadmj.plant import ModelError
    from quadmj.scenario import load_scenario_dict
    from quadmj.simulate import run

    t0 = time.perf_counter()
    rec: dict[str, Any] = {"key": task.key, "status": "refused", "passed": False}
    rpath: Path | None = None
    tmp: Path | None = None
    try:
        scenario = load_scenario_dict(task.doc, task.source, Path(task.base_dir), task.overrides)
        if task.record != "none":
            assert task.record_dir is not None
            rdir = Path(task.record_dir)
            rdir.mkdir(parents=True, exist_ok=True)
            rpath = rdir / f"{scenario.name}-{task.key[:16]}.rrd"
            tmp = rdir / f".{rpath.name}.{process_tag()}.tmp"
        result = run(
            scenario, progress=False, models=_MODELS, keep_episode=task.series, recording=tmp
        )
    except Exception as exc:
        if tmp is not None:
            tmp.unlink(missing_ok=True)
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


def run_group(tasks: Sequence[Task]) -> list[dict[str, Any]]:
    """The default group runner: the tasks one after the other, one record each, in order."""
    return [execute(t) for t in tasks]
