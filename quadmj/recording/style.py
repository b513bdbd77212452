"""Legend names (with units), colours and line widths of the recorded series.

One convention everywhere: the components of a vector are x/roll/r1 red, y/pitch/r2 green,
z/yaw/r3 blue, r4 orange (Rerun's own axis colours); where different *kinds* of one quantity are
compared in one view (actual vs desired, filter output vs true velocity error, command vs force),
the kind sets the colour: actual blue (thick), desired red (thin), commanded orange, as in the
paper's figure 9 (trajectory blue, desired red).
"""

from __future__ import annotations

import numpy as np
import rerun as rr

Color = tuple[int, int, int]

ACTUAL_COLOR: Color = (40, 100, 220)
DESIRED_COLOR: Color = (228, 26, 28)
COMMANDED_COLOR: Color = (230, 150, 0)
BOUND_COLOR: Color = (110, 110, 110)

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

# Unit of each known series ("" for dimensionless, None for flags); unknown keys get none.
UNITS: dict[str, str] = {
    "truth/position": "m",
    "truth/velocity": "m/s",
    "truth/quaternion": "",
    "truth/euler": "rad",
    "truth/angular_velocity": "rad/s",
    "reference/position": "m",
    "reference/velocity": "m/s",
    "reference/acceleration": "m/s²",
    "reference/yaw": "rad",
    "measurement/position": "m",
    "measurement/specific_force": "m/s²",
    "measurement/angular_rate": "rad/s",
    "measurement/quaternion": "",
    "error/position": "m",
    "error/attitude_estimate": "rad",
    "error/tilt_estimate": "rad",
    "error/gyro_bias_estimate": "rad/s",
    "rotor/command": "N",
    "rotor/force": "N",
    "rotor/speed": "rad/s",
    "disturbance/force": "N",
    "disturbance/torque": "N m",
    "plant/gyroscopic_torque": "N m",
    "truth/airspeed": "m/s",
    "disturbance/wind": "m/s",
    "aero/force": "N",
    "aero/torque": "N m",
    "controller/v": "m/s",
    "controller/U": "m/s²",
    "controller/attitude_desired": "rad",
    "controller/attitude_commanded": "rad",
    "controller/attitude_error": "rad",
    "controller/rate_error": "rad/s",
    "controller/thrust": "N",
    "controller/torque": "N m",
    "controller/force_unsaturated": "N",
    "controller/barrier_margin": "",
    "estimator/quaternion": "",
    "estimator/euler": "rad",
    "estimator/gyro_bias": "rad/s",
    "estimator/innovation": "m",
}
FLAGS = ("rotor/saturated", "controller/saturated", "controller/guard")
"""0/1 series; drawn with distinct colours and widths so that coinciding flags stay visible."""

_FLAG_STYLE: dict[str, tuple[Color, float]] = {
    "controller/guard": ((150, 80, 190), 6.0),  # widest, drawn under the others
    "controller/saturated": ((230, 150, 0), 3.5),
    "rotor/saturated": ((228, 26, 28), 1.5),
}
_SCALAR_STYLE: dict[str, Color] = {
    "controller/V_p": ACTUAL_COLOR,
    "controller/V_att": COMMANDED_COLOR,
    "controller/V_p_potential": (0, 170, 170),
    "controller/thrust": (40, 40, 40),
    "error/tilt_estimate": DESIRED_COLOR,
}
_QUALIFIED_ROOTS = ("truth", "reference", "measurement", "error", "estimator")
AGGREGATION = rr.components.AggregationPolicy.MinMax
"""Zoomed-out plots draw each pixel column's min and max: a 0.1 m/s peak of a 40 s run stays
visible (the viewer's default averaging flattens it)."""


def unit(key: str) -> str | None:
    """The unit of a series (``""``: dimensionless), or None when unknown or a flag."""
    return UNITS.get(key)


def _with_unit(name: str, key: str) -> str:
    u = unit(key)
    return f"{name} [{u}]" if u else name


def _component_names(key: str, k: int) -> list[str]:
    """Legend names: component, source and unit, e.g. ``x (reference) [m]``."""
    parts = key.split("/")
    leaf = parts[-1]
    if k == 1:
        if key in FLAGS:
            return [f"{key} (0/1)"]
        return [
            _with_unit(leaf if len(parts) == 1 or parts[0] not in _QUALIFIED_ROOTS else key, key)
        ]
    qualifier = parts[0] if parts[0] in _QUALIFIED_ROOTS and len(parts) > 1 else leaf
    return [_with_unit(f"{c} ({qualifier})", key) for c in _components(key, k)]


