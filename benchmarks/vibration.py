# ruff: noqa: E402  (quadmj is imported after the sys.path fallback below)
"""What rotor vibration on the IMU does to the onboard estimator and the tracking (issue 21).

Runs a scenario (default ``scenarios/hummingbird_vibration.yaml``: the Hummingbird's circle in
real air with a MEMS IMU) with its sensors' vibration replaced by each level of a sweep, over
seeds ``0 .. --seeds - 1``, and prints one row per level: the median and the worst over the seeds
of the tilt-estimate error, the tracking error (max and RMS), the yaw drift and the fraction of
the time a rotor command sits at its limit. The levels are per rotor, 1P amplitude ``a`` with the
2P amplitude ``a / 2``, on every axis; first the accelerometer alone, then the gyro alone (the
other sensor's vibration off, the scenario's noise and biases kept).

Usage::

    python benchmarks/vibration.py [--scenario PATH] [--seeds N] [--json PATH]
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
if str(REPO) not in sys.path:
    sys.path.insert(0, str(REPO))

from quadmj.scenario import load_scenario
from quadmj.simulate import run

ACCEL_LEVELS = (0.0, 1.0, 3.0, 10.0, 20.0)
"""1P amplitudes per rotor on the accelerometer [m/s^2] (2P: half)."""
GYRO_LEVELS = (0.02, 0.1, 0.3)
"""1P amplitudes per rotor on the gyro [rad/s] (2P: half)."""
METRICS = (
    "tilt_estimate_error_max_rad",
    "position_error_max_m",
    "position_error_rms_m",
    "yaw_drift_rate_rad_s",
    "rotor_saturation_fraction",
)


def _vibration(a: float) -> str:
    return "null" if a == 0.0 else f"{{amplitude: {a!r}, harmonic2: {a / 2.0!r}}}"


def sweep(scenario: Path, seeds: int) -> list[dict]:
    """One row per level: {sensor, amplitude, metric: (median, worst)}."""
    rows = []
    levels = [("accelerometer", a) for a in ACCEL_LEVELS] + [("gyro", g) for g in GYRO_LEVELS]
    for sensor, a in levels:
        other = "gyro" if sensor == "accelerometer" else "accelerometer"
        sets = [f"sensors.{sensor}.vibration={_vibration(a)}", f"sensors.{other}.vibration=null"]
        values: dict[str, list[float]] = {k: [] for k in METRICS}
        ends = set()
        for seed in range(seeds):
            sc = load_scenario(scenario, [*sets, f"seed={seed}", "statistics=null"])
            res = run(sc, progress=False, keep_episode=False)
            ends.add(res.termination.value)
            for k in METRICS:
                values[k].append(float(res.metrics[k]))
        row: dict = {"sensor": sensor, "amplitude": a, "terminations": sorted(ends)}
        for k, v in values.items():
            row[k] = (statistics.median(v), max(v))
        rows.append(row)
        print(_line(row), flush=True)
    return rows


def _line(r: dict) -> str:
    cells = [f"{r['sensor']} {r['amplitude']:g}"]
    for k in METRICS:
        med, worst = r[k]
        cells.append(f"{k} {med:.3g} ({worst:.3g})")
    return " | ".join(cells) + f" | {', '.join(r['terminations'])}"


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument(
        "--scenario", type=Path, default=REPO / "scenarios" / "hummingbird_vibration.yaml"
    )
    p.add_argument("--seeds", type=int, default=5, help="seeds 0 .. N-1 per level (5)")
    p.add_argument("--json", type=Path, default=None, help="also write the rows as JSON")
    args = p.parse_args(argv)
    rows = sweep(args.scenario, args.seeds)
    if args.json is not None:
        args.json.write_text(json.dumps(rows, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
