"""The engine's API for drivers (the sweep, the bench, a tuner): execute planned runs on an
executor with the journal, and get one record per run back, in plan order.

::

    runs = plan_runs(cases)                     # or plan(sweep)
    with make_executor(jobs=2, retries=2) as ex:  # or Serial(), LocalPool(2), RayExecutor(...)
        records = execute_runs(runs, out_dir, executor=ex, log=lambda run, rec: ...)

A run already in ``out_dir/journal.jsonl`` (not as an error) is not run again; each finished run
is appended to it at once. Runs with the same key (the same resolved scenario) run once.
"""

from __future__ import annotations

import sys
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from quadmj.errors import ConfigError
from quadmj.experiments.executors import (
    DEFAULT_RETRIES,
    Executor,
    OnRecord,
    Serial,
    check_retries,
    check_run_timeout,
    make_executor,
)
from quadmj.experiments.journal import Journal
from quadmj.experiments.plan import RunSpec, ScenarioFile, read_scenario
from quadmj.experiments.records import RECORD_MODES, unfinished_record
from quadmj.experiments.worker import Task, run_group, run_group_batched


def groups_of(tasks: Sequence[Task], size: int = 1) -> list[list[Task]]:
    """The tasks in consecutive groups of ``size`` (the last may be shorter)."""
    if size < 1:
        raise ConfigError("group_size", f"expected an integer >= 1, got {size!r}")
    return [list(tasks[i : i + size]) for i in range(0, len(tasks), size)]


def resolve_batch(value: Any, run_timeout: float | None = None) -> int:
    """The ``--batch`` in force: the value given (checked: an integer >= 1, else ConfigError),
    else :data:`quadmj.batch.DEFAULT_BATCH`, or 1 with a ``--run-timeout`` (a batch past its
    limit would stop all its runs)."""
    from quadmj.batch import DEFAULT_BATCH, check_batch

    if value is None:
        return 1 if run_timeout is not None else DEFAULT_BATCH
    return check_batch(value)


KIND_FREE = ("seed", "initial")
"""Top-level scenario keys that runs of one batch kind may differ in (:func:`batch_kind`), with
``controller.gains``: per-vehicle values of the array laws (quadmj.batch_laws)."""


def batch_kind(scenario: Any) -> str:
    """What runs must share to be grouped by :func:`batch_groups`: the resolved scenario but its
    seed, initial state and gains (a sweep's cell over seeds, a tuner's trials on one
    scenario, a region-of-attraction grid). Runs that differ in more (a sensor setting, the
    duration, another controller) would not share an array group (quadmj.batch)."""
    import json

    doc = {k: v for k, v in scenario.to_dict().items() if k not in KIND_FREE}
    ctrl = doc.get("controller")
    if isinstance(ctrl, dict):
        if ctrl.get("name") not in ARRAY_CONTROLLERS or ctrl.get("oracle"):
            return SINGLE_KIND
        doc["controller"] = {k: v for k, v in ctrl.items() if k != "gains"}
    return json.dumps(doc, sort_keys=True, separators=(",", ":"), default=str)


ARRAY_CONTROLLERS = ("hierarchical_blf",)
"""Controllers with an array form (quadmj.batch_laws): only their runs are worth grouping."""

SINGLE_KIND = ""
"""The kind of a run that cannot join an array group (another controller, an oracle channel):
:func:`batch_groups` hands such runs out one by one, so that they spread over the workers."""


