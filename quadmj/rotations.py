"""Rotations and small linear-system helpers, as pure scalar functions.

Conventions (CONTROL_SPEC 1): Z-Y-X Euler angles (roll phi, pitch theta, yaw psi) with
R = Rz(psi) Ry(theta) Rx(phi), body -> world; quaternions are (w, x, y, z), body -> world.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

TWO_PI = 2.0 * math.pi


def wrap_angle(a):
    """Wraps an angle (a float, or elementwise a numpy array) to [-pi, pi)."""
    if type(a) is np.ndarray and a.size:
        b = a + math.pi
        # all of b in [0, 2 pi) (the usual small errors): b % 2 pi is b itself, exactly, so the
        # (slow) elementwise remainder can be skipped
        if b.min() >= 0.0 and b.max() < TWO_PI:
            return b - math.pi
        return b % TWO_PI - math.pi
    return (a + math.pi) % TWO_PI - math.pi


def euler_from_quat(q: Sequence[float]) -> tuple[float, float, float]:
    """Z-Y-X Euler angles (phi, theta, psi) of a unit quaternion (w, x, y, z)."""
    w, x, y, z = q
    r31 = 2.0 * (x * z - w * y)
    r32 = 2.0 * (y * z + w * x)
    r33 = 1.0 - 2.0 * (x * x + y * y)
    r21 = 2.0 * (x * y + w * z)
    r11 = 1.0 - 2.0 * (y * y + z * z)
    r31 = -1.0 if r31 < -1.0 else (1.0 if r31 > 1.0 else r31)
    return math.atan2(r32, r33), -math.asin(r31), math.atan2(r21, r11)


def quat_from_euler(phi: float, theta: float, psi: float) -> tuple[float, float, float, float]:
    """The unit quaternion (w, x, y, z) of Z-Y-X Euler angles."""
    cr, sr = math.cos(0.5 * phi), math.sin(0.5 * phi)
    cp, sp = math.cos(0.5 * theta), math.sin(0.5 * theta)
    cy, sy = math.cos(0.5 * psi), math.sin(0.5 * psi)
    return (
        cr * cp * cy + sr * sp * sy,
        sr * cp * cy - cr * sp * sy,
        cr * sp * cy + sr * cp * sy,
        cr * cp * sy - sr * sp * cy,
    )


def rotation_from_quat(q: Sequence[float]) -> tuple[tuple[float, float, float], ...]:
    """The rotation matrix (rows) of a unit quaternion (w, x, y, z)."""
    w, x, y, z = q
    return (
        (1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)),
        (2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)),
        (2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)),
    )


def rotation_from_euler(phi: float, theta: float, psi: float) -> np.ndarray:
    """R = Rz(psi) Ry(theta) Rx(phi) (CONTROL_SPEC 1, paper eq 3) as a numpy array."""
    cf, sf = math.cos(phi), math.sin(phi)
    ct, st = math.cos(theta), math.sin(theta)
    cs, ss = math.cos(psi), math.sin(psi)
    return np.array(
        [
            [ct * cs, sf * st * cs - cf * ss, cf * st * cs + sf * ss],
            [ct * ss, sf * st * ss + cf * cs, cf * st * ss - sf * cs],
            [-st, sf * ct, cf * ct],
        ]
    )


def euler_rate_matrix(phi: float, theta: float) -> np.ndarray:
    """W(Theta) with Theta_dot = W(Theta) Omega (Z-Y-X, valid for |theta| < pi/2)."""
    cf, sf = math.cos(phi), math.sin(phi)
    ct, tt = math.cos(theta), math.tan(theta)
    return np.array([[1.0, sf * tt, cf * tt], [0.0, cf, -sf], [0.0, sf / ct, cf / ct]])


def expm(a: np.ndarray) -> np.ndarray:
    """Matrix exponential by scaling and squaring with a 20-term Taylor series (small matrices)."""
    a = np.asarray(a, dtype=float)
    norm = float(np.abs(a).sum(axis=1).max()) if a.size else 0.0
    s = max(0, math.ceil(math.log2(norm)) + 1) if norm > 0.5 else 0
    b = a / (2.0**s)
    out = np.eye(a.shape[0])
    term = np.eye(a.shape[0])
    for n in range(1, 21):
        term = term @ b / n
        out = out + term
    for _ in range(s):
        out = out @ out
    return out


def second_order_zoh(
    w: float, zeta: float, h: float
) -> tuple[tuple[float, float, float, float], tuple[float, float]]:
    """Exact zero-order-hold discretisation of x_ddot = w^2 (u - x) - 2 zeta w x_dot.

    Returns:
      (Phi11, Phi12, Phi21, Phi22), (Gam1, Gam2) with x_{k+1} = Phi x_k + Gam u_k, from
      expm([[A h, B h], [0, 0]]), A = [[0, 1], [-w^2, -2 zeta w]], B = [0, w^2] (CONTROL_SPEC 7).
    """
    m = np.zeros((3, 3))
    m[0, 1] = h
    m[1, 0] = -w * w * h
    m[1, 1] = -2.0 * zeta * w * h
    m[1, 2] = w * w * h
    e = expm(m).tolist()  # Python floats: numpy scalars make every product of a tick ~10x slower
    return (e[0][0], e[0][1], e[1][0], e[1][1]), (e[0][2], e[1][2])


_LN2 = math.log(2.0)


def log_cosh(x: float) -> float:
    """ln cosh(x) without overflow: |x| + ln(1 + e^(-2|x|)) - ln 2."""
    ax = abs(x)
    return ax + math.log1p(math.exp(-2.0 * ax)) - _LN2
