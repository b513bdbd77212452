"""Baselines: geometric tracking control on SE(3) (Lee, Leok, McClamroch, CDC 2010).

Three variants make the comparison with the velocity-free controller meaningful. All of them fly
on the onboard attitude estimate and the bias-corrected gyro (quadmj.estimation), like the
velocity-free controller; they differ only in where the velocity comes from:

* :class:`LeeOracle` reads the **true** velocity through the opt-in oracle channel: an upper bound
  on what velocity feedback buys. The scenario must say ``controller.oracle: [velocity]``; every
  result is marked ``uses_velocity: true``.
* :class:`LeeEstimated` estimates the velocity from the position measurement (a finite difference
  over the time between new position samples, then a first-order low-pass): what a practitioner
  without a velocity sensor would do.
* :class:`LeeINS` uses the onboard estimator's velocity (its translational motion observer, which
  integrates the accelerometer and is corrected by the position): the fair "velocity-fed on the
  same sensors" comparison. An estimate, not an oracle: metrics say ``velocity_source: estimator``.

The law, in a z-up world (the paper is written z-down), with e_x = p - p_d, e_v = v - v_d:

    F    = -kx e_x - kv e_v + m g e3 + m a_d          desired force [N], world frame
    f    = F . R e3                                    collective thrust
    b3d  = F/|F|,  b2d = b3d x b1c / |b3d x b1c|,  b1d = b2d x b3d,  b1c = (cos psi_d, sin psi_d, 0)
    e_R  = 0.5 vee(R_d^T R - R^T R_d),  e_W = Omega - R^T R_d Omega_d
    M    = -kR e_R - kW e_W + Omega x J Omega - J (Omega^ R^T R_d Omega_d)

Omega_d comes from the reference jerk with the flatness relation h = (m/f)(j - (b3d . j) b3d),
Omega_d = (-h . b2d, h . b1d, psi_d_dot b3d . e3); Omega_d_dot is taken as zero (it needs the
snap). The gains are per axis; defaults were tuned for the paper's airframe (bandwidths about 4
rad/s in position and 15 rad/s in attitude).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any, ClassVar

from quadmj.allocation import allocator
from quadmj.controllers.base import Controller, VehicleParams
from quadmj.types import Measurement, Oracle, Reference, Vec3

_SIGNALS = (
    ("velocity_used", 3),  # the velocity the law used (true or estimated) [m/s]
    ("force_desired", 3),  # F [N]
    ("attitude_commanded", 3),  # Z-Y-X Euler angles of R_d [rad]
    ("attitude_error", 3),  # e_R [-]
    ("rate_error", 3),  # e_W [rad/s]
    ("thrust", 1),  # f [N]
    ("torque", 3),  # M [N m]
    ("force_unsaturated", 4),  # M^-1 (f, M) before saturation [N]
    ("saturated", 1),  # 1 when the allocation saturated
)


class _Lee(Controller):
    """The geometric law; subclasses say where the velocity comes from."""

    signal_names: ClassVar[tuple[str, ...]] = tuple(n for n, _ in _SIGNALS)
    signal_sizes: ClassVar[tuple[int, ...]] = tuple(s for _, s in _SIGNALS)
    GAINS: ClassVar[Mapping[str, Any]] = {
        "kx": (16.0, 16.0, 16.0),  # position gain per unit mass [1/s^2] (force = m kx e_x)
        "kv": (5.6, 5.6, 7.0),  # velocity gain per unit mass [1/s]
        "kR": (4.8, 4.8, 1.5),  # attitude gain [N m/rad]
        "kW": (0.6, 0.6, 0.35),  # angular-rate gain [N m s/rad]
    }

    @classmethod
    def default_gains(cls, vehicle: VehicleParams, reference: VehicleParams) -> dict[str, Any]:
        """The printed gains time-scaled to ``vehicle`` (quadmj.controllers.gains,
        docs/vehicles.md) from ``reference``, the vehicle they were designed for: exactly
        :attr:`GAINS` on it."""
        from quadmj.controllers.gains import lee_gains

        return {**cls.GAINS, **lee_gains(vehicle, cls.GAINS, reference)}

    def __init__(
        self, vehicle: VehicleParams, gains: Mapping[str, Any], period: float, **kwargs: Any
    ):
        super().__init__(vehicle, gains, period, **kwargs)
        self._velocity: Vec3 = (0.0, 0.0, 0.0)
        self._signals: tuple[float, ...] = ()
        # The gains and vehicle numbers the tick uses, resolved once (self.gains is read here
        # only), with the expressions the tick used to evaluate.
        g, vh = self.gains, vehicle
        self._kx, self._kv, self._kR, self._kW = g["kx"], g["kv"], g["kR"], g["kW"]
        self._m, self._mg, self._J = vh.mass, vh.mass * vh.gravity, vh.inertia
        # the vehicle's allocation (quadmj.allocation; the paper's "+": allocate, bit for bit)
        self._allocate = allocator(vh)

    def _velocity_estimate(self, meas: Measurement) -> Vec3:
        return self._velocity

    def update(self, meas: Measurement, ref: Reference) -> tuple[float, float, float, float]:
        """One tick of the law (module docstring), written out component by component: the dot
        and cross products, unit vectors and ``rotation_from_quat`` (this runs every tick; helper
        calls and tuples cost more than the arithmetic)."""
        sqrt = math.sqrt
        m, mg = self._m, self._mg
        v0, v1, v2 = v = self._velocity_estimate(meas)
        p = meas.position
        pd, vd, ad, jd, yaw_d, yaw_rate_d = ref
        kx0, kx1, kx2 = self._kx
        kv0, kv1, kv2 = self._kv
        # F = m (-kx e_x - kv e_v + a_d) + m g e3
        F0 = m * (-kx0 * (p[0] - pd[0]) - kv0 * (v0 - vd[0]) + ad[0]) + 0.0
        F1 = m * (-kx1 * (p[1] - pd[1]) - kv1 * (v1 - vd[1]) + ad[1]) + 0.0
        F2 = m * (-kx2 * (p[2] - pd[2]) - kv2 * (v2 - vd[2]) + ad[2]) + mg
        # R = rotation_from_quat(attitude) (rows)
        w, x, y, z = self.attitude
        R00, R01, R02 = 1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)
        R10, R11, R12 = 2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)
        R20, R21, R22 = 2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)
        f = F0 * R02 + F1 * R12 + F2 * R22  # F . R e3
        n = sqrt(F0 * F0 + F1 * F1 + F2 * F2)
        b3d0, b3d1, b3d2 = F0 / n, F1 / n, F2 / n  # b3d = F / |F|
        c0, c1 = math.cos(yaw_d), math.sin(yaw_d)  # b1c = (c0, c1, 0)
        a0 = b3d1 * 0.0 - b3d2 * c1  # b3d x b1c
        a1 = b3d2 * c0 - b3d0 * 0.0
        a2 = b3d0 * c1 - b3d1 * c0
        n = sqrt(a0 * a0 + a1 * a1 + a2 * a2)
        b2d0, b2d1, b2d2 = a0 / n, a1 / n, a2 / n
        b1d0 = b2d1 * b3d2 - b2d2 * b3d1  # b1d = b2d x b3d
        b1d1 = b2d2 * b3d0 - b2d0 * b3d2
        b1d2 = b2d0 * b3d1 - b2d1 * b3d0
        # e_R = 0.5 vee(Rd^T R - R^T Rd); with E = Rd^T R: vee(E - E^T) = (E21-E12,E02-E20,E10-E01)
        E00 = b1d0 * R00 + b1d1 * R10 + b1d2 * R20
        E01 = b1d0 * R01 + b1d1 * R11 + b1d2 * R21
        E02 = b1d0 * R02 + b1d1 * R12 + b1d2 * R22
        E10 = b2d0 * R00 + b2d1 * R10 + b2d2 * R20
        E11 = b2d0 * R01 + b2d1 * R11 + b2d2 * R21
        E12 = b2d0 * R02 + b2d1 * R12 + b2d2 * R22
        E20 = b3d0 * R00 + b3d1 * R10 + b3d2 * R20
        E21 = b3d0 * R01 + b3d1 * R11 + b3d2 * R21
        E22 = b3d0 * R02 + b3d1 * R12 + b3d2 * R22
        eR0, eR1, eR2 = 0.5 * (E21 - E12), 0.5 * (E02 - E20), 0.5 * (E10 - E01)
        fd = F0 * b3d0 + F1 * b3d1 + F2 * b3d2
        fd = 1e-6 if fd < 1e-6 else fd  # max(F . b3d, 1e-6)
        hj = m / fd
        jb = jd[0] * b3d0 + jd[1] * b3d1 + jd[2] * b3d2
        h0, h1, h2 = hj * (jd[0] - jb * b3d0), hj * (jd[1] - jb * b3d1), hj * (jd[2] - jb * b3d2)
        # Omega_d = (-h . b2d, h . b1d, psi_d_dot b3d . e3)
        wdd0 = -(h0 * b2d0 + h1 * b2d1 + h2 * b2d2)
        wdd1 = h0 * b1d0 + h1 * b1d1 + h2 * b1d2
        wdd2 = yaw_rate_d * b3d2
        # R^T Rd Omega_d = E^T Omega_d
        wd0 = E00 * wdd0 + E10 * wdd1 + E20 * wdd2
        wd1 = E01 * wdd0 + E11 * wdd1 + E21 * wdd2
        wd2 = E02 * wdd0 + E12 * wdd1 + E22 * wdd2
        om0, om1, om2 = self.rate
        eW0, eW1, eW2 = om0 - wd0, om1 - wd1, om2 - wd2
        J0, J1, J2 = self._J
        Jw0, Jw1, Jw2 = J0 * om0, J1 * om1, J2 * om2
        # M = -kR e_R - kW e_W + Omega x J Omega - J (Omega x R^T Rd Omega_d)
        kR0, kR1, kR2 = self._kR
        kW0, kW1, kW2 = self._kW
        M0 = -kR0 * eR0 - kW0 * eW0 + (om1 * Jw2 - om2 * Jw1) - J0 * (om1 * wd2 - om2 * wd1)
        M1 = -kR1 * eR1 - kW1 * eW1 + (om2 * Jw0 - om0 * Jw2) - J1 * (om2 * wd0 - om0 * wd2)
        M2 = -kR2 * eR2 - kW2 * eW2 + (om0 * Jw1 - om1 * Jw0) - J2 * (om0 * wd1 - om1 * wd0)
        forces, raw, sat = self._allocate(f, M0, M1, M2)
        # Z-Y-X Euler angles of Rd = [b1d b2d b3d] (columns)
        r20 = b1d2 if b1d2 < 1.0 else 1.0  # max(-1.0, min(1.0, Rd20))
        r20 = r20 if r20 > -1.0 else -1.0
        phi_d = math.atan2(b2d2, b3d2)
        theta_d = -math.asin(r20)
        psi_d = math.atan2(b1d1, b1d0)
        self._signals = (
            *v,
            F0,
            F1,
            F2,
            phi_d,
            theta_d,
            psi_d,
            eR0,
            eR1,
            eR2,
            eW0,
            eW1,
            eW2,
            f,
            M0,
            M1,
            M2,
            *raw,
            float(sat),
        )
        return forces

    def signals(self) -> tuple[float, ...]:
        return self._signals


class LeeOracle(_Lee):
    """Geometric SE(3) tracking fed the true velocity (oracle upper bound)."""

    name: ClassVar[str] = "lee_oracle"
    oracle_channels: ClassVar[tuple[str, ...]] = ("velocity",)
    velocity_source: ClassVar[str] = "oracle"

    def observe_oracle(self, oracle: Oracle) -> None:
        super().observe_oracle(oracle)
        self._velocity = oracle.velocity


class LeeEstimated(_Lee):
    """Geometric SE(3) tracking with velocity from filtered finite differences of position."""

    name: ClassVar[str] = "lee_estimated"
    velocity_source: ClassVar[str] = "finite_difference"
    GAINS: ClassVar[Mapping[str, Any]] = {
        **_Lee.GAINS,
        "velocity_cutoff_hz": 15.0,  # first-order low-pass on the finite difference [Hz]
    }

    def __init__(
        self, vehicle: VehicleParams, gains: Mapping[str, Any], period: float, **kwargs: Any
    ):
        super().__init__(vehicle, gains, period, **kwargs)
        self._wc = 2.0 * math.pi * self.gains["velocity_cutoff_hz"]
        self._p_last: Vec3 | None = None
        self._t_last = 0.0

    def reset(self, meas: Measurement, ref: Reference) -> None:
        # start from the reference velocity: the best prior without a velocity measurement
        self._velocity = ref.velocity
        self._p_last = meas.position
        self._t_last = meas.t

    def _velocity_estimate(self, meas: Measurement) -> Vec3:
        p = meas.position
        last = self._p_last
        if last is not None and p != last and meas.t > self._t_last:
            # a new position sample: finite difference over the time since the previous one
            gap = meas.t - self._t_last
            inv = 1.0 / gap
            raw = ((p[0] - last[0]) * inv, (p[1] - last[1]) * inv, (p[2] - last[2]) * inv)
            a = 1.0 - math.exp(-self._wc * gap)  # exact first-order low-pass over the gap
            v = self._velocity
            self._velocity = (
                v[0] + a * (raw[0] - v[0]),
                v[1] + a * (raw[1] - v[1]),
                v[2] + a * (raw[2] - v[2]),
            )
            self._p_last = p
            self._t_last = meas.t
        return self._velocity


class LeeINS(_Lee):
    """Geometric SE(3) tracking with the onboard estimator's velocity (INS-style, estimated)."""

    name: ClassVar[str] = "lee_ins"
    velocity_source: ClassVar[str] = "estimator"

    def _velocity_estimate(self, meas: Measurement) -> Vec3:
        return self.estimator.velocity
