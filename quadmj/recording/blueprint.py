"""The default Rerun blueprint stored in every recording: a layout designed for reviewing a run.

:func:`build_blueprint` is a pure function of the run's name, its series' shapes and its
description (:class:`~quadmj.recording.context.RecordingContext`: the scenario's duration,
events and reference box), so a streaming writer or a live viewer builds the same layout before
the first step. Layout (see ``docs/recording.md``):

* left: the 3D view, its camera framed on the reference path and the start (from the scenario),
  above the **Markers** text log (click a row to jump to that instant);
* right: short tabs, one per group of the paper's figures. Views of a transient (the first 3 s,
  paper fig. 4; the first later yaw step for attitude) sit beside the same series over the whole
  run. Titles carry the units; legends are hidden in the transient views (their twin's legend
  names the same lines) and sit top-right in whole-run views, over steady state only.

Legend names, colours and widths of the series: :mod:`quadmj.recording.style`.
"""

from __future__ import annotations

import functools
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
import rerun.blueprint as rrb
from rerun.blueprint.encodings import TextLogColumn

from quadmj.recording._format import MARKERS_ENTITY, TIMELINE
from quadmj.recording.context import RecordingContext, as_context
from quadmj.recording.style import series_lines
from quadmj.recording.views import ViewData, derived_shapes, narrow_ranges, view_data

__all__ = [
    "TAB_TITLES",
    "blueprint_for_episode",
    "build_blueprint",
    "camera",
    "series_lines",
    "shapes_of",
]

TAB_TITLES = (
    "Position",
    "Filter",
    "Attitude",
    "Rotors",
    "Limits",
    "Lyapunov",
    "Disturb.",
    "Estimator",
)
"""Every tab a recording can have, in order (a tab appears only when its series exist)."""

_VEHICLE_PAD_M = 0.35  # a recording that does not know its vehicle's size: the paper's airframe
_MIN_RADIUS_M = 0.6  # ... and the smallest half-diagonal it frames
_PAD_PER_EXTENT = 1.0  # room around the path: one vehicle extent (the vehicle, its thrust arrows)
_MIN_RADIUS_PER_EXTENT = 1.7  # the smallest half-diagonal framed: 1.7 extents (as 0.6 / 0.35)
_EYE_DIRECTION = np.array([1.0, -1.5, 0.8]) / np.linalg.norm([1.0, -1.5, 0.8])
_EYE_DISTANCE = 2.2  # x the half-diagonal of the padded box: the whole box in view


def shapes_of(series: Mapping[str, Any]) -> dict[str, tuple[int, ...]]:
    """``{key: trailing shape}`` of an episode's series (what :func:`build_blueprint` needs)."""
    return {k: tuple(np.shape(v)[1:]) for k, v in series.items()}


def blueprint_for_episode(episode: Any) -> rrb.Blueprint:
    """The default blueprint of a recording of ``episode`` (what the writer stores)."""
    context = RecordingContext.from_meta(episode.meta)
    if not len(episode.t):
        return build_blueprint(episode.name, {}, context)
    data = view_data(episode.name, episode.t, episode.series, context)
    return build_blueprint(episode.name, shapes_of(episode.series), context, data=data)


def camera(meta: Mapping[str, Any] | RecordingContext) -> rrb.EyeControls3D | None:
    """An orbit eye that frames the reference path and the start, or None (viewer default).

    The box is padded by the vehicle's size (``vehicle_extent_m``, the radius about its CoM
    that holds every geom: 0.356 m for the paper's airframe, 0.075 m for a Crazyflie, 0.46 m
    for the PX4 SIH quad-x), so a hover of any vehicle fills the view alike; a recording that
    does not know its vehicle's size pads by the paper's."""
    context = as_context(meta)
    bounds = context.reference_bounds
    if bounds is None:
        return None
    extent = context.vehicle_extent_m
    pad = _VEHICLE_PAD_M if extent is None else _PAD_PER_EXTENT * extent
    floor = _MIN_RADIUS_M if extent is None else _MIN_RADIUS_PER_EXTENT * extent
    lo = np.asarray(bounds[0], dtype=np.float64) - pad
    hi = np.asarray(bounds[1], dtype=np.float64) + pad
    centre = 0.5 * (lo + hi)
    radius = max(float(np.linalg.norm(hi - lo)) / 2.0, floor)
    eye = centre + _EYE_DIRECTION * _EYE_DISTANCE * radius
    return rrb.EyeControls3D(
        kind=rrb.Eye3DKind.Orbital,
        position=eye.tolist(),
        look_target=centre.tolist(),
        eye_up=[0.0, 0.0, 1.0],
    )