def _components(key: str, k: int) -> list[str]:
    """Component names of a k-column series, guessed from its key (generic ``leaf[i]``)."""
    leaf = key.split("/")[-1].lower()
    root = key.split("/")[0].lower()
    if k == 4 and "quat" in leaf:
        return ["w", "x", "y", "z"]
    if k == 3 and ("euler" in leaf or "attitude" in leaf):
        return ["roll", "pitch", "yaw"]
    if k == 3 and ("angular" in leaf or "rate" in leaf or leaf == "omega" or "bias" in leaf):
        return ["p", "q", "r"]
    if k == 2 and ("barrier" in leaf or "tilt" in leaf):
        return ["roll", "pitch"]
    if root == "rotor" or "rotor" in leaf or k == 4:  # 4 columns that are not a quaternion
        return [f"r{i + 1}" for i in range(k)]
    if k == 3:
        return ["x", "y", "z"]
    return [f"{leaf}[{i}]" for i in range(k)]


def _component_colors(key: str, k: int) -> list[Color]:
    if k == 1 and key in _FLAG_STYLE:
        return [_FLAG_STYLE[key][0]]
    if k == 1 and key in _SCALAR_STYLE:
        return [_SCALAR_STYLE[key]]
    leaf = key.split("/")[-1]
    root = key.split("/")[0]
    base = _PALETTE[np.arange(k) % len(_PALETTE)]
    if k == 4 and "quat" in leaf:  # w gets the 4th colour so x, y, z match positions
        base = _PALETTE[[3, 0, 1, 2]]
    if root == "reference" or "desired" in leaf:
        base = base + (255.0 - base) * 0.5  # lighter
    elif "command" in leaf:
        base = base * 0.55  # darker
    return [(round(r), round(g), round(b)) for r, g, b in base]


ROTOR_WIDTHS = (4.0, 3.0, 2.0, 1.2)
"""Rotor lines r1..r4 get decreasing widths: rotors that coincide (r1 = r3 and r2 = r4 in a pure
yaw manoeuvre) show as nested stripes instead of one colour hiding the other."""


def rotor_widths(k: int) -> list[float]:
    return [ROTOR_WIDTHS[i] if i < len(ROTOR_WIDTHS) else 1.0 for i in range(k)]


def _component_widths(key: str, k: int) -> list[float]:
    if k == 1 and key in _FLAG_STYLE:
        return [_FLAG_STYLE[key][1]]
    if key == "rotor/command":
        return [1.0] * k  # thin and dark over the force it is compared with
    if key.startswith("rotor/") or key == "controller/force_unsaturated":
        return rotor_widths(k)
    return [1.5] * k


def series_lines(key: str, k: int) -> rr.SeriesLines:
    """The static ``rr.SeriesLines`` of a recorded series of ``k`` columns."""
    return rr.SeriesLines(
        names=_component_names(key, k),
        colors=_component_colors(key, k),
        widths=_component_widths(key, k),
        aggregation_policy=AGGREGATION,
    )


# --- 3D scene -------------------------------------------------------------------------------------

ACTUAL_PATH_RADIUS_M = 0.006
DESIRED_PATH_RADIUS_M = 0.0025
DESIRED_BEAD_RADIUS_M = 0.011  # beads stick out of the actual path where the two coincide
DESIRED_BEAD_SPACING_M = 0.04
_MAX_BEADS = 400
BODY_AXIS_RADIUS_M = 0.008
_AXIS_COLORS = [(228, 26, 28), (55, 160, 60), (40, 100, 220)]  # body x, y, z


def actual_path(points: np.ndarray) -> rr.LineStrips3D:
    """The flown path: thin, opaque, blue (paper fig. 9)."""
    return rr.LineStrips3D([points], colors=[ACTUAL_COLOR], radii=[ACTUAL_PATH_RADIUS_M])


def desired_path(points: np.ndarray) -> rr.LineStrips3D:
    """The reference path: a thin red line (its beads: :func:`desired_beads`)."""
    return rr.LineStrips3D([points], colors=[DESIRED_COLOR], radii=[DESIRED_PATH_RADIUS_M])


def desired_beads(points: np.ndarray) -> rr.Points3D:
    """Red beads along the reference path, equally spaced in arc length (a dashed look).

    Wider than the actual path, so that both show where the vehicle flies on its reference.
    """
    p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    if p.shape[0] < 2:
        return rr.Points3D(p, colors=[DESIRED_COLOR], radii=[DESIRED_BEAD_RADIUS_M])
    s = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(p, axis=0), axis=1))]
    spacing = max(DESIRED_BEAD_SPACING_M, s[-1] / _MAX_BEADS)
    at = np.arange(0.0, s[-1] + 1e-12, spacing) if s[-1] > 0 else np.zeros(1)
    beads = np.column_stack([np.interp(at, s, p[:, i]) for i in range(3)])
    return rr.Points3D(beads, colors=[DESIRED_COLOR], radii=[DESIRED_BEAD_RADIUS_M])


def body_axes(arm_m: float) -> rr.Arrows3D:
    """Body axes x (red), y (green), z (blue) as arrows 1.4 arm lengths long."""
    length = 1.4 * arm_m
    return rr.Arrows3D(
        origins=np.zeros((3, 3)),
        vectors=np.eye(3) * length,
        colors=_AXIS_COLORS,
        radii=[BODY_AXIS_RADIUS_M] * 3,
        labels=["x_b", "y_b", "z_b"],
        show_labels=False,
    )
