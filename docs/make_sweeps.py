# ruff: noqa: E402  (quadmj is imported after the sys.path fallback below)
"""Regenerates the shipped sweeps' results and figures in ``docs/results/sweeps/``, in one command.

    python docs/make_sweeps.py [--jobs N] [--only NAME ...] [--resume]

Runs ``sweeps/roa.yaml``, ``sweeps/wind_offset.yaml``, ``sweeps/robustness.yaml`` and
``sweeps/gusts_noise.yaml`` (each into ``runs/sweeps/<name>/``, started afresh unless ``--resume``:
the journal only knows the quadmj version, not the code, so a stale one would mix old results
into new), copies each sweep's ``summary.md`` and plots into
``docs/results/sweeps/<name>/``, draws the figures the README shows (``roa.png``,
``wind_offset.png``, ``robustness.png``) and writes ``docs/results/sweeps/README.md`` with the
headline numbers, the wall time of every sweep and the command.
"""

from __future__ import annotations

import argparse
import datetime as _dt
import json
import math
import os
import shutil
import sys
import time
from pathlib import Path
from typing import Any

REPO = Path(__file__).resolve().parent.parent
try:
    import quadmj  # noqa: F401
except ImportError:  # running from a checkout without an install
    sys.path.insert(0, str(REPO))

from quadmj import sweep as sw

SWEEPS = ("roa", "wind_offset", "robustness", "gusts_noise")
DOCS = REPO / "docs" / "results" / "sweeps"
RUNS = REPO / "runs" / "sweeps"
CONTROLLER_ORDER = ("paper", "paper_bounded", "lee_estimated")


def _rows(name: str) -> list[dict[str, Any]]:
    import pyarrow.parquet as pq

    return pq.read_table(RUNS / name / "results.parquet").to_pylist()


def _cells(name: str) -> list[dict[str, Any]]:
    return json.loads((RUNS / name / "summary.json").read_text())["cells"]


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


# ----------------------------------------------------------------------------------------------
# Figures
# ----------------------------------------------------------------------------------------------

ROA_CLASSES = (
    ("recovered", "#2ca02c"),
    ("completed, > 1 cm", "#ffbf00"),
    ("barrier crossed", "#d62728"),
    ("fly-away / ground / diverged", "#7f7f7f"),
    ("refused", "#000000"),
)


def _roa_class(row: dict[str, Any]) -> int:
    if row["passed"]:
        return 0
    t = row["termination"]
    if t == "completed":
        return 1
    if t == "barrier_crossed":
        return 2
    if row["status"] == "refused":
        return 4
    return 3


def roa_panel(
    ax: Any,
    rows: list[dict[str, Any]],
    rk: str,
    pk: str,
    rolls: list[float],
    pitches: list[float],
    half: float,
) -> None:
    """One roll x pitch map of the :data:`ROA_CLASSES` of ``rows`` (columns ``rk``, ``pk``) on
    ``ax``, each cell ``half`` wide either side of its grid point."""
    import numpy as np
    from matplotlib.colors import ListedColormap

    z = np.full((len(pitches), len(rolls)), np.nan)
    for r in rows:
        z[pitches.index(r[pk]), rolls.index(r[rk])] = _roa_class(r)
    ax.imshow(
        z,
        origin="lower",
        cmap=ListedColormap([c for _, c in ROA_CLASSES]),
        vmin=-0.5,
        vmax=len(ROA_CLASSES) - 0.5,
        extent=(rolls[0] - half, rolls[-1] + half, pitches[0] - half, pitches[-1] + half),
    )


def roa_recovery(rows: list[dict[str, Any]], rk: str, pk: str) -> dict[str, Any]:
    """How many of ``rows`` recovered, and the largest roll (pitch) recovered at zero pitch
    (roll)."""

    def largest(axis_key: str, other_key: str) -> float:
        ok = [r[axis_key] for r in rows if r[other_key] == 0.0 and r["passed"]]
        return max(ok) if ok else float("nan")

    return {
        "recovered": sum(r["passed"] for r in rows),
        "points": len(rows),
        "max_roll_recovered_at_zero_pitch": largest(rk, pk),
        "max_pitch_recovered_at_zero_roll": largest(pk, rk),
    }