_CORNERS = (  # preference order on ties
    (rrb.Corner2D.RightTop, True, True),
    (rrb.Corner2D.RightBottom, True, False),
    (rrb.Corner2D.LeftTop, False, True),
    (rrb.Corner2D.LeftBottom, False, False),
)
# Legend box estimate, measured on 1600x1000 screenshots: ~23 px per entry, ~36 % of a plot's
# width in a two-column tab; the tabs share ~870 px of height, ~45 px per view go to its title
# bar and time axis.
_LEGEND_WIDTH = 0.36
_LEGEND_ENTRY_PX = 23.0
_LEGEND_PAD_PX = 12.0
_VIEWPORT_PX = 870.0
_VIEW_CHROME_PX = 45.0


def legend_corner(
    data: ViewData | None,
    keys: Sequence[str],
    window: tuple[float, float] | None,
    y_range: tuple[float, float] | None = None,
    *,
    rows: int = 2,
) -> rrb.Corner2D:
    """The plot corner whose legend-sized box holds the fewest samples (top right without data)."""
    if data is None:
        return rrb.Corner2D.RightTop
    arrays = [data.values[k] for k in keys if k in data.values]
    if not arrays:
        return rrb.Corner2D.RightTop
    t = data.t
    keep = np.ones(t.size, dtype=bool) if window is None else (t >= window[0]) & (t <= window[1])
    if not keep.any():
        return rrb.Corner2D.RightTop
    y = np.concatenate([a[keep] for a in arrays], axis=1)
    x = np.repeat(t[keep][:, None], y.shape[1], axis=1)
    ok = np.isfinite(y)
    if not ok.any():
        return rrb.Corner2D.RightTop
    x, y = x[ok], y[ok]
    x0, x1 = window if window is not None else (float(x.min()), float(x.max()))
    if y_range is None and window is None:  # whole run: the exact extent, peaks included
        ext = [data.extent[k] for k in keys if k in data.extent]
        if ext:
            y_range = (min(e[0] for e in ext), max(e[1] for e in ext))
    y0, y1 = y_range if y_range is not None else (float(y.min()), float(y.max()))
    xs = (x - x0) / ((x1 - x0) or 1.0)
    ys = (y - y0) / ((y1 - y0) or 1.0)
    plot_px = _VIEWPORT_PX / max(rows, 1) - _VIEW_CHROME_PX
    entries = sum(a.shape[1] for a in arrays)
    height = min(0.9, (_LEGEND_ENTRY_PX * entries + _LEGEND_PAD_PX) / plot_px)
    best, best_count = rrb.Corner2D.RightTop, None
    for corner, right, top in _CORNERS:
        in_x = xs >= 1.0 - _LEGEND_WIDTH if right else xs <= _LEGEND_WIDTH
        in_y = ys >= 1.0 - height if top else ys <= height
        count = int(np.count_nonzero(in_x & in_y))
        if best_count is None or count < best_count:
            best, best_count = corner, count
    return best


def _window(lo: float, hi: float) -> rrb.VisibleTimeRange:
    return rrb.VisibleTimeRange(
        TIMELINE,
        start=rrb.TimeRangeBoundary.absolute(seconds=lo),
        end=rrb.TimeRangeBoundary.absolute(seconds=hi),
    )


# The properties of the time-series views, each converted to Arrow once and shared by every view
# (and both blueprints of a run) that has it: rerun converts them in Python per view otherwise,
# about a third of building the ~80 views. The archetypes are not changed after construction.
@functools.lru_cache(maxsize=64)
def _time_ranges(lo: float, hi: float) -> rrb.archetypes.VisibleTimeRanges:
    return rrb.archetypes.VisibleTimeRanges([_window(lo, hi)])


@functools.lru_cache(maxsize=64)
def _legend(corner: rrb.Corner2D, visible: bool) -> rrb.PlotLegend:
    return rrb.PlotLegend(corner=corner, visible=visible)


@functools.lru_cache(maxsize=256)
def _y_axis(lo: float, hi: float) -> rrb.ScalarAxis:
    return rrb.ScalarAxis(range=(lo, hi))


