"""What the review views show beside the episode's own series, and what the layout may know of
the data: the ``derived/...`` helper plots (their shapes, and their rows chunk by chunk) and a
bounded sample of every plotted series (:class:`ViewData`).

The blueprint (:mod:`quadmj.recording.blueprint`) lists the helper plots' entities and refines
its layout with the sample; the review writer (:mod:`quadmj.recording.review`) writes their rows
and keeps the sample as the run goes. Both read this module; it reads neither.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from quadmj.recording.context import RecordingContext, as_context
from quadmj.recording.style import ACTUAL_COLOR, COMMANDED_COLOR, DESIRED_COLOR, unit

__all__ = [
    "MIN_SPAN",
    "VIEW_DATA_ROWS",
    "DerivedPlots",
    "ViewData",
    "ViewSample",
    "derived_shapes",
    "narrow_ranges",
    "view_data",
]

# Narrowest y span of a view [unit]: a series flat to round-off (x, y of the paper scenario: 1e-17)
# is shown on this span around its value instead of being blown up to fill the plot.
MIN_SPAN = {"m": 2e-3, "m/s": 2e-3, "rad": 2e-3, "rad/s": 2e-2, "N": 2e-2, "N m": 2e-3}
_DERIVED_UNITS = {
    "derived/position/": "m",
    "derived/filter/": "m/s",
    "derived/attitude/": "rad",
    "derived/rotor_speed_deviation": "rad/s",
}

AXES = ("x", "y", "z")
ANGLES = ("roll", "pitch", "yaw")
ATTITUDE_SOURCES = (
    ("truth/euler", "actual", ACTUAL_COLOR, 2.5),
    ("controller/attitude_commanded", "commanded", COMMANDED_COLOR, 1.8),
    ("controller/attitude_desired", "desired", DESIRED_COLOR, 1.2),
)
"""(series, label, colour, width) of the lines of ``derived/attitude/<angle>``, in order."""

VIEW_DATA_ROWS = 4000


def _has(shapes: Mapping[str, Sequence[int]], key: str, shape: tuple[int, ...]) -> bool:
    return key in shapes and tuple(shapes[key]) == shape


def attitude_sources(shapes: Mapping[str, Sequence[int]]) -> list[tuple[str, str, Any, float]]:
    """The :data:`ATTITUDE_SOURCES` a run with these series has."""
    return [s for s in ATTITUDE_SOURCES if _has(shapes, s[0], (3,))]


def derived_shapes(
    shapes: Mapping[str, Sequence[int]], meta: Mapping[str, Any] | RecordingContext
) -> dict[str, tuple[int, ...]]:
    """The ``derived/...`` entities (and their widths) a run with these series gets."""
    context = as_context(meta)
    out: dict[str, tuple[int, ...]] = {}
    if _has(shapes, "truth/position", (3,)) and _has(shapes, "reference/position", (3,)):
        out |= {f"derived/position/{a}": (2,) for a in AXES}
    if (
        _has(shapes, "controller/v", (3,))
        and _has(shapes, "truth/velocity", (3,))
        and _has(shapes, "reference/velocity", (3,))
    ):
        out |= {f"derived/filter/{a}": (2,) for a in AXES}
    sources = attitude_sources(shapes)
    if len(sources) >= 2:
        out |= {f"derived/attitude/{a}": (len(sources),) for a in ANGLES}
    speed = shapes.get("rotor/speed")
    if speed is not None and len(speed) == 1 and "rotor/force" in shapes:
        if context.hover_force_n is not None:
            out["derived/rotor_speed_deviation"] = tuple(speed)
        if context.rotor_speed_limits is not None:
            out["derived/rotor_speed_limits"] = (2,)
    return out


class DerivedPlots:
    """The helper plots of a run with these series: their shapes and their rows.

    Args:
      shapes: series key -> trailing shape.
      context: the run's description (the hover thrust of the rotor-speed deviation).
    """

    def __init__(self, shapes: Mapping[str, Sequence[int]], context: RecordingContext) -> None:
        self.context = context
        self.shapes = derived_shapes(shapes, context)
        self.attitude = attitude_sources(shapes)
        self._hover_speed: float | None = None

    def arrays(self, series: Mapping[str, np.ndarray]) -> dict[str, np.ndarray]:
        """The helper plots' rows (entity -> (rows, columns)) for these rows of the series."""
        d = self.shapes
        out: dict[str, np.ndarray] = {}
        for i, a in enumerate(AXES):
            if f"derived/position/{a}" in d:
                out[f"derived/position/{a}"] = np.column_stack(
                    [series["truth/position"][:, i], series["reference/position"][:, i]]
                )
            if f"derived/filter/{a}" in d:
                de = series["truth/velocity"][:, i] - series["reference/velocity"][:, i]
                out[f"derived/filter/{a}"] = np.column_stack([series["controller/v"][:, i], de])
        for i, a in enumerate(ANGLES):
            if f"derived/attitude/{a}" in d:
                out[f"derived/attitude/{a}"] = np.column_stack(
                    [series[key][:, i] for key, *_ in self.attitude]
                )
        if "derived/rotor_speed_deviation" in d:
            speed = np.asarray(series["rotor/speed"], dtype=np.float64)
            hover = self._hover(speed, np.asarray(series["rotor/force"], dtype=np.float64))
            if hover is not None:
                out["derived/rotor_speed_deviation"] = speed - hover
        return out

    def _hover(self, speed: np.ndarray, force: np.ndarray) -> float | None:
        """Hover speed sqrt(m g / 4 / k), with k = force / speed^2 read from the data."""
        if self._hover_speed is None:
            ok = np.isfinite(speed) & np.isfinite(force) & (speed > 1.0)
            hover_force = self.context.hover_force_n
            if ok.any() and hover_force is not None:
                k = float(np.median(force[ok] / speed[ok] ** 2))
                if k > 0:
                    self._hover_speed = math.sqrt(hover_force / k)
        return self._hover_speed


