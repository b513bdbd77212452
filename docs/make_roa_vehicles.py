# ruff: noqa: E402  (quadmj is imported after the sys.path fallback below)
"""The region of attraction of the paper's controller on each bundled real airframe.

    python docs/make_roa_vehicles.py [--jobs N] [--resume] [--figures-only]

Runs ``sweeps/roa_vehicles.yaml`` (the map of ``sweeps/roa.yaml``, initial roll x pitch, paper
vs bounded-level x/y form, on each vehicle with its default gains; into
``runs/sweeps/roa_vehicles/``, afresh unless ``--resume``), copies its ``summary.md`` and heat
map into ``docs/results/sweeps/roa_vehicles/`` and draws ``roa_vehicles.png`` there (the outcome
classes of ``docs/results/sweeps/roa.png``, one row per vehicle) with a ``README.md`` of the
headline numbers beside each vehicle's rotor limits and barrier bounds. The paper vehicle's own
map stays ``sweeps/roa.yaml`` (``python docs/make_sweeps.py``).
"""

from __future__ import annotations

import argparse
import datetime as _dt
import json
import math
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
sys.path.insert(0, str(REPO / "docs"))

from make_sweeps import ROA_CLASSES, _plt, _roa_class, roa_legend, roa_panel, roa_recovery

from quadmj import sweep as sw

NAME = "roa_vehicles"
RUNS = REPO / "runs" / "sweeps" / NAME
DOCS = REPO / "docs" / "results" / "sweeps" / NAME
RK, PK, VK = "initial.attitude[0]", "initial.attitude[1]", "plant.vehicle"


def _rows() -> list[dict[str, Any]]:
    import pyarrow.parquet as pq

    return pq.read_table(RUNS / "results.parquet").to_pylist()


def vehicle_facts(vehicle: str) -> dict[str, Any]:
    """What bounds the map on ``vehicle``: its thrust-to-weight ratio, angular authority at hover
    (from its rotor limits), motor lag, and the derived gains' barrier widths and tilt limit."""
    from quadmj.controllers.gains import authority
    from quadmj.resources import bundled_scenarios
    from quadmj.scenario import load_scenario

    sc = load_scenario(
        bundled_scenarios()["roll_0p2"],
        [f"plant.vehicle={vehicle}", "controller.name=hierarchical_blf", "controller.gains={}"],
    )
    from quadmj.resources import default_scene
    from quadmj.vehicle_models import nominal_vehicle

    a = authority(nominal_vehicle(default_scene(), sc.plant.vehicle))
    g = sc.controller.gains
    return {
        "thrust_to_weight": a.thrust_to_weight,
        "angular_authority_rad_s2": list(a.angular),
        "motor_time_constant_s": a.motor_time_constant,
        "kb_phi": g["kb_phi"],
        "kb_theta": g["kb_theta"],
        "tilt_max": g["tilt_max"],
        "k_phi": g["k_phi"],
        "k_theta": g["k_theta"],
    }


def figure(rows: list[dict[str, Any]], out: Path) -> dict[str, Any]:
    """``roa_vehicles.png``: one row per vehicle, one column per form; returns the headline."""
    plt = _plt()
    vehicles = list(dict.fromkeys(r[VK] for r in rows))
    forms = list(dict.fromkeys(r["form"] for r in rows))
    rolls = sorted({r[RK] for r in rows})
    pitches = sorted({r[PK] for r in rows})
    half = 0.5 * (rolls[1] - rolls[0])
    fig, axes = plt.subplots(
        len(vehicles), len(forms), figsize=(4.6 * len(forms), 3.9 * len(vehicles)), squeeze=False
    )
    headline: dict[str, Any] = {}
    for i, vehicle in enumerate(vehicles):
        headline[vehicle] = {}
        for ax, form in zip(axes[i], forms, strict=True):
            sub = [r for r in rows if r[VK] == vehicle and r["form"] == form]
            roa_panel(ax, sub, RK, PK, rolls, pitches, half)
            ax.set_xlabel("initial roll [rad]", fontsize=8)
            ax.set_ylabel("initial pitch [rad]", fontsize=8)
            recovery = roa_recovery(sub, RK, PK)
            n_ok = recovery["recovered"]
            ax.set_title(f"{vehicle}, {form} form: {n_ok}/{len(sub)} recovered", fontsize=9)
            margins = [r["barrier_margin_min"] for r in sub if r["termination"] == "completed"]
            margins = [m for m in margins if m is not None]
            sat = [r["rotor_saturation_fraction"] for r in sub if r["passed"]]
            classes = {lbl: 0 for lbl, _ in ROA_CLASSES}
            for r in sub:
                classes[ROA_CLASSES[_roa_class(r)][0]] += 1
            headline[vehicle][form] = {
                **recovery,
                "outcomes": classes,
                "barrier_margin_min_completed": min(margins) if margins else None,
                "rotor_saturation_max_recovered": max(sat) if sat else None,
            }
    roa_legend(fig)
    fig.suptitle(
        "hierarchical_blf, each vehicle's default gains, hover in its own air, its rotor limits:"
        " outcome after 10 s",
        fontsize=10,
    )
    fig.tight_layout(rect=(0, 0.04, 1, 0.98))
    fig.savefig(out / "roa_vehicles.png", dpi=100)
    plt.close(fig)
    return headline


def _fmt(v: Any, d: int = 3) -> str:
    return "–" if v is None or (isinstance(v, float) and math.isnan(v)) else f"{v:.{d}g}"