def roa_legend(fig: Any) -> None:
    """The :data:`ROA_CLASSES` as the figure's legend, along its bottom."""
    from matplotlib.patches import Patch

    fig.legend(
        handles=[Patch(color=c, label=lbl) for lbl, c in ROA_CLASSES],
        loc="lower center",
        ncol=len(ROA_CLASSES),
        fontsize=8,
    )


def roa_figure(out: Path) -> dict[str, Any]:
    plt = _plt()
    rows = _rows("roa")
    rk, pk = "initial.attitude[0]", "initial.attitude[1]"
    rolls = sorted({r[rk] for r in rows})
    pitches = sorted({r[pk] for r in rows})
    forms = list(dict.fromkeys(r["form"] for r in rows))
    fig, axes = plt.subplots(1, len(forms), figsize=(5.2 * len(forms), 4.8), squeeze=False)
    headline: dict[str, Any] = {}
    for ax, form in zip(axes[0], forms, strict=True):
        sub = [r for r in rows if r["form"] == form]
        roa_panel(ax, sub, rk, pk, rolls, pitches, 0.025)
        ax.set_xlabel("initial roll [rad]")
        ax.set_ylabel("initial pitch [rad]")
        headline[form] = roa_recovery(sub, rk, pk)
        n_ok = headline[form]["recovered"]
        ax.set_title(f"{form} form: {n_ok}/{len(sub)} initial attitudes recovered", fontsize=10)
    roa_legend(fig)
    fig.suptitle(
        "hierarchical_blf (printed gains), hover, real rotor limits: outcome after 10 s",
        fontsize=11,
    )
    fig.tight_layout(rect=(0, 0.07, 1, 1))
    fig.savefig(out / "roa.png", dpi=110)
    plt.close(fig)
    return headline


def wind_figure(out: Path) -> dict[str, Any]:
    import numpy as np

    from quadmj.controllers import registry
    from quadmj.scenario import load_scenario
    from quadmj.simulate import build

    plt = _plt()
    setup = build(load_scenario(REPO / "scenarios" / "wind_1n.yaml"))
    m = setup.nominal.mass
    gains = registry.get("hierarchical_blf").GAINS
    kp = float(gains["kp"][0])
    lp = float(gains["Lp"])
    rows = _rows("wind_offset")
    fk = "disturbances.force[0].value[0]"
    fig, ax = plt.subplots(figsize=(7.5, 4.8))
    f = np.linspace(0, 4.0, 400)
    paper_pred = np.arctanh(np.clip(f / (m * kp), 0, 1 - 1e-12))
    with np.errstate(invalid="ignore"):
        bounded_pred = np.where(
            f < m * lp, (lp / kp) * np.arctanh(np.clip(f / (m * lp), 0, 1 - 1e-12)), np.nan
        )
    ax.plot(f, 1e3 * paper_pred, "-", color="C0", lw=1, label="paper: atanh(F / (m kp))")
    ax.plot(
        f, 1e3 * bounded_pred, "-", color="C1", lw=1, label="bounded: (Lp/kp) atanh(F / (m Lp))"
    )
    ax.axvline(m * lp, color="C1", ls=":", lw=0.8)
    ax.text(m * lp, 1.0, " F = m Lp", color="C1", fontsize=8, va="bottom")
    headline: dict[str, Any] = {"mass_kg": m, "kp": kp, "Lp": lp}
    for form, color in (("paper", "C0"), ("bounded", "C1")):
        sub = sorted((r for r in rows if r["form"] == form), key=lambda r: r[fk])
        ok = [r for r in sub if r["passed"]]
        bad = [r for r in sub if not r["passed"]]
        ax.plot(
            [r[fk] for r in ok],
            [1e3 * r["position_error_final_m"] for r in ok],
            "o",
            color=color,
            ms=5,
            label=f"{form}: measured (error at 10 s, completed runs)",
        )
        if bad:
            ax.plot(
                [r[fk] for r in bad],
                [max(1e3 * (r["position_error_final_m"] or 0), 0.3) for r in bad],
                "x",
                color=color,
                ms=7,
                label=f"{form}: stopped early ({bad[0]['termination']})",
            )
        one = next((r for r in sub if r[fk] == 1.0), None)
        pred1 = (
            math.atanh(1 / (m * kp)) if form == "paper" else (lp / kp) * math.atanh(1 / (m * lp))
        )
        headline[form] = {
            "final_error_at_1N_mm": None if one is None else 1e3 * one["position_error_final_m"],
            "predicted_at_1N_mm": 1e3 * pred1,
            "largest_force_completed_N": max((r[fk] for r in ok), default=None),
            "first_force_failed_N": min((r[fk] for r in bad), default=None),
        }
    ax.set_yscale("log")
    ax.set_ylim(0.3, 2000)
    ax.set_xlabel("constant wind force F along x [N]")
    ax.set_ylabel("position error at t = 10 s [mm]")
    ax.set_title(
        f"steady offset vs wind (m = {m:.3f} kg, kp = {kp:g} s^-2, Lp = {lp:g} m/s^2)", fontsize=10
    )
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=7, loc="upper left")
    fig.tight_layout()
    fig.savefig(out / "wind_offset.png", dpi=110)
    plt.close(fig)
    return headline


