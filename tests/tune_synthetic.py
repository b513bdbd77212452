"""A synthetic objective for the tuner's tests: an engine group runner (see
quadmj.experiments.executors) that reads a run's gains from its overrides and returns a record
without simulating anything.

``position_error_rms_m = log(kp / 200)^2 + log(kd / 30)^2 + 1e-3 * (seed % 3)``: the optimum is at
kp = 200, kd = 30 (the controller's defaults are kp = 160, kd = 20). ``control_effort_rms_n =
log(kp / 40)^2`` pulls kp down (a second objective with a Pareto front). A run with kp > 500
"flies away" after 0.25 of its duration, one with kd > 60 raises in the "controller".
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from typing import Any

OPTIMUM = {"kp": 200.0, "kd": 30.0}
DURATION = 1.0


def _gains(overrides: Sequence[str]) -> tuple[dict[str, Any], int]:
    gains: dict[str, Any] = {"kp": 160.0, "kd": 20.0}
    seed = 0
    for o in overrides:
        key, _, text = o.partition("=")
        if key.startswith("controller.gains."):
            v = json.loads(text)
            gains[key.removeprefix("controller.gains.")] = v[0] if isinstance(v, list) else v
        elif key == "seed":
            seed = int(text)
    return gains, seed


def record(key: str, overrides: Sequence[str]) -> dict[str, Any]:
    g, seed = _gains(overrides)
    kp, kd = float(g["kp"]), float(g["kd"])
    base = {"key": key, "violations": [], "wall_s": 0.0, "startup_s": 0.0, "recording": None}
    if kd > 60:
        return {
            **base,
            "status": "error",
            "passed": False,
            "termination": None,
            "message": "error: ZeroDivisionError: synthetic",
            "metrics": {},
        }
    if kp > 500:
        return {
            **base,
            "status": "fail",
            "passed": False,
            "termination": "fly_away",
            "message": "flew away",
            "metrics": {"simulated_time_s": 0.25 * DURATION, "position_error_rms_m": 3.0},
        }
    err = math.log(kp / OPTIMUM["kp"]) ** 2 + math.log(kd / OPTIMUM["kd"]) ** 2
    err += 1e-3 * (seed % 3)
    return {
        **base,
        "status": "pass" if err < 0.01 else "fail",
        "passed": err < 0.01,
        "termination": "completed",
        "message": "completed the scenario",
        "metrics": {
            "simulated_time_s": DURATION,
            "position_error_rms_m": err,
            "control_effort_rms_n": math.log(kp / 40.0) ** 2,
        },
    }


def run_group(tasks: Sequence[Any]) -> list[dict[str, Any]]:
    """The group runner: one synthetic record per task."""
    return [record(t.key, t.overrides) for t in tasks]
