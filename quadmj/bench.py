"""The benchmark matrix: ``python -m quadmj.bench [--scenarios DIR|FILE ...] [--out DIR]``.

Runs every controller (column) on every scenario (row) and writes, into ``--out``
(default ``bench_out/``):

* ``results.md``: Markdown tables (verdict, position error, attitude error, barrier margin,
  rotor saturation), with the machine, date, versions and the exact command;
* ``results.json``: every cell with its full metrics (schema in docs/benchmark.md);
* ``position_error_heatmap.png``, ``position_error_vs_time.png``: summary plots (unless
  ``--no-plots``).

A controller column is a list of ``--set`` overrides applied on top of the scenario (see
:data:`CONTROLLERS`); ``scenario`` is the scenario as written. Each cell is judged against the
scenario's own thresholds. A failing cell is a result, not an error: the exit code is 0 when the
matrix ran, 2 on bad input (one line on stderr). A cell whose controller refuses to start (e.g.
an initial attitude outside its barrier) is recorded as ``refused: <reason>``.

Results are deterministic except the timing metrics (``realtime_factor``,
``controller_step_us_*``, ``wall_s``), also with ``--jobs 2``.

This module is the command and the old import path: the bench is a preset on the experiment
engine (:mod:`quadmj.experiments.bench`: the columns and the cells; its tables in
:mod:`quadmj.experiments.summary`, its plots in :mod:`quadmj.experiments.plots`), run by the
same executors as every sweep. Every name this module had is still importable from here.
"""

from __future__ import annotations

from quadmj.experiments._format import fmt_fixed as _fixed  # noqa: F401
from quadmj.experiments._format import fmt_number as _num  # noqa: F401
from quadmj.experiments._format import json_safe as _json_safe  # noqa: F401
from quadmj.experiments.bench import (  # noqa: F401
    COLUMNS,
    CONTROLLERS,
    DESCRIPTIONS,
    ORACLE_MARK,
    Column,
    _cell,
    _controller_columns,
    _quick_override,
    _summary,
    as_sweep,
    machine,
    run_cell,
    run_matrix,
    scenario_files,
)
from quadmj.experiments.cli import bench_main as main
from quadmj.experiments.cli import bench_parser as build_parser
from quadmj.experiments.pipeline import write_results
from quadmj.experiments.plots import _oracle  # noqa: F401
from quadmj.experiments.plots import bench_plots as plots
from quadmj.experiments.summary import (  # noqa: F401
    _SHORT,
    _scenario_controller,
    _table,
    _verdict,
)
from quadmj.experiments.summary import bench_json as results_json
from quadmj.experiments.summary import bench_markdown as markdown
from quadmj.experiments.worker import SERIES_POINTS
from quadmj.experiments.worker import error_series as _series  # noqa: F401

__all__ = [
    "COLUMNS",
    "CONTROLLERS",
    "DESCRIPTIONS",
    "ORACLE_MARK",
    "SERIES_POINTS",
    "Column",
    "as_sweep",
    "build_parser",
    "machine",
    "main",
    "markdown",
    "plots",
    "results_json",
    "run_cell",
    "run_matrix",
    "scenario_files",
    "write_results",
]

if __name__ == "__main__":
    raise SystemExit(main())
