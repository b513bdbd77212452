"""The instants of a run that a reviewer wants a click away, known before the run.

Pure functions of a scenario's sections (:func:`reference_events`, :func:`disturbance_events`,
:func:`bounds`, :func:`window`) and the same read from a recording's ``meta`` (the resolved
scenario in ``meta["scenario"]``: :func:`scenario_events`, :func:`reference_bounds`,
:func:`transient_window`): the reference's step times
(:attr:`quadmj.trajectories.Trajectory.step_times`, split into position and yaw steps) and the
disturbance onsets. They are computed once per
recording into its :class:`~quadmj.recording.context.RecordingContext`: the blueprint uses them
for its transient windows and :mod:`quadmj.recording.review` writes them as markers, together
with the instants only the data know (barrier-margin minimum, first saturation, peak error,
early stop).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

__all__ = [
    "Bounds",
    "Event",
    "bounds",
    "disturbance_events",
    "reference_bounds",
    "reference_events",
    "scenario_duration",
    "scenario_events",
    "transient_window",
    "window",
    "within",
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


def _positive(d: Any) -> float | None:
    return float(d) if isinstance(d, int | float) and math.isfinite(d) and d > 0 else None


def scenario_duration(meta: Mapping[str, Any]) -> float | None:
    return _positive(_scenario(meta).get("duration"))


def _reference_parts(
    reference: Mapping[str, Any],
) -> tuple[dict[str, Any], Any]:
    """A recorded ``reference`` section split into its trajectory config and its origin."""
    cfg = {k: v for k, v in reference.items() if k != "origin"}
    return cfg, reference.get("origin", (0.0, 0.0, 0.0))


def reference_events(cfg: Mapping[str, Any], origin: Any) -> list[Event]:
    """The reference's position and yaw steps (``cfg``: the reference without its origin)."""
    from quadmj.errors import ConfigError
    from quadmj.trajectories import build_trajectory

    try:
        traj = build_trajectory(dict(cfg), origin)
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


def _sequence(value: Any) -> bool:
    # a list in a recorded (JSON) scenario, a tuple in a loaded (frozen) one
    return isinstance(value, list | tuple)


def disturbance_events(section: Mapping[str, Any]) -> list[Event]:
    """The onsets (and ends) of the ``disturbances`` section's force and torque profiles."""
    out: list[Event] = []
    for what, unit in (("force", "N"), ("torque", "N m")):
        profiles = section.get(what) or []
        if not _sequence(profiles):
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
            if _sequence(value) and all(isinstance(v, int | float) for v in value):
                vec = " [" + ", ".join(f"{v:g}" for v in value) + f"] {unit}"
            out.append(Event(float(onset), "disturbance", f"disturbance {what}: {kind}{vec}"))
            end = p.get("end")
            if isinstance(end, int | float) and math.isfinite(end):
                out.append(Event(float(end), "disturbance", f"disturbance {what}: {kind} ends"))
    return out


def within(events: list[Event], duration: float | None) -> list[Event]:
    """The events in [0, duration] (all without a duration), sorted by time."""
    if duration is not None:
        events = [e for e in events if 0.0 <= e.t <= duration]
    return sorted(events, key=lambda e: (e.t, e.kind))


def scenario_events(meta: Mapping[str, Any]) -> list[Event]:
    """Reference steps, yaw steps and disturbance onsets/ends within the run, sorted by time."""
    sc = _scenario(meta)
    events: list[Event] = []
    if isinstance(sc.get("reference"), Mapping):
        events += reference_events(*_reference_parts(sc["reference"]))
    if isinstance(sc.get("disturbances"), Mapping):
        events += disturbance_events(sc["disturbances"])
    return within(events, scenario_duration(meta))


def window(
    events: Sequence[Event], duration: float | None, kind: str = "start"
) -> tuple[float, float] | None:
    """The time window [s] of a transient view, or None when it would show the whole run.

    ``start``: the first :data:`TRANSIENT_S` seconds (paper fig. 4). ``yaw``: around the first
    yaw step after the start (the paper scenario's step at 20 s), else as ``start``.
    """
    lo, hi = 0.0, TRANSIENT_S
    if kind == "yaw":
        later = [e.t for e in events if e.kind == "yaw_step" and e.t > 1.0]
        if later:
            lo, hi = later[0] - _LEAD_S, later[0] - _LEAD_S + TRANSIENT_S
    if duration is not None and lo <= 0.0 and duration <= hi:
        return None  # the run is no longer than the window
    return lo, hi


def transient_window(meta: Mapping[str, Any], kind: str = "start") -> tuple[float, float] | None:
    """:func:`window` of a recording's meta."""
    return window(scenario_events(meta), scenario_duration(meta), kind)


Bounds = tuple[tuple[float, float, float], tuple[float, float, float]]
"""The (min, max) corners of a box [m]."""


def bounds(
    cfg: Mapping[str, Any],
    origin: Any,
    duration: float | None,
    initial_position: Any,
    samples: int = 400,
) -> Bounds | None:
    """Bounding box [m] of the reference path (``cfg`` without its origin) over the run and
    the initial position (None: not a list of 3 numbers, skipped); None when unusable."""
    import numpy as np

    from quadmj.errors import ConfigError
    from quadmj.trajectories import build_trajectory

    if duration is None:
        return None
    try:
        traj = build_trajectory(dict(cfg), origin)
        pts = [traj.sample(float(t)).position for t in np.linspace(0.0, duration, samples)]
    except (ConfigError, TypeError, ValueError, ArithmeticError):
        return None
    if _sequence(initial_position):
        pts.append(tuple(initial_position))
    arr = np.asarray(pts, dtype=np.float64)
    arr = arr[np.all(np.isfinite(arr), axis=1)]
    if arr.size == 0 or arr.ndim != 2 or arr.shape[1] != 3:
        return None
    lo, hi = arr.min(axis=0).tolist(), arr.max(axis=0).tolist()
    return (lo[0], lo[1], lo[2]), (hi[0], hi[1], hi[2])


def reference_bounds(meta: Mapping[str, Any], samples: int = 400) -> Bounds | None:
    """Bounding box (min, max corners) [m] of the reference path and the initial position.

    Sampled from the scenario before any data exist (so a streaming writer's blueprint can frame
    the flight too); None when the scenario is missing or unusable.
    """
    sc = _scenario(meta)
    reference = sc.get("reference")
    if not isinstance(reference, Mapping):
        return None
    initial = sc.get("initial")
    position = initial.get("position") if isinstance(initial, Mapping) else None
    cfg, origin = _reference_parts(reference)
    return bounds(cfg, origin, scenario_duration(meta), position, samples)
