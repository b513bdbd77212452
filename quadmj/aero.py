"""The air: rotor drag, induced inflow, translational lift, blade flapping, frame drag, ground
effect (AERO_SPEC sections 2 and 3), as pure functions of floats.

Frames and symbols as in ``/work/shared/AERO_SPEC.md`` (CONTROL_SPEC's): ``R`` body -> world
(from the unit quaternion w x y z), ``Omega`` the body rates (B), ``v`` the CoM velocity (W),
``w_air`` the wind (W). The body airspeed is ``v_a = R^T (v - w_air)``, the local airspeed at
rotor hub i ``u_i = v_a + Omega x r_i`` (B). Per rotor, spinning at ``w_i >= 0`` with the thrust
``T_i = k w_i^2`` along e3:

=====================  ==================================================  ====================
term                   force / moment on the body (B)                      coefficient
=====================  ==================================================  ====================
translational lift     ``+ k_h (u_ix^2 + u_iy^2) e3``                      ``translational_lift``
rotor drag, inflow     ``H_i = - w_i diag(k_d, k_d, k_z) u_i``             ``rotor_drag``,
                                                                           ``induced_inflow``
blade flapping         ``M_flap,i = - k_flap w_i (u_i x e3)``              ``flapping``
ground effect          ``(rho(z_i) - 1) T_i e3``                           ``rotor_radius``
frame drag (at CoM)    ``D_f = - |v_a| diag(C_D) v_a``                     ``frame_drag``
=====================  ==================================================  ====================

The force of each rotor term acts at its hub, so it also adds ``r_i x F_i`` to the moment.
:func:`body_wrench` returns the sum of these terms only: the vacuum thrust ``k w_i^2 e3`` and the
reaction torque ``s_i c w_i^2 e3`` are MuJoCo's thrust actuators (``assets/*.xml``), unchanged.

Ground effect (Cheeseman & Bennett 1955, per rotor): ``rho(z) = T_IGE / T_OGE =
1 / (1 - (R_r / (4 z))^2)`` with ``z`` the hub's height above the floor (the plane z = 0 of the
shipped scene). It diverges at ``z = R_r / 4``; quadmj caps it at the height
:data:`GROUND_EFFECT_MIN_HEIGHT` ``R_r`` (``z`` is taken as at least ``R_r / 2``), i.e.
``rho <= 4/3`` (:data:`GROUND_EFFECT_CAP`): the ratio multirotor measurements reach with the
rotors half a radius above the floor (Sanchez-Cuevas, Heredia, Ollero 2017, Fig. 6, measure
about 1.3 to 1.4 there; their fitted multirotor form is not offered here). The vehicle's rotors
are assumed to spin about e3 (every bundled vehicle's do; :func:`check_rotor_axes`).

All functions take and return plain floats and tuples (no numpy): the plant evaluates the wrench
once per physics step, and for four rotors ``math`` is several times cheaper than numpy.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

from quadmj.types import Quat, Vec3

__all__ = [
    "AERO_NUMERICS",
    "GROUND_EFFECT_CAP",
    "GROUND_EFFECT_MIN_HEIGHT",
    "AeroOverrides",
    "AeroParams",
    "airspeed_body",
    "body_wrench",
    "flapping_moment",
    "frame_drag",
    "ground_effect_ratio",
    "h_force",
    "local_airspeed",
    "translational_lift",
]

AERO_NUMERICS: tuple[str, ...] = (
    "rotor_drag",
    "induced_inflow",
    "translational_lift",
    "flapping",
    "frame_drag",
)
"""The MJCF ``<numeric>`` names of the coefficients (= the ``plant.aerodynamics`` keys)."""

GROUND_EFFECT_MIN_HEIGHT = 0.5
"""The hub height, in rotor radii, below which the ground-effect ratio is held (the cap)."""

GROUND_EFFECT_CAP = 1.0 / (1.0 - (1.0 / (4.0 * GROUND_EFFECT_MIN_HEIGHT)) ** 2)
"""The largest ground-effect thrust ratio: ``rho(R_r / 2) = 4/3``."""


@dataclass(frozen=True, slots=True)
class AeroParams:
    """The aerodynamic coefficients of a vehicle (AERO_SPEC 2, 3); zero switches a term off.

    Attributes:
      rotor_drag: k_d [kg/rad] = N / ((rad/s) (m/s)), the in-plane H force.
      induced_inflow: k_z [kg/rad], the same along the rotor axis.
      translational_lift: k_h [kg/m].
      flapping: k_flap [kg m/rad].
      frame_drag: C_D along body x, y, z [N/(m/s)^2].
      rotor_radius: R_r [m] for the ground effect; 0 switches it off.
    """

    rotor_drag: float = 0.0
    induced_inflow: float = 0.0
    translational_lift: float = 0.0
    flapping: float = 0.0
    frame_drag: Vec3 = (0.0, 0.0, 0.0)
    rotor_radius: float = 0.0

    @property
    def active(self) -> bool:
        """True when any term is on (the air then reaches the vehicle)."""
        return any(
            (
                self.rotor_drag,
                self.induced_inflow,
                self.translational_lift,
                self.flapping,
                *self.frame_drag,
                self.rotor_radius,
            )
        )


def airspeed_body(quat: Quat, velocity: Vec3, wind: Vec3) -> Vec3:
    """``v_a = R^T (v - w_air)``: the CoM's airspeed in body axes [m/s].

    Args:
      quat: attitude, unit quaternion (w, x, y, z), body -> world.
      velocity: CoM velocity in W [m/s].
      wind: the air's velocity in W [m/s].
    """
    w, x, y, z = quat
    ax, ay, az = velocity[0] - wind[0], velocity[1] - wind[1], velocity[2] - wind[2]
    # columns of R = rows of R^T
    return (
        (1.0 - 2.0 * (y * y + z * z)) * ax
        + 2.0 * (x * y + w * z) * ay
        + 2.0 * (x * z - w * y) * az,
        2.0 * (x * y - w * z) * ax
        + (1.0 - 2.0 * (x * x + z * z)) * ay
        + 2.0 * (y * z + w * x) * az,
        2.0 * (x * z + w * y) * ax
        + 2.0 * (y * z - w * x) * ay
        + (1.0 - 2.0 * (x * x + y * y)) * az,
    )


def local_airspeed(v_a: Vec3, omega: Vec3, r: Vec3) -> Vec3:
    """``u_i = v_a + Omega x r_i``: the airspeed at a rotor hub, body axes [m/s]."""
    p, q, s = omega
    rx, ry, rz = r
    return (v_a[0] + q * rz - s * ry, v_a[1] + s * rx - p * rz, v_a[2] + p * ry - q * rx)


def h_force(speed: float, u: Vec3, k_d: float, k_z: float) -> Vec3:
    """Rotor drag and induced inflow ``H_i = - w_i diag(k_d, k_d, k_z) u_i`` [N], body axes."""
    return (-speed * k_d * u[0], -speed * k_d * u[1], -speed * k_z * u[2])


def translational_lift(u: Vec3, k_h: float) -> float:
    """The thrust added by edgewise flow, ``k_h (u_x^2 + u_y^2)`` [N] along e3."""
    return k_h * (u[0] * u[0] + u[1] * u[1])


def flapping_moment(speed: float, u: Vec3, k_flap: float) -> Vec3:
    """Blade flapping ``- k_flap w_i (u_i x e3)`` [N m], body axes (``u x e3 = (u_y, -u_x, 0)``)."""
    return (-k_flap * speed * u[1], k_flap * speed * u[0], 0.0)


def frame_drag(v_a: Vec3, c_d: Vec3) -> Vec3:
    """Parasitic drag of the airframe at the CoM, ``- |v_a| diag(C_D) v_a`` [N], body axes."""
    n = math.sqrt(v_a[0] * v_a[0] + v_a[1] * v_a[1] + v_a[2] * v_a[2])
    return (-n * c_d[0] * v_a[0], -n * c_d[1] * v_a[1], -n * c_d[2] * v_a[2])


def ground_effect_ratio(height: float, rotor_radius: float) -> float:
    """Cheeseman & Bennett's ``T_IGE / T_OGE = 1 / (1 - (R_r / (4 z))^2)``, capped (module doc).

    Args:
      height: the hub's height z above the floor [m] (any value: below ``R_r / 2``, including
        under the floor, the ratio is the cap :data:`GROUND_EFFECT_CAP`).
      rotor_radius: R_r [m], > 0.
    """
    z = max(height, GROUND_EFFECT_MIN_HEIGHT * rotor_radius)
    a = rotor_radius / (4.0 * z)
    return 1.0 / (1.0 - a * a)


def body_wrench(
    p: AeroParams,
    rotor_positions: Sequence[Vec3],
    quat: Quat,
    position: Vec3,
    velocity: Vec3,
    omega: Vec3,
    wind: Vec3,
    speeds: Sequence[float],
    thrusts: Sequence[float],
) -> tuple[Vec3, Vec3, Vec3]:
    """The aerodynamic wrench on the body beyond the vacuum thrust and reaction torque.

    Args:
      p: the coefficients.
      rotor_positions: hub r_i of each rotor relative to the CoM, body axes [m].
      quat: attitude (w, x, y, z), body -> world.
      position: CoM position in W [m] (the floor is the plane z = 0).
      velocity: CoM velocity in W [m/s].
      omega: body rates (B) [rad/s].
      wind: the air's velocity in W [m/s].
      speeds: rotor speeds w_i >= 0 [rad/s].
      thrusts: the vacuum thrusts T_i = k w_i^2 [N] (for the ground effect).

    Returns:
      ``(F_B, M_B, v_a)``: force [N] and moment about the CoM [N m] in body axes, and the body
      airspeed [m/s] they were computed at.
    """
    v_a = airspeed_body(quat, velocity, wind)
    k_d, k_z, k_h, k_f = p.rotor_drag, p.induced_inflow, p.translational_lift, p.flapping
    r_r = p.rotor_radius
    if r_r:
        w, x, y, _ = quat
        r20, r21 = 2.0 * (x * quat[3] - w * y), 2.0 * (y * quat[3] + w * x)
        r22 = 1.0 - 2.0 * (x * x + y * y)
    fx = fy = fz = mx = my = mz = 0.0
    vx, vy, vz = v_a
    wp, wq, wr = omega
    for r, speed, thrust in zip(rotor_positions, speeds, thrusts, strict=True):
        rx, ry, rz = r
        ux = vx + wq * rz - wr * ry
        uy = vy + wr * rx - wp * rz
        uz = vz + wp * ry - wq * rx
        gx = -speed * k_d * ux
        gy = -speed * k_d * uy
        gz = -speed * k_z * uz + k_h * (ux * ux + uy * uy)
        if r_r:
            gz += (ground_effect_ratio(position[2] + r20 * rx + r21 * ry + r22 * rz, r_r) - 1.0) * (
                thrust
            )
        fx += gx
        fy += gy
        fz += gz
        mx += ry * gz - rz * gy - k_f * speed * uy
        my += rz * gx - rx * gz + k_f * speed * ux
        mz += rx * gy - ry * gx
    c = p.frame_drag
    if c[0] or c[1] or c[2]:
        n = math.sqrt(vx * vx + vy * vy + vz * vz)
        fx -= n * c[0] * vx
        fy -= n * c[1] * vy
        fz -= n * c[2] * vz
    return (fx, fy, fz), (mx, my, mz), v_a


@dataclass(frozen=True, slots=True)
class AeroOverrides:
    """A scenario's ``plant.aerodynamics`` (quadmj.scenario): None keeps the vehicle's value.

    Attributes:
      rotor_drag, induced_inflow, translational_lift, flapping: the coefficients of
        :class:`AeroParams` (>= 0), or None.
      frame_drag: C_D (x, y, z) (>= 0), or None.
      ground_effect: True/False switches the ground effect on (it needs the vehicle's
        ``rotor_radius``) or off; None keeps it as the vehicle has it (on with a rotor radius).
      off: ``plant.aerodynamics: off``: every term off, whatever the vehicle's numerics.
    """

    rotor_drag: float | None = None
    induced_inflow: float | None = None
    translational_lift: float | None = None
    flapping: float | None = None
    frame_drag: Vec3 | None = None
    ground_effect: bool | None = None
    off: bool = False

    def coefficients(self) -> list[tuple[str, tuple[float, ...]]]:
        """The coefficients set, as (numeric name, data) pairs."""
        out: list[tuple[str, tuple[float, ...]]] = []
        for name in AERO_NUMERICS:
            value = getattr(self, name)
            if value is not None:
                out.append((name, tuple(value) if isinstance(value, tuple) else (value,)))
        return out

    def to_data(self) -> str | dict[str, object]:
        """The scenario form: ``"off"`` or the keys set (lists for vectors)."""
        if self.off:
            return "off"
        out: dict[str, object] = {}
        for name in (*AERO_NUMERICS, "ground_effect"):
            value = getattr(self, name)
            if value is not None:
                out[name] = list(value) if isinstance(value, tuple) else value
        return out


WrenchFn = Callable[..., tuple[float, ...]]


def wrench_function(p: AeroParams, rotor_positions: Sequence[Vec3]) -> WrenchFn:
    """:func:`body_wrench` specialised to one vehicle, for the plant's per-step call.

    The same arithmetic as :func:`body_wrench` (tested to agree to rounding), written for the
    hot path: flat float arguments and result, the four rotors unrolled with their hubs bound as
    constants, the terms whose coefficient is zero skipped, the ground effect inlined.

    Returns:
      ``f(w, x, y, z, pz, vx, vy, vz, p, q, r, wx, wy, wz, s1, s2, s3, s4, t1, t2, t3, t4)``
      (attitude quaternion, CoM height, velocity (W), body rates, wind (W), rotor speeds, vacuum
      thrusts) -> ``(fx, fy, fz, mx, my, mz, vax, vay, vaz)``: force and moment (B), airspeed (B).
    """
    if len(rotor_positions) != 4:
        raise ValueError("wrench_function is written for four rotors")
    (r1x, r1y, r1z), (r2x, r2y, r2z), (r3x, r3y, r3z), (r4x, r4y, r4z) = (
        tuple(float(c) for c in r) for r in rotor_positions
    )
    k_d, k_z, k_h, k_f = p.rotor_drag, p.induced_inflow, p.translational_lift, p.flapping
    cdx, cdy, cdz = p.frame_drag
    frame = bool(cdx or cdy or cdz)
    radius = p.rotor_radius
    z_min = GROUND_EFFECT_MIN_HEIGHT * radius
    a_ge = radius / 4.0
    sqrt = math.sqrt

    def f(
        w: float, x: float, y: float, z: float, pz: float,
        vx: float, vy: float, vz: float, p_: float, q: float, r: float,
        wx: float, wy: float, wz: float,
        s1: float, s2: float, s3: float, s4: float,
        t1: float, t2: float, t3: float, t4: float,
    ) -> tuple[float, ...]:  # fmt: skip
        ax, ay, az = vx - wx, vy - wy, vz - wz
        r20 = 2.0 * (x * z - w * y)
        r21 = 2.0 * (y * z + w * x)
        r22 = 1.0 - 2.0 * (x * x + y * y)
        vax = (1.0 - 2.0 * (y * y + z * z)) * ax + 2.0 * (x * y + w * z) * ay + r20 * az
        vay = 2.0 * (x * y - w * z) * ax + (1.0 - 2.0 * (x * x + z * z)) * ay + r21 * az
        vaz = 2.0 * (x * z + w * y) * ax + 2.0 * (y * z - w * x) * ay + r22 * az
        fx = fy = fz = mx = my = mz = 0.0
        # rotor 1: u = v_a + Omega x r, H = -s diag(k_d, k_d, k_z) u, lift, ground effect
        ux = vax + q * r1z - r * r1y
        uy = vay + r * r1x - p_ * r1z
        uz = vaz + p_ * r1y - q * r1x
        gx = -s1 * k_d * ux
        gy = -s1 * k_d * uy
        gz = k_h * (ux * ux + uy * uy) - s1 * k_z * uz
        if radius:
            h = pz + r20 * r1x + r21 * r1y + r22 * r1z
            a = a_ge / (h if h > z_min else z_min)
            gz += (1.0 / (1.0 - a * a) - 1.0) * t1
        fx += gx
        fy += gy
        fz += gz
        mx += r1y * gz - r1z * gy - k_f * s1 * uy
        my += r1z * gx - r1x * gz + k_f * s1 * ux
        mz += r1x * gy - r1y * gx
        # rotor 2: u = v_a + Omega x r, H = -s diag(k_d, k_d, k_z) u, lift, ground effect
        ux = vax + q * r2z - r * r2y
        uy = vay + r * r2x - p_ * r2z
        uz = vaz + p_ * r2y - q * r2x
        gx = -s2 * k_d * ux
        gy = -s2 * k_d * uy
        gz = k_h * (ux * ux + uy * uy) - s2 * k_z * uz
        if radius:
            h = pz + r20 * r2x + r21 * r2y + r22 * r2z
            a = a_ge / (h if h > z_min else z_min)
            gz += (1.0 / (1.0 - a * a) - 1.0) * t2
        fx += gx
        fy += gy
        fz += gz
        mx += r2y * gz - r2z * gy - k_f * s2 * uy
        my += r2z * gx - r2x * gz + k_f * s2 * ux
        mz += r2x * gy - r2y * gx
        # rotor 3: u = v_a + Omega x r, H = -s diag(k_d, k_d, k_z) u, lift, ground effect
        ux = vax + q * r3z - r * r3y
        uy = vay + r * r3x - p_ * r3z
        uz = vaz + p_ * r3y - q * r3x
        gx = -s3 * k_d * ux
        gy = -s3 * k_d * uy
        gz = k_h * (ux * ux + uy * uy) - s3 * k_z * uz
        if radius:
            h = pz + r20 * r3x + r21 * r3y + r22 * r3z
            a = a_ge / (h if h > z_min else z_min)
            gz += (1.0 / (1.0 - a * a) - 1.0) * t3
        fx += gx
        fy += gy
        fz += gz
        mx += r3y * gz - r3z * gy - k_f * s3 * uy
        my += r3z * gx - r3x * gz + k_f * s3 * ux
        mz += r3x * gy - r3y * gx
        # rotor 4: u = v_a + Omega x r, H = -s diag(k_d, k_d, k_z) u, lift, ground effect
        ux = vax + q * r4z - r * r4y
        uy = vay + r * r4x - p_ * r4z
        uz = vaz + p_ * r4y - q * r4x
        gx = -s4 * k_d * ux
        gy = -s4 * k_d * uy
        gz = k_h * (ux * ux + uy * uy) - s4 * k_z * uz
        if radius:
            h = pz + r20 * r4x + r21 * r4y + r22 * r4z
            a = a_ge / (h if h > z_min else z_min)
            gz += (1.0 / (1.0 - a * a) - 1.0) * t4
        fx += gx
        fy += gy
        fz += gz
        mx += r4y * gz - r4z * gy - k_f * s4 * uy
        my += r4z * gx - r4x * gz + k_f * s4 * ux
        mz += r4x * gy - r4y * gx
        if frame:
            n = sqrt(vax * vax + vay * vay + vaz * vaz)
            fx -= n * cdx * vax
            fy -= n * cdy * vay
            fz -= n * cdz * vaz
        return (fx, fy, fz, mx, my, mz, vax, vay, vaz)

    return f
