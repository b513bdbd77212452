"""The benchmark matrix on each bundled vehicle but the paper's, into docs/results/vehicles/.

A thin call of the bench with its vehicle axis; the same as

    python -m quadmj.bench --vehicles crazyflie hummingbird px4_quadx \\
        --scenarios circle figure8 step_x hover_yaw helix circle_brisk figure8_brisk \\
                    roll_0p2 wind_1n gusts mass_plus20 noise_mocap \\
        --controllers paper,paper_bounded,lee_oracle,lee_estimated,lee_ins,paper_tuned,\\
lee_oracle_tuned,lee_estimated_tuned,lee_ins_tuned \\
        --out docs/results/vehicles --jobs 2

Every cell flies ``--set plant.vehicle=NAME`` and every column resets the gains, so each cell
flies the controller's **default gains for that vehicle** (quadmj.controllers.gains,
docs/vehicles.md "Controllers on each vehicle"), in the vehicle's own air (the scenarios set no
``plant.aerodynamics``: the MJCF's numerics). A ``*_tuned`` column flies the vehicle's own
``tunes/tuned/<vehicle>/<controller>.yaml`` and is left out, with a note, where the vehicle has
none. The scenarios' thresholds are the paper vehicle's: the verdict table measures each
airframe against the paper's numbers, the metrics tables are the comparison that matters.

    python docs/make_vehicle_bench.py --jobs 2             # every vehicle but the paper's
    python docs/make_vehicle_bench.py --vehicles crazyflie --quick 2 --out /tmp/vb

The paper's own matrix stays docs/results/ (made by ``quadmj-bench`` without ``--vehicles``).
"""

from __future__ import annotations

import argparse
import os
import sys
from collections.abc import Sequence
from pathlib import Path

RESULTS = Path(__file__).resolve().parent / "results" / "vehicles"
VEHICLES = ("crazyflie", "hummingbird", "px4_quadx")
COLUMNS = (
    "paper,paper_bounded,lee_oracle,lee_estimated,lee_ins,"
    "paper_tuned,lee_oracle_tuned,lee_estimated_tuned,lee_ins_tuned"
)
"""The bench columns run per vehicle: the seed paper's controller (its defaults for the
vehicle), its bounded-level form, the three Lee baselines, and each controller's tuned set for
the vehicle where one is stored; the attitude-oracle ablation and the paper-vehicle-only
``lee_oracle_stiff`` gains are left out."""
SCENARIOS = (
    "circle", "figure8", "step_x", "hover_yaw", "helix", "circle_brisk", "figure8_brisk",
    "roll_0p2", "wind_1n", "gusts", "mass_plus20", "noise_mocap",
)  # fmt: skip
"""The scenarios run per vehicle: every shipped trajectory, and one of each disturbance kind
(initial attitude error, steady wind, gusts, model mismatch, position noise)."""


def command(vehicles: Sequence[str], jobs: int, out: Path, quick: float | None = None) -> list[str]:
    """The ``python -m quadmj.bench`` arguments."""
    args = ["--vehicles", *vehicles, "--scenarios", *SCENARIOS, "--controllers", COLUMNS]
    args += ["--out", os.path.relpath(out), "--jobs", str(jobs), "--quiet"]
    return args + (["--quick", f"{quick:g}"] if quick is not None else [])


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--vehicles", nargs="+", default=list(VEHICLES))
    parser.add_argument("--jobs", type=int, default=1)
    parser.add_argument("--quick", type=float, default=None, help="cap durations at S seconds")
    parser.add_argument("--out", type=Path, default=RESULTS)
    args = parser.parse_args(argv)
    from quadmj.bench import main as bench

    return bench(command(args.vehicles, args.jobs, args.out, args.quick))


if __name__ == "__main__":
    sys.exit(main())