def _completion(cell: dict[str, Any]) -> tuple[int, int]:
    """(runs without an early stop, runs) of a summary cell."""
    return cell["terminations"].get("completed", 0), cell["runs"]


def robustness_figure(out: Path) -> dict[str, Any]:
    import numpy as np

    plt = _plt()
    cells = _cells("robustness") + _cells("gusts_noise")
    scenarios = list(dict.fromkeys(c["scenario"] for c in cells))
    fig, axes = plt.subplots(2, len(scenarios), figsize=(3.3 * len(scenarios), 6.4), squeeze=False)
    headline: dict[str, Any] = {}
    for j, sc in enumerate(scenarios):
        sub = {c["axes"]["controller"]: c for c in cells if c["scenario"] == sc}
        ctrls = [k for k in CONTROLLER_ORDER if k in sub]
        x = np.arange(len(ctrls))
        a = axes[0][j]
        for off, label, color, rates in (
            (-0.2, "no early stop", "0.6", [_completion(sub[k]) for k in ctrls]),
            (0.2, "thresholds met", "C2", [(sub[k]["passed"], sub[k]["runs"]) for k in ctrls]),
        ):
            rate = [kk / n for kk, n in rates]
            ci = [sw.wilson(kk, n) or (0.0, 0.0) for kk, n in rates]
            a.bar(x + off, rate, width=0.4, color=color, label=label)
            a.errorbar(
                x + off,
                rate,
                yerr=[
                    [r - c[0] for r, c in zip(rate, ci, strict=True)],
                    [c[1] - r for r, c in zip(rate, ci, strict=True)],
                ],
                fmt="none",
                ecolor="k",
                capsize=2,
            )
        a.set_ylim(0, 1.05)
        a.set_xticks(x, ctrls, rotation=25, fontsize=7)
        a.set_title(sc + (" (+ mocap noise)" if sc == "gusts" else ""), fontsize=9)
        if j == 0:
            a.set_ylabel("share of 100 seeds (Wilson 95 %)", fontsize=8)
        b = axes[1][j]
        key = "position_error_rms_m"
        for i, k in enumerate(ctrls):
            s = sub[k]["metrics"].get(key) or {}
            if s.get("median") is None:
                continue
            med, p5, p95 = 1e3 * s["median"], 1e3 * s["p5"], 1e3 * s["p95"]
            b.errorbar(
                [i], [med], yerr=[[med - p5], [p95 - med]], fmt="o", color=f"C{i}", capsize=4
            )
        b.set_yscale("log")
        b.set_xticks(x, ctrls, rotation=25, fontsize=7)
        b.set_xlim(-0.5, len(ctrls) - 0.5)
        b.grid(True, which="both", alpha=0.3)
        if j == 0:
            b.set_ylabel("position error RMS [mm]\nmedian, p5-p95", fontsize=8)
        headline[sc] = {
            k: {
                "success_rate": sub[k]["success_rate"],
                "wilson95": sub[k]["wilson95"],
                "completion_rate": _completion(sub[k])[0] / sub[k]["runs"],
                "completion_wilson95": sw.wilson(*_completion(sub[k])),
                "runs": sub[k]["runs"],
                "early_stops": {
                    t: n for t, n in sub[k]["terminations"].items() if t != "completed"
                },
                "position_error_rms_mm_median": (
                    None
                    if (sub[k]["metrics"].get(key) or {}).get("median") is None
                    else 1e3 * sub[k]["metrics"][key]["median"]
                ),
            }
            for k in ctrls
        }
    fig.suptitle("100 seeds per cell, 10 s runs, each scenario's own thresholds", fontsize=11)
    handles, labels = axes[0][0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncol=2, fontsize=8)
    fig.tight_layout(rect=(0, 0.04, 1, 1))
    fig.savefig(out / "robustness.png", dpi=110)
    plt.close(fig)
    return headline


