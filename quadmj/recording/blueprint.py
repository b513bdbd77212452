"""The default Rerun blueprint stored in every recording, and the legend names and colours of the
scalar series (what the viewer shows, not what is stored)."""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from typing import Any

import numpy as np
import rerun.blueprint as rrb

from quadmj.recording._format import TIMELINE, _barrier_bounds, _rotor_speed_limits

# Component colours: x/roll/r1, y/pitch/r2, z/yaw/r3, w/r4, further components.
_PALETTE = np.array(
    [
        (228, 26, 28),
        (55, 160, 60),
        (40, 100, 220),
        (230, 150, 0),
        (150, 80, 190),
        (0, 170, 170),
        (160, 100, 40),
        (230, 90, 170),
    ],
    dtype=np.float64,
)
_BOUND_COLOR = (120, 120, 120)


# --- component names and colours ------------------------------------------------------------------

_QUALIFIED_ROOTS = ("truth", "reference", "measurement", "error")


def _component_names(key: str, k: int) -> list[str]:
    """Legend names: the component plus where it comes from, e.g. ``x (reference)``."""
    parts = key.split("/")
    leaf = parts[-1]
    if k == 1:
        return [leaf if len(parts) == 1 or parts[0] not in _QUALIFIED_ROOTS else key]
    qualifier = parts[0] if parts[0] in _QUALIFIED_ROOTS and len(parts) > 1 else leaf
    return [f"{c} ({qualifier})" for c in _components(key, k)]


def _components(key: str, k: int) -> list[str]:
    """Component names of a k-column series, guessed from its key (generic ``leaf[i]``)."""
    leaf = key.split("/")[-1].lower()
    root = key.split("/")[0].lower()
    if k == 4 and "quat" in leaf:
        return ["w", "x", "y", "z"]
    if k == 3 and ("euler" in leaf or "attitude" in leaf):
        return ["roll", "pitch", "yaw"]
    if k == 3 and ("angular" in leaf or "rate" in leaf or leaf == "omega"):
        return ["p", "q", "r"]
    if k == 2 and ("barrier" in leaf or "tilt" in leaf):
        return ["roll", "pitch"]
    if root == "rotor" or "rotor" in leaf or k == 4:  # 4 columns that are not a quaternion
        return [f"r{i + 1}" for i in range(k)]
    if k == 3:
        return ["x", "y", "z"]
    return [f"{leaf}[{i}]" for i in range(k)]


def _component_colors(key: str, k: int) -> list[tuple[int, int, int]]:
    leaf = key.split("/")[-1]
    root = key.split("/")[0]
    base = _PALETTE[np.arange(k) % len(_PALETTE)]
    if k == 4 and "quat" in leaf:  # w gets the 4th colour so x, y, z match positions
        base = _PALETTE[[3, 0, 1, 2]]
    if root == "reference" or "desired" in leaf:
        base = base + (255.0 - base) * 0.5  # lighter
    elif "command" in leaf:
        base = base * 0.55  # darker
    return [tuple(round(c) for c in row) for row in base]


def blueprint_for_episode(episode: Any) -> rrb.Blueprint:
    """The default blueprint of a recording of ``episode`` (what :func:`write_recording` stores)."""
    return _blueprint(episode.name, episode.series, episode.meta, len(episode.t))


def _blueprint(
    name: str, series: Mapping[str, np.ndarray], meta: Mapping[str, Any], n: int
) -> rrb.Blueprint:
    def have(*keys: str) -> list[str]:  # only entities that the file will contain
        return [f"/{k}" for k in keys if k in series and n > 0]

    def view(title: str, contents: list[str]) -> rrb.TimeSeriesView:
        return rrb.TimeSeriesView(
            origin="/", contents=contents, name=title, plot_legend=rrb.PlotLegend(visible=True)
        )

    derived_velocity = n > 0 and "truth/velocity" in series and "reference/velocity" in series
    barrier = n > 0 and bool(_barrier_bounds(meta))
    limits = n > 0 and _rotor_speed_limits(meta) is not None

    tabs: list[rrb.Container | rrb.View] = []

    def tab(title: str, *views: rrb.View | None) -> None:
        views_ = [v for v in views if v is not None]
        if len(views_) == 1:
            tabs.append(views_[0])
        elif views_:
            tabs.append(rrb.Vertical(*views_, name=title))

    def maybe(title: str, contents: list[str], needs: Iterable[str]) -> rrb.View | None:
        return view(title, contents) if any(c in contents for c in needs) else None

    pos = have("truth/position", "reference/position")
    tab(
        "Position (fig. 3-4)",
        maybe("Position vs desired (fig. 3)", pos, pos),
        maybe("Position error (fig. 4)", have("error/position"), have("error/position")),
    )
    vel = have("controller/v") + (["/derived/velocity_error"] if derived_velocity else [])
    tab("Filter (fig. 5-6)", maybe("Filter output v vs true velocity error (fig. 5-6)", vel, vel))
    att = have("truth/euler", "controller/attitude_desired", "controller/attitude_commanded")
    att_err = have("controller/attitude_error")
    tab(
        "Attitude (fig. 7-8)",
        maybe("Attitude vs desired and commanded (fig. 7)", att, att),
        maybe(
            "Attitude error and barrier (fig. 8)",
            att_err + (["/derived/barrier_bounds"] if barrier and att_err else []),
            att_err,
        ),
    )
    speeds = have("rotor/speed")
    tab(
        "Rotors",
        maybe(
            "Rotor speeds and limits",
            speeds + (["/derived/rotor_speed_limits"] if limits and speeds else []),
            speeds,
        ),
        maybe(
            "Rotor thrust",
            have("rotor/command", "rotor/force"),
            have("rotor/command", "rotor/force"),
        ),
    )
    sat = have("rotor/saturated", "controller/saturated", "controller/guard")
    tab("Saturation", maybe("Saturation and guard", sat, sat))
    lyap = have("controller/V_p", "controller/V_att")
    tab("Lyapunov", maybe("Lyapunov functions", lyap, lyap))
    tab(
        "Disturbances",
        maybe("Disturbance force", have("disturbance/force"), have("disturbance/force")),
        maybe("Disturbance torque", have("disturbance/torque"), have("disturbance/torque")),
    )
    if not tabs:  # nothing standard: one plot of everything that is not 3D
        tabs.append(view("All series", ["/**", "- /world/**"]))

    spatial = rrb.Spatial3DView(
        origin="/world",
        name=f"{name} (3D)",
        line_grid=rrb.LineGrid3D(visible=True, spacing=0.5),
    )
    return rrb.Blueprint(
        rrb.Horizontal(spatial, rrb.Tabs(*tabs, active_tab=0), column_shares=[1, 1]),
        rrb.TimePanel(timeline=TIMELINE, state="expanded"),
        rrb.SelectionPanel(state="collapsed"),
        collapse_panels=False,
    )
