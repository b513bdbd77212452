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
from typing import Any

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


# --------------------------------------------------------------------------------------------
# The per-step wrench, specialised to one vehicle (the plant's hot path)
# --------------------------------------------------------------------------------------------
#
# The specialised function is generated as Python source from the vehicle's constants: its
# hubs and coefficients become literals (``repr`` of a float reads back the same float) and
# every product with a constant 0.0 is left out, with its sum. This is exact, not merely close:
# for finite inputs such a product is +-0.0, and ``a +- (+-0.0)`` is ``a`` for any ``a`` other
# than -0.0. The one case where a dropped zero could matter, a sum that is -0.0, cannot reach
# a result: the six wrench sums start from the literal 0.0 (and a sum that starts from +0.0 is
# never -0.0 in round-to-nearest), and every other sum whose sign of zero could change (the
# local airspeeds u_i) only enters products that feed those sums. Every operation left keeps
# the order and grouping of the general form (tests/test_aero.py holds the two equal with ``==``
# on random states, zeros included), so a vehicle's results do not move by a bit.


def _prod(*factors: float | str) -> str | None:
    """``a * b * ...`` (left to right), or None when a factor is the constant 0.0."""
    if any(isinstance(f, float) and f == 0.0 for f in factors):
        return None
    return " * ".join(repr(f) if isinstance(f, float) else f for f in factors)


def _neg_prod(*factors: float | str) -> str | None:
    """``-(a * b * ...)`` with the sign taken into the first constant factor instead of a
    negation of its own: flipping one factor's sign flips the product's exactly (the sign of
    a product is that of its factors; its magnitude does not depend on them), zeros included."""
    for k, f in enumerate(factors):
        if isinstance(f, float):
            return _prod(*factors[:k], -f, *factors[k + 1 :])
    body = _prod(*factors)
    return None if body is None else f"-({body})"


Term = tuple[float | str, ...] | None
"""A product's factors, or None for a term that is not there."""


def _chain(first: str | None, *terms: tuple[str, Term]) -> str | None:
    """``first +- t1 +- t2 ...`` (left to right, each ``t`` the product of its factors) without
    the zero parts; None if all are. A leading ``-t`` is written as :func:`_neg_prod`."""
    out = first
    for sign, factors in terms:
        if factors is None:
            continue
        t = _prod(*factors)
        if t is None:
            continue
        # (a leading minus goes into the product, _neg_prod, not a negation of its own)
        if out is None:
            out = t if sign == "+" else _neg_prod(*factors)
            continue
        out = f"{out} {sign} {t}"
    return out


