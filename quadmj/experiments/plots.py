"""The plots of experiments: a sweep's heat map, curves or scatter (success rate with its Wilson
interval beside a metric's median and p5-p95), and the bench's heat maps and error-vs-time small
multiples. matplotlib is imported only here, only when a plot is drawn."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

from quadmj.experiments._format import fmt_number, fmt_value, is_num

if TYPE_CHECKING:
    from quadmj.experiments.spec import Axis, Sweep


def _numeric_labels(labels: Sequence[Any]) -> bool:
    return all(is_num(v) for v in labels)


def _band(
    ax: Any,
    xs: Sequence[Any],
    mid: Sequence[Any],
    lo: Sequence[Any],
    hi: Sequence[Any],
    numeric: bool,
    label: str | None = None,
    color: Any = None,
) -> Any:
    """One curve with its band: a shaded interval over a numeric axis, error bars over labels.

    Returns the curve's colour (so the next panel can reuse it)."""
    import numpy as np

    (line,) = ax.plot(xs, mid, "-o" if numeric else "o", ms=4, label=label, color=color)
    colour = line.get_color()
    if numeric:
        ax.fill_between(xs, lo, hi, color=colour, alpha=0.2)
    else:
        ax.errorbar(
            xs,
            mid,
            yerr=[np.subtract(mid, lo), np.subtract(hi, mid)],
            fmt="none",
            ecolor=colour,
            capsize=3,
        )
    return colour


