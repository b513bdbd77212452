"""Control allocation: (T, tau) -> rotor thrusts, with saturation priority, for any layout.

A vehicle's mixing matrix M (rows T, tau_x, tau_y, tau_z, columns f1..f4) comes from its rotor
geometry (:func:`mixing`, from :class:`~quadmj.controllers.base.VehicleParams`): column i is
(a_iz, r_i x a_i + s_i kappa a_i), the collective thrust along zB and the body torque of one
newton on rotor i. :func:`allocator` returns the vehicle's allocation function; it applies M^-1
and, when a rotor would leave [f_min, f_max], the priority thrust > roll/pitch > yaw
(CONTROL_SPEC 6.2), written for a general M (:class:`Allocator`).

The paper's "+" layout keeps its own expression path, :func:`allocate` (CONTROL_SPEC 6.1), the
same floating-point operations as ever, so that every shipped result stays bit-identical;
:func:`allocator` picks it whenever the geometry is exactly the paper's. Its matrix
(CONTROL_SPEC 2.2):

    M = [[ 1,     1,     1,     1    ],
         [-l,     0,     l,     0    ],
         [ 0,     l,     0,    -l    ],
         [ kappa, -kappa, kappa, -kappa]]        kappa = c/k

:func:`allocate` applies its exact inverse (CONTROL_SPEC 6.1) and, when a rotor would leave
[f_min, f_max], the priority thrust > roll/pitch > yaw (CONTROL_SPEC 6.2).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from functools import partial
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from quadmj.controllers.base import VehicleParams

Forces = tuple[float, float, float, float]
AllocateFn = Callable[[float, float, float, float], tuple[Forces, Forces, bool]]
"""(T, tau_x, tau_y, tau_z) -> (forces, unsaturated, saturated), as :func:`allocate` returns."""


def mixing_matrix(arm: float, kappa: float) -> np.ndarray:
    """The 4x4 matrix M with (T, tau_x, tau_y, tau_z) = M (f1, f2, f3, f4)."""
    l, k = arm, kappa
    return np.array([[1.0, 1.0, 1.0, 1.0], [-l, 0.0, l, 0.0], [0.0, l, 0.0, -l], [k, -k, k, -k]])


def _max_scale(base: Forces, dirn: Forces, f_min: float, f_max: float) -> float:
    """Largest s in [0, 1] with f_min <= base_i + s dirn_i <= f_max for every i."""
    s = 1.0
    for a, b in zip(base, dirn, strict=True):
        if b > 0.0:
            s = min(s, (f_max - a) / b)
        elif b < 0.0:
            s = min(s, (f_min - a) / b)
    return max(s, 0.0)


def allocate(
    thrust: float,
    tau_x: float,
    tau_y: float,
    tau_z: float,
    arm: float,
    kappa: float,
    f_min: float,
    f_max: float,
) -> tuple[Forces, Forces, bool]:
    """Rotor thrusts for a collective thrust and body torques, saturating with priority.

    Args:
      thrust: collective thrust T [N].
      tau_x, tau_y, tau_z: body torques [N m].
      arm: arm length l [m].
      kappa: drag-to-thrust ratio c/k [m].
      f_min, f_max: rotor thrust limits [N].

    Returns:
      (forces, unsaturated, saturated): the thrusts to command, the exact inverse M^-1 (T, tau)
      before any saturation, and whether saturation changed anything.
    """
    a = 0.25 * thrust
    fx = tau_x / (2.0 * arm)
    fy = tau_y / (2.0 * arm)
    fz = tau_z / (4.0 * kappa)
    raw = (a - fx + fz, a + fy - fz, a + fx + fz, a - fy - fz)
    if min(raw) >= f_min and max(raw) <= f_max:
        return raw, raw, False
    # 1. thrust first
    a = min(max(a, f_min), f_max)
    xy = (-fx, fy, fx, -fy)
    z = (fz, -fz, fz, -fz)
    base = (a + xy[0], a + xy[1], a + xy[2], a + xy[3])
    if min(base) >= f_min and max(base) <= f_max:
        # 2. roll/pitch fit: keep as much yaw as fits
        s = _max_scale(base, z, f_min, f_max)
        f = tuple(b + s * d for b, d in zip(base, z, strict=True))
    else:
        # 3. drop yaw, scale the roll/pitch part as a whole (keeps the tilt-torque direction)
        s = _max_scale((a, a, a, a), xy, f_min, f_max)
        f = tuple(a + s * d for d in xy)
    # 4. final safety clip
    out = tuple(min(max(x, f_min), f_max) for x in f)
    return out, raw, True  # type: ignore[return-value]


def mixing(vehicle: VehicleParams) -> np.ndarray:
    """The vehicle's 4x4 mixing matrix M, (T, tau_x, tau_y, tau_z) = M (f1, f2, f3, f4).

    Column i: rotor i's thrust along zB and torque about the CoM per newton of its thrust,
    (a_iz, r_i x a_i + s_i kappa a_i) (:class:`~quadmj.controllers.base.VehicleParams`). T is
    the collective along zB: a tilted rotor's sideways force is not allocated (it is zero for
    flat vehicles).
    """
    kappa = vehicle.kappa
    cols = []
    for r, a, s in zip(
        vehicle.rotor_positions, vehicle.rotor_axes, vehicle.rotor_spins, strict=True
    ):
        rv, av = np.asarray(r, dtype=float), np.asarray(a, dtype=float)
        cols.append(np.concatenate(([av[2]], np.cross(rv, av) + s * kappa * av)))
    return np.array(cols).T


def rotor_tilt(vehicle: VehicleParams) -> float:
    """The largest angle [rad] between a rotor axis and the body z axis (0 for a flat vehicle,
    every bundled one): the sideways force that :func:`mixing` leaves out is up to
    ``sin(tilt)`` of each rotor's thrust."""
    return max(
        math.atan2(math.hypot(a[0], a[1]), a[2]) if a != (0.0, 0.0, 1.0) else 0.0
        for a in vehicle.rotor_axes
    )