def _wrench_lines(p: AeroParams, rotor_positions: Sequence[Vec3]) -> list[str]:
    """The statements computing ``fx, fy, fz, mx, my, mz`` (B), ``vax, vay, vaz`` and the
    rotation entries ``R00 .. R22`` from the locals ``w, x, y, z, pz, vx, vy, vz, p_, q, r,
    wx, wy, wz, s1..s4, t1..t4`` (see :func:`wrench_function`)."""
    if len(rotor_positions) != 4:
        raise ValueError("wrench_function is written for four rotors")
    k_d, k_z, k_h, k_f = (float(c) for c in (p.rotor_drag, p.induced_inflow,
                                             p.translational_lift, p.flapping))  # fmt: skip
    cdx, cdy, cdz = (float(c) for c in p.frame_drag)
    radius = float(p.rotor_radius)
    lines = [
        "ax, ay, az = vx - wx, vy - wy, vz - wz",
        # R (body -> world) from the unit quaternion; v_a = R^T (v - w_air)
        "R00 = 1.0 - 2.0 * (y * y + z * z)",
        "R01 = 2.0 * (x * y - w * z)",
        "R02 = 2.0 * (x * z + w * y)",
        "R10 = 2.0 * (x * y + w * z)",
        "R11 = 1.0 - 2.0 * (x * x + z * z)",
        "R12 = 2.0 * (y * z - w * x)",
        "R20 = 2.0 * (x * z - w * y)",
        "R21 = 2.0 * (y * z + w * x)",
        "R22 = 1.0 - 2.0 * (x * x + y * y)",
        "vax = R00 * ax + R10 * ay + R20 * az",
        "vay = R01 * ax + R11 * ay + R21 * az",
        "vaz = R02 * ax + R12 * ay + R22 * az",
    ]
    sums: dict[str, list[str]] = {k: [] for k in ("fx", "fy", "fz", "mx", "my", "mz")}
    need_xy = bool(k_d or k_h or k_f)
    squared: dict[str, str] = {}

    def square(name: str) -> str:
        """``name * name``; computed once for the CoM's airspeed (the hub airspeed of every
        rotor on that axis), whose square the lift of two rotors shares."""
        if not name.startswith("va"):
            return f"{name} * {name}"
        if name not in squared:
            squared[name] = f"{name}2"
            lines.append(f"{name}2 = {name} * {name}")
        return squared[name]

    for i, hub in enumerate(rotor_positions, start=1):
        rx, ry, rz = (float(c) for c in hub)
        s, t = f"s{i}", f"t{i}"
        lines.append(f"# rotor {i} at {(rx, ry, rz)}: u = v_a + Omega x r, H, lift, ground effect")
        u: dict[str, str] = {}
        for axis, expr in (
            ("x", _chain("vax", ("+", ("q", rz)), ("-", ("r", ry)))),
            ("y", _chain("vay", ("+", ("r", rx)), ("-", ("p_", rz)))),
            ("z", _chain("vaz", ("+", ("p_", ry)), ("-", ("q", rx)))),
        ):
            assert expr is not None
            if (axis != "z" and not need_xy) or (axis == "z" and not k_z):
                continue
            name = f"u{axis}{i}"
            if expr == f"va{axis}":  # the hub's airspeed is the CoM's: no new name
                u[axis] = expr
            else:
                lines.append(f"{name} = {expr}")
                u[axis] = name
        ux, uy, uz = u.get("x", ""), u.get("y", ""), u.get("z", "")
        gx = _neg_prod(s, k_d, ux) if k_d else None  # -s k_d u_x
        gy = _neg_prod(s, k_d, uy) if k_d else None
        gz = _chain(
            _prod(k_h, f"({square(ux)} + {square(uy)})") if k_h else None,
            ("-", (s, k_z, uz) if k_z else None),
        )
        for name, expr in ((f"gx{i}", gx), (f"gy{i}", gy)):
            if expr is not None:
                lines.append(f"{name} = {expr}")
        gx = gx and f"gx{i}"
        gy = gy and f"gy{i}"
        if radius:  # Cheeseman & Bennett at the hub's height, capped (ground_effect_ratio)
            h = _chain("pz", ("+", ("R20", rx)), ("+", ("R21", ry)), ("+", ("R22", rz)))
            z_min = GROUND_EFFECT_MIN_HEIGHT * radius
            lines.append(f"h = {h}")
            lines.append(f"a = {radius / 4.0!r} / (h if h > {z_min!r} else {z_min!r})")
            ge = f"(1.0 / (1.0 - a * a) - 1.0) * {t}"
            if gz is not None:
                lines.append(f"gz{i} = {gz}")
            lines.append(f"gz{i} = {ge}" if gz is None else f"gz{i} += {ge}")
            gz = f"gz{i}"
        elif gz is not None:
            lines.append(f"gz{i} = {gz}")
            gz = f"gz{i}"
        for key, g in (("fx", gx), ("fy", gy), ("fz", gz)):
            if g is not None:
                sums[key].append(g)
        # r_i x g_i plus the flapping moment, grouped as the general form groups them
        moments = (
            ("mx", _chain(gz and _prod(ry, gz), ("-", (rz, gy) if gy else None),
                          ("-", (k_f, s, uy) if k_f else None))),
            ("my", _chain(gx and _prod(rz, gx), ("-", (rx, gz) if gz else None),
                          ("+", (k_f, s, ux) if k_f else None))),
            ("mz", _chain(gy and _prod(rx, gy), ("-", (ry, gx) if gx else None))),
        )  # fmt: skip
        for key, m in moments:
            if m is not None:
                sums[key].append(f"({m})")
    for key, terms in sums.items():
        lines.append(f"{key} = " + " + ".join(("0.0", *terms)))
    if cdx or cdy or cdz:  # frame drag at the CoM
        lines.append("n = sqrt(vax * vax + vay * vay + vaz * vaz)")
        for key, c, v in (("fx", cdx, "vax"), ("fy", cdy, "vay"), ("fz", cdz, "vaz")):
            if c:
                lines.append(f"{key} -= n * {c!r} * {v}")
    return lines


