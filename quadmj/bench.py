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
"""

from __future__ import annotations

import argparse
import datetime as _dt
import json
import math
import os
import platform
import shlex
import sys
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from quadmj import __version__, _cli
from quadmj.errors import ConfigError


@dataclass(frozen=True)
class Column:
    """A benchmark column: ``--set`` overrides applied on top of each scenario, and what it is."""

    overrides: tuple[str, ...]
    description: str


COLUMNS: dict[str, Column] = {
    "paper": Column(
        ("controller.name=hierarchical_blf", "controller.gains={}", "controller.oracle=[]"),
        "hierarchical_blf, printed gains (gains reset to the defaults)",
    ),
    "paper_attitude_oracle": Column(
        ("controller.name=hierarchical_blf", "controller.gains={}", "controller.oracle=[attitude]"),
        "ablation: hierarchical_blf, printed gains, on the TRUE attitude and the raw gyro (oracle"
        " channel 'attitude', the paper's assumption) instead of the onboard estimate",
    ),
    "paper_bounded": Column(
        (
            "controller.name=hierarchical_blf",
            "controller.gains={xy_levels: true}",
            "controller.oracle=[]",
        ),
        "hierarchical_blf, printed gains + bounded-level x/y form (xy_levels: true)",
    ),
    "lee_oracle": Column(
        ("controller.name=lee_oracle", "controller.gains={}", "controller.oracle=[velocity]"),
        "Lee et al. SE(3) geometric control with the TRUE velocity (oracle channel)",
    ),
    "lee_oracle_stiff": Column(
        (
            "controller.name=lee_oracle",
            "controller.gains={kx: 144, kv: 17, kR: [60, 60, 12.8], kW: [1.7, 1.7, 1.0]}",
            "controller.oracle=[velocity]",
        ),
        "lee_oracle with gains matched to the paper's position bandwidth (kx = 144 s^-2, about"
        " 12 rad/s) and a 50 rad/s attitude loop: what velocity feedback buys at equal stiffness",
    ),
    "lee_estimated": Column(
        ("controller.name=lee_estimated", "controller.gains={}", "controller.oracle=[]"),
        "Lee et al. SE(3) geometric control, velocity from finite differences",
    ),
    "lee_ins": Column(
        ("controller.name=lee_ins", "controller.gains={}", "controller.oracle=[]"),
        "Lee et al. SE(3) geometric control, velocity from the onboard estimator (estimated, no"
        " oracle)",
    ),
    "scenario": Column((), "the scenario's own controller and gains, as written"),
}
"""The columns of the matrix, in order: name -> overrides and description. A new column (e.g. an
ablation) is one entry here. ``paper``: the seed paper's controller with its printed gains
(resets gains a scenario tuned), on the onboard attitude estimate like every column;
``paper_attitude_oracle``: the same on the true attitude (the estimator ablation);
``paper_bounded``: the same with the bounded-level x/y form
(CONTROL_SPEC 4.5); ``lee_oracle``: geometric SE(3) control with the true velocity (oracle);
``lee_oracle_stiff``: the oracle with gains as stiff as the paper's position loop;
``lee_estimated``: the same law with a finite-difference velocity estimate; ``lee_ins``: with
the onboard estimator's velocity; ``scenario``: as written. The matrix is a sweep over this
controller axis (a ``cases`` axis, quadmj.sweep)."""

CONTROLLERS: dict[str, tuple[str, ...]] = {k: c.overrides for k, c in COLUMNS.items()}
"""Column name -> ``--set`` overrides (a view of :data:`COLUMNS`)."""

DESCRIPTIONS: dict[str, str] = {k: c.description for k, c in COLUMNS.items()}
"""Column name -> description (a view of :data:`COLUMNS`)."""

ORACLE_MARK = "†"
SERIES_POINTS = 1500  # points kept per cell for the error-vs-time plot

# Short names of threshold metrics for the verdict table.
_SHORT = {
    "position_error_max_m": "e_max",
    "position_error_rms_m": "e_rms",
    "position_error_max_m_xyz": "e_max_xyz",
    "position_error_rms_m_xyz": "e_rms_xyz",
    "position_error_final_m": "e_final",
    "attitude_error_max_rad_rpy": "att_rpy",
    "yaw_error_max_rad": "yaw",
    "settling_time_s": "settle",
    "yaw_settling_time_s": "yaw_settle",
    "rotor_saturation_fraction": "sat",
    "rotor_speed_max_rad_s": "w_max",
    "rotor_speed_min_rad_s": "w_min",
    "barrier_margin_min": "barrier",
}


# ----------------------------------------------------------------------------------------------
# Running
# ----------------------------------------------------------------------------------------------


def scenario_files(targets: Sequence[str | Path]) -> list[Path]:
    """Scenario files from directories (their ``*.yaml``, sorted) and files, in order.

    A target that does not exist as a path may name a bundled scenario, or be ``scenarios`` for all
    of them (:func:`quadmj.resources.resolve_scenario_target`).

    Raises:
      ConfigError: a target does not exist, or a directory holds no scenario.
    """
    from quadmj.resources import resolve_scenario_target

    out: list[Path] = []
    for target in targets:
        p = resolve_scenario_target(target)
        if p.is_dir():
            files = sorted(f for f in p.iterdir() if f.suffix in (".yaml", ".yml"))
            if not files:
                raise ConfigError("", "no *.yaml scenarios in this directory", str(p))
            out.extend(files)
        elif p.exists():
            out.append(p)
        else:
            raise ConfigError("", "file not found", str(p))
    if not out:
        raise ConfigError("--scenarios", "no scenario given")
    return out


def _controller_columns(
    controllers: Sequence[str] | Mapping[str, Sequence[str]] | None,
) -> dict[str, tuple[str, ...]]:
    if controllers is None:
        return dict(CONTROLLERS)
    if isinstance(controllers, Mapping):
        return {str(k): tuple(v) for k, v in controllers.items()}
    out: dict[str, tuple[str, ...]] = {}
    for name in controllers:
        if name not in CONTROLLERS:
            raise ConfigError(
                "--controllers",
                f"unknown controller column {name!r}; available: {', '.join(CONTROLLERS)}",
            )
        out[name] = CONTROLLERS[name]
    if not out:
        raise ConfigError("--controllers", "no controller given")
    return out


def _quick_override(path: Path, quick: float | None) -> list[str]:
    """``duration=min(d, quick)`` for ``--quick`` (loads the scenario once to read d)."""
    if quick is None:
        return []
    from quadmj.scenario import load_scenario

    d = load_scenario(path).duration
    return [f"duration={min(d, float(quick))!r}"]


def _summary(metrics: Mapping[str, Any]) -> dict[str, Any]:
    def mm(key: str) -> float | None:
        v = metrics.get(key)
        return None if v is None else 1e3 * v

    att = metrics.get("attitude_error_max_rad_rpy")
    att_vals = [a for a in att if a is not None] if att else []
    sat = metrics.get("rotor_saturation_fraction")
    return {
        "position_rms_mm": mm("position_error_rms_m"),
        "position_max_mm": mm("position_error_max_m"),
        "attitude_max_mrad": 1e3 * max(att_vals) if att_vals else None,
        "barrier_margin_min": metrics.get("barrier_margin_min"),
        "rotor_saturation_pct": None if sat is None else 100.0 * sat,
    }


def _series(result) -> dict[str, list[float]]:
    import numpy as np

    ep = result.episode
    n = len(ep)
    if n == 0:
        return {"t": [], "position_error_m": []}
    stride = max(1, math.ceil(n / SERIES_POINTS))
    e = np.linalg.norm(ep["error/position"], axis=1)
    # keep the max of each window so the plot shows the peaks
    m = (n // stride) * stride
    t = ep.t[:m:stride].tolist()
    emax = e[:m].reshape(-1, stride).max(axis=1).tolist()
    if m < n:
        t.append(float(ep.t[m]))
        emax.append(float(e[m:].max()))
    return {"t": t, "position_error_m": emax}


def _cell(run, rec: Mapping[str, Any], column: str) -> dict[str, Any]:
    """A matrix cell (docs/benchmark.md) from a sweep run and its record."""
    sc = run.scenario
    metrics = dict(rec["metrics"])
    refused = rec["status"] == "refused"
    reason = rec["message"][len("refused: ") :] if refused else None
    return {
        "scenario": sc.name if sc is not None else run.file.stem,
        "scenario_file": str(run.file),
        "controller": column,
        "overrides": list(run.overrides),
        "controller_name": sc.controller.name if sc is not None else None,
        "status": rec["status"],
        "passed": bool(rec["passed"]),
        "termination": rec["termination"],
        "termination_time_s": metrics.get("simulated_time_s"),
        "message": rec["message"],
        "refused_reason": reason,
        "uses_velocity": bool(
            metrics.get("uses_velocity", sc is not None and "velocity" in sc.controller.oracle)
        ),
        "summary": _summary(metrics),
        "violations": list(rec["violations"]),
        "thresholds": (
            {k: list(v) if isinstance(v, tuple) else v for k, v in sc.thresholds.items()}
            if sc is not None
            else {}
        ),
        "metrics": metrics,
        "wall_s": rec["wall_s"],
        "series": rec.get("series") or {"t": [], "position_error_m": []},
    }


def as_sweep(
    scenario_paths: Sequence[str | Path],
    controllers: Sequence[str] | Mapping[str, Sequence[str]] | None = None,
    quick: float | None = None,
):
    """The matrix as a sweep: the scenarios x a ``controller`` cases axis (one run per cell, the
    scenario's own seed), with ``--quick`` as a per-scenario duration cap."""
    from quadmj.sweep import Axis, Sweep

    if quick is not None and not (quick > 0 and math.isfinite(quick)):
        raise ConfigError("--quick", f"expected a positive number of seconds, got {quick!r}")
    files = scenario_files(scenario_paths)
    columns = _controller_columns(controllers)
    axis = Axis("controller", tuple(columns), tuple(tuple(ov) for ov in columns.values()))
    return Sweep(
        name="bench",
        description="controllers x scenarios",
        source=Path("bench"),
        scenarios=tuple(files),
        dims=((axis,),),
        per_scenario={f: tuple(_quick_override(f, quick)) for f in files},
    )


def run_cell(path: str | Path, column: str, overrides: Sequence[str], quick: float | None = None):
    """Runs one scenario x controller cell; returns its result dict (see docs/benchmark.md).

    A controller that cannot be configured for the scenario or refuses the initial state gives
    ``status: "refused"``; the scenario file itself must be valid (ConfigError otherwise).
    """
    return run_matrix([path], {column: tuple(overrides)}, quick)[0]


def run_matrix(
    scenario_paths: Sequence[str | Path],
    controllers: Sequence[str] | Mapping[str, Sequence[str]] | None = None,
    quick: float | None = None,
    *,
    jobs: int = 1,
    log=None,
    ray: str | bool | None = None,
) -> list[dict[str, Any]]:
    """Runs every controller column on every scenario, as a sweep (quadmj.sweep's executors).

    Args:
      scenario_paths: scenario files and/or directories (their ``*.yaml``).
      controllers: column names from :data:`COLUMNS` (default: all), or a mapping
        column name -> ``--set`` overrides for custom columns.
      quick: cap every scenario's duration at this many seconds (smoke tests).
      jobs: worker processes (1: sequential in this process).
      log: a text stream for one progress line per cell (None: silent).
      ray: run the cells as Ray tasks (see :func:`quadmj.sweep.execute_runs`).

    Returns:
      One dict per cell, scenario-major, columns in the given order (see docs/benchmark.md;
      ``series`` holds the downsampled position-error norm for plotting).

    Raises:
      ConfigError: a scenario path is missing or a scenario file (as written) is invalid, or an
        unknown controller column.
    """
    from quadmj.sweep import execute_runs, plan

    sweep = as_sweep(scenario_paths, controllers, quick)
    runs = plan(sweep, invalid="refuse")
    total = len(runs)
    counter = [0]

    def report(run, rec: Mapping[str, Any]) -> None:
        if log is None:
            return
        counter[0] += 1
        status = rec["status"]
        if status == "fail" and rec["termination"] != "completed":
            status += f" ({rec['termination']})"
        name = run.scenario.name if run.scenario is not None else run.file.stem
        log.write(
            f"[{counter[0]:>3}/{total}] {name:<18} {run.axes['controller']:<14} {status:<24}"
            f" {rec['wall_s']:6.2f} s\n"
        )
        log.flush()

    records = execute_runs(runs, None, jobs=jobs, ray=ray, series=True, progress=False, log=report)
    return [_cell(r, rec, r.axes["controller"]) for r, rec in zip(runs, records, strict=True)]


# ----------------------------------------------------------------------------------------------
# Reporting
# ----------------------------------------------------------------------------------------------


def _num(v: float | None, digits: int = 3) -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "–"
    if v == 0:
        return "0"
    a = abs(v)
    if a >= 1000:
        return f"{v:.0f}"
    return f"{v:.{digits}g}" if a < 1 else f"{v:.{max(digits - 1 - int(math.log10(a)), 0)}f}"


def _fixed(v: float | None, decimals: int) -> str:
    if v is None or not math.isfinite(v):
        return "–"
    return f"{v:.{decimals}f}"


def _verdict(cell: Mapping[str, Any]) -> str:
    mark = ORACLE_MARK if cell["uses_velocity"] else ""
    if cell["status"] == "refused":
        return f"refused: {cell['refused_reason']}{mark}"
    if cell["status"] == "pass":
        return f"pass{mark}"
    bits = []
    if cell["termination"] != "completed":
        bits.append(f"{cell['termination']} @ {cell['termination_time_s']:.2f} s")
    bad = [
        _SHORT.get(v["metric"], v["metric"]) + ("=null" if v["value"] is None else "")
        for v in cell["violations"]
    ]
    if bad:
        bits.append(", ".join(bad))
    return f"**FAIL**{mark} ({'; '.join(bits)})" if bits else f"**FAIL**{mark}"


def _scenario_controller(path: str) -> str:
    from quadmj.scenario import load_scenario

    sc = load_scenario(path)
    cls_gains: dict[str, Any] = {}
    try:
        from quadmj.controllers import registry

        defaults = registry.get(sc.controller.name).GAINS
        cls_gains = {
            k: v for k, v in sc.controller.gains.items() if k in defaults and v != defaults[k]
        }
    except Exception:  # pragma: no cover - a plugin that fails to import
        cls_gains = dict(sc.controller.gains)

    def show(v: Any) -> str:
        if isinstance(v, bool):
            return "true" if v else "false"
        if isinstance(v, tuple) and len(set(v)) == 1:
            return show(v[0])
        if isinstance(v, tuple):
            return "[" + ", ".join(show(x) for x in v) + "]"
        if isinstance(v, float):
            return f"{v:g}"
        return str(v)

    text = sc.controller.name
    if cls_gains:
        text += " {" + ", ".join(f"{k}: {show(v)}" for k, v in cls_gains.items()) + "}"
    if sc.controller.oracle:
        text += f" oracle: [{', '.join(sc.controller.oracle)}]"
    return text


def _table(
    rows: list[str],
    cols: list[str],
    grid: dict[tuple[str, str], str],
    headers: dict[str, str],
    first: str = "scenario",
) -> list[str]:
    head = [first, *(headers[c] for c in cols)]
    lines = ["| " + " | ".join(head) + " |", "|" + "|".join(["---"] + [":-:"] * len(cols)) + "|"]
    for r in rows:
        lines.append("| " + " | ".join([f"`{r}`", *(grid.get((r, c), "") for c in cols)]) + " |")
    return lines


def markdown(cells: Sequence[Mapping[str, Any]], meta: Mapping[str, Any]) -> str:
    """The ``results.md`` document: header, legend and one table per metric group."""
    rows: list[str] = []
    cols: list[str] = []
    files: dict[str, str] = {}
    by: dict[tuple[str, str], Mapping[str, Any]] = {}
    for c in cells:
        if c["scenario"] not in rows:
            rows.append(c["scenario"])
            files[c["scenario"]] = c["scenario_file"]
        if c["controller"] not in cols:
            cols.append(c["controller"])
        by[(c["scenario"], c["controller"])] = c
    oracle_cols = {c["controller"] for c in cells if c["uses_velocity"]}
    headers = {c: f"{c}{ORACLE_MARK}" if c in oracle_cols else c for c in cols}
    v = meta.get("versions", {})
    out = [
        "# quadmj benchmark: controllers side by side",
        "",
        f"- command: `{meta['command']}`",
        f"- date: {meta['date']}; wall time {meta['wall_s']:.0f} s for {len(cells)} cells"
        f" ({meta['jobs']} job(s))",
        f"- machine: {meta['machine']}",
        "- versions: "
        + ", ".join(f"{k} {v[k]}" for k in ("quadmj", "mujoco", "numpy", "python") if k in v)
        + (f", git {str(v['git_commit'])[:12]}" if v.get("git_commit") else ""),
    ]
    if meta.get("quick") is not None:
        out.append(f"- **quick mode**: durations capped at {meta['quick']:g} s (smoke test only)")
    out += ["", "Columns (each a set of `--set` overrides on top of the scenario):", ""]
    for col in cols:
        ov = " ".join(f"`{o}`" for o in meta["controllers"].get(col, ())) or "(none)"
        out.append(f"- **{headers[col]}**: {DESCRIPTIONS.get(col, 'custom column')}; {ov}")
    out += [
        "",
        f"{ORACLE_MARK} reads the true velocity through the oracle channel (`uses_velocity: "
        "true`): an upper bound for velocity feedback, not a velocity-free controller.",
        "",
        "## Verdict against each scenario's own thresholds",
        "",
        "`pass` = completed and every threshold met. FAIL lists the early stop (reason @ time) "
        "and the failed thresholds (e_max/e_rms/e_final: position error max/RMS/final, _xyz: per "
        "axis, att_rpy: attitude error, settle: settling time, sat: rotor saturation, w_max: "
        "rotor speed, barrier: barrier margin; =null: the metric does not exist for this "
        "controller, e.g. no barrier, or never settled, and a null never passes). The last column "
        "names the scenario's own controller.",
        "",
    ]
    grid = {k: _verdict(c) for k, c in by.items()}
    scen_ctrl = {}
    for r in rows:
        try:
            scen_ctrl[r] = _scenario_controller(files[r])
        except (ConfigError, OSError):
            scen_ctrl[r] = "?"
        grid[(r, "_gate")] = f"`{scen_ctrl[r]}`"
    hdr = {**headers, "_gate": "scenario's controller"}
    out += _table(rows, [*cols, "_gate"], grid, hdr)

    def metric_table(title: str, note: str, fmt) -> None:
        nonlocal out
        out += ["", f"## {title}", "", note, ""] if note else ["", f"## {title}", ""]
        g = {}
        for k, c in by.items():
            if c["status"] == "refused":
                g[k] = "refused"
            else:
                s = fmt(c)
                early = c["termination"] not in (None, "completed")
                g[k] = f"{s} ⚠" if early else s
        out += _table(rows, cols, g, headers)

    metric_table(
        "Position error RMS / max [mm]",
        "Over the whole run (up to an early stop, marked ⚠). Truth vs raw reference.",
        lambda c: (
            f"{_num(c['summary']['position_rms_mm'])} / {_num(c['summary']['position_max_mm'])}"
        ),
    )
    metric_table(
        "Attitude error max [mrad]",
        "Max over roll, pitch, yaw of |true Euler - the controller's own commanded attitude| "
        "(attitude_error_max_rad_rpy): the baselines are measured against their own command, "
        "so this compares inner-loop tracking, not the same quantity across designs.",
        lambda c: _num(c["summary"]["attitude_max_mrad"]),
    )
    metric_table(
        "Barrier margin min [-]",
        "min of 1 - |e|/kb over the roll/pitch barriers (hierarchical_blf only; – elsewhere; "
        "<= 0 means crossed).",
        lambda c: _fixed(c["summary"]["barrier_margin_min"], 3),
    )
    metric_table(
        "Rotor saturation [% of physics steps]",
        "Share of physics steps with a rotor command at a limit (rotor_saturation_fraction).",
        lambda c: _num(c["summary"]["rotor_saturation_pct"]),
    )
    refused = [c for c in cells if c["status"] == "refused"]
    if refused:
        out += ["", "## Refused cells", ""]
        for c in refused:
            out.append(f"- `{c['scenario']}` × {c['controller']}: {c['refused_reason']}")
    return "\n".join(out) + "\n"


def _json_safe(x: Any) -> Any:
    if isinstance(x, float):
        return x if math.isfinite(x) else None
    if isinstance(x, Mapping):
        return {str(k): _json_safe(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [_json_safe(v) for v in x]
    return x


def results_json(cells: Sequence[Mapping[str, Any]], meta: Mapping[str, Any]) -> dict[str, Any]:
    """The ``results.json`` document (cells without their plot series)."""
    return _json_safe(
        {
            "meta": dict(meta),
            "cells": [{k: v for k, v in c.items() if k != "series"} for c in cells],
        }
    )


def plots(cells: Sequence[Mapping[str, Any]], out: Path) -> list[Path]:
    """Writes the summary PNGs; returns their paths."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np
    from matplotlib.colors import LogNorm

    rows: list[str] = []
    cols: list[str] = []
    for cell in cells:
        if cell["scenario"] not in rows:
            rows.append(cell["scenario"])
        if cell["controller"] not in cols:
            cols.append(cell["controller"])
    by = {(c["scenario"], c["controller"]): c for c in cells}
    written: list[Path] = []

    # 1. heat maps of position error RMS and max, and attitude max (log colour scale)
    panels = (
        ("position_rms_mm", "position error RMS [mm]"),
        ("position_max_mm", "position error max [mm]"),
        ("attitude_max_mrad", "attitude error max [mrad]"),
    )
    fig, axes = plt.subplots(
        1, len(panels), figsize=(4.2 * len(panels) + 1, 0.42 * len(rows) + 2.2), squeeze=False
    )
    for ax, (key, title) in zip(axes[0], panels, strict=True):
        z = np.full((len(rows), len(cols)), np.nan)
        for i, r in enumerate(rows):
            for j, col in enumerate(cols):
                c = by.get((r, col))
                v = None if c is None else c["summary"].get(key)
                if v is not None and v > 0:
                    z[i, j] = v
        finite = z[np.isfinite(z)]
        lo, hi = (finite.min(), finite.max()) if finite.size else (1e-3, 1.0)
        hi = max(hi, lo * 10)
        im = ax.imshow(np.ma.masked_invalid(z), cmap="viridis", norm=LogNorm(lo, hi), aspect="auto")
        for i, r in enumerate(rows):
            for j, col in enumerate(cols):
                c = by.get((r, col))
                if c is None:
                    continue
                if c["status"] == "refused":
                    txt = "refused"
                else:
                    txt = _num(c["summary"].get(key), 2)
                    if c["status"] == "fail":
                        txt += "\nFAIL"
                val = z[i, j]
                bright = np.isfinite(val) and im.norm(val) > 0.65
                ax.text(
                    j, i, txt, ha="center", va="center", fontsize=6.5, color="k" if bright else "w"
                )
        ax.set_xticks(range(len(cols)), [c + (" †" if _oracle(cells, c) else "") for c in cols])
        ax.tick_params(axis="x", rotation=35, labelsize=8)
        ax.set_yticks(range(len(rows)), rows, fontsize=8)
        ax.set_title(title, fontsize=10)
        fig.colorbar(im, ax=ax, shrink=0.8)
    fig.suptitle("quadmj benchmark (FAIL: scenario thresholds; † uses true velocity)", fontsize=11)
    fig.tight_layout()
    p = out / "position_error_heatmap.png"
    fig.savefig(p, dpi=110)
    plt.close(fig)
    written.append(p)

    # 2. small multiples: |e_p|(t) per scenario, one line per controller
    ncol = 4 if len(rows) > 4 else len(rows)
    nrow = math.ceil(len(rows) / ncol)
    fig, axes = plt.subplots(nrow, ncol, figsize=(4.0 * ncol, 2.6 * nrow), squeeze=False)
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for k, r in enumerate(rows):
        ax = axes[k // ncol][k % ncol]
        for j, col in enumerate(cols):
            c = by.get((r, col))
            if c is None or not c["series"]["t"]:
                continue
            e = np.maximum(np.asarray(c["series"]["position_error_m"]) * 1e3, 1e-4)
            style = "--" if col == "scenario" else "-"
            ax.semilogy(
                c["series"]["t"],
                e,
                style,
                color=colors[j % len(colors)],
                lw=0.9,
                label=col + (" †" if c["uses_velocity"] else ""),
            )
        ax.set_title(r, fontsize=9)
        ax.tick_params(labelsize=7)
        ax.grid(True, which="major", alpha=0.3)
        if k % ncol == 0:
            ax.set_ylabel("|p - p_d| [mm]", fontsize=8)
        if k // ncol == nrow - 1:
            ax.set_xlabel("t [s]", fontsize=8)
    for k in range(len(rows), nrow * ncol):
        axes[k // ncol][k % ncol].axis("off")
    handles, labels = axes[0][0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower right", fontsize=8, ncol=1)
    fig.suptitle("position error norm vs time (window max; † uses true velocity)", fontsize=11)
    fig.tight_layout()
    p = out / "position_error_vs_time.png"
    fig.savefig(p, dpi=100)
    plt.close(fig)
    written.append(p)
    return written


def _oracle(cells: Sequence[Mapping[str, Any]], col: str) -> bool:
    return any(c["uses_velocity"] for c in cells if c["controller"] == col)


def machine() -> str:
    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return f"{platform.system()} {platform.release()}, {cpu}, {os.cpu_count()} logical CPU(s)"


def write_results(
    cells: Sequence[Mapping[str, Any]],
    out: Path,
    meta: Mapping[str, Any],
    make_plots: bool = True,
) -> list[Path]:
    """Writes results.md, results.json and (optionally) the plots into ``out``."""
    out.mkdir(parents=True, exist_ok=True)
    md = out / "results.md"
    md.write_text(markdown(cells, meta), encoding="utf-8")
    js = out / "results.json"
    js.write_text(
        json.dumps(results_json(cells, meta), indent=1, allow_nan=False) + "\n", encoding="utf-8"
    )
    written = [md, js]
    if make_plots:
        written += plots(cells, out)
    return written


# ----------------------------------------------------------------------------------------------
# Command line
# ----------------------------------------------------------------------------------------------


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="python -m quadmj.bench",
        description="Run controllers x scenarios and write a results table, JSON and plots.",
    )
    p.add_argument(
        "--scenarios",
        nargs="+",
        default=["scenarios"],
        metavar="DIR_OR_FILE",
        help="scenario directories, files and/or bundled scenario names (default: scenarios/, or"
        " the bundled scenarios when there is no such directory)",
    )
    p.add_argument(
        "--controllers",
        default=",".join(CONTROLLERS),
        help=f"comma-separated columns (default: {','.join(CONTROLLERS)})",
    )
    p.add_argument("--out", type=Path, default=Path("bench_out"), help="output directory")
    p.add_argument(
        "--quick", type=float, default=None, metavar="S", help="cap durations at S seconds"
    )
    p.add_argument("--no-plots", action="store_true", help="write no PNG plots")
    p.add_argument("--jobs", type=int, default=1, help="worker processes (default 1)")
    p.add_argument("--quiet", action="store_true", help="no progress lines on stderr")
    p.add_argument("--version", action="version", version=f"quadmj {__version__}")
    _cli.add_debug_flag(p)
    return p


@_cli.command("quadmj.bench")
def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    raw = list(sys.argv[1:] if argv is None else argv)
    args = _cli.parse_args(parser, raw)
    if isinstance(args, int):  # --help (0) or a usage error (2, message already printed)
        return args
    columns = [c.strip() for c in args.controllers.split(",") if c.strip()]
    t0 = time.perf_counter()
    try:
        if args.jobs < 1:
            raise ConfigError("--jobs", f"expected a positive integer, got {args.jobs}")
        from quadmj.preflight import check_output_dir
        from quadmj.sweep import plan

        plan(as_sweep(args.scenarios, columns, args.quick), invalid="refuse")  # bad input first
        check_output_dir(args.out)  # a bad --out is found before the matrix runs, not after
        cells = run_matrix(
            args.scenarios,
            columns,
            quick=args.quick,
            jobs=args.jobs,
            log=None if args.quiet else sys.stderr,
        )
    except ConfigError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    from quadmj.simulate import versions

    wall = time.perf_counter() - t0
    meta = {
        "command": shlex.join(["python", "-m", "quadmj.bench", *raw]),
        "date": _dt.datetime.now(_dt.UTC).strftime("%Y-%m-%d %H:%M UTC"),
        "machine": machine(),
        "versions": versions(),
        "wall_s": wall,
        "jobs": args.jobs,
        "quick": args.quick,
        "controllers": {c: list(CONTROLLERS[c]) for c in columns},
    }
    written = write_results(cells, args.out, meta, make_plots=not args.no_plots)
    n_pass = sum(c["status"] == "pass" for c in cells)
    n_ref = sum(c["status"] == "refused" for c in cells)
    print(
        f"{len(cells)} cells: {n_pass} pass, {len(cells) - n_pass - n_ref} fail, {n_ref} refused;"
        f" {wall:.1f} s; wrote {', '.join(str(p) for p in written)}"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
