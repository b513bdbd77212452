"""The recorded episode: what one run produced, as float64 arrays, one row per physics step.

The run loop fills an :class:`Episode`; metrics, recordings and comparisons read it. Series are
keyed by a slash path that doubles as the Rerun entity path of the recording (see
``docs/recording.md``). Standard keys (shape ``(N,)`` or ``(N, k)``):

========================  ======  ==========================================================
key                       shape   meaning
========================  ======  ==========================================================
truth/position            (N,3)   true CoM position in W [m] (never fed to a controller)
truth/velocity            (N,3)   true CoM velocity in W [m/s]
truth/quaternion          (N,4)   true attitude, body -> world, w x y z
truth/euler               (N,3)   true Z-Y-X Euler angles (roll, pitch, yaw) [rad]
truth/angular_velocity    (N,3)   true body rates in B [rad/s]
reference/position        (N,3)   desired position [m]
reference/velocity        (N,3)   desired velocity [m/s]
reference/acceleration    (N,3)   desired acceleration [m/s^2]
reference/yaw             (N,)    desired yaw (raw) [rad]
measurement/position      (N,3)   what the controller saw [m]
measurement/specific_force (N,3)  accelerometer as seen [m/s^2]
measurement/angular_rate  (N,3)   gyro as seen [rad/s]
error/position            (N,3)   truth/position - reference/position [m]
estimator/quaternion      (N,4)   the onboard attitude estimate, w x y z (quadmj.estimation)
estimator/euler           (N,3)   its Z-Y-X Euler angles [rad]
estimator/gyro_bias       (N,3)   its gyro-bias estimate [rad/s]
estimator/innovation      (N,3)   its position innovation p_m - p_hat [m]
truth/gyro_bias           (N,3)   the true gyro bias of the sensor layer [rad/s]
error/attitude_estimate   (N,3)   wrapped estimate - truth, roll pitch yaw [rad]
error/tilt_estimate       (N,)    angle between estimated and true vertical in B [rad]
error/gyro_bias_estimate  (N,3)   estimator/gyro_bias - truth/gyro_bias [rad/s]
rotor/command             (N,4)   thrust commands from the controller [N]
rotor/force               (N,4)   thrust actually produced (after limits and motor lag) [N]
rotor/speed               (N,4)   rotor speeds sqrt(f/k) [rad/s]
rotor/saturated           (N,)    1 where a command was outside the rotor limits, else 0
disturbance/force         (N,3)   external force applied in W [N]
disturbance/torque        (N,3)   external torque applied in W [N m]
plant/gyroscopic_torque   (N,3)   rotor gyroscopic torque applied in B [N m]
truth/airspeed            (N,3)   with an air model only: v_a = R^T (v - wind), B [m/s]
disturbance/wind          (N,3)   with an air model only: the air's velocity, W [m/s]
aero/force                (N,3)   with an air model only: aerodynamic force, B [N]
aero/torque               (N,3)   with an air model only: aerodynamic moment, B [N m]
controller/<signal>       (N,k)   the controller's own internal signals (see its docs)
========================  ======  ==========================================================

Row i holds the state at time ``t[i]`` (before the physics step from ``t[i]`` to ``t[i] + dt``)
together with the command computed from that state and held over the step.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np


@dataclass
class Episode:
    """A finished (or early-stopped) run.

    Attributes:
      name: scenario name.
      t: sample times [s], shape (N,).
      series: key -> float64 array with N rows (see the module docstring).
      meta: JSON-serialisable facts about the run: resolved scenario, seed, versions,
        termination, metrics, controller name, barrier widths, rotor limits ...
    """

    name: str
    t: np.ndarray
    series: dict[str, np.ndarray] = field(default_factory=dict)
    meta: dict[str, Any] = field(default_factory=dict)

    def __len__(self) -> int:
        return int(self.t.shape[0])

    def __getitem__(self, key: str) -> np.ndarray:
        return self.series[key]

    def __contains__(self, key: object) -> bool:
        return key in self.series
