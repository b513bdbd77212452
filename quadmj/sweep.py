"""Monte-Carlo sweeps: ``python -m quadmj.sweep FILE --out DIR [--jobs N] [--ray [ADDRESS]]``.

A sweep file (``sweeps/*.yaml``, schema in ``docs/sweeps.md``) names one or more scenarios,
``--set`` overrides for every run, axes whose product gives the cells, and seeds run in every
cell::

    name: mass_noise
    scenarios: [../scenarios/noise_mocap.yaml]   # relative to the sweep file
    set: [duration=10]
    axes:
      plant.mass_scale: [0.8, 0.9, 1.0, 1.1, 1.2]          # a list of --set values
      initial.attitude[1]: {start: -0.3, stop: 0.3, num: 7} # one vector component, a linspace
      plant.motor_time_constant: {start: 0, stop: 0.04, step: 0.01}
      plant.inertia_scale: {uniform: [0.8, 1.2], n: 10}     # drawn from a seeded generator
      zip: {initial.attitude[0]: [0.1, 0.2], initial.attitude[2]: [0.3, 0.4]}  # pairwise
      form: {cases: {paper: [controller.gains={}], bounded: ["controller.gains={xy_levels: 1}"]}}
    seeds: 100                                   # 0..99 in every cell, or a list

It writes, into ``--out``: ``results.parquet`` and ``results.csv`` (one row per run),
``summary.md``, ``summary.json`` and PNG plots (per cell: success rate with a Wilson 95 %
interval, each metric's median, p5 and p95), and ``journal.jsonl``, the append-only record of
finished runs that makes a killed sweep resumable: rerun the same command and the runs already in
the journal are skipped (each run is keyed by a hash of its fully resolved scenario, seed included).

The executors (a local pool of persistent worker processes, or Ray tasks) give the same table row
for row and value for value; only the timing columns (:data:`TIMING_COLUMNS`) differ.

A worker lost mid-run (SIGKILL, the OOM killer, a preempted node) is replaced and its run done
again (``--retries N``, default 2), then recorded as an error row with the reason; a run past
``--run-timeout S`` is stopped and recorded the same way.

Exit codes: 0 when the sweep ran (failing runs are results), 2 on bad input (one line on stderr
naming the file, the key and the problem), 3 when a run raised or was lost, 130/143 when
interrupted (the journal keeps what finished).

This module is the command and the old import path: the code lives in the package
:mod:`quadmj.experiments` (spec, plan, executors, journal, tables, statistics, summary, plots,
cli), and every name this module had is still importable from here.
"""

from __future__ import annotations

from quadmj.experiments._format import atomic_write as _atomic  # noqa: F401
from quadmj.experiments._format import fmt_value as _fmt  # noqa: F401
from quadmj.experiments._format import is_num as _is_num  # noqa: F401
from quadmj.experiments._format import json_safe as _json_safe  # noqa: F401
from quadmj.experiments.cli import _on_sigterm, _Terminated  # noqa: F401
from quadmj.experiments.cli import sweep_main as main
from quadmj.experiments.cli import sweep_parser as build_parser
from quadmj.experiments.engine import execute_runs, execute_tasks
from quadmj.experiments.executors import (
    DEFAULT_RETRIES,
    Executor,
    LocalPool,
    RayExecutor,
    Serial,
    make_executor,
)
from quadmj.experiments.journal import Journal
from quadmj.experiments.pipeline import run_sweep
from quadmj.experiments.plan import JOURNAL_FORMAT, RunSpec, plan, plan_runs, run_key
from quadmj.experiments.plan import ScenarioFile as _ScenarioFile  # noqa: F401
from quadmj.experiments.plan import read_scenario as _read_scenario  # noqa: F401
from quadmj.experiments.plots import plot_summary
from quadmj.experiments.records import FIXED_COLUMNS, RECORD_MODES, TIMING_COLUMNS
from quadmj.experiments.records import valid_record as _valid_record  # noqa: F401
from quadmj.experiments.spec import (
    DEFAULT_SUMMARY_METRICS,
    RANGE_MAX,
    Axis,
    Sweep,
    load_sweep,
    sweep_from_dict,
)
from quadmj.experiments.statistics import WILSON_Z, summarize, wilson
from quadmj.experiments.statistics import percentiles as _percentiles  # noqa: F401
from quadmj.experiments.summary import summary_markdown
from quadmj.experiments.tables import metric_columns, table_rows, to_table, write_table
from quadmj.experiments.worker import _MODELS, Task, execute  # noqa: F401
from quadmj.experiments.worker import warm_up as _worker_init  # noqa: F401

__all__ = [
    "DEFAULT_RETRIES",
    "DEFAULT_SUMMARY_METRICS",
    "FIXED_COLUMNS",
    "JOURNAL_FORMAT",
    "RANGE_MAX",
    "RECORD_MODES",
    "TIMING_COLUMNS",
    "WILSON_Z",
    "Axis",
    "Executor",
    "Journal",
    "LocalPool",
    "RayExecutor",
    "RunSpec",
    "Serial",
    "Sweep",
    "Task",
    "build_parser",
    "execute",
    "execute_runs",
    "execute_tasks",
    "load_sweep",
    "main",
    "make_executor",
    "metric_columns",
    "plan",
    "plan_runs",
    "plot_summary",
    "run_key",
    "run_sweep",
    "summarize",
    "summary_markdown",
    "sweep_from_dict",
    "table_rows",
    "to_table",
    "wilson",
    "write_table",
]

if __name__ == "__main__":
    raise SystemExit(main())