def build_blueprint(
    name: str,
    shapes: Mapping[str, Sequence[int]],
    meta: Mapping[str, Any] | RecordingContext,
    *,
    data: ViewData | None = None,
    active_tab: int | None = None,
) -> rrb.Blueprint:
    """The review layout of a run with these series (``shapes``: key -> trailing shape).

    ``meta``: the run's description (:class:`~quadmj.recording.context.RecordingContext`), or
    an episode's meta to read it from.

    Views list only entities the file will contain: the episode's series and the ``derived/...``
    helper plots of :func:`quadmj.recording.review.derived_shapes`. An empty ``shapes`` (an
    empty episode) gives the 3D view alone.

    ``data`` (:func:`quadmj.recording.review.view_data`, whole-run writes only) refines two
    things and nothing else: the y axis of a view whose every series is flat to round-off gets a
    minimum span (:func:`~quadmj.recording.review.narrow_ranges`), and each legend goes to the
    corner where it covers the fewest samples (without data: top right). All other views
    auto-scale to their data.
    """
    context = as_context(meta)
    narrow = narrow_ranges(data)
    shapes = {k: tuple(v) for k, v in shapes.items()}
    derived = derived_shapes(shapes, context) if shapes else {}
    present = set(shapes) | set(derived)
    start = context.transient_window("start")
    yaw_window = context.transient_window("yaw")

    def have(*keys: str) -> list[str]:
        return [f"/{k}" for k in keys if k in present]

    grid = {"rows": 2}  # rows of the tab being built: sets the legend's height in plot units

    def plot(
        title: str,
        contents: list[str],
        *,
        window: tuple[float, float] | None = None,
        legend: bool = True,
    ) -> rrb.TimeSeriesView:
        kwargs: dict[str, Any] = {}
        if window is not None:
            kwargs["time_ranges"] = _time_ranges(*window)
        keys = [c.lstrip("/") for c in contents]
        y_range = None
        if keys and all(k in narrow for k in keys):
            y_range = (min(narrow[k][0] for k in keys), max(narrow[k][1] for k in keys))
            kwargs["axis_y"] = _y_axis(*y_range)
        corner = (
            legend_corner(data, keys, window, y_range, rows=grid["rows"])
            if legend
            else rrb.Corner2D.RightTop
        )
        return rrb.TimeSeriesView(
            origin="/",
            contents=contents,
            name=title,
            plot_legend=_legend(corner, legend),
            **kwargs,
        )

    def pair(title: str, contents: list[str], window: tuple[float, float] | None) -> list[Any]:
        """The transient (no legend) beside the whole run (legend), or the whole run alone."""
        if not contents:
            return []
        if window is None:
            return [plot(title, contents)]
        lo, hi = window
        first = f"first {hi:g} s" if lo <= 0 else f"{lo:g}-{hi:g} s"
        return [
            rrb.Horizontal(
                plot(f"{title}, {first}", contents, window=window, legend=False),
                plot(f"{title}, whole run", contents),
                column_shares=[1, 1],
            )
        ]

    tabs: list[Any] = []

    def tab(title: str, rows: list[Any]) -> None:
        rows = [r for r in rows if r is not None]
        if rows:
            tabs.append(rrb.Vertical(*rows, name=title))

    grid["rows"] = 2
    # Position (figs. 3-4): each axis against its desired value, then the error.
    per_axis = [
        plot(f"{a} vs {a}_d [m] (fig. 3)", c) for a in "xyz" if (c := have(f"derived/position/{a}"))
    ]
    tab(
        "Position",
        [
            rrb.Horizontal(*per_axis) if per_axis else None,
            *pair("Position error e [m] (fig. 4)", have("error/position"), start),
        ],
    )
    grid["rows"] = 3
    # Filter (figs. 5-6): v against the true velocity error, per axis.
    tab(
        "Filter",
        [
            row
            for a in "xyz"
            for row in pair(
                f"{a}: filter v vs true velocity error [m/s]", have(f"derived/filter/{a}"), start
            )
        ],
    )
    grid["rows"] = 4
    # Attitude (figs. 7-8): each angle against commanded and desired, then the error. The
    # transient is the first yaw step after the start when there is one (the paper's at 20 s).
    rows = [
        row
        for a in ("roll", "pitch", "yaw")
        for row in pair(f"{a} [rad] (fig. 7)", have(f"derived/attitude/{a}"), yaw_window)
    ]
    if not rows:  # no commanded/desired attitude (a baseline): the angles themselves
        rows = pair("Attitude [rad]", have("truth/euler"), yaw_window)
    rows += pair("Attitude error [rad] (fig. 8)", have("controller/attitude_error"), yaw_window)
    tab("Attitude", rows)
    grid["rows"] = 2
    # Rotors: speeds as deviation from hover (the four rotors apart), command vs force.
    speed = have("derived/rotor_speed_deviation") or have("rotor/speed")
    speed_title = (
        "Rotor speed - hover speed [rad/s]"
        if "derived/rotor_speed_deviation" in present
        else "Rotor speed [rad/s]"
    )
    tab(
        "Rotors",
        pair(speed_title, speed, start)
        + pair(
            "Rotor thrust: command (thin, dark) vs force [N]",
            have("rotor/command", "rotor/force"),
            start,
        ),
    )
    grid["rows"] = 3
    # Limits: where the vehicle sits against its limits.
    limits_rows: list[Any] = []
    if "rotor/speed" in present:
        limits_rows.append(
            plot(
                "Rotor speeds with limits [rad/s]",
                have("rotor/speed", "derived/rotor_speed_limits"),
            )
        )
    limits_rows += pair(
        "Barrier margin 1 - |e|/kb (0 = barrier)",
        have("controller/barrier_margin"),
        start,
    )
    limits_rows += pair(
        "Saturated / guard (0/1)",
        have("rotor/saturated", "controller/saturated", "controller/guard"),
        start,
    )
    tab("Limits", limits_rows)
    grid["rows"] = 2
    tab(
        "Lyapunov",
        # one row each: V_p is orders of magnitude above V_att and would flatten it
        pair("Lyapunov function V_p (position loop)", have("controller/V_p"), start)
        + pair("Lyapunov function V_att (attitude loop)", have("controller/V_att"), yaw_window),
    )
    air_plots = [
        plot(title, c)
        for title, c in (
            ("Wind, the air's velocity (W) [m/s]", have("disturbance/wind")),
            ("Airspeed (B) [m/s]", have("truth/airspeed")),
            ("Aerodynamic force (B) [N]", have("aero/force")),
            ("Aerodynamic torque (B) [N m]", have("aero/torque")),
        )
        if c
    ]
    grid["rows"] = 2 + (len(air_plots) + 1) // 2
    tab(
        "Disturb.",
        [plot("Disturbance force [N]", c) for c in [have("disturbance/force")] if c]
        + [plot("Disturbance torque [N m]", c) for c in [have("disturbance/torque")] if c]
        + [rrb.Horizontal(*air_plots[i : i + 2]) for i in range(0, len(air_plots), 2)],
    )
    grid["rows"] = 3
    est_rows = pair("Attitude estimate error [rad]", have("error/attitude_estimate"), start) + pair(
        "Gyro bias: estimate vs its error [rad/s]",
        have("estimator/gyro_bias", "error/gyro_bias_estimate"),
        start,
    )
    tail = [
        plot(title, c)
        for title, c in (
            ("Tilt estimate error [rad]", have("error/tilt_estimate")),
            ("Position innovation [m]", have("estimator/innovation")),
        )
        if c
    ]
    if tail:
        est_rows.append(rrb.Horizontal(*tail))
    tab("Estimator", est_rows)

    if not tabs and shapes:  # nothing standard: one plot of everything that is not 3D
        tabs.append(plot("All series", ["/**", "- /world/**", f"- /{MARKERS_ENTITY}"]))

    duration = context.duration
    spatial = rrb.Spatial3DView(
        origin="/world",
        name=f"{name} (3D)" if duration is None else f"{name} (3D, {duration:g} s)",
        line_grid=rrb.LineGrid3D(visible=True, spacing=0.5),
        eye_controls=camera(context),
    )
    left: Any = spatial
    if shapes:
        left = rrb.Vertical(
            spatial,
            rrb.TextLogView(
                origin=f"/{MARKERS_ENTITY}",
                name="Markers (click to jump)",
                # time, level and text: the entity path is always /markers
                columns=rrb.TextLogColumns(
                    text_log_columns=[
                        TextLogColumn("loglevel"),
                        TextLogColumn("body"),
                        TextLogColumn("entitypath", visible=False),
                    ]
                ),
            ),
            row_shares=[3, 1],
        )
    if active_tab is not None and not 0 <= active_tab < len(tabs):
        raise ValueError(f"active_tab {active_tab} out of range (0..{len(tabs) - 1})")
    root = (
        rrb.Horizontal(left, rrb.Tabs(*tabs, active_tab=active_tab or 0), column_shares=[2, 3])
        if tabs
        else left
    )
    return rrb.Blueprint(
        root,
        rrb.TimePanel(timeline=TIMELINE, state="collapsed"),
        rrb.BlueprintPanel(state="collapsed"),
        rrb.SelectionPanel(state="collapsed"),
        collapse_panels=False,
    )
