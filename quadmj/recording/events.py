"""The instants of a run that a reviewer wants a click away, known before the run.

Pure functions of the recording's ``meta`` (the resolved scenario in ``meta["scenario"]``): the
reference's step times (:attr:`quadmj.trajectories.Trajectory.step_times`, split into position
and yaw steps) and the disturbance onsets. The blueprint uses them for its transient windows and
:mod:`quadmj.recording.review` writes them as markers, together with the instants only the data
know (barrier-margin minimum, first saturation, peak error, early stop).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

__all__ = [
    "Event",
    "reference_bounds",
    "scenario_duration",
    "scenario_events",
    "transient_window",
]

TRANSIENT_S = 3.0
"""Length of the transient views [s] (the paper's fig. 4 shows the first 3 s)."""

_LEAD_S = 0.5  # a window around a later event starts this much before it


@dataclass(frozen=True)
class Event:
    """One marker: time [s], kind (``reference_step``, ``yaw_step``, ``disturbance``, ...), text."""

    t: float
    kind: str
    text: str
    level: str = "INFO"  # rr.TextLog level: INFO, WARN, ERROR


def _scenario(meta: Mapping[str, Any]) -> Mapping[str, Any]:
    sc = meta.get("scenario")
    return sc if isinstance(sc, Mapping) else {}


def scenario_duration(meta: Mapping[str, Any]) -> float | None:
    d = _scenario(meta).get("duration")
    return float(d) if isinstance(d, int | float) and math.isfinite(d) and d > 0 else None


def _reference_events(reference: Mapping[str, Any]) -> list[Event]:
    from quadmj.errors import ConfigError
    from quadmj.trajectories import build_trajectory

    cfg = {k: v for k, v in reference.items() if k != "origin"}
    origin = reference.get("origin", (0.0, 0.0, 0.0))
    try:
        traj = build_trajectory(cfg, origin)
    except (ConfigError, TypeError, ValueError):
        return []  # a recording of an older or foreign scenario: no reference markers
    kind = str(cfg.get("type", "reference"))
    out = [
        Event(float(s), "reference_step", f"reference: {kind} {'starts' if s == 0 else 'step'}")
        for s in traj.path.step_times
    ]
    zero = (0.0, 0.0, 0.0)
    for s in traj.yaw_law.step_times:
        target = traj.yaw_law.evaluate(s, zero, zero)[0]  # steps are stateless
        out.append(Event(float(s), "yaw_step", f"reference: yaw step to {target:.4g} rad"))
    return out


def _disturbance_events(section: Mapping[str, Any]) -> list[Event]:
    out: list[Event] = []
    for what, unit in (("force", "N"), ("torque", "N m")):
        profiles = section.get(what) or []
        if not isinstance(profiles, list):
            continue
        for p in profiles:
            if not isinstance(p, Mapping):
                continue
            kind = str(p.get("type", "?"))
            onset = p.get("time", p.get("start", 0.0))
            if not isinstance(onset, int | float):
                continue
            value = p.get("value", p.get("amplitude"))
            vec = ""
            if isinstance(value, list) and all(isinstance(v, int | float) for v in value):
                vec = " [" + ", ".join(f"{v:g}" for v in value) + f"] {unit}"
            out.append(Event(float(onset), "disturbance", f"disturbance {what}: {kind}{vec}"))
            end = p.get("end")
            if isinstance(end, int | float) and math.isfinite(end):
                out.append(Event(float(end), "disturbance", f"disturbance {what}: {kind} ends"))
    return out


def scenario_events(meta: Mapping[str, Any]) -> list[Event]:
    """Reference steps, yaw steps and disturbance onsets/ends within the run, sorted by time."""
    sc = _scenario(meta)
    events: list[Event] = []
    if isinstance(sc.get("reference"), Mapping):
        events += _reference_events(sc["reference"])
    if isinstance(sc.get("disturbances"), Mapping):
        events += _disturbance_events(sc["disturbances"])
    duration = scenario_duration(meta)
    if duration is not None:
        events = [e for e in events if 0.0 <= e.t <= duration]
    return sorted(events, key=lambda e: (e.t, e.kind))


def transient_window(meta: Mapping[str, Any], kind: str = "start") -> tuple[float, float] | None:
    """The time window [s] of a transient view, or None when it would show the whole run.

    ``start``: the first :data:`TRANSIENT_S` seconds (paper fig. 4). ``yaw``: around the first
    yaw step after the start (the paper scenario's step at 20 s), else as ``start``.
    """
    lo, hi = 0.0, TRANSIENT_S
    if kind == "yaw":
        later = [e.t for e in scenario_events(meta) if e.kind == "yaw_step" and e.t > 1.0]
        if later:
            lo, hi = later[0] - _LEAD_S, later[0] - _LEAD_S + TRANSIENT_S
    duration = scenario_duration(meta)
    if duration is not None and lo <= 0.0 and duration <= hi:
        return None  # the run is no longer than the window
    return lo, hi


def reference_bounds(meta: Mapping[str, Any], samples: int = 400) -> tuple[Any, Any] | None:
    """Bounding box (min, max corners) [m] of the reference path and the initial position.

    Sampled from the scenario before any data exist (so a streaming writer's blueprint can frame
    the flight too); None when the scenario is missing or unusable.
    """
    import numpy as np

    from quadmj.errors import ConfigError
    from quadmj.trajectories import build_trajectory

    sc = _scenario(meta)
    reference = sc.get("reference")
    duration = scenario_duration(meta)
    if not isinstance(reference, Mapping) or duration is None:
        return None
    cfg = {k: v for k, v in reference.items() if k != "origin"}
    try:
        traj = build_trajectory(cfg, reference.get("origin", (0.0, 0.0, 0.0)))
        pts = [traj.sample(float(t)).position for t in np.linspace(0.0, duration, samples)]
    except (ConfigError, TypeError, ValueError, ArithmeticError):
        return None
    initial = sc.get("initial")
    if isinstance(initial, Mapping) and isinstance(initial.get("position"), list | tuple):
        pts.append(tuple(initial["position"]))
    arr = np.asarray(pts, dtype=np.float64)
    arr = arr[np.all(np.isfinite(arr), axis=1)]
    if arr.size == 0 or arr.ndim != 2 or arr.shape[1] != 3:
        return None
    return arr.min(axis=0), arr.max(axis=0)
