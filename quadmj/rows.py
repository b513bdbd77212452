"""The run loop's row buffer: the columns of one row, in order (one source for every user).

Row i of a run is packed straight from the step's floats into one preallocated float64 chunk
(:func:`quadmj.simulate.run`): first the columns of :data:`ROW_LAYOUT`, then the controller's
signals (``Controller.tick_signals``). The run turns a chunk of rows into episode series
(``quadmj.simulate``); the pre-flight checks size an episode by its row width
(``quadmj.preflight.estimate``). Plain data, no imports: both sit above it.
"""

from __future__ import annotations

from collections.abc import Iterable

__all__ = ["AIR_LAYOUT", "AIR_WIDTH", "ROW_LAYOUT", "ROW_WIDTH", "row_width"]

ROW_LAYOUT: tuple[tuple[str, int], ...] = (
    ("truth/position", 3),  # qpos of the free joint ...
    ("truth/quaternion", 4),
    ("truth/velocity", 3),  # ... and its qvel
    ("truth/angular_velocity", 3),
    ("reference/position", 3),
    ("reference/velocity", 3),
    ("reference/acceleration", 3),
    ("reference/yaw", 1),
    ("measurement/position", 3),
    ("measurement/specific_force", 3),
    ("measurement/angular_rate", 3),
    ("estimator/quaternion", 4),
    ("estimator/gyro_bias", 3),
    ("estimator/innovation", 3),
    ("truth/gyro_bias", 3),  # in the gyro sample of the last controller tick
    ("_tick/quaternion", 4),  # truth at the last controller tick (not a series: for the errors)
    ("rotor/command", 4),
    ("rotor/force", 4),
    ("disturbance/force", 3),
    ("disturbance/torque", 3),
    ("plant/gyroscopic_torque", 3),
)
"""(column group, floats) of a row before the controller's signals, in buffer order."""

ROW_WIDTH = sum(k for _, k in ROW_LAYOUT)
"""Floats of a row before the controller's signals."""


AIR_LAYOUT: tuple[tuple[str, int], ...] = (
    ("truth/airspeed", 3),  # v_a = R^T (v - w_air), body axes (quadmj.aero)
    ("disturbance/wind", 3),  # the air's velocity, W
    ("aero/force", 3),  # the aerodynamic force beyond the vacuum thrust, body axes
    ("aero/torque", 3),  # ... and moment about the CoM, body axes
)
"""Columns after the controller's signals when the plant has an air model
(``Plant.air_row``, in this order); none otherwise."""

AIR_WIDTH = sum(k for _, k in AIR_LAYOUT)
"""Floats of a row's air columns."""


def row_width(signal_sizes: Iterable[int], air: bool = False) -> int:
    """Floats of one row for a controller whose signals have these sizes (``air``: the plant
    has an air model, :data:`AIR_LAYOUT`)."""
    return ROW_WIDTH + sum(signal_sizes) + (AIR_WIDTH if air else 0)
