"""Control allocation for the "+" quadrotor: (T, tau) -> rotor thrusts, with saturation priority.

The mixing matrix (CONTROL_SPEC 2.2), rows T, tau_x, tau_y, tau_z, columns f1..f4:

    M = [[ 1,     1,     1,     1    ],
         [-l,     0,     l,     0    ],
         [ 0,     l,     0,    -l    ],
         [ kappa, -kappa, kappa, -kappa]]        kappa = c/k

:func:`allocate` applies its exact inverse (CONTROL_SPEC 6.1) and, when a rotor would leave
[f_min, f_max], the priority thrust > roll/pitch > yaw (CONTROL_SPEC 6.2).
"""

from __future__ import annotations

import numpy as np

Forces = tuple[float, float, float, float]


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