_STATE_ARGS = "w, x, y, z, pz, vx, vy, vz, p_, q, r, wx, wy, wz, s1, s2, s3, s4, t1, t2, t3, t4"


def _compile(source: str, name: str) -> Callable[..., Any]:
    namespace: dict[str, Any] = {"sqrt": math.sqrt}
    exec(compile(source, f"<quadmj.aero.{name}>", "exec"), namespace)  # our own generated source
    return namespace[name]


def wrench_function(p: AeroParams, rotor_positions: Sequence[Vec3]) -> WrenchFn:
    """:func:`body_wrench` specialised to one vehicle (generated source, see above).

    The same terms as :func:`body_wrench` (tested to agree to rounding), for the hot path:
    flat float arguments and result, the four rotors unrolled with their hubs and coefficients
    as constants, every product with a zero constant left out (exactly: see the comment above).

    Returns:
      ``f(w, x, y, z, pz, vx, vy, vz, p, q, r, wx, wy, wz, s1, s2, s3, s4, t1, t2, t3, t4)``
      (attitude quaternion, CoM height, velocity (W), body rates, wind (W), rotor speeds, vacuum
      thrusts) -> ``(fx, fy, fz, mx, my, mz, vax, vay, vaz)``: force and moment (B), airspeed (B).
    """
    body = "\n".join("    " + line for line in _wrench_lines(p, rotor_positions))
    return _compile(
        f"def wrench({_STATE_ARGS}):\n{body}\n    return (fx, fy, fz, mx, my, mz, vax, vay, vaz)\n",
        "wrench",
    )


def plant_function(
    p: AeroParams,
    rotor_positions: Sequence[Vec3],
    qpos: Sequence[float],
    velocity: Sequence[float],
    omega: Sequence[float],
    force_out: Any,
    torque_out: Any,
) -> WrenchFn:
    """The plant's per-step air: :func:`wrench_function`'s arithmetic, reading the state and
    writing the wrench itself (one call a step, no argument tuple in between).

    Args:
      p, rotor_positions: as :func:`wrench_function`.
      qpos: the free joint's 7 positions (x, y, z, w, qx, qy, qz), read at each call.
      velocity, omega: the CoM velocity (W) and body rates (B), read at each call.
      force_out: receives ``R F_B`` (W) in items 0..2 (the free joint's linear qfrc_applied).
      torque_out: receives ``tau + M_B`` (B) in items 0..2 (its angular qfrc_applied).

    Returns:
      ``g(wind, s1, s2, s3, s4, t1, t2, t3, t4, tx, ty, tz)`` (wind (W) as a 3-tuple, rotor
      speeds, vacuum thrusts, the torque ``tau`` (B) already in ``torque_out``'s place, e.g. the
      rotor gyroscopics) -> ``(vax, vay, vaz, wx, wy, wz, fx, fy, fz, mx, my, mz)``.
    """
    body = "\n".join("        " + line for line in _wrench_lines(p, rotor_positions))
    source = f"""
def make(qpos, vel, om, lin, ang):
    def apply(wind, s1, s2, s3, s4, t1, t2, t3, t4, tx, ty, tz):
        _, _, pz, w, x, y, z = qpos
        vx, vy, vz = vel
        p_, q, r = om
        wx, wy, wz = wind
{body}
        lin[0] = R00 * fx + R01 * fy + R02 * fz
        lin[1] = R10 * fx + R11 * fy + R12 * fz
        lin[2] = R20 * fx + R21 * fy + R22 * fz
        ang[0] = tx + mx
        ang[1] = ty + my
        ang[2] = tz + mz
        return (vax, vay, vaz, wx, wy, wz, fx, fy, fz, mx, my, mz)
    return apply
"""
    return _compile(source, "make")(qpos, velocity, omega, force_out, torque_out)