def is_paper_layout(vehicle: VehicleParams) -> bool:
    """True when the rotor geometry is exactly the paper's "+" (CONTROL_SPEC 1): hubs
    (0, -l), (-l, 0), (0, l), (l, 0) at any height, axes +zB, spin signs (+1, -1, +1, -1)."""
    (x1, y1, _), (x2, y2, _), (x3, y3, _), (x4, y4, _) = vehicle.rotor_positions
    arm = y3
    return (
        arm > 0.0
        and all(a == (0.0, 0.0, 1.0) for a in vehicle.rotor_axes)
        and tuple(vehicle.rotor_spins) == (1.0, -1.0, 1.0, -1.0)
        and (x1, y1, x2, y2, x3, x4, y4) == (0.0, -arm, -arm, 0.0, 0.0, arm, 0.0)
    )


class Allocator:
    """The allocation of a general mixing matrix: M^-1 (T, tau), then the priority of
    CONTROL_SPEC 6.2 written for any M.

    With u = M^-1 e1 (the thrusts of one newton of collective, no torque), x = M^-1 (0, tau_x,
    tau_y, 0) and z = M^-1 (0, 0, 0, tau_z), the rotor thrusts are f = T u + x + z. When f
    leaves [f_min, f_max]: 1. clip T to the range in which T u is feasible (for "+" and "X",
    u = 1/4: [4 f_min, 4 f_max]); 2. if T u + x is feasible keep the largest share s_z of the
    yaw part z; 3. otherwise drop yaw and keep the largest share s_xy of x (the tilt-torque
    direction is kept); 4. clip elementwise. For the paper's "+" M this is exactly
    :func:`allocate` (tested to 1e-12).

    Args:
      matrix: the 4x4 mixing matrix M (:func:`mixing`); must be invertible.
      f_min, f_max: rotor thrust limits [N].
    """

    def __init__(self, matrix: np.ndarray, f_min: float, f_max: float):
        m = np.asarray(matrix, dtype=float)
        if m.shape != (4, 4) or np.linalg.cond(m) > 1e12:
            raise ValueError("the mixing matrix must be an invertible 4x4 matrix")
        inv = np.linalg.inv(m)
        self.matrix = m
        self.inverse = inv
        self.f_min, self.f_max = float(f_min), float(f_max)
        self._cols = tuple(tuple(float(v) for v in inv[:, j]) for j in range(4))
        u = self._cols[0]
        if min(u) <= 0.0:
            raise ValueError("collective thrust without torque needs every rotor to push")
        # the collective range in which T u is feasible
        self._t_lo = max(self.f_min / ui for ui in u)
        self._t_hi = min(self.f_max / ui for ui in u)

    def __call__(
        self, thrust: float, tau_x: float, tau_y: float, tau_z: float
    ) -> tuple[Forces, Forces, bool]:
        """(forces, unsaturated, saturated), as :func:`allocate`."""
        (u1, u2, u3, u4), (x1, x2, x3, x4), (y1, y2, y3, y4), (z1, z2, z3, z4) = self._cols
        f_min, f_max = self.f_min, self.f_max
        xy: Forces = (tau_x * x1 + tau_y * y1, tau_x * x2 + tau_y * y2,
                      tau_x * x3 + tau_y * y3, tau_x * x4 + tau_y * y4)  # fmt: skip
        z: Forces = (tau_z * z1, tau_z * z2, tau_z * z3, tau_z * z4)
        raw: Forces = (thrust * u1 + xy[0] + z[0], thrust * u2 + xy[1] + z[1],
                       thrust * u3 + xy[2] + z[2], thrust * u4 + xy[3] + z[3])  # fmt: skip
        if min(raw) >= f_min and max(raw) <= f_max:
            return raw, raw, False
        t = min(max(thrust, self._t_lo), self._t_hi)  # 1. thrust first
        a: Forces = (t * u1, t * u2, t * u3, t * u4)
        base: Forces = (a[0] + xy[0], a[1] + xy[1], a[2] + xy[2], a[3] + xy[3])
        if min(base) >= f_min and max(base) <= f_max:  # 2. tilt fits: as much yaw as fits
            s = _max_scale(base, z, f_min, f_max)
            f = (base[0] + s * z[0], base[1] + s * z[1], base[2] + s * z[2], base[3] + s * z[3])
        else:  # 3. no yaw, as much tilt as fits, in its direction
            s = _max_scale(a, xy, f_min, f_max)
            f = (a[0] + s * xy[0], a[1] + s * xy[1], a[2] + s * xy[2], a[3] + s * xy[3])
        lo, hi = f_min, f_max  # 4. final safety clip
        out: Forces = (min(max(f[0], lo), hi), min(max(f[1], lo), hi),
                       min(max(f[2], lo), hi), min(max(f[3], lo), hi))  # fmt: skip
        return out, raw, True


