"""What a recording adds for review, beside the episode's own series: helper plots and markers.

Nothing here is read back by :func:`~quadmj.recording.read_recording` (``derived/...`` and
``markers`` are for viewing only). :class:`ReviewWriter` is fed the run in row chunks, so a
streaming writer can use it without holding the episode:

    review = ReviewWriter(name, shapes, meta)
    review.open(rec)                              # static styling
    review.add(rec, start_row, t_chunk, series_chunk)   # per chunk, full-rate rows
    review.close(rec, final_meta)                 # constant lines and the markers

Helper plots (``derived/...``), each named and coloured for the view that shows it:

* ``derived/position/{x,y,z}``: actual and desired position of one axis [m] (paper fig. 3).
* ``derived/filter/{x,y,z}``: the filter output ``v`` against the true velocity error
  ``truth/velocity - reference/velocity`` of one axis [m/s] (figs. 5-6).
* ``derived/attitude/{roll,pitch,yaw}``: actual, commanded and desired angle of one axis [rad]
  (fig. 7).
* ``derived/rotor_speed_deviation``: rotor speeds minus the hover speed [rad/s], so that the four
  rotors can be told apart (they differ by a few rad/s around ~450 rad/s).
* ``derived/rotor_speed_limits``: the constant limit lines ``w_min``, ``w_max`` (two rows).

Markers (``markers``, one ``rr.TextLog`` row at the instant's ``sim_time``; a click on a row in the
viewer's text-log view moves the time cursor there): the reference's steps and the disturbance
onsets (:func:`~quadmj.recording.events.scenario_events`), the first saturation of the rotors
and when it ends, the minimum of the barrier margin, the peak position error, and an early stop.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import rerun as rr

from quadmj.recording._format import (
    TIMELINE,
    ColumnSender,
    _nanoseconds,
    _rotor_speed_limits,
    scalar_column,
)
from quadmj.recording.events import Event, scenario_events
from quadmj.recording.style import (
    ACTUAL_COLOR,
    AGGREGATION,
    BOUND_COLOR,
    COMMANDED_COLOR,
    DESIRED_COLOR,
    _component_colors,
    rotor_widths,
    unit,
)

__all__ = [
    "MARKERS_ENTITY",
    "ReviewWriter",
    "ViewData",
    "derived_shapes",
    "narrow_ranges",
    "view_data",
]

MARKERS_ENTITY = "markers"

MARGIN_MARK_BELOW = 1e-3
"""The barrier-margin minimum is marked only when the margin fell below 1 by more than this."""

# Narrowest y span of a view [unit]: a series flat to round-off (x, y of the paper scenario: 1e-17)
# is shown on this span around its value instead of being blown up to fill the plot.
MIN_SPAN = {"m": 2e-3, "m/s": 2e-3, "rad": 2e-3, "rad/s": 2e-2, "N": 2e-2, "N m": 2e-3}
_DERIVED_UNITS = {
    "derived/position/": "m",
    "derived/filter/": "m/s",
    "derived/attitude/": "rad",
    "derived/rotor_speed_deviation": "rad/s",
}

_AXES = ("x", "y", "z")
_ANGLES = ("roll", "pitch", "yaw")
_ATTITUDE_SOURCES = (
    ("truth/euler", "actual", ACTUAL_COLOR, 2.5),
    ("controller/attitude_commanded", "commanded", COMMANDED_COLOR, 1.8),
    ("controller/attitude_desired", "desired", DESIRED_COLOR, 1.2),
)


def _has(shapes: Mapping[str, Sequence[int]], key: str, shape: tuple[int, ...]) -> bool:
    return key in shapes and tuple(shapes[key]) == shape


def derived_shapes(
    shapes: Mapping[str, Sequence[int]], meta: Mapping[str, Any]
) -> dict[str, tuple[int, ...]]:
    """The ``derived/...`` entities (and their widths) a run with these series gets."""
    out: dict[str, tuple[int, ...]] = {}
    if _has(shapes, "truth/position", (3,)) and _has(shapes, "reference/position", (3,)):
        out |= {f"derived/position/{a}": (2,) for a in _AXES}
    if (
        _has(shapes, "controller/v", (3,))
        and _has(shapes, "truth/velocity", (3,))
        and _has(shapes, "reference/velocity", (3,))
    ):
        out |= {f"derived/filter/{a}": (2,) for a in _AXES}
    sources = [s for s in _ATTITUDE_SOURCES if _has(shapes, s[0], (3,))]
    if len(sources) >= 2:
        out |= {f"derived/attitude/{a}": (len(sources),) for a in _ANGLES}
    speed = shapes.get("rotor/speed")
    if speed is not None and len(speed) == 1 and "rotor/force" in shapes:
        if _hover_force(meta) is not None:
            out["derived/rotor_speed_deviation"] = tuple(speed)
        if _rotor_speed_limits(meta) is not None:
            out["derived/rotor_speed_limits"] = (2,)
    return out


def _hover_force(meta: Mapping[str, Any]) -> float | None:
    f = meta.get("hover_force_n")
    return float(f) if isinstance(f, int | float) and math.isfinite(f) and f > 0 else None


class ReviewWriter:
    """Helper plots and markers of one recording, written chunk by chunk."""

    def __init__(
        self, name: str, shapes: Mapping[str, Sequence[int]], meta: Mapping[str, Any]
    ) -> None:
        self.name = name
        self.shapes = {k: tuple(v) for k, v in shapes.items()}
        self.meta = dict(meta)
        self.derived = derived_shapes(self.shapes, self.meta)
        self._attitude = [s for s in _ATTITUDE_SOURCES if _has(self.shapes, s[0], (3,))]
        self._t0: float | None = None
        self._t_last: float | None = None
        self._hover_speed: float | None = None
        # running extrema for the markers: (value, time, detail)
        self._sat_intervals: list[tuple[float, float]] = []
        self._sat_open: float | None = None  # start of an interval reaching the chunk's end
        self._margin_min: tuple[float, float, str] | None = None
        self._error_max: tuple[float, float, str] | None = None
        self._guard_first: float | None = None
        # a bounded sample of what the views plot, for the blueprint sent at close
        self._rows = 0
        self._stride = 1  # a power of two: the sample holds the rows with index % stride == 0
        self._sample_t: list[np.ndarray] = []
        self._sample: dict[str, list[np.ndarray]] = {}
        self._sample_first: list[int] = []  # the row index of each piece's first row
        self._extent: dict[str, tuple[float, float]] = {}

    # --- styling ---------------------------------------------------------------------------------

    def open(self, rec: rr.RecordingStream) -> None:
        d = self.derived

        def lines(entity: str, names: list[str], colors: Any, widths: Any) -> None:
            if entity in d:
                style = rr.SeriesLines(
                    aggregation_policy=AGGREGATION, names=names, colors=colors, widths=widths
                )
                rec.log(entity, style, static=True)

        for a in _AXES:
            lines(
                f"derived/position/{a}",
                [f"{a} actual [m]", f"{a}_d desired [m]"],
                [ACTUAL_COLOR, DESIRED_COLOR],
                [2.5, 1.5],
            )
            lines(
                f"derived/filter/{a}",
                [f"v_{a} filter output [m/s]", f"{a} true velocity error [m/s]"],
                [ACTUAL_COLOR, DESIRED_COLOR],
                [2.5, 1.5],
            )
        for a in _ANGLES:
            lines(
                f"derived/attitude/{a}",
                [f"{a} {label} [rad]" for _, label, _, _ in self._attitude],
                [c for _, _, c, _ in self._attitude],
                [w for _, _, _, w in self._attitude],
            )
        if "derived/rotor_speed_deviation" in d:
            k = d["derived/rotor_speed_deviation"][0]
            lines(
                "derived/rotor_speed_deviation",
                [f"r{i + 1} - hover [rad/s]" for i in range(k)],
                _component_colors("rotor/speed", k),
                rotor_widths(k),
            )
        lines(
            "derived/rotor_speed_limits",
            ["w_min [rad/s]", "w_max [rad/s]"],
            [BOUND_COLOR] * 2,
            1.5,
        )

    # --- per chunk -------------------------------------------------------------------------------

    def add(
        self,
        rec: ColumnSender,
        start_row: int,
        t: np.ndarray,
        series: Mapping[str, np.ndarray],
    ) -> None:
        """Derived rows for ``t`` (seconds, this chunk) and the running extrema."""
        del start_row  # rows are placed by their time; kept for the writer's bookkeeping
        t = np.asarray(t, dtype=np.float64).reshape(-1)
        if t.size == 0:
            return
        if self._t0 is None:
            self._t0 = float(t[0])
        self._t_last = float(t[-1])
        times = rr.TimeColumn(TIMELINE, duration=_nanoseconds(t))
        derived = self.derived_arrays(series)
        for entity, values in derived.items():
            rec.send_columns(entity, indexes=[times], columns=[scalar_column(values)])
        self._track(t, series)
        self._keep_sample(t, series, derived)

    def _keep_sample(
        self, t: np.ndarray, series: Mapping[str, np.ndarray], derived: Mapping[str, np.ndarray]
    ) -> None:
        """Every ``stride``-th row (the stride doubles to keep <= VIEW_DATA_ROWS) and extents."""
        n = t.size
        first = -self._rows % self._stride  # the first row of this chunk that is a multiple
        self._rows += n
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
        keep = slice(first, n, self._stride)
        self._sample_first.append(self._rows - n + first)
        self._sample_t.append(t[keep].copy())
        for entity, arr in values.items():
            self._sample.setdefault(entity, []).append(arr[keep].copy())
        while self._rows / self._stride > VIEW_DATA_ROWS:
            # the sample holds rows 0, s, 2s, ...: every second one is a multiple of 2s. Each
            # piece keeps its own (half as many rows copied as concatenating them all first)
            s = self._stride
            self._stride *= 2
            starts = [(g // s) % 2 for g in self._sample_first]
            self._sample_first = [
                g + a * s for g, a in zip(self._sample_first, starts, strict=True)
            ]
            self._sample_t = [v[a::2].copy() for v, a in zip(self._sample_t, starts, strict=True)]
            for entity, pieces in self._sample.items():
                self._sample[entity] = [v[a::2].copy() for v, a in zip(pieces, starts, strict=True)]

    def view_data(self) -> ViewData | None:
        """The sample of the run so far, for :func:`~quadmj.recording.blueprint.build_blueprint`."""
        if not self._sample_t:
            return None
        return ViewData(
            np.concatenate(self._sample_t),
            {k: np.concatenate(v) for k, v in self._sample.items()},
            dict(self._extent),
        )

    def derived_arrays(self, series: Mapping[str, np.ndarray]) -> dict[str, np.ndarray]:
        """The helper plots' rows (entity -> (rows, columns)) for these rows of the series."""
        d = self.derived
        out: dict[str, np.ndarray] = {}
        for i, a in enumerate(_AXES):
            if f"derived/position/{a}" in d:
                out[f"derived/position/{a}"] = np.column_stack(
                    [series["truth/position"][:, i], series["reference/position"][:, i]]
                )
            if f"derived/filter/{a}" in d:
                de = series["truth/velocity"][:, i] - series["reference/velocity"][:, i]
                out[f"derived/filter/{a}"] = np.column_stack([series["controller/v"][:, i], de])
        for i, a in enumerate(_ANGLES):
            if f"derived/attitude/{a}" in d:
                out[f"derived/attitude/{a}"] = np.column_stack(
                    [series[key][:, i] for key, *_ in self._attitude]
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
            hover_force = _hover_force(self.meta)
            if ok.any() and hover_force is not None:
                k = float(np.median(force[ok] / speed[ok] ** 2))
                if k > 0:
                    self._hover_speed = math.sqrt(hover_force / k)
        return self._hover_speed

    def _track(self, t: np.ndarray, series: Mapping[str, np.ndarray]) -> None:
        sat = series.get("rotor/saturated")
        if sat is not None:
            # intervals [first saturated row, first free row), stitched across chunks
            flag: np.ndarray = np.asarray(np.asarray(sat).reshape(t.size, -1).any(axis=1))
            edges = np.flatnonzero(np.diff(np.r_[False, flag, False].astype(np.int8)))
            if self._sat_open is not None and not flag[0]:  # ended with the previous chunk
                self._sat_intervals.append((self._sat_open, float(t[0])))
                self._sat_open = None
            for lo, hi in zip(edges[::2], edges[1::2], strict=True):
                start = self._sat_open if lo == 0 and self._sat_open is not None else float(t[lo])
                if hi == t.size:  # may go on in the next chunk
                    self._sat_open = start
                else:
                    self._sat_intervals.append((start, float(t[hi])))
                    self._sat_open = None
        guard = series.get("controller/guard")
        if guard is not None and self._guard_first is None:
            hit = np.flatnonzero(np.asarray(guard).reshape(-1) > 0.5)
            if hit.size:
                self._guard_first = float(t[hit[0]])
        margin = series.get("controller/barrier_margin")
        if margin is not None:
            m = np.asarray(margin, dtype=np.float64).reshape(t.size, -1)
            finite = np.where(np.isfinite(m), m, np.inf)
            i = int(np.argmin(finite.min(axis=1)))
            j = int(np.argmin(finite[i]))
            value = float(finite[i, j])
            if math.isfinite(value) and (self._margin_min is None or value < self._margin_min[0]):
                axis = ("roll", "pitch", "yaw")[j] if m.shape[1] <= 3 else f"[{j}]"
                self._margin_min = (value, float(t[i]), axis)
        err = series.get("error/position")
        if err is not None:
            e = np.abs(np.asarray(err, dtype=np.float64).reshape(t.size, -1))
            e = np.where(np.isfinite(e), e, -np.inf)
            row, col = np.unravel_index(int(np.argmax(e)), e.shape)
            i, j = int(row), int(col)
            value = float(e[i, j])
            if math.isfinite(value) and (self._error_max is None or value > self._error_max[0]):
                signed = float(np.asarray(err)[i].reshape(-1)[j])
                self._error_max = (value, float(t[i]), f"{_AXES[j] if j < 3 else j}={signed:+.4g}")

    # --- at the end ------------------------------------------------------------------------------

    def events(self, meta: Mapping[str, Any] | None = None) -> list[Event]:
        """Every marker of the run so far, sorted by time (``meta``: the final meta)."""
        meta = self.meta if meta is None else meta
        t0, t1 = self._t0, self._t_last
        out = [
            e
            for e in scenario_events(meta)
            if t0 is not None and t1 is not None and t0 <= e.t <= t1
        ]
        intervals = list(self._sat_intervals)
        if self._sat_open is not None:
            intervals.append((self._sat_open, t1 if t1 is not None else self._sat_open))
        if intervals:
            start, end = intervals[0]
            total = sum(b - a for a, b in intervals)
            out.append(
                Event(
                    start,
                    "saturation",
                    f"rotors saturate (first of {len(intervals)} intervals, {total:.3g} s in all)"
                    if len(intervals) > 1
                    else f"rotors saturate ({total:.3g} s)",
                    "WARN",
                )
            )
            out.append(Event(end, "saturation", "rotors leave saturation (first interval)"))
        if self._guard_first is not None:
            out.append(Event(self._guard_first, "guard", "thrust guard acts (first)", "WARN"))
        if self._margin_min is not None and self._margin_min[0] < 1.0 - MARGIN_MARK_BELOW:
            value, t, axis = self._margin_min
            out.append(Event(t, "barrier", f"barrier margin minimum {value:.3f} ({axis})"))
        if self._error_max is not None:
            value, t, detail = self._error_max
            out.append(Event(t, "peak_error", f"peak position error {detail} m"))
        term = meta.get("termination")
        if isinstance(term, Mapping) and t1 is not None:
            reason = term.get("reason")
            if reason not in (None, "completed"):
                msg = term.get("message") or reason
                out.append(Event(t1, "early_stop", f"early stop ({reason}): {msg}", "ERROR"))
        return sorted(out, key=lambda e: e.t)

    def close(self, rec: rr.RecordingStream, meta: Mapping[str, Any] | None = None) -> None:
        """Constant limit lines over the run, the markers, and the refined blueprint.

        ``meta``: the final meta. The blueprint saved when the file was opened knew no data; the
        one sent here is the same layout with legends in their emptiest corners and minimum spans
        for flat series (:func:`~quadmj.recording.blueprint.build_blueprint` with ``data``). It
        becomes the file's default: the viewer shows the last default blueprint it receives.
        """
        if self._t0 is None or self._t_last is None:
            return
        from quadmj.recording.blueprint import build_blueprint  # blueprint imports this module

        final = dict(self.meta) if meta is None else dict(meta)
        rec.send_blueprint(
            build_blueprint(self.name, self.shapes, final, data=self.view_data()),
            make_active=True,
            make_default=True,
        )
        ends = np.unique([self._t0, self._t_last])
        times = rr.TimeColumn(TIMELINE, duration=_nanoseconds(ends))
        limits = _rotor_speed_limits(self.meta)
        if "derived/rotor_speed_limits" in self.derived and limits is not None:
            values = np.tile(np.array(limits, dtype=np.float64), (ends.size, 1))
            rec.send_columns(
                "derived/rotor_speed_limits", indexes=[times], columns=[scalar_column(values)]
            )
        events = self.events(meta)
        if events:
            rec.send_columns(
                MARKERS_ENTITY,
                indexes=[
                    rr.TimeColumn(TIMELINE, duration=_nanoseconds(np.array([e.t for e in events])))
                ],
                columns=rr.TextLog.columns(
                    text=[e.text for e in events], level=[e.level for e in events]
                ),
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


VIEW_DATA_ROWS = 4000


def view_data(
    name: str, t: np.ndarray, series: Mapping[str, np.ndarray], meta: Mapping[str, Any]
) -> ViewData | None:
    """The :class:`ViewData` of a whole run (None for an empty one), as a writer collects it."""
    t = np.asarray(t, dtype=np.float64).reshape(-1)
    review = ReviewWriter(name, {k: np.shape(v)[1:] for k, v in series.items()}, meta)
    for start in range(0, t.size, 4096):
        part = {k: np.asarray(v)[start : start + 4096] for k, v in series.items()}
        review._keep_sample(t[start : start + 4096], part, review.derived_arrays(part))
    return review.view_data()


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
