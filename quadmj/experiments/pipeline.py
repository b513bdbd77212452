"""Experiments end to end: a sweep from its file to every output (:func:`run_sweep`: spec ->
plan -> executor -> journal -> table -> summary -> plots), and the bench's outputs
(:func:`write_results`)."""

from __future__ import annotations

import datetime as _dt
import json
import time
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from quadmj.experiments._format import atomic_write, json_safe
from quadmj.experiments.engine import execute_runs
from quadmj.experiments.executors import DEFAULT_RETRIES, Executor
from quadmj.experiments.journal import Journal
from quadmj.experiments.plan import plan
from quadmj.experiments.plots import bench_plots, plot_summary
from quadmj.experiments.spec import Sweep
from quadmj.experiments.statistics import summarize
from quadmj.experiments.summary import (
    bench_json,
    bench_markdown,
    summary_markdown,
    vehicles_markdown,
)
from quadmj.experiments.tables import table_rows, to_table, write_table
from quadmj.outputs import remove_stale_temporaries


def run_sweep(
    sweep: Sweep,
    out: Path,
    *,
    jobs: int = 1,
    ray: str | bool | None = None,
    record: str = "none",
    progress: bool | None = None,
    plots: bool = True,
    command: str = "",
    retries: int = DEFAULT_RETRIES,
    run_timeout: float | None = None,
    executor: Executor | None = None,
    batch: int = 1,
) -> dict[str, Any]:
    """Plans, executes (resuming from ``out/journal.jsonl``) and writes every output: the
    results table, ``summary.json``, ``summary.md`` and the plots.

    Args:
      jobs, ray, record, progress, retries, run_timeout, executor, batch: as for
        :func:`~quadmj.experiments.engine.execute_runs`.
      plots: write the PNG plots.
      command: the command shown in the summary.

    Returns:
      The ``summary.json`` document.
    """
    t0 = time.perf_counter()
    runs = plan(sweep)
    out.mkdir(parents=True, exist_ok=True)
    if (out / "runs").is_dir():  # recordings half-written by a killed sweep of this host
        remove_stale_temporaries(out / "runs", None)
    journal_before = Journal(out / "journal.jsonl")
    journal_before.close()
    resumed = len({r.key for r in runs} & set(journal_before.records))
    records = execute_runs(
        runs,
        out,
        jobs=jobs,
        ray=ray,
        record=record,
        progress=progress,
        desc=sweep.name,
        retries=retries,
        run_timeout=run_timeout,
        executor=executor,
        batch=batch,
    )
    rows = table_rows(runs, records)
    table = to_table(rows)
    written = write_table(table, out)
    axis_keys = [a.key for a in sweep.axes]
    cells = summarize(rows, axis_keys)
    from quadmj.simulate import versions

    if executor is not None:
        used = executor.describe()
    elif ray not in (None, False):
        used = f"Ray ({ray if isinstance(ray, str) and ray else 'local'})"
    else:
        used = f"{jobs} local job(s)"
    meta = {
        "name": sweep.name,
        "description": sweep.description,
        "sweep_file": str(sweep.source),
        "command": command or f"python -m quadmj.sweep {sweep.source}",
        "date": _dt.datetime.now(_dt.UTC).strftime("%Y-%m-%d %H:%M UTC"),
        "versions": versions(),
        "runs": len(runs),
        "unique_runs": len({r.key for r in runs}),
        "executed": len({r.key for r in runs}) - resumed,
        "resumed": resumed,
        "wall_s": time.perf_counter() - t0,
        "executor": used,
        "axes": axis_keys,
        "seeds": list(sweep.seeds) if sweep.seeds is not None else None,
        "errors": sum(1 for r in rows if r["status"] == "error"),
        "first_error": next((r["message"] for r in rows if r["status"] == "error"), None),
    }
    doc = json_safe({"meta": meta, "cells": cells})
    js = out / "summary.json"
    atomic_write(js, lambda p: p.write_text(json.dumps(doc, indent=1, allow_nan=False) + "\n"))
    md = out / "summary.md"
    text = summary_markdown(cells, axis_keys, sweep.summary, meta)
    atomic_write(md, lambda p: p.write_text(text, encoding="utf-8"))
    written += [js, md]
    if plots:
        written += plot_summary(sweep, cells, out)
    doc["written"] = [str(p) for p in written]
    return doc


def write_results(
    cells: Sequence[Mapping[str, Any]],
    out: Path,
    meta: Mapping[str, Any],
    make_plots: bool = True,
) -> list[Path]:
    """Writes the bench's results.md, results.json and (optionally) its plots into ``out``."""
    out.mkdir(parents=True, exist_ok=True)
    md = out / "results.md"
    md.write_text(bench_markdown(cells, meta), encoding="utf-8")
    js = out / "results.json"
    js.write_text(
        json.dumps(bench_json(cells, meta), indent=1, allow_nan=False) + "\n", encoding="utf-8"
    )
    written = [md, js]
    if make_plots:
        written += bench_plots(cells, out)
    return written


def write_vehicle_results(
    cells: Sequence[Mapping[str, Any]],
    out: Path,
    meta: Mapping[str, Any],
    per_vehicle: Mapping[str, Mapping[str, Any]],
    make_plots: bool = True,
) -> list[Path]:
    """Writes a bench with a vehicle axis: ``out/<vehicle>/`` as :func:`write_results` writes one
    matrix (its cells, ``meta`` updated by ``per_vehicle[vehicle]``: ``vehicle``,
    ``vehicle_override``, ``controllers``, ``descriptions``, ``left_out``), and the index
    ``out/results.md`` (:func:`~quadmj.experiments.summary.vehicles_markdown`)."""
    out.mkdir(parents=True, exist_ok=True)
    written: list[Path] = []
    for name, extra in per_vehicle.items():
        sub = [c for c in cells if c.get("vehicle") == name]
        written += write_results(sub, out / name, {**meta, **extra}, make_plots=make_plots)
    index = out / "results.md"
    index.write_text(vehicles_markdown(cells, meta, per_vehicle), encoding="utf-8")
    return [index, *written]