def index(meta: dict[str, Any], headline: dict[str, Any], facts: dict[str, Any]) -> str:
    paper = json.loads((REPO / "docs" / "results" / "sweeps" / "headline.json").read_text())["roa"]
    lines = [
        "# Region of attraction per vehicle (`sweeps/roa_vehicles.yaml`)",
        "",
        "Generated by `python docs/make_roa_vehicles.py` (do not edit by hand).",
        "",
        f"- date: {meta['date']}; {meta['runs']} runs in {meta['wall_s']:.0f} s"
        f" ({meta['executor']}); versions: "
        + ", ".join(f"{k} {v}" for k, v in meta["versions"].items() if v),
        "- the sweep's own table and heat map (barrier margin): [summary.md](summary.md),"
        " [heatmap.png](heatmap.png)",
        "",
        "![roa per vehicle](roa_vehicles.png)",
        "",
        "Recovered = no early stop and within 1 cm of the hover point after 10 s; grid"
        f" {meta['grid']} (the paper vehicle's map, `sweeps/roa.yaml`, is 0 to 0.6 rad"
        " in 0.05 rad steps; its numbers are in the first rows).",
        "",
        "| vehicle | form | recovered | largest roll recovered (pitch 0) | largest pitch"
        " recovered (roll 0) | outcomes | min barrier margin (completed runs) | max rotor"
        " saturation (recovered runs) |",
        "|---|---|--:|--:|--:|---|--:|--:|",
    ]
    for form, h in paper.items():
        lines.append(
            f"| paper (roa.yaml) | {form} | {h['recovered']}/{h['points']} |"
            f" {_fmt(h['max_roll_recovered_at_zero_pitch'])} rad |"
            f" {_fmt(h['max_pitch_recovered_at_zero_roll'])} rad | | | |"
        )
    for vehicle, by in headline.items():
        for form, h in by.items():
            outcomes = ", ".join(f"{k} {n}" for k, n in h["outcomes"].items() if n)
            sat = h["rotor_saturation_max_recovered"]
            lines.append(
                f"| {vehicle} | {form} | {h['recovered']}/{h['points']} |"
                f" {_fmt(h['max_roll_recovered_at_zero_pitch'])} rad |"
                f" {_fmt(h['max_pitch_recovered_at_zero_roll'])} rad | {outcomes} |"
                f" {_fmt(h['barrier_margin_min_completed'])} |"
                f" {_fmt(None if sat is None else 100 * sat)} % |"
            )
    lines += [
        "",
        "What bounds the map on each vehicle (its nominal model and the derived gains):",
        "",
        "| vehicle | T/W | angular authority x, y at hover [rad/s^2] | motor lag [s] |"
        " barriers kb_phi, kb_theta [rad] | tilt_max [rad] | k_phi, k_theta [1/s] |",
        "|---|--:|--:|--:|--:|--:|--:|",
    ]
    for vehicle, f in facts.items():
        ax, ay, _ = f["angular_authority_rad_s2"]
        lines.append(
            f"| {vehicle} | {f['thrust_to_weight']:.3g} | {ax:.3g}, {ay:.3g} |"
            f" {f['motor_time_constant_s']:g} | {f['kb_phi']:g}, {f['kb_theta']:g} |"
            f" {f['tilt_max']:g} | {f['k_phi']:.3g}, {f['k_theta']:.3g} |"
        )
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description="Regenerate docs/results/sweeps/roa_vehicles/.")
    p.add_argument("--jobs", type=int, default=1, help="worker processes")
    p.add_argument("--resume", action="store_true", help="keep runs/sweeps/roa_vehicles/")
    p.add_argument("--figures-only", action="store_true", help="redraw from runs/ only")
    args = p.parse_args(argv)
    t0 = time.perf_counter()
    if not args.figures_only:
        if RUNS.exists() and not args.resume:
            shutil.rmtree(RUNS)
        sw.run_sweep(
            sw.load_sweep(REPO / "sweeps" / f"{NAME}.yaml"),
            RUNS,
            jobs=args.jobs,
            progress=None,
            command=f"python docs/make_roa_vehicles.py --jobs {args.jobs}",
        )
    summary = json.loads((RUNS / "summary.json").read_text())["meta"]
    DOCS.mkdir(parents=True, exist_ok=True)
    for f in RUNS.iterdir():
        if f.suffix in (".md", ".png"):
            shutil.copy2(f, DOCS / f.name)
    rows = _rows()
    headline = figure(rows, DOCS)
    facts = {v: vehicle_facts(v) for v in headline}
    grid = sorted({r[RK] for r in rows})
    meta = {
        "grid": f"{grid[0]:g} to {grid[-1]:g} rad in {grid[1] - grid[0]:.2g} rad steps",
        "date": _dt.datetime.now(_dt.UTC).strftime("%Y-%m-%d %H:%M UTC"),
        "runs": summary["runs"],
        "wall_s": summary["wall_s"],
        "executor": summary["executor"],
        "versions": summary["versions"],
    }
    (DOCS / "headline.json").write_text(
        json.dumps(sw._json_safe({"meta": meta, "roa": headline, "vehicles": facts}), indent=1)
        + "\n"
    )
    (DOCS / "README.md").write_text(index(meta, headline, facts))
    print(f"wrote {DOCS} ({time.perf_counter() - t0:.0f} s)", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
