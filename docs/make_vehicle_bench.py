"""The benchmark matrix (quadmj-bench) on each bundled vehicle, into docs/results/vehicles/<name>/.

``quadmj-bench`` has no vehicle option yet, so this script writes each bundled scenario once per
vehicle with ``plant: {vehicle: NAME}`` added (everything else as shipped) into a temporary
directory and runs the bench on it (``python -m quadmj.bench --scenarios DIR ...``). Every
controller column resets the gains (``controller.gains={}`` and the like), so each cell flies
with the controller's **default gains for that vehicle** (quadmj.controllers.gains,
docs/vehicles.md "Controllers on each vehicle"), in the vehicle's own air (the scenarios set
no ``plant.aerodynamics``: the MJCF's numerics). The scenarios' thresholds are the paper
vehicle's: the verdict table measures each airframe against the paper's numbers, the metrics
table is the comparison that matters.

    python docs/make_vehicle_bench.py                       # every vehicle but the paper's
    python docs/make_vehicle_bench.py --vehicles crazyflie --jobs 2

The paper's own matrix stays docs/results/ (made by ``quadmj-bench``), unchanged.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
from collections.abc import Sequence
from pathlib import Path

RESULTS = Path(__file__).resolve().parent / "results" / "vehicles"
COLUMNS = "paper,paper_bounded,lee_oracle,lee_estimated,lee_ins"
"""The bench columns run per vehicle: the seed paper's controller (as printed: its defaults for
the vehicle), its bounded-level form and the three Lee baselines; the attitude-oracle ablation
and the paper-vehicle-tuned ``lee_oracle_stiff`` gains are left out."""
SCENARIOS = (
    "circle", "figure8", "step_x", "hover_yaw", "helix", "circle_brisk", "figure8_brisk",
    "roll_0p2", "wind_1n", "gusts", "mass_plus20", "noise_mocap",
)  # fmt: skip
"""The scenarios run per vehicle: every shipped trajectory, and one of each disturbance kind
(initial attitude error, steady wind, gusts, model mismatch, position noise); ``--scenarios all``
runs every bundled scenario."""


def scenario_files(vehicle: str, out: Path, names: Sequence[str] | None) -> list[Path]:
    """The bundled scenarios ``names`` (None: all) with ``plant.vehicle`` set, into ``out``."""
    import yaml

    from quadmj._yaml import parse_yaml
    from quadmj.resources import bundled_scenarios

    paths = []
    for name, path in sorted(bundled_scenarios().items()):
        if names is not None and name not in names:
            continue
        doc = parse_yaml(path.read_text())
        doc.setdefault("plant", {})["vehicle"] = vehicle
        target = out / path.name
        target.write_text(yaml.safe_dump(doc, sort_keys=False))
        paths.append(target)
    return paths


def main(argv: Sequence[str] | None = None) -> int:
    from quadmj.resources import bundled_vehicles

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    others = ",".join(sorted(v for v in bundled_vehicles() if v != "paper"))
    parser.add_argument("--vehicles", default=others)
    parser.add_argument("--controllers", default=COLUMNS)
    parser.add_argument("--jobs", default="1")
    parser.add_argument("--quick", default=None, help="cap durations at S seconds")
    parser.add_argument("--scenarios", default=",".join(SCENARIOS), help="names, or 'all'")
    parser.add_argument("--out", type=Path, default=RESULTS, help="one directory per vehicle")
    args = parser.parse_args(argv)
    status = 0
    for vehicle in args.vehicles.split(","):
        with tempfile.TemporaryDirectory() as tmp:
            names = None if args.scenarios == "all" else args.scenarios.split(",")
            scenario_files(vehicle, Path(tmp), names)
            cmd = [sys.executable, "-m", "quadmj.bench", "--scenarios", tmp, "--controllers",
                   args.controllers, "--out", str(args.out / vehicle), "--no-plots", "--quiet",
                   "--jobs", args.jobs]  # fmt: skip
            if args.quick:
                cmd += ["--quick", args.quick]
            print(" ".join(cmd[1:]), file=sys.stderr, flush=True)
            status = max(status, subprocess.call(cmd))
    return status


if __name__ == "__main__":
    sys.exit(main())
