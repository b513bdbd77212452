"""The one typed description of a run that its recording reads, built once per recording.

Everything the writer, the blueprint and the review layer need to know of a run before its
first row: the scenario's duration, its events (reference steps, disturbance onsets), the box
the camera frames, the seed of the recording id, the vehicle's hover thrust, rotor speed
limits and size. A run builds it from its :class:`~quadmj.scenario.Scenario`
(:meth:`RecordingContext.from_scenario`, in :func:`quadmj.simulate.run`); a recording of an
episode builds it from the episode's ``meta`` (:meth:`RecordingContext.from_meta`: the resolved
scenario in ``meta["scenario"]``, as ``Scenario.to_dict`` wrote it). Both give the same
description of the same run. How the run ended (``meta["termination"]``) is not part of it:
the writer gets the final meta at the end.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from quadmj.recording._format import _is_number
from quadmj.recording.events import (
    Bounds,
    Event,
    bounds,
    disturbance_events,
    reference_bounds,
    reference_events,
    scenario_duration,
    scenario_events,
    window,
    within,
)

if TYPE_CHECKING:
    from quadmj.scenario import Scenario

__all__ = ["RecordingContext", "as_context"]


def _positive_force(value: Any) -> float | None:  # a positive finite number (a force, a size)
    if isinstance(value, int | float) and math.isfinite(value) and value > 0:
        return float(value)
    return None


def _speed_limits(limits: Any) -> tuple[float, float] | None:
    if (
        isinstance(limits, list | tuple)
        and len(limits) == 2
        and all(_is_number(v) and math.isfinite(float(v)) for v in limits)
    ):
        return float(limits[0]), float(limits[1])
    return None


@dataclass(frozen=True)
class RecordingContext:
    """What a recording knows of its run before the data (see the module doc).

    Attributes:
      seed: the scenario's seed (part of the recording id), None if unknown.
      duration: the scenario's duration [s], None if unknown.
      events: the scenario's instants within [0, duration], sorted by time (markers, windows).
      reference_bounds: (min, max) corners [m] of the reference path over the run and the
        initial position (the camera's box), None if unusable.
      hover_force_n: m g / 4 [N] (rotor speeds as deviation from hover), None if unknown.
      rotor_speed_limits: (w_min, w_max) [rad/s] when both are finite, else None.
      vehicle_extent_m: the vehicle's size [m] (:func:`quadmj.plant.vehicle_extent`: the
        radius about the CoM that holds every geom; the camera's padding), None if unknown.
    """

    seed: Any = None
    duration: float | None = None
    events: tuple[Event, ...] = ()
    reference_bounds: Bounds | None = None
    hover_force_n: float | None = None
    rotor_speed_limits: tuple[float, float] | None = None
    vehicle_extent_m: float | None = None

    @classmethod
    def from_scenario(cls, scenario: Scenario, meta: Mapping[str, Any]) -> RecordingContext:
        """The description of a run of ``scenario``; ``meta``: the run's meta before the loop
        (``hover_force_n``, ``rotor_speed_limits`` of the compiled vehicle)."""
        duration = float(scenario.duration)
        origin = scenario.reference_origin
        events = reference_events(scenario.reference, origin)
        events += disturbance_events(scenario.disturbances)
        return cls(
            seed=scenario.seed,
            duration=duration,
            events=tuple(within(events, duration)),
            reference_bounds=bounds(
                scenario.reference, origin, duration, scenario.initial.position
            ),
            hover_force_n=_positive_force(meta.get("hover_force_n")),
            rotor_speed_limits=_speed_limits(meta.get("rotor_speed_limits")),
            vehicle_extent_m=_positive_force(meta.get("vehicle_extent_m")),
        )

    @classmethod
    def from_meta(cls, meta: Mapping[str, Any]) -> RecordingContext:
        """The description read from an episode's ``meta`` (a recorded run, or one of an older
        or foreign scenario: what cannot be read is None or empty)."""
        seed = meta.get("seed")
        scenario = meta.get("scenario")
        if seed is None and isinstance(scenario, Mapping):
            seed = scenario.get("seed")
        return cls(
            seed=seed,
            duration=scenario_duration(meta),
            events=tuple(scenario_events(meta)),
            reference_bounds=reference_bounds(meta),
            hover_force_n=_positive_force(meta.get("hover_force_n")),
            rotor_speed_limits=_speed_limits(meta.get("rotor_speed_limits")),
            vehicle_extent_m=_positive_force(meta.get("vehicle_extent_m")),
        )

    def transient_window(self, kind: str = "start") -> tuple[float, float] | None:
        """The window [s] of a transient view (:func:`quadmj.recording.events.window`)."""
        return window(self.events, self.duration, kind)


def as_context(meta: Mapping[str, Any] | RecordingContext) -> RecordingContext:
    """``meta`` itself when it is a description already, else the one read from it."""
    return meta if isinstance(meta, RecordingContext) else RecordingContext.from_meta(meta)
