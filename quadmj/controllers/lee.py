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

from quadmj.allocation import allocate
from quadmj.controllers.base import Controller, VehicleParams
from quadmj.rotations import rotation_from_quat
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


def _cross(a: Vec3, b: Vec3) -> Vec3:
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def _dot(a: Vec3, b: Vec3) -> float:
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def _unit(a: Vec3) -> Vec3:
    n = math.sqrt(_dot(a, a))
    return (a[0] / n, a[1] / n, a[2] / n)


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

    def __init__(
        self, vehicle: VehicleParams, gains: Mapping[str, Any], period: float, **kwargs: Any
    ):
        super().__init__(vehicle, gains, period, **kwargs)
        self._velocity: Vec3 = (0.0, 0.0, 0.0)
        self._signals: tuple[float, ...] = ()

    def _velocity_estimate(self, meas: Measurement) -> Vec3:
        return self._velocity

    def update(self, meas: Measurement, ref: Reference) -> tuple[float, float, float, float]:
        g = self.gains
        vh = self.vehicle
        m = vh.mass
        v = self._velocity_estimate(meas)
        p, pd, vd, ad, jd = meas.position, ref.position, ref.velocity, ref.acceleration, ref.jerk
        kx, kv = g["kx"], g["kv"]
        F = tuple(
            m * (-kx[i] * (p[i] - pd[i]) - kv[i] * (v[i] - vd[i]) + ad[i])
            + (m * vh.gravity if i == 2 else 0.0)
            for i in range(3)
        )
        R = rotation_from_quat(self.attitude)
        b3 = (R[0][2], R[1][2], R[2][2])
        f = _dot(F, b3)
        b3d = _unit(F)  # type: ignore[arg-type]
        b1c = (math.cos(ref.yaw), math.sin(ref.yaw), 0.0)
        b2d = _unit(_cross(b3d, b1c))
        b1d = _cross(b2d, b3d)
        # e_R = 0.5 vee(Rd^T R - R^T Rd); with E = Rd^T R: vee(E - E^T) = (E32-E23,E13-E31,E21-E12)
        cols = ((R[0][0], R[1][0], R[2][0]), (R[0][1], R[1][1], R[2][1]), b3)
        E = [[_dot(bd, c) for c in cols] for bd in (b1d, b2d, b3d)]
        eR = (0.5 * (E[2][1] - E[1][2]), 0.5 * (E[0][2] - E[2][0]), 0.5 * (E[1][0] - E[0][1]))
        fd = max(_dot(F, b3d), 1e-6)
        hj = m / fd
        jb = _dot(jd, b3d)
        hv = (hj * (jd[0] - jb * b3d[0]), hj * (jd[1] - jb * b3d[1]), hj * (jd[2] - jb * b3d[2]))
        wd_d = (-_dot(hv, b2d), _dot(hv, b1d), ref.yaw_rate * b3d[2])
        # R^T Rd Omega_d = E^T Omega_d
        wd0, wd1, wd2 = (
            E[0][i] * wd_d[0] + E[1][i] * wd_d[1] + E[2][i] * wd_d[2] for i in range(3)
        )
        wd = (wd0, wd1, wd2)
        om = self.rate
        eW = (om[0] - wd[0], om[1] - wd[1], om[2] - wd[2])
        J = vh.inertia
        Jw = (J[0] * om[0], J[1] * om[1], J[2] * om[2])
        gyr = _cross(om, Jw)
        ow = _cross(om, wd)  # Omega^ (R^T Rd Omega_d)
        kR, kW = g["kR"], g["kW"]
        M = tuple(-kR[i] * eR[i] - kW[i] * eW[i] + gyr[i] - J[i] * ow[i] for i in range(3))
        forces, raw, sat = allocate(
            f, M[0], M[1], M[2], vh.arm, vh.kappa, vh.force_min, vh.force_max
        )
        Rd = ((b1d[0], b2d[0], b3d[0]), (b1d[1], b2d[1], b3d[1]), (b1d[2], b2d[2], b3d[2]))
        phi_d = math.atan2(Rd[2][1], Rd[2][2])
        theta_d = -math.asin(max(-1.0, min(1.0, Rd[2][0])))
        psi_d = math.atan2(Rd[1][0], Rd[0][0])
        self._signals = (*v, *F, phi_d, theta_d, psi_d, *eR, *eW, f, *M, *raw, float(sat))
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