# ----------------------------------------------------------------------------------------------


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description="Regenerate docs/results/sweeps/ (see module doc).")
    p.add_argument("--jobs", type=int, default=os.cpu_count() or 1, help="worker processes")
    p.add_argument("--only", nargs="+", choices=SWEEPS, help="run only these sweeps")
    p.add_argument("--resume", action="store_true", help="keep runs/sweeps/<name>/ journals")
    p.add_argument("--figures-only", action="store_true", help="redraw from runs/sweeps/ only")
    args = p.parse_args(argv)
    # The figures and the index draw on every sweep: the ones not rerun must be there already.
    kept = [n for n in SWEEPS if n not in (args.only or SWEEPS) or args.figures_only]
    missing = [n for n in kept if not (RUNS / n / "results.parquet").exists()]
    if missing:
        print(
            f"make_sweeps: {', '.join(str(RUNS / n / 'results.parquet') for n in missing)} "
            "missing: run those sweeps too (leave out --only / --figures-only)",
            file=sys.stderr,
        )
        return 2
    DOCS.mkdir(parents=True, exist_ok=True)
    timing_path = DOCS / "timing.json"
    timing = json.loads(timing_path.read_text()) if timing_path.exists() else {}
    t_all = time.perf_counter()
    for name in args.only or SWEEPS:
        if args.figures_only:
            break
        out = RUNS / name
        if out.exists() and not args.resume:
            shutil.rmtree(out)
        t0 = time.perf_counter()
        doc = sw.run_sweep(
            sw.load_sweep(REPO / "sweeps" / f"{name}.yaml"),
            out,
            jobs=args.jobs,
            progress=None,
            command=f"python docs/make_sweeps.py --jobs {args.jobs}",
        )
        wall = time.perf_counter() - t0
        timing[name] = {
            "wall_s": wall,
            "runs": doc["meta"]["runs"],
            "executed": doc["meta"]["executed"],
            "jobs": args.jobs,
            "load_average_1min": os.getloadavg()[0],
            "git_commit": (doc["meta"]["versions"].get("git_commit") or "")[:12],
            "date": doc["meta"]["date"],
        }
        dest = DOCS / name
        if dest.exists():
            shutil.rmtree(dest)
        dest.mkdir(parents=True)
        for f in out.iterdir():
            if f.suffix in (".md", ".png"):  # the full tables stay in runs/sweeps/ (MBs)
                shutil.copy2(f, dest / f.name)
        print(f"{name}: {doc['meta']['runs']} runs in {wall:.0f} s", file=sys.stderr)
    total = time.perf_counter() - t_all
    headline = {
        "roa": roa_figure(DOCS),
        "wind_offset": wind_figure(DOCS),
        "robustness": robustness_figure(DOCS),
    }
    from quadmj.simulate import versions

    meta = {
        "date": _dt.datetime.now(_dt.UTC).strftime("%Y-%m-%d %H:%M UTC"),
        "command": "python docs/make_sweeps.py" + (f" --jobs {args.jobs}"),
        "versions": versions(),
        "machine": f"{os.cpu_count()} CPU(s)",
    }
    if not args.figures_only:
        timing["_last_total_s"] = total
    timing_path.write_text(json.dumps(timing, indent=1) + "\n")
    (DOCS / "headline.json").write_text(
        json.dumps(sw._json_safe({"meta": meta, **headline}), indent=1) + "\n"
    )
    _index(meta, headline, timing)
    print(f"wrote {DOCS} ({total:.0f} s)", file=sys.stderr)
    return 0