@dataclass(frozen=True)
class ViewData:
    """What the blueprint may know of the data (known at the end of a run).

    ``t`` [s] and ``values`` (entity -> (rows, columns) float64: the series and the helper
    plots): every ``stride``-th row, at most :data:`VIEW_DATA_ROWS`; ``extent``: entity ->
    (min, max) of its finite values over *every* row (the sample may miss a narrow peak).
    """

    t: np.ndarray
    values: Mapping[str, np.ndarray]
    extent: Mapping[str, tuple[float, float]]


class ViewSample:
    """A bounded sample of what the views plot, fed chunk by chunk: every ``stride``-th row
    (the stride doubles to keep at most :data:`VIEW_DATA_ROWS`) and the extents of every row.
    The sample does not depend on how the rows are chunked."""

    def __init__(self) -> None:
        self.rows = 0
        self.stride = 1  # a power of two: the sample holds the rows with index % stride == 0
        self._t: list[np.ndarray] = []
        self._values: dict[str, list[np.ndarray]] = {}
        self._first: list[int] = []  # the row index of each piece's first row
        self._extent: dict[str, tuple[float, float]] = {}

    def add(
        self, t: np.ndarray, series: Mapping[str, np.ndarray], derived: Mapping[str, np.ndarray]
    ) -> None:
        """The next rows: times [s], the series and the helper plots' rows."""
        n = t.size
        first = -self.rows % self.stride  # the first row of this chunk that is a multiple
        self.rows += n
        values = {k: np.asarray(v, dtype=np.float64).reshape(n, -1) for k, v in series.items()}
        values |= derived
        for entity, arr in values.items():
            extent = _finite_extent(arr)
            if extent is not None:
                lo, hi = extent
                old = self._extent.get(entity)
                self._extent[entity] = (
                    (lo, hi) if old is None else (min(old[0], lo), max(old[1], hi))
                )
        keep = slice(first, n, self.stride)
        self._first.append(self.rows - n + first)
        self._t.append(t[keep].copy())
        for entity, arr in values.items():
            self._values.setdefault(entity, []).append(arr[keep].copy())
        while self.rows / self.stride > VIEW_DATA_ROWS:
            # the sample holds rows 0, s, 2s, ...: every second one is a multiple of 2s. Each
            # piece keeps its own (half as many rows copied as concatenating them all first)
            s = self.stride
            self.stride *= 2
            starts = [(g // s) % 2 for g in self._first]
            self._first = [g + a * s for g, a in zip(self._first, starts, strict=True)]
            self._t = [v[a::2].copy() for v, a in zip(self._t, starts, strict=True)]
            for entity, pieces in self._values.items():
                self._values[entity] = [v[a::2].copy() for v, a in zip(pieces, starts, strict=True)]

    def data(self) -> ViewData | None:
        """The sample so far (None before any row)."""
        if not self._t:
            return None
        return ViewData(
            np.concatenate(self._t),
            {k: np.concatenate(v) for k, v in self._values.items()},
            dict(self._extent),
        )


def _finite_extent(arr: np.ndarray) -> tuple[float, float] | None:
    """(min, max) of the finite values of ``arr`` (None: there are none).

    Two plain reductions when every value is finite (a NaN makes the minimum NaN, an infinity
    makes an extremum infinite), the masked gather only otherwise: the extents are taken over
    every row of every series and helper plot, so this runs over all of a run's data.
    """
    if arr.size == 0:
        return None
    lo, hi = float(arr.min()), float(arr.max())
    if math.isfinite(lo) and math.isfinite(hi):
        return lo, hi
    finite = arr[np.isfinite(arr)]
    if not finite.size:
        return None
    return float(finite.min()), float(finite.max())


def view_data(
    name: str,
    t: np.ndarray,
    series: Mapping[str, np.ndarray],
    meta: Mapping[str, Any] | RecordingContext,
) -> ViewData | None:
    """The :class:`ViewData` of a whole run (None for an empty one), as a writer collects it."""
    del name  # the run's name: not part of the data
    t = np.asarray(t, dtype=np.float64).reshape(-1)
    plots = DerivedPlots({k: np.shape(v)[1:] for k, v in series.items()}, as_context(meta))
    sample = ViewSample()
    for start in range(0, t.size, 4096):
        part = {k: np.asarray(v)[start : start + 4096] for k, v in series.items()}
        sample.add(t[start : start + 4096], part, plots.arrays(part))
    return sample.data()


def narrow_ranges(data: ViewData | None) -> dict[str, tuple[float, float]]:
    """Y ranges for the entities whose data span less than :data:`MIN_SPAN` of their unit.

    Every other entity is left to the viewer's auto-scaling (the data set the scale).
    """
    out: dict[str, tuple[float, float]] = {}
    if data is None:
        return out
    for entity, (lo, hi) in data.extent.items():
        u = unit(entity)
        if u is None:
            u = next((v for k, v in _DERIVED_UNITS.items() if entity.startswith(k)), None)
        span = MIN_SPAN.get(u or "")
        if span is None:
            continue
        if hi - lo < span:
            mid = 0.5 * (lo + hi)
            out[entity] = (mid - span / 2, mid + span / 2)
    return out
