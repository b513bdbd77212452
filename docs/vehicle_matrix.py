"""Every bundled vehicle x the four built-in controllers x trajectory scenarios, default gains.

The acceptance matrix of issue 20 ("every vehicle flies every shipped trajectory with every
built-in controller out of the box"): each cell is the bundled scenario with
``--set plant.vehicle=NAME`` (in the vehicle's own air, as every scenario flies it by default)
and the controller's **default gains for that vehicle**
(``controller.gains={}``; quadmj.controllers.gains), on the onboard attitude estimate; the
scenario's thresholds are the paper vehicle's and are not judged here. A cell completes when the
run is not stopped early (fly-away, ground contact, non-finite state, barrier refusal).

    python docs/vehicle_matrix.py                  # the full matrix, a table on stdout
    python docs/vehicle_matrix.py --quick 3        # durations capped at 3 s
    python docs/vehicle_matrix.py --out docs/results/vehicles   # also matrix.md / matrix.json

Exit status 1 when a cell did not complete. ``tests/test_vehicle_gains.py`` runs a shortened
matrix.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

CONTROLLERS: dict[str, tuple[str, ...]] = {
    "hierarchical_blf": ("controller.name=hierarchical_blf", "controller.oracle=[]"),
    "lee_oracle": ("controller.name=lee_oracle", "controller.oracle=[velocity]"),
    "lee_estimated": ("controller.name=lee_estimated", "controller.oracle=[]"),
    "lee_ins": ("controller.name=lee_ins", "controller.oracle=[]"),
}
"""Matrix columns: the ``--set`` overrides of each built-in controller (default gains)."""

ACCEPTANCE: tuple[str, ...] = ("circle", "figure8", "step_x", "hover_yaw")
"""The trajectories issue 20 names."""

SCENARIOS: tuple[str, ...] = (*ACCEPTANCE, "helix", "circle_brisk", "figure8_brisk")
"""Every shipped trajectory scenario (the others are the paper's disturbances and faults)."""


def cell(vehicle: str, controller: str, scenario: str, quick: float | None = None) -> dict:
    """One run: its termination, the largest position error and the rotor saturation share."""
    from quadmj.resources import bundled_scenarios
    from quadmj.scenario import load_scenario
    from quadmj.simulate import run

    overrides = [f"plant.vehicle={vehicle}", "controller.gains={}", *CONTROLLERS[controller]]
    sc = load_scenario(bundled_scenarios()[scenario], overrides)
    if quick is not None and sc.duration > quick:
        sc = load_scenario(bundled_scenarios()[scenario], [*overrides, f"duration={quick}"])
    result = run(sc, keep_episode=False)
    term = result.episode.meta["termination"]
    m = result.metrics
    return {
        "vehicle": vehicle,
        "controller": controller,
        "scenario": scenario,
        "termination": term["reason"],
        "message": term.get("message", ""),
        "duration_s": sc.duration,
        "position_error_max_m": m.get("position_error_max_m"),
        "position_error_rms_m": m.get("position_error_rms_m"),
        "rotor_saturation_fraction": m.get("rotor_saturation_fraction"),
    }


def matrix(
    vehicles: Sequence[str], controllers: Sequence[str], scenarios: Sequence[str], quick=None
) -> list[dict]:
    cells = []
    for v in vehicles:
        for c in controllers:
            for s in scenarios:
                out = cell(v, c, s, quick)
                print(
                    f"{v:12s} {c:17s} {s:14s} {out['termination']:15s} "
                    f"max {out['position_error_max_m']:.3g} m  "
                    f"sat {out['rotor_saturation_fraction']:.3g}",
                    file=sys.stderr,
                    flush=True,
                )
                cells.append(out)
    return cells


def markdown(cells: list[dict], quick: float | None) -> str:
    """One table per vehicle: scenarios x controllers, the max position error or the early stop."""
    vehicles = list(dict.fromkeys(c["vehicle"] for c in cells))
    ctrls = list(dict.fromkeys(c["controller"] for c in cells))
    scens = list(dict.fromkeys(c["scenario"] for c in cells))
    lines = [
        "# Every vehicle x every built-in controller, default gains per vehicle",
        "",
        "Written by `python docs/vehicle_matrix.py"
        + (f" --quick {quick:g}" if quick else "")
        + ' --out docs/results/vehicles` (docs/vehicles.md, "Controllers on each vehicle"). Each'
        " cell: the bundled scenario with `--set plant.vehicle=NAME` and `controller.gains={}`"
        " (the controller's defaults for that vehicle), onboard attitude estimate; the largest"
        " position error over the run [m] and, when any, the share of time a rotor sat at a"
        " limit. An early stop is marked **STOP** with its reason and time. Each vehicle flies in"
        " its own air (`plant.aerodynamics` default: the MJCF's numerics; the crazyflie,"
        " hummingbird and px4_quadx have them, the paper's vehicle flies in a vacuum);"
        " `--set plant.aerodynamics=off` gives the vacuum numbers.",
        "",
    ]
    for v in vehicles:
        lines += [f"## {v}", "", "| scenario | " + " | ".join(ctrls) + " |"]
        lines.append("|---|" + "---|" * len(ctrls))
        for s in scens:
            row = [s]
            for c in ctrls:
                (x,) = [
                    k for k in cells if (k["vehicle"], k["controller"], k["scenario"]) == (v, c, s)
                ]
                if x["termination"] != "completed":
                    row.append(f"**STOP** {x['message']}")
                    continue
                text = f"{x['position_error_max_m']:.3g}"
                if x["rotor_saturation_fraction"]:
                    text += f" (sat {100 * x['rotor_saturation_fraction']:.1f} %)"
                row.append(text)
            lines.append("| " + " | ".join(row) + " |")
        lines.append("")
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> int:
    from quadmj.resources import bundled_vehicles

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--vehicles", default=",".join(sorted(bundled_vehicles())))
    parser.add_argument("--controllers", default=",".join(CONTROLLERS))
    parser.add_argument("--scenarios", default=",".join(SCENARIOS))
    parser.add_argument("--quick", type=float, default=None, help="cap durations at S seconds")
    parser.add_argument("--out", type=Path, default=None, help="write matrix.md and matrix.json")
    args = parser.parse_args(argv)
    cells = matrix(
        args.vehicles.split(","), args.controllers.split(","), args.scenarios.split(","), args.quick
    )
    text = markdown(cells, args.quick)
    print(text)
    if args.out is not None:
        args.out.mkdir(parents=True, exist_ok=True)
        (args.out / "matrix.md").write_text(text + "\n")
        doc: dict[str, Any] = {"quick_s": args.quick, "cells": cells}
        (args.out / "matrix.json").write_text(json.dumps(doc, indent=1) + "\n")
    return 0 if all(c["termination"] == "completed" for c in cells) else 1


if __name__ == "__main__":
    sys.exit(main())