def allocator(vehicle: VehicleParams) -> AllocateFn:
    """The vehicle's allocation function (T, tau_x, tau_y, tau_z) -> (forces, raw, saturated).

    The paper's "+" layout (:func:`is_paper_layout`) gets :func:`allocate` with its arm length,
    bit for bit as before; any other layout an :class:`Allocator` of its :func:`mixing` matrix.
    """
    if is_paper_layout(vehicle):
        return partial(
            allocate,
            arm=vehicle.rotor_positions[2][1],
            kappa=vehicle.kappa,
            f_min=vehicle.force_min,
            f_max=vehicle.force_max,
        )
    return Allocator(mixing(vehicle), vehicle.force_min, vehicle.force_max)


def torque_limits(
    vehicle: VehicleParams, thrust: float | None = None
) -> tuple[float, float, float]:
    """The largest |tau_x|, |tau_y|, |tau_z| [N m] the rotors can give alone at a collective.

    For each axis j: the largest s >= 0 with f_min <= T u + s M^-1 e_j <= f_max and with
    -s as well (u = M^-1 e1), the other torques zero. At hover (``thrust`` None: m g) on the
    paper's vehicle these are CONTROL_SPEC 2.1's l T/2 = 1.22 N m and (c/k) T = 1.50 N m: the
    torque authority a vehicle's gains must respect.
    """
    t = vehicle.mass * vehicle.gravity if thrust is None else float(thrust)
    inv = np.linalg.inv(mixing(vehicle))
    base = t * inv[:, 0]
    lo, hi = vehicle.force_min, vehicle.force_max
    out = []
    for j in (1, 2, 3):
        col = inv[:, j]
        s = math.inf
        for a, b in zip(base, col, strict=True):
            if b != 0.0:  # both signs of the torque: |b| s within the room on either side
                s = min(s, (hi - a) / abs(b), (a - lo) / abs(b))
        out.append(max(s, 0.0))
    return out[0], out[1], out[2]
