"""Onboard attitude estimation from position, accelerometer and gyro (docs/estimation.md).

A pure component: no MuJoCo, no numpy in the per-tick path (scalar :mod:`math` on Python floats),
fed by the same :class:`~quadmj.types.Measurement` a controller gets, once per controller tick.

Design: a fixed-gain, position-aided nonlinear observer in the style of Grip, Fossen, Johansen and
Saberi (2015, "Globally exponentially stable attitude and gyro bias estimation with application
to GNSS/INS integration", Automatica 51), with one reference-vector pair (the specific force) and
no heading reference:

* a **translational motion observer** (TMO), per world axis a third-order linear observer driven
  by the position innovation ``p - p_hat``, whose third state ``xi`` turns the accelerometer
  rotated by the current estimate into an estimate of the world-frame specific force
  ``fW_hat = R_hat f_B + xi`` (what the position says the vehicle's acceleration is, plus g);
* an **attitude observer** on the unit quaternion, propagated with the bias-corrected gyro and
  corrected by ``sigma = k1 (f_B/|f_B|) x R_hat^T (fW_hat/|fW_hat|)``: the rotation that brings the
  measured specific-force direction onto the one the position implies. ``sigma`` is perpendicular
  to ``f_B``, i.e. (without external force) to the body z axis: it never rotates the estimate
  about the thrust axis, so it corrects tilt only and leaves the heading to the gyro;
* a **gyro-bias estimate** ``b_hat' = -kI sigma``, projected onto a ball of radius ``bias_max``
  so that it stays bounded. Because ``sigma`` is perpendicular to ``f_B``, the bias estimate never
  moves along the instantaneous unobservable axis (the direction of the specific force).

The accelerometer is never taken for a gravity sensor: on a circle it reads (0, 0, T/m) whatever
the tilt, and the tilt comes from the position through ``xi``. Discretisation (tick period h): the
attitude is propagated over [t_{k-1}, t_k] by the exact quaternion exponential of the trapezoidal
gyro rate (minus the bias, plus the previous tick's correction); the TMO with the accelerometer
sample of t_k (it reads the thrust held over the interval) rotated by the interval's mean attitude,
its innovation terms by forward Euler. See
docs/estimation.md for the derivation, the gains, the alignment options and the measured costs.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from quadmj.rotations import euler_from_quat, quat_from_euler
from quadmj.types import Measurement, Quat, Vec3

ALIGNMENTS: tuple[str, ...] = ("aligned", "level")
"""How the estimate is initialised at t = 0 (see :class:`EstimatorSettings`)."""


@dataclass(frozen=True, slots=True)
class EstimatorSettings:
    """The scenario's ``estimator:`` section (defaults documented in docs/estimation.md).

    Attributes:
      alignment: ``aligned``: the estimate starts from the true initial attitude, as after a
        ground alignment (the run loop hands the true quaternion to :meth:`AttitudeEstimator.reset`
        once, at t = 0, and never again); ``level``: roll and pitch from the first accelerometer
        sample taken as gravity (the vehicle at rest), yaw 0.
      misalignment: (roll, pitch, yaw) [rad] added to the initial Euler angles, to test
        convergence.
      k_attitude: k1 [1/s], gain of the attitude correction sigma (tilt convergence rate).
      k_bias: kI [1/s], gain of the gyro-bias estimate, b_hat' = -kI sigma (the tilt/bias loop is
        s^2 + k1 s + k1 kI).
      position_bandwidth: w [rad/s], the TMO's triple pole: gains (3 w, 3 w^2, w^3).
      bias_max: radius [rad/s] of the ball the bias estimate is projected onto.
    """

    alignment: str = "aligned"
    misalignment: Vec3 = (0.0, 0.0, 0.0)
    k_attitude: float = 2.0
    k_bias: float = 0.5
    position_bandwidth: float = 10.0
    bias_max: float = 0.2


def level_attitude(specific_force: Vec3, yaw: float = 0.0) -> tuple[float, float, float]:
    """(roll, pitch, yaw) of a vehicle at rest whose accelerometer reads ``specific_force``.

    At rest ``f_B = R^T g e3 = g (-sin theta, sin phi cos theta, cos phi cos theta)``.
    """
    fx, fy, fz = specific_force
    return math.atan2(fy, fz), math.atan2(-fx, math.sqrt(fy * fy + fz * fz)), yaw


class AttitudeEstimator:
    """Position-aided attitude and gyro-bias observer (Grip et al. 2015 style, one vector pair).

    Use: :meth:`reset` once with the first measurement (and, for ``aligned``, the alignment
    quaternion), then :meth:`update` with every later tick's measurement. After either call the
    estimate is in the attributes:

    * ``quaternion``: attitude estimate, body -> world, (w, x, y, z);
    * ``rate``: bias-corrected body rate ``Omega_m - b_hat`` [rad/s];
    * ``bias``: gyro-bias estimate [rad/s];
    * ``velocity``: the TMO's velocity estimate in W [m/s] (internal: a controller may read it
      only if it says so, see quadmj.controllers.base);
    * ``innovation``: position innovation ``p - p_hat`` [m] (after the prediction to this tick).
    """

    __slots__ = (
        "_b",
        "_bmax2",
        "_f",
        "_g",
        "_h",
        "_hh",
        "_hkI",
        "_hkp",
        "_hkx",
        "_k1",
        "_kI",
        "_kp",
        "_kv",
        "_kx",
        "_p",
        "_sig",
        "_t",
        "_v",
        "_w",
        "_xi",
        "bias",
        "innovation",
        "quaternion",
        "rate",
        "settings",
        "velocity",
    )

    def __init__(self, settings: EstimatorSettings, period: float, gravity: float):
        """Builds the observer for a tick period ``period`` [s] and gravity ``gravity`` [m/s^2]."""
        if settings.alignment not in ALIGNMENTS:
            raise ValueError(f"unknown alignment {settings.alignment!r}")
        self.settings = settings
        self._h = float(period)
        self._g = float(gravity)
        w = settings.position_bandwidth
        self._kp, self._kv, self._kx = 3.0 * w, 3.0 * w * w, w * w * w
        self._k1 = settings.k_attitude
        self._kI = settings.k_bias
        self._bmax2 = settings.bias_max * settings.bias_max
        # products of constants the tick uses, computed once (the same values: h kx e is
        # (h kx) e as written)
        self._hkx, self._hkp = self._h * self._kx, self._h * self._kp
        self._hh, self._hkI = 0.5 * self._h, self._h * self._kI
        zero = (0.0, 0.0, 0.0)
        self.quaternion: Quat = (1.0, 0.0, 0.0, 0.0)
        self.rate: Vec3 = zero
        self.bias: Vec3 = zero
        self.velocity: Vec3 = zero
        self.innovation: Vec3 = zero
        self._b = zero
        self._sig = zero
        self._w = zero
        self._p = zero
        self._v = zero
        self._xi = zero
        self._f = (0.0, 0.0, gravity)
        self._t = -math.inf

    def reset(self, meas: Measurement, quaternion: Quat | None = None) -> None:
        """Initialises the estimate at the first tick (alignment).

        Args:
          meas: the first measurement. The velocity estimate starts at 0 (alignment at rest) and
            the world specific-force estimate at the accelerometer rotated by the initial
            attitude estimate (``xi = 0``): right for any acceleration when the alignment is.
          quaternion: the true initial attitude, required for ``alignment: aligned`` and ignored
            for ``level``. This is the one place truth enters: an alignment, never an oracle.

        Raises:
          ValueError: ``aligned`` without a quaternion.
        """
        s = self.settings
        dr, dp, dy = s.misalignment
        if s.alignment == "aligned":
            if quaternion is None:
                raise ValueError("alignment 'aligned' needs the initial attitude")
            if dr == dp == dy == 0.0:  # exactly the aligned attitude (no Euler round trip, which
                w, x, y, z = quaternion  # is lossy at gimbal lock)
                n = 1.0 / math.sqrt(w * w + x * x + y * y + z * z)
                q: Quat = (w * n, x * n, y * n, z * n)
            else:
                roll, pitch, yaw = euler_from_quat(quaternion)
                q = quat_from_euler(roll + dr, pitch + dp, yaw + dy)
        else:
            roll, pitch, yaw = level_attitude(meas.specific_force)
            q = quat_from_euler(roll + dr, pitch + dp, yaw + dy)
        self.quaternion = q
        zero = (0.0, 0.0, 0.0)
        self._b = self.bias = zero
        self._sig = zero
        self._w = meas.angular_rate
        self.rate = meas.angular_rate
        self._p = meas.position
        self._v = self.velocity = zero
        self.innovation = zero
        # fW_hat = R_hat f_B: the TMO trusts the aligned attitude; a misalignment shows up in the
        # position within ~1/w and is then corrected (an at-rest prior fW = g e3 instead would
        # pull the tilt toward level whenever the start is not an equilibrium, e.g. a rolled start).
        self._xi = zero
        self._f = meas.specific_force
        self._t = meas.t

    def update(self, meas: Measurement) -> None:
        """Advances the estimate from the previous tick to ``meas`` (one tick period later).

        A measurement no later than the last one (the first tick right after :meth:`reset`) is
        the same instant: nothing to propagate, the estimate stays. A non-finite position or
        accelerometer sample is dropped (a sensor fault must not poison the TMO for good): the
        tick runs on the last good specific force with no position innovation. A non-finite
        gyro sample is not caught: it makes the attitude non-finite, loudly.
        """
        t, pm, f, w = meas
        if t <= self._t:
            return
        self._t = t
        sqrt = math.sqrt
        h = self._h
        fx, fy, fz = f
        chk = fx + fy + fz + pm[0] + pm[1] + pm[2]
        good = chk - chk == 0.0  # False for a NaN or infinite sample
        if good:
            self._f = (fx, fy, fz)
        else:  # drop the sample: hold the last good specific force, no position innovation
            fx, fy, fz = self._f
        wx, wy, wz = w
        ox, oy, oz = self._w
        bx, by, bz = self._b
        sx, sy, sz = self._sig
        # 1. attitude: q <- q (x) Exp(h u), u = trapezoidal gyro - bias + last correction
        ux = h * (0.5 * (ox + wx) - bx + sx)
        uy = h * (0.5 * (oy + wy) - by + sy)
        uz = h * (0.5 * (oz + wz) - bz + sz)
        n2 = ux * ux + uy * uy + uz * uz
        if n2 < 1e-10:  # series of cos(a/2), sin(a/2)/a (error < 1e-22)
            c = 1.0 - 0.125 * n2
            s = 0.5 - n2 / 48.0
        else:
            a = sqrt(n2)
            c = math.cos(0.5 * a)
            s = math.sin(0.5 * a) / a
        dx, dy, dz = s * ux, s * uy, s * uz
        qw, qx, qy, qz = self.quaternion
        rw = qw * c - qx * dx - qy * dy - qz * dz
        rx = qw * dx + qx * c + qy * dz - qz * dy
        ry = qw * dy - qx * dz + qy * c + qz * dx
        rz = qw * dz + qx * dy - qy * dx + qz * c
        n = 1.0 / sqrt(rw * rw + rx * rx + ry * ry + rz * rz)
        qw, qx, qy, qz = rw * n, rx * n, ry * n, rz * n
        self.quaternion = (qw, qx, qy, qz)
        # rotation matrix of the new estimate (rows)
        xx, yy, zz = qx * qx, qy * qy, qz * qz
        xy, xz, yz = qx * qy, qx * qz, qy * qz
        wx_, wy_, wz_ = qw * qx, qw * qy, qw * qz
        r11, r12, r13 = 1.0 - 2.0 * (yy + zz), 2.0 * (xy - wz_), 2.0 * (xz + wy_)
        r21, r22, r23 = 2.0 * (xy + wz_), 1.0 - 2.0 * (xx + zz), 2.0 * (yz - wx_)
        r31, r32, r33 = 2.0 * (xz - wy_), 2.0 * (yz + wx_), 1.0 - 2.0 * (xx + yy)
        # 2. TMO over [t_{k-1}, t_k] with the previous innovation e
        ex, ey, ez = self.innovation
        kv = self._kv
        hkx, hkp = self._hkx, self._hkp  # h kx, h kp
        # xi' = kx e - R_hat (sigma x f): the correction sigma_{k-1}, just applied to R_hat,
        # must not move fW_hat (it rotates R_hat f toward fW_hat, not fW_hat along with it).
        cx = h * (sy * fz - sz * fy)
        cy = h * (sz * fx - sx * fz)
        cz = h * (sx * fy - sy * fx)
        xi0, xi1, xi2 = self._xi
        xi0 += hkx * ex - (r11 * cx + r12 * cy + r13 * cz)
        xi1 += hkx * ey - (r21 * cx + r22 * cy + r23 * cz)
        xi2 += hkx * ez - (r31 * cx + r32 * cy + r33 * cz)
        self._xi = (xi0, xi1, xi2)
        a0 = r11 * fx + r12 * fy + r13 * fz + xi0  # fW_hat at t_k
        a1 = r21 * fx + r22 * fy + r23 * fz + xi1
        a2 = r31 * fx + r32 * fy + r33 * fz + xi2
        # The specific force over the interval: f_k (the accelerometer reads the thrust held
        # since t_{k-1}) rotated by the mean attitude, R_hat_k (f - (g x f)/2) with g the gyro
        # part of this step's rotation (the correction part is cancelled in xi above).
        gx, gy, gz = ux - h * sx, uy - h * sy, uz - h * sz
        dx = 0.5 * (gy * fz - gz * fy)
        dy = 0.5 * (gz * fx - gx * fz)
        dz = 0.5 * (gx * fy - gy * fx)
        m0 = a0 - (r11 * dx + r12 * dy + r13 * dz)
        m1 = a1 - (r21 * dx + r22 * dy + r23 * dz)
        m2 = a2 - (r31 * dx + r32 * dy + r33 * dz) - self._g
        v0, v1, v2 = self._v
        n0 = v0 + h * (m0 + kv * ex)
        n1 = v1 + h * (m1 + kv * ey)
        n2v = v2 + h * (m2 + kv * ez)
        hh = self._hh  # h / 2
        p0, p1, p2 = self._p
        p0 += hh * (v0 + n0) + hkp * ex
        p1 += hh * (v1 + n1) + hkp * ey
        p2 += hh * (v2 + n2v) + hkp * ez
        self._p = (p0, p1, p2)
        self._v = self.velocity = (n0, n1, n2v)
        self.innovation = (pm[0] - p0, pm[1] - p1, pm[2] - p2) if good else (0.0, 0.0, 0.0)
        # 3. correction: sigma = k1 f x (R_hat^T fW_hat) / (|f| |fW_hat|)
        d = (fx * fx + fy * fy + fz * fz) * (a0 * a0 + a1 * a1 + a2 * a2)
        if d > 1e-12:
            k = self._k1 / sqrt(d)
            gx = r11 * a0 + r21 * a1 + r31 * a2
            gy = r12 * a0 + r22 * a1 + r32 * a2
            gz = r13 * a0 + r23 * a1 + r33 * a2
            sx = k * (fy * gz - fz * gy)
            sy = k * (fz * gx - fx * gz)
            sz = k * (fx * gy - fy * gx)
        else:  # free fall: no direction to align
            sx = sy = sz = 0.0
        self._sig = (sx, sy, sz)
        # 4. bias: b <- Proj(b - h kI sigma) onto the ball |b| <= bias_max
        hk = self._hkI  # h kI
        bx -= hk * sx
        by -= hk * sy
        bz -= hk * sz
        b2 = bx * bx + by * by + bz * bz
        if b2 > self._bmax2:
            sc = sqrt(self._bmax2 / b2)
            bx, by, bz = bx * sc, by * sc, bz * sc
        self._b = self.bias = (bx, by, bz)
        self._w = (wx, wy, wz)
        self.rate = (wx - bx, wy - by, wz - bz)


# ---------------------------------------------------------------------------------------------
# Array helpers for the recording and the metrics (numpy; never in the per-tick path)


def euler_array(q, *, exact: bool = False):
    """Z-Y-X Euler angles (N, 3) of unit quaternions (N, 4) w x y z (as euler_from_quat).

    The products and sums are numpy's, the same IEEE operations as the scalar
    :func:`~quadmj.rotations.euler_from_quat`. ``exact``: the ``atan2``/``asin`` are :mod:`math`'s
    mapped over the rows, so that each row is bit for bit the scalar function's (numpy's
    vectorised ones differ from them in the last bit on some CPUs, e.g. with AVX-512); about
    6x slower than numpy's, which the default uses.
    """
    import numpy as np

    q = np.asarray(q, dtype=float).reshape(-1, 4)
    w, x, y, z = q[:, 0], q[:, 1], q[:, 2], q[:, 3]
    r31 = np.clip(2.0 * (x * z - w * y), -1.0, 1.0)
    r32 = 2.0 * (y * z + w * x)
    r33 = 1.0 - 2.0 * (x * x + y * y)
    r21 = 2.0 * (x * y + w * z)
    r11 = 1.0 - 2.0 * (y * y + z * z)
    if not exact:
        return np.column_stack([np.arctan2(r32, r33), -np.arcsin(r31), np.arctan2(r21, r11)])
    out = np.empty((q.shape[0], 3))
    out[:, 0] = list(map(math.atan2, r32.tolist(), r33.tolist()))
    out[:, 1] = list(map(math.asin, r31.tolist()))
    np.negative(out[:, 1], out=out[:, 1])
    out[:, 2] = list(map(math.atan2, r21.tolist(), r11.tolist()))
    return out


def estimate_errors(true_quat, est_quat, true_bias, est_bias):
    """The estimator's error series from truth (recording names of COORD.md).

    Returns a dict of
      ``estimator/euler`` (N, 3): roll, pitch, yaw of the estimate [rad];
      ``error/attitude_estimate`` (N, 3): wrapped estimate - truth, roll pitch yaw [rad];
      ``error/tilt_estimate`` (N,): angle between the estimated and the true vertical seen from
        the body, i.e. between the third rows of R_hat and R [rad] (heading-free);
      ``error/gyro_bias_estimate`` (N, 3): b_hat - b [rad/s].
    """
    import numpy as np

    from quadmj.rotations import wrap_angle

    tq = np.asarray(true_quat, dtype=float).reshape(-1, 4)
    eq = np.asarray(est_quat, dtype=float).reshape(-1, 4)
    e_est = euler_array(eq)
    e_true = euler_array(tq)

    def third_row(q):
        w, x, y, z = q[:, 0], q[:, 1], q[:, 2], q[:, 3]
        return np.column_stack(
            [2.0 * (x * z - w * y), 2.0 * (y * z + w * x), 1.0 - 2.0 * (x * x + y * y)]
        )

    a, b = third_row(eq), third_row(tq)
    # angle between unit vectors, accurate for small angles: atan2(|a x b|, a . b)
    tilt = np.arctan2(np.linalg.norm(np.cross(a, b), axis=1), np.sum(a * b, axis=1))
    return {
        "estimator/euler": e_est,
        "error/attitude_estimate": wrap_angle(e_est - e_true),
        "error/tilt_estimate": tilt,
        "error/gyro_bias_estimate": np.asarray(est_bias, dtype=float).reshape(-1, 3)
        - np.asarray(true_bias, dtype=float).reshape(-1, 3),
    }