def plot_summary(
    sweep: Sweep, cells: Sequence[Mapping[str, Any]], out: Path, metric: str | None = None
) -> list[Path]:
    """Plots of the summary: a heat map for two varying axes, curves for one, a scatter for a
    zipped group; panels per scenario (and per further axis). Returns the PNGs written."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    metric = metric or sweep.plot.get("metric") or (sweep.summary[0] if sweep.summary else None)
    varying = [d for d in sweep.dims if len(d[0]) > 1]
    if not varying:
        return []
    dim_of = {a.key: d for d in varying for a in d}
    chosen: list[tuple[Axis, ...]] = []
    for k in ("x", "y"):
        if k in sweep.plot and sweep.plot[k] in dim_of and dim_of[sweep.plot[k]] not in chosen:
            chosen.append(dim_of[sweep.plot[k]])
    for d in varying:
        if len(chosen) >= 2 or ("x" in sweep.plot and len(chosen) >= 1 and "y" not in sweep.plot):
            break
        if d not in chosen:
            chosen.append(d)
    if "x" in sweep.plot and "y" not in sweep.plot:
        chosen = chosen[:1]
    rest = [d for d in varying if d not in chosen]
    scenarios = list(dict.fromkeys(c["scenario"] for c in cells))

    def panel_key(c: Mapping[str, Any]) -> tuple:
        return (c["scenario"] if len(scenarios) > 1 else "", *(c["axes"][d[0].key] for d in rest))

    panels = list(dict.fromkeys(panel_key(c) for c in cells))[:12]

    def title(pk: tuple) -> str:
        bits = [pk[0]] if pk[0] else []
        bits += [f"{d[0].key}={fmt_value(v)}" for d, v in zip(rest, pk[1:], strict=True)]
        return ", ".join(bits)

    def mval(c: Mapping[str, Any], q: str = "median") -> float:
        s = c["metrics"].get(metric or "")
        return np.nan if not s or s.get(q) is None else float(s[q])

    written: list[Path] = []
    scatter = (
        len(chosen) == 1
        and len(chosen[0]) >= 2
        and all(_numeric_labels(a.labels) for a in chosen[0][:2])
    )
    if len(chosen) == 2 or scatter:
        if scatter:
            ax_x, ax_y = chosen[0][0], chosen[0][1]
        else:
            ax_x, ax_y = chosen[0][0], chosen[1][0]
        fig, axes = plt.subplots(len(panels), 2, figsize=(11, 4.3 * len(panels)), squeeze=False)
        for row, pk in enumerate(panels):
            sub = [c for c in cells if panel_key(c) == pk]
            for col, (what, cmap) in enumerate((("success", "RdYlGn"), (metric, "viridis"))):
                ax = axes[row][col]
                vals = [c["success_rate"] if what == "success" else mval(c) for c in sub]
                if scatter:
                    xs = [c["axes"][ax_x.key] for c in sub]
                    ys = [c["axes"][ax_y.key] for c in sub]
                    sc = ax.scatter(xs, ys, c=vals, cmap=cmap, s=28, edgecolors="k", linewidths=0.3)
                    fig.colorbar(sc, ax=ax, shrink=0.85)
                else:
                    xl = list(ax_x.labels)
                    yl = list(ax_y.labels)
                    z = np.full((len(yl), len(xl)), np.nan)
                    for c, v in zip(sub, vals, strict=True):
                        z[yl.index(c["axes"][ax_y.key]), xl.index(c["axes"][ax_x.key])] = v
                    vmin, vmax = (0.0, 1.0) if what == "success" else (None, None)
                    im = ax.imshow(
                        np.ma.masked_invalid(z),
                        origin="lower",
                        aspect="auto",
                        cmap=cmap,
                        vmin=vmin,
                        vmax=vmax,
                    )
                    fig.colorbar(im, ax=ax, shrink=0.85)
                    step_x = max(1, len(xl) // 12)
                    step_y = max(1, len(yl) // 12)
                    ax.set_xticks(range(0, len(xl), step_x), [fmt_value(v) for v in xl[::step_x]])
                    ax.set_yticks(range(0, len(yl), step_y), [fmt_value(v) for v in yl[::step_y]])
                    ax.tick_params(axis="x", rotation=45)
                ax.set_xlabel(ax_x.key)
                ax.set_ylabel(ax_y.key)
                label = "success rate" if what == "success" else f"{metric} (median)"
                ax.set_title(f"{label}\n{title(pk)}".strip(), fontsize=9)
        fig.suptitle(f"sweep {sweep.name}", fontsize=11)
        fig.tight_layout()
        p = out / ("scatter.png" if scatter else "heatmap.png")
        fig.savefig(p, dpi=100)
        plt.close(fig)
        written.append(p)
        return written

    # one axis: curves, one line per panel key
    axis = chosen[0][0]
    numeric = _numeric_labels(axis.labels)
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(12, 4.5))
    for pk in panels:
        sub = [c for c in cells if panel_key(c) == pk]
        sub.sort(key=lambda c: list(axis.labels).index(c["axes"][axis.key]))
        xs = [
            c["axes"][axis.key] if numeric else list(axis.labels).index(c["axes"][axis.key])
            for c in sub
        ]
        rate = [c["success_rate"] for c in sub]
        lo = [c["wilson95"][0] for c in sub]
        hi = [c["wilson95"][1] for c in sub]
        colour = _band(a1, xs, rate, lo, hi, numeric, label=title(pk) or sweep.name)
        med = [mval(c) for c in sub]
        p5 = [mval(c, "p5") for c in sub]
        p95 = [mval(c, "p95") for c in sub]
        _band(a2, xs, med, p5, p95, numeric, color=colour)
    for a in (a1, a2):
        a.set_xlabel(axis.key)
        a.grid(True, alpha=0.3)
        if not numeric:
            a.set_xticks(range(len(axis.labels)), [fmt_value(v) for v in axis.labels], rotation=30)
    a1.set_ylabel("success rate (Wilson 95 %)")
    a1.set_ylim(-0.02, 1.02)
    a2.set_ylabel(f"{metric} (median, p5-p95)")
    a1.legend(fontsize=7)
    fig.suptitle(f"sweep {sweep.name}", fontsize=11)
    fig.tight_layout()
    p = out / "curves.png"
    fig.savefig(p, dpi=100)
    plt.close(fig)
    written.append(p)
    return written


def bench_plots(cells: Sequence[Mapping[str, Any]], out: Path) -> list[Path]:
    """Writes the bench's PNGs (heat maps, error vs time); returns their paths."""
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
                    txt = fmt_number(c["summary"].get(key), 2)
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
