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
from typing import Any

import numpy as np
import rerun as rr

from quadmj.recording._format import (
    MARKERS_ENTITY,
    TIMELINE,
    ColumnSender,
    _nanoseconds,
    scalar_column,
)
from quadmj.recording.blueprint import build_blueprint
from quadmj.recording.context import RecordingContext, as_context
from quadmj.recording.events import Event
from quadmj.recording.style import (
    ACTUAL_COLOR,
    AGGREGATION,
    BOUND_COLOR,
    DESIRED_COLOR,
    _component_colors,
    rotor_widths,
)
from quadmj.recording.views import (  # ViewData .. view_data: also importable from here
    ANGLES,
    AXES,
    DerivedPlots,
    ViewData,
    ViewSample,
    derived_shapes,
    narrow_ranges,
    view_data,
)

__all__ = [
    "MARKERS_ENTITY",
    "ReviewWriter",
    "ViewData",
    "derived_shapes",
    "narrow_ranges",
    "view_data",
]

MARGIN_MARK_BELOW = 1e-3
"""The barrier-margin minimum is marked only when the margin fell below 1 by more than this."""


class ReviewWriter:
    """Helper plots and markers of one recording, written chunk by chunk."""

    def __init__(
        self,
        name: str,
        shapes: Mapping[str, Sequence[int]],
        meta: Mapping[str, Any],
        context: RecordingContext | None = None,
    ) -> None:
        self.name = name
        self.shapes = {k: tuple(v) for k, v in shapes.items()}
        self.meta = dict(meta)
        # the run's description, read once (from ``meta`` unless the run built it)
        self.context = as_context(self.meta) if context is None else context
        self.plots = DerivedPlots(self.shapes, self.context)
        self.derived = self.plots.shapes
        self._attitude = self.plots.attitude
        self._t0: float | None = None
        self._t_last: float | None = None
        # running extrema for the markers: (value, time, detail)
        self._sat_intervals: list[tuple[float, float]] = []
        self._sat_open: float | None = None  # start of an interval reaching the chunk's end
        self._margin_min: tuple[float, float, str] | None = None
        self._error_max: tuple[float, float, str] | None = None
        self._guard_first: float | None = None
        self.sample = ViewSample()  # a bounded sample of what the views plot, for the blueprint

    # --- styling ---------------------------------------------------------------------------------

    def open(self, rec: rr.RecordingStream) -> None:
        d = self.derived

        def lines(entity: str, names: list[str], colors: Any, widths: Any) -> None:
            if entity in d:
                style = rr.SeriesLines(
                    aggregation_policy=AGGREGATION, names=names, colors=colors, widths=widths
                )
                rec.log(entity, style, static=True)

        for a in AXES:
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
        for a in ANGLES:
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
        self.sample.add(t, series, derived)

    def view_data(self) -> ViewData | None:
        """The sample of the run so far, for :func:`~quadmj.recording.blueprint.build_blueprint`."""
        return self.sample.data()

    def derived_arrays(self, series: Mapping[str, np.ndarray]) -> dict[str, np.ndarray]:
        """The helper plots' rows (entity -> (rows, columns)) for these rows of the series."""
        return self.plots.arrays(series)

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
                self._error_max = (value, float(t[i]), f"{AXES[j] if j < 3 else j}={signed:+.4g}")

    # --- at the end ------------------------------------------------------------------------------

    def events(self, meta: Mapping[str, Any] | None = None) -> list[Event]:
        """Every marker of the run so far, sorted by time (``meta``: the final meta, for how the
        run ended; the scenario's instants come from the run's description)."""
        meta = self.meta if meta is None else meta
        t0, t1 = self._t0, self._t_last
        out = [
            e for e in self.context.events if t0 is not None and t1 is not None and t0 <= e.t <= t1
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
        rec.send_blueprint(
            build_blueprint(self.name, self.shapes, self.context, data=self.view_data()),
            make_active=True,
            make_default=True,
        )
        ends = np.unique([self._t0, self._t_last])
        times = rr.TimeColumn(TIMELINE, duration=_nanoseconds(ends))
        limits = self.context.rotor_speed_limits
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
