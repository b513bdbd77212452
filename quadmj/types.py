"""The values that cross the boundary between the simulator and a controller.

Everything here is a plain tuple of Python floats: cheap to build every physics step, immutable,
and impossible to confuse with simulator state. Frames and units are fixed:

* world frame W: z up, gravity ``-g e3``; body frame B: x forward, y left, z up (along thrust).
* quaternions are **w, x, y, z** (MuJoCo's order), unit norm, body -> world.
"""

from __future__ import annotations

from typing import NamedTuple

Vec3 = tuple[float, float, float]
Quat = tuple[float, float, float, float]


class Measurement(NamedTuple):
    """What a controller may see at one tick, as the sensor layer produced it (noise included).

    The three sensors of a real vehicle and nothing else: there is deliberately no velocity and
    no attitude field. The attitude is estimated on board from these (quadmj.estimation); the
    true attitude and velocity reach a controller only through an enabled :class:`Oracle`.

    Attributes:
      t: simulation time of the tick [s].
      position: position of the IMU site in W [m].
      specific_force: accelerometer, proper acceleration in B [m/s^2] (+g e3 at hover).
      angular_rate: gyro, body rates (p, q, r) in B [rad/s].
    """

    t: float
    position: Vec3
    specific_force: Vec3
    angular_rate: Vec3


class Reference(NamedTuple):
    """The desired flat output at one instant, with analytic derivatives.

    Attributes:
      position: desired position in W [m].
      velocity: its first derivative [m/s].
      acceleration: second derivative [m/s^2].
      jerk: third derivative [m/s^3].
      yaw: desired heading psi_d [rad].
      yaw_rate: its derivative [rad/s] (0 across a step; the step itself is not differentiable).
    """

    position: Vec3
    velocity: Vec3
    acceleration: Vec3
    jerk: Vec3
    yaw: float
    yaw_rate: float


class Oracle(NamedTuple):
    """Ground truth that only an explicitly enabled oracle channel delivers (see controllers.base).

    The run loop fills both fields every tick when any channel is enabled; a controller reads
    only the channels the scenario enabled (``controller.oracle``), and every result of such a
    run lists them in ``oracle_channels``.

    Attributes:
      velocity: true linear velocity of the centre of mass in W [m/s] (channel ``velocity``).
      attitude: true attitude, body -> world, (w, x, y, z) (channel ``attitude``).
    """

    velocity: Vec3
    attitude: Quat