def _index(meta: dict[str, Any], headline: dict[str, Any], timing: dict[str, Any]) -> None:
    def fmt(v: Any, d: int = 3) -> str:
        return "–" if v is None or (isinstance(v, float) and math.isnan(v)) else f"{v:.{d}g}"

    lines = [
        "# Shipped sweeps: results",
        "",
        "Generated by `python docs/make_sweeps.py` (do not edit by hand).",
        "",
        f"- date: {meta['date']}; versions: "
        + ", ".join(f"{k} {v}" for k, v in meta["versions"].items() if v),
        "- wall time per sweep (this machine, the jobs and 1-minute load average then):",
        "",
        "| sweep | runs | wall [s] | jobs | load | run at (commit) |",
        "|---|--:|--:|--:|--:|---|",
    ]
    for name in SWEEPS:
        t = timing.get(name)
        if t:
            lines.append(
                f"| [`{name}`]({name}/summary.md) | {t['runs']} | {t['wall_s']:.0f} | {t['jobs']} "
                f"| {t['load_average_1min']:.1f} | {t.get('date', '?')} "
                f"({t.get('git_commit') or '?'}) |"
            )
    total = sum(timing[n]["wall_s"] for n in SWEEPS if n in timing)
    lines += [f"| all | | {total:.0f} | | | |", ""]
    roa = headline["roa"]
    lines += [
        "## Region of attraction (`sweeps/roa.yaml`)",
        "",
        "![roa](roa.png)",
        "",
        "| form | recovered | largest roll recovered (pitch 0) |"
        " largest pitch recovered (roll 0) |",
        "|---|--:|--:|--:|",
    ]
    for form, h in roa.items():
        lines.append(
            f"| {form} | {h['recovered']}/{h['points']} | "
            f"{fmt(h['max_roll_recovered_at_zero_pitch'])} rad | "
            f"{fmt(h['max_pitch_recovered_at_zero_roll'])} rad |"
        )
    w = headline["wind_offset"]
    lines += [
        "",
        "## Steady offset against wind (`sweeps/wind_offset.yaml`)",
        "",
        "![wind](wind_offset.png)",
        "",
        f"m = {w['mass_kg']:.4f} kg, kp = {w['kp']:g} s^-2, Lp = {w['Lp']:g} m/s^2.",
        "",
        "| form | final error at 1 N [mm] | predicted [mm] | largest F completed [N] |"
        " first F stopped early [N] |",
        "|---|--:|--:|--:|--:|",
    ]
    for form in ("paper", "bounded"):
        h = w[form]
        lines.append(
            f"| {form} | {fmt(h['final_error_at_1N_mm'], 4)} | {fmt(h['predicted_at_1N_mm'], 4)} | "
            f"{fmt(h['largest_force_completed_N'])} | {fmt(h['first_force_failed_N'])} |"
        )
    lines += [
        "",
        "## Noise, gusts and turbulence over 100 seeds "
        "(`sweeps/robustness.yaml`, `sweeps/gusts_noise.yaml`)",
        "",
        "![robustness](robustness.png)",
        "",
        "Two success rates per cell: no early stop (the run completed its 10 s), and every"
        " threshold of the scenario met (the thresholds were set for the full-length runs, so a"
        " duration-dependent one, an RMS over a run that starts with a transient, is harder at"
        " 10 s).",
        "",
        "| scenario | controller | no early stop [95 % CI] | thresholds met [95 % CI] |"
        " early stops | position error RMS median [mm] |",
        "|---|---|--:|--:|---|--:|",
    ]
    for sc, by in headline["robustness"].items():
        for k, h in by.items():
            ci = h["wilson95"]
            cc = h["completion_wilson95"]
            stops = ", ".join(f"{t} {n}" for t, n in h["early_stops"].items()) or "–"
            lines.append(
                f"| `{sc}` | {k} | {h['completion_rate']:.2f} [{cc[0]:.2f}, {cc[1]:.2f}] | "
                f"{h['success_rate']:.2f} [{ci[0]:.2f}, {ci[1]:.2f}] | {stops} | "
                f"{fmt(h['position_error_rms_mm_median'])} |"
            )
    (DOCS / "README.md").write_text("\n".join(lines) + "\n")


if __name__ == "__main__":
    raise SystemExit(main())