def batch_groups(
    tasks: Sequence[Task], batch: int, kinds: Sequence[Any] | None = None
) -> list[list[Task]]:
    """The groups of ``--batch N``, from the plan alone (never from the job count): the tasks of
    each kind (``kinds``, one per task, e.g. :func:`batch_kind`; None: all one kind), in plan
    order, kinds in the order they first appear, in as few groups of at most ``batch`` as it
    takes, of even sizes. A group too small to pay (under :data:`quadmj.batch.ROUTE_MIN_GROUP`
    runs), and the runs of :data:`SINGLE_KIND` (no array laws), gain nothing from running
    together, so they are handed out run by run: the single path, spread over the workers as
    without ``--batch``."""
    from quadmj.batch import ROUTE_MIN_GROUP

    if batch < 1:
        raise ConfigError("--batch", f"expected an integer >= 1 (1 = off), got {batch!r}")
    by_kind: dict[Any, list[Task]] = {}
    for k, task in enumerate(tasks):
        by_kind.setdefault(None if kinds is None else kinds[k], []).append(task)
    out: list[list[Task]] = []
    for kind, same in by_kind.items():
        n = -(-len(same) // batch)  # groups of this kind
        for g in range(n):
            group = same[g * len(same) // n : (g + 1) * len(same) // n]
            if len(group) < ROUTE_MIN_GROUP or kind == SINGLE_KIND:
                out.extend([t] for t in group)
            else:
                out.append(group)
    return out


def execute_tasks(
    tasks: Sequence[Task],
    executor: Executor,
    *,
    journal: Journal | None = None,
    on_record: OnRecord | None = None,
    group_size: int = 1,
    batch: int = 1,
    kinds: Sequence[Any] | None = None,
) -> dict[str, dict[str, Any]]:
    """Runs the tasks on ``executor`` in groups of ``group_size`` (or, with ``batch`` > 1, in
    :func:`batch_groups` of ``kinds``); each record is appended to ``journal`` (if any) and
    handed to ``on_record`` as it arrives.

    Returns:
      key -> record, one per task.
    """
    got: dict[str, dict[str, Any]] = {}

    def take(rec: dict[str, Any]) -> None:
        got[rec["key"]] = rec
        if journal is not None:
            journal.append(rec["key"], rec)
        if on_record is not None:
            on_record(rec)

    if tasks:
        groups = batch_groups(tasks, batch, kinds) if batch > 1 else groups_of(tasks, group_size)
        executor.run(groups, take)
    return got


def execute_runs(
    runs: Sequence[RunSpec],
    out: Path | None,
    *,
    jobs: int = 1,
    ray: str | bool | None = None,
    record: str = "none",
    series: bool = False,
    progress: bool | None = None,
    desc: str = "runs",
    log: Callable[[RunSpec, dict[str, Any]], None] | None = None,
    retries: int = DEFAULT_RETRIES,
    run_timeout: float | None = None,
    executor: Executor | None = None,
    group_size: int = 1,
    batch: int = 1,
) -> list[dict[str, Any]]:
    """Runs (or resumes) the runs; returns one record per run, in run order.

    Args:
      runs: from :func:`~quadmj.experiments.plan.plan` or
        :func:`~quadmj.experiments.plan.plan_runs`.
      out: the sweep's directory: its journal is read (finished runs are skipped) and appended
        to; None keeps no journal (nothing is resumable).
      jobs: worker processes (1: in this process); with ``ray``, the CPUs of a local Ray.
      ray: None/False: the local executor; True or "": a local Ray instance; an address: that
        Ray cluster.
      record: ``none``, ``failures`` or ``all``: which runs write a ``.rrd`` into ``out/runs``.
      series: also keep the downsampled position-error series per run (the bench's plot).
      progress: a tqdm bar over runs (None: when stderr is a terminal).
      log: called in the parent with each finished run and its record (e.g. a progress line).
      retries: how often a run lost with its worker is run again before it is an error row.
      run_timeout: seconds a run may take before it is stopped and recorded as an error row.
      executor: an executor to use (and leave open, e.g. a tuner's pool across batches); None:
        one made from ``jobs``, ``ray``, ``retries`` and ``run_timeout``, closed at the end.
      group_size: runs handed to a worker at once (1: one by one).
      batch: runs a worker advances together (:mod:`quadmj.batch`; 1: off, the single path;
        the command lines default to :data:`quadmj.batch.DEFAULT_BATCH`). Above 1 the groups
        are :func:`batch_groups` of the plan (not of the job count), run by
        :func:`~quadmj.experiments.worker.run_group_batched` on an executor made here (a given
        ``executor`` keeps its own group runner: make it with
        ``group_runner=run_group_batched``, as the tuner does).
    """
    from quadmj.batch import check_batch

    batch = check_batch(batch)
    if record not in RECORD_MODES:
        raise ConfigError("--record", f"expected one of {', '.join(RECORD_MODES)}, got {record!r}")
    retries = check_retries(retries)
    run_timeout = check_run_timeout(run_timeout)
    if record != "none" and out is None:
        raise ConfigError("--record", "recordings need an output directory")
    journal = Journal(out / "journal.jsonl") if out is not None else None
    done: dict[str, dict[str, Any]] = {
        k: v for k, v in (journal.records.items() if journal else ()) if v["status"] != "error"
    }
    by_key: dict[str, list[RunSpec]] = {}
    for r in runs:
        by_key.setdefault(r.key, []).append(r)
    docs: dict[Path, ScenarioFile] = {}
    tasks: list[Task] = []
    kinds: list[str] = []
    for key, group in by_key.items():
        r = group[0]
        if key in done:
            continue
        if r.refused is not None:
            rec = unfinished_record(key, "refused", f"refused: {r.refused}")
            done[key] = rec
            if journal:
                journal.append(key, rec)
            continue
        sf = docs.get(r.file) or docs.setdefault(r.file, read_scenario(r.file))
        tasks.append(
            Task(
                r.index,
                key,
                sf.doc,
                sf.source,
                str(sf.path.parent),
                r.overrides,
                record,
                str(out / "runs") if out is not None else None,
                series,
            )
        )
        if batch > 1:
            kinds.append(batch_kind(r.scenario))
    own = executor is None
    runner = run_group_batched if batch > 1 else run_group
    if executor is None:
        if ray in (None, False) and len(tasks) <= 1 and run_timeout is None:
            executor = Serial(runner)  # one run: no pool to start
        else:
            executor = make_executor(
                jobs, ray, retries=retries, run_timeout=run_timeout, group_runner=runner
            )
    bar = None
    if tasks:
        from tqdm import tqdm

        bar = tqdm(
            total=len(tasks),
            desc=desc,
            unit="run",
            # no bar without a stderr (started with 2>&-: sys.stderr is None), else as asked
            disable=(
                sys.stderr is None
                or ((not sys.stderr.isatty()) if progress is None else not progress)
            ),
            file=sys.stderr,
            dynamic_ncols=True,
        )

    def on_record(rec: dict[str, Any]) -> None:
        if bar is not None:
            bar.update(1)
        if log is not None:
            for r in by_key[rec["key"]]:
                log(r, rec)

    try:
        done.update(
            execute_tasks(
                tasks,
                executor,
                journal=journal,
                on_record=on_record,
                group_size=group_size,
                batch=batch,
                kinds=kinds if batch > 1 else None,
            )
        )
    finally:
        if own:
            executor.close()
        if bar is not None:
            bar.close()
        if journal:
            journal.close()
    return [done[r.key] for r in runs]
