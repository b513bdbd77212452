"""The seed paper's velocity-free hierarchical controller, as corrected by CONTROL_SPEC.md.

"A Hierarchical Tracking Controller for Quadrotor Without Linear Velocity Measurements":

* position loop (outer): a tanh nonlinear filter of the position error replaces the velocity
  (spec 4.1), the virtual control U = -kp tanh(e) - kd tanh(v) + eta_d_ddot + g e3 (4.2, with the
  tilt/vertical guard), thrust and desired attitude from U (4.3); optional bounded-level x/y form
  (4.5);
* command filters for the derivatives a velocity-free controller cannot compute (5.2);
* attitude loop (inner): backstepping with barrier Lyapunov functions on roll and pitch
  (5.3-5.6), torque with the corrected signs;
* allocation with priority thrust > roll/pitch > yaw (6); discrete update order of section 7.

It reads only position, accelerometer and gyro: the attitude its laws use is the onboard estimate
(``self.attitude``, quadmj.estimation, CONTROL_SPEC 12) and the body rate the bias-corrected gyro
(``self.rate``). It never receives any linear velocity, true or estimated (the estimator's
internal velocity is not read here). With the ``attitude`` oracle channel it runs on the true
attitude and the raw gyro instead (the paper's assumption; an ablation). Deviations from the
spec, and why:

* G_a compensation (6.3) uses the rotor speeds allocated at the previous tick (the spec allows it;
  |G_a| < 1e-3 N m) instead of a second allocation pass: it halves the allocation cost.
* The yaw prefilter input is unwrapped onto the branch nearest its state (a heading reference
  that wraps at +-pi would otherwise command a full turn).
* V_att (5.7) adds the dimensionless barrier function V1 to a rotational energy: the paper
  weights V1 by an implicit 1 N m, which is the coupling term beta's scale in the torque (5.6).
  ``blf_weight`` makes that weight a gain (default 1 N m: the paper's, bit for bit); the torque
  uses -blf_weight beta and V_att = blf_weight V1 + 0.5 Omega_e' I Omega_e, for which 5.7 holds
  as written. On another vehicle the default weight scales with its inertia and time scale
  (quadmj.controllers.gains), like every other default gain.
* V_p (4.4) needs the true velocity error, which this controller cannot know. It reports the
  velocity-free part ``V_p_potential`` = sum kp ln cosh(e) + (kd/B) ln cosh(v) (bounded-level
  form: its own potential), and the run adds 0.5 |e_dot|^2 from ground truth for the recording.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any, ClassVar

import numpy as np

from quadmj import _checks as checks
from quadmj.allocation import allocate, allocator, is_paper_layout
from quadmj.controllers.base import Controller, VehicleParams
from quadmj.errors import InitialStateError
from quadmj.rotations import TWO_PI, euler_from_quat, log_cosh, second_order_zoh, wrap_angle
from quadmj.types import Measurement, Reference

_PI = math.pi
_TWO_PI = TWO_PI
_LN2 = math.log(2.0)  # as quadmj.rotations.log_cosh
_exp = math.exp
_log1p = math.log1p


def _mapped(*fns_x: Any) -> np.ndarray:
    """``_mapped(f, g, x)``: f(g(x)) of each element of the array x, with math's functions, same
    shape (derive_signals: numpy's own vectorised exp/log differ from math's in the last bit)."""
    *fns, x = fns_x
    it = iter(x.ravel().tolist())
    for fn in reversed(fns):
        it = map(fn, it)
    return np.fromiter(it, float, x.size).reshape(x.shape)


_SIGNALS = (
    ("v", 3),  # filter output v (4.1), a scaled, lagged velocity error [m/s]
    ("U", 3),  # virtual control after the guard [m/s^2]
    ("attitude_desired", 3),  # phi_d, theta_d (from U), psi_d (raw reference) [rad]
    ("attitude_commanded", 3),  # phi_c, theta_c, psi_c (command-filter outputs) [rad]
    ("attitude_error", 3),  # e_phi, e_theta, e_psi [rad]
    ("alpha", 3),  # virtual rates alpha (5.5) [rad/s]
    ("rate_error", 3),  # Omega_e = Omega - alpha [rad/s]
    ("thrust", 1),  # T = m_hat |U| [N]
    ("torque", 3),  # tau (5.6) [N m]
    ("V_p_potential", 1),  # velocity-free part of V_p (4.4 / 4.5)
    ("V_att", 1),  # blf_weight V1 + 0.5 Omega_e' I Omega_e (5.7)
    ("barrier_margin", 2),  # 1 - |e_phi|/kb_phi, 1 - |e_theta|/kb_theta
    ("force_unsaturated", 4),  # M^-1 (T, tau) before saturation [N]
    ("saturated", 1),  # 1 when the allocation saturated
    ("guard", 1),  # 1 when the U guard (4.2) acted
)


class HierarchicalBLF(Controller):
    """Velocity-free tanh-filter position loop + BLF backstepping attitude loop (CONTROL_SPEC)."""

    name: ClassVar[str] = "hierarchical_blf"
    has_barrier: ClassVar[bool] = True
    signal_names: ClassVar[tuple[str, ...]] = tuple(n for n, _ in _SIGNALS)
    signal_sizes: ClassVar[tuple[int, ...]] = tuple(s for _, s in _SIGNALS)
    # The Lyapunov functions and the margins only feed the recording: computed per chunk from
    # the tick's signals (derive_signals), not in the tick. The position error e of the tick is
    # their one input that is not a signal: returned first by signals(), not recorded.
    derived_signals: ClassVar[tuple[str, ...]] = ("V_p_potential", "V_att", "barrier_margin")
    auxiliary_signals: ClassVar[tuple[tuple[str, int], ...]] = (("position_error", 3),)
    GAINS: ClassVar[Mapping[str, Any]] = {
        "A": (40.0, 40.0, 40.0),  # filter gain [1/s] (4.1)
        "B": (30.0, 30.0, 30.0),  # filter gain [1/s] (4.1)
        "kp": (160.0, 160.0, 160.0),  # position tanh level/slope [m/s^2] (4.2)
        "kd": (20.0, 20.0, 20.0),  # damping tanh level [m/s^2] (4.2)
        "k_phi": 4.0,  # roll error gain [1/s] (5.5)
        "k_theta": 8.0,  # pitch error gain [1/s]
        "k_psi": 4.0,  # yaw error gain [1/s]
        "K_e": (7.0, 7.0, 7.0),  # rate-error gain [N m s] (5.6, sign -)
        "kb_phi": 0.9,  # roll barrier width [rad] (5.4)
        "kb_theta": 0.9,  # pitch barrier width [rad]
        "guard": True,  # apply the U guard (4.2)
        "tilt_max": 0.5,  # guard's tilt limit [rad]
        "uz_min_fraction": 0.2,  # guard's U_z floor, as a fraction of g
        "deriv": "cf2",  # roll/pitch derivative source: cf2 | dirty (5.2)
        "w_cf": 80.0,  # command filter natural frequency [rad/s]
        "z_cf": 0.5,  # command filter damping [-]
        "w_dd": 100.0,  # dirty-derivative bandwidth (deriv: dirty) [rad/s]
        "yaw_ref": "filter",  # filter (prefilter psi_d) | raw (paper's step) (5.2)
        "w_psi": 4.0,  # yaw prefilter natural frequency [rad/s]
        "z_psi": 1.0,  # yaw prefilter damping [-]
        "w_a": 50.0,  # alpha dirty-derivative bandwidth [rad/s]
        "xy_levels": False,  # bounded-level x/y form (4.5)
        "Lp": 2.5,  # its position level [m/s^2]
        "Ld": 2.5,  # its damping level [m/s^2]
        "gyro_compensation": True,  # cancel G_a in the torque (5.6)
        "blf_weight": 1.0,  # weight of V1 in V_att [N m] (5.7; the paper's implicit 1)
    }
    CHOICES: ClassVar[Mapping[str, tuple[str, ...]]] = {
        "deriv": ("cf2", "dirty"),
        "yaw_ref": ("filter", "raw"),
    }

    @classmethod
    def default_gains(cls, vehicle: VehicleParams, reference: VehicleParams) -> dict[str, Any]:
        """The printed gains time-scaled to ``vehicle`` (quadmj.controllers.gains,
        docs/vehicles.md) from ``reference``, the vehicle they were designed for: exactly
        :attr:`GAINS` on it."""
        from quadmj.controllers.gains import blf_gains

        return {**cls.GAINS, **blf_gains(vehicle, cls.GAINS, reference)}

    @classmethod
    def check_gains(cls, gains: Mapping[str, Any]) -> None:
        for key in ("kb_phi", "kb_theta", "tilt_max"):
            if not 0.0 < gains[key] < math.pi / 2:
                raise checks.expected(key, "a number in (0, pi/2) rad", gains[key])
        if not 0.0 < gains["uz_min_fraction"] < 1.0:
            raise checks.expected("uz_min_fraction", "a number in (0, 1)", gains["uz_min_fraction"])

    def __init__(
        self, vehicle: VehicleParams, gains: Mapping[str, Any], period: float, **kwargs: Any
    ):
        super().__init__(vehicle, gains, period, **kwargs)
        g = self.gains
        h = self.period
        self._g = vehicle.gravity
        self._m = vehicle.mass
        self._I = vehicle.inertia
        self._uz_min = g["uz_min_fraction"] * vehicle.gravity
        self._tan_tilt = math.tan(g["tilt_max"])
        # the command filter's and the yaw prefilter's ZOH, flat: (Phi11, Phi12, Phi21, Phi22,
        # Gam1, Gam2)
        transition, gain = second_order_zoh(g["w_cf"], g["z_cf"], h)
        self._cf_zoh = (*transition, *gain)
        transition, gain = second_order_zoh(g["w_psi"], g["z_psi"], h)
        self._psi_zoh = (*transition, *gain)
        self._a_alpha = math.exp(-g["w_a"] * h)
        self._a_dirty = math.exp(-g["w_dd"] * h)
        # The gains and vehicle numbers the tick uses, resolved once (self.gains is read here only;
        # editing it later does not retune the controller). Derived constants are computed with
        # the same expressions the tick would use, so results do not depend on this caching.
        self._B, self._kp, self._kd = g["B"], g["kp"], g["kd"]
        self._hA = tuple(h * a for a in g["A"])
        self._kd_B = tuple(kd / b for kd, b in zip(g["kd"], g["B"], strict=True))
        self._k_phi, self._k_theta, self._k_psi = g["k_phi"], g["k_theta"], g["k_psi"]
        self._K_e = g["K_e"]
        self._kb_phi, self._kb_theta = g["kb_phi"], g["kb_theta"]
        self._kbp2, self._kbt2 = g["kb_phi"] ** 2, g["kb_theta"] ** 2
        self._guard = g["guard"]
        self._cf2 = g["deriv"] == "cf2"
        self._dirty = g["deriv"] == "dirty"
        self._yaw_filter = g["yaw_ref"] == "filter"
        self._w_dd, self._w_a = g["w_dd"], g["w_a"]
        self._xy_levels = g["xy_levels"]
        self._Lp, self._Ld = g["Lp"], g["Ld"]
        # bounded-level x/y potential weights Lp^2/kp and Ld^2/(kd B) (4.5)
        self._pot_e = tuple(g["Lp"] * g["Lp"] / kp for kp in g["kp"])
        self._pot_v = tuple(
            g["Ld"] * g["Ld"] / (kd * b) for kd, b in zip(g["kd"], g["B"], strict=True)
        )
        self._gyro_comp = g["gyro_compensation"]
        self._ir = vehicle.rotor_inertia
        self._ik = 1.0 / vehicle.thrust_factor
        self._alloc = (vehicle.arm, vehicle.kappa, vehicle.force_min, vehicle.force_max)
        self._arm2, self._kappa4 = 2.0 * vehicle.arm, 4.0 * vehicle.kappa  # allocate's divisors
        # The paper's "+" layout takes the allocation written out below (allocate's expressions);
        # any other layout the general inverse of its own mixing matrix (quadmj.allocation).
        self._plus = is_paper_layout(vehicle)
        self._allocate = allocator(vehicle)
        # rotor angular-velocity directions -s_i along +zB for h_r (exact: the paper's
        # -w1 + w2 - w3 + w4)
        self._spins = tuple(-float(s) for s in vehicle.rotor_spins)
        self._b_alpha = 1 - self._a_alpha
        self._crossed = False
        self._w1 = g["blf_weight"]  # weight of V1: multiplies beta in the torque
        self._signals: tuple[float, ...] = ()

    # ----------------------------------------------------------------------------------------
    def _U(
        self,
        e: tuple[float, float, float],
        v: tuple[float, float, float],
        acc_d: tuple[float, float, float],
    ) -> tuple[float, float, float, float, bool]:
        """Virtual control (4.2 / 4.5) and guard; returns (Ux, Uy, Uz, potential, guard_acted)."""
        kp, kd = self._kp, self._kd
        th = math.tanh
        ex, ey, ez = e
        vx, vy, vz = v
        if self._xy_levels:
            lp, ld = self._Lp, self._Ld
            pe, pv = self._pot_e, self._pot_v
            ux = -lp * th(kp[0] * ex / lp) - ld * th(kd[0] * vx / ld) + acc_d[0]
            uy = -lp * th(kp[1] * ey / lp) - ld * th(kd[1] * vy / ld) + acc_d[1]
            pot_x = pe[0] * log_cosh(kp[0] * ex / lp) + pv[0] * log_cosh(kd[0] * vx / ld)
            pot_y = pe[1] * log_cosh(kp[1] * ey / lp) + pv[1] * log_cosh(kd[1] * vy / ld)
        else:
            kd_b = self._kd_B
            ux = -kp[0] * th(ex) - kd[0] * th(vx) + acc_d[0]
            uy = -kp[1] * th(ey) - kd[1] * th(vy) + acc_d[1]
            pot_x = kp[0] * log_cosh(ex) + kd_b[0] * log_cosh(vx)
            pot_y = kp[1] * log_cosh(ey) + kd_b[1] * log_cosh(vy)
        uz = -kp[2] * th(ez) - kd[2] * th(vz) + acc_d[2] + self._g
        pot_z = kp[2] * log_cosh(ez) + self._kd_B[2] * log_cosh(vz)
        pot = pot_x + pot_y + pot_z
        acted = False
        if self._guard:
            if uz < self._uz_min:
                uz = self._uz_min
                acted = True
            hxy = math.hypot(ux, uy)
            hmax = uz * self._tan_tilt
            if hxy > hmax:
                s = hmax / hxy
                ux *= s
                uy *= s
                acted = True
        return ux, uy, uz, pot, acted

    @staticmethod
    def _desired_attitude(ux: float, uy: float, uz: float, psi_c: float) -> tuple[float, float]:
        n = math.sqrt(ux * ux + uy * uy + uz * uz)
        cp, sp = math.cos(psi_c), math.sin(psi_c)
        arg = (ux * sp - uy * cp) / n
        arg = -1.0 if arg < -1.0 else (1.0 if arg > 1.0 else arg)
        return math.asin(arg), math.atan2(ux * cp + uy * sp, uz)

    def _alpha(self, ang, omega, e_ang, rates_c) -> tuple[float, float, float]:
        phi, theta, _ = ang
        _, q, r = omega
        e_phi, e_theta, e_psi = e_ang
        phi_c_dot, theta_c_dot, psi_c_dot = rates_c
        cf, sf = math.cos(phi), math.sin(phi)
        ct, tt = math.cos(theta), math.tan(theta)
        a_p = phi_c_dot - self._k_phi * e_phi - sf * tt * q - cf * tt * r
        a_q = -self._k_theta * cf * e_theta + (sf / cf) * r + theta_c_dot / cf
        a_r = (ct / cf) * (psi_c_dot - (sf / ct) * q - self._k_psi * e_psi)
        return a_p, a_q, a_r

    def _commanded(self) -> tuple[tuple[float, float, float], tuple[float, float, float]]:
        """(phi_c, theta_c, psi_c) and their rates as the attitude loop uses them this tick."""
        if self._cf2:
            (phi, phi_rate), (theta, theta_rate) = self._phi_c, self._theta_c
        else:
            phi, theta = self._phi_d, self._theta_d
            w = self._w_dd
            phi_rate, theta_rate = w * (phi - self._dx[0]), w * (theta - self._dx[1])
        if self._yaw_filter:
            psi, psi_rate = self._psi_c
        else:
            psi, psi_rate = self._psi_raw, self._psi_raw_rate
        return (phi, theta, psi), (phi_rate, theta_rate, psi_rate)

    # ----------------------------------------------------------------------------------------
    def reset(self, meas: Measurement, ref: Reference) -> None:
        """Initial conditions of CONTROL_SPEC 7 and the barrier precondition of 5.4 (Lemma 1)."""
        g = self.gains
        p, pd = meas.position, ref.position
        e = (p[0] - pd[0], p[1] - pd[1], p[2] - pd[2])
        self._qf = [-g["B"][i] * e[i] for i in range(3)]
        phi, theta, psi = euler_from_quat(self.attitude)
        self._psi_c = [psi, 0.0]
        self._psi_raw, self._psi_raw_rate = ref.yaw, ref.yaw_rate
        psi_c0 = psi if g["yaw_ref"] == "filter" else ref.yaw
        ux, uy, uz, _, _ = self._U(e, (0.0, 0.0, 0.0), ref.acceleration)
        phi_d, theta_d = self._desired_attitude(ux, uy, uz, psi_c0)
        self._phi_d, self._theta_d = phi_d, theta_d
        self._phi_c = [phi_d, 0.0]
        self._theta_c = [theta_d, 0.0]
        self._dx = [phi_d, theta_d]
        self._x_a = (0.0, 0.0, 0.0)
        self._prev_forces = (self._m * self._g / 4.0,) * 4
        ang_c, rate_c = self._commanded()
        e_ang = (phi - ang_c[0], theta - ang_c[1], wrap_angle(psi - ang_c[2]))
        for _ in range(2):
            self._x_a = self._alpha((phi, theta, psi), self.rate, e_ang, rate_c)
        for name, err, kb in (("roll", e_ang[0], g["kb_phi"]), ("pitch", e_ang[1], g["kb_theta"])):
            if abs(err) >= kb:
                raise InitialStateError(
                    f"initial {name} error {err:+.4f} rad is outside the barrier "
                    f"|e| < {kb} rad (kb_{'phi' if name == 'roll' else 'theta'}): the paper's "
                    "Lemma 1 needs the initial error inside the barrier"
                )

    def update(self, meas: Measurement, ref: Reference) -> tuple[float, float, float, float]:
        """One tick of CONTROL_SPEC section 7.

        The helpers (:meth:`_commanded`, :meth:`_U`, :meth:`_desired_attitude`, :meth:`_alpha`,
        ``euler_from_quat``, ``wrap_angle``, ``log_cosh``, ``allocate``'s unsaturated case) are
        written out here with their exact floating-point expressions: this runs every tick, and
        the calls, tuples and attribute loads cost more than the arithmetic. :meth:`reset` and
        the tests use the helpers themselves.
        """
        th = math.tanh
        sqrt = math.sqrt
        cos = math.cos
        sin = math.sin
        _, p, _, _ = meas
        pd, _, acc_d, _, yaw_d, yaw_rate_d = ref
        # 1-2. errors and filter output (4.1)
        ex, ey, ez = p[0] - pd[0], p[1] - pd[1], p[2] - pd[2]
        B0, B1, B2 = self._B
        qf = self._qf
        vx, vy, vz = qf[0] + B0 * ex, qf[1] + B1 * ey, qf[2] + B2 * ez
        tvx, tvy, tvz = th(vx), th(vy), th(vz)  # tanh(v): in U (4.2) and in the filter update
        # the commanded yaw and its rate (5.2), as _commanded()
        if self._yaw_filter:
            psi_c, psi_c_dot = self._psi_c
        else:
            psi_c, psi_c_dot = yaw_d, yaw_rate_d
        # 3. virtual control (4.2 / 4.5), as _U() (its potential: derive_signals)
        kp0, kp1, kp2 = self._kp
        kd0, kd1, kd2 = self._kd
        if self._xy_levels:
            lp, ld = self._Lp, self._Ld
            ux = -lp * th(kp0 * ex / lp) - ld * th(kd0 * vx / ld) + acc_d[0]
            uy = -lp * th(kp1 * ey / lp) - ld * th(kd1 * vy / ld) + acc_d[1]
        else:
            ux = -kp0 * th(ex) - kd0 * tvx + acc_d[0]
            uy = -kp1 * th(ey) - kd1 * tvy + acc_d[1]
        uz = -kp2 * th(ez) - kd2 * tvz + acc_d[2] + self._g
        # 4. the guard (4.2): U_z floor, then the tilt limit on the horizontal part
        guard = False
        if self._guard:
            uz_min = self._uz_min
            if uz < uz_min:
                uz = uz_min
                guard = True
            hxy = math.hypot(ux, uy)
            hmax = uz * self._tan_tilt
            if hxy > hmax:
                s = hmax / hxy
                ux *= s
                uy *= s
                guard = True
        # 5. thrust T = m_hat |U| and desired attitude (4.3), as _desired_attitude()
        n = sqrt(ux * ux + uy * uy + uz * uz)
        thrust = self._m * n
        cp, sp = cos(psi_c), sin(psi_c)
        arg = (ux * sp - uy * cp) / n
        arg = -1.0 if arg < -1.0 else (1.0 if arg > 1.0 else arg)
        phi_d, theta_d = math.asin(arg), math.atan2(ux * cp + uy * sp, uz)
        # the commanded roll/pitch and their rates (5.2), as _commanded()
        if self._cf2:
            x = self._phi_c
            phi_c, phi_c_dot = x[0], x[1]
            x = self._theta_c
            theta_c, theta_c_dot = x[0], x[1]
        else:
            self._phi_d, self._theta_d = phi_d, theta_d
            w = self._w_dd
            dx = self._dx
            phi_c, theta_c = phi_d, theta_d
            phi_c_dot, theta_c_dot = w * (phi_d - dx[0]), w * (theta_d - dx[1])
        # 6. attitude (euler_from_quat of the estimate), errors, virtual rates alpha (5.5)
        qw, qx, qy, qz = self.attitude
        r31 = 2.0 * (qx * qz - qw * qy)
        r31 = -1.0 if r31 < -1.0 else (1.0 if r31 > 1.0 else r31)
        phi = math.atan2(2.0 * (qy * qz + qw * qx), 1.0 - 2.0 * (qx * qx + qy * qy))
        theta = -math.asin(r31)
        psi = math.atan2(2.0 * (qx * qy + qw * qz), 1.0 - 2.0 * (qy * qy + qz * qz))
        pr, qr, rr = self.rate
        e_phi = phi - phi_c
        e_theta = theta - theta_c
        e_psi = (psi - psi_c + _PI) % _TWO_PI - _PI  # wrap_angle
        cf, sf = cos(phi), sin(phi)
        ct, tt = cos(theta), math.tan(theta)
        a_p = phi_c_dot - self._k_phi * e_phi - sf * tt * qr - cf * tt * rr
        a_q = -self._k_theta * cf * e_theta + (sf / cf) * rr + theta_c_dot / cf
        a_r = (ct / cf) * (psi_c_dot - (sf / ct) * qr - self._k_psi * e_psi)
        # alpha_dot by the dirty derivative of alpha (5.5)
        wa = self._w_a
        xa0, xa1, xa2 = self._x_a
        ad_p, ad_q, ad_r = wa * (a_p - xa0), wa * (a_q - xa1), wa * (a_r - xa2)
        # 7. BLF coupling, torque (5.6), allocation (6)
        kbp2, kbt2 = self._kbp2, self._kbt2
        dp, dt_ = kbp2 - e_phi * e_phi, kbt2 - e_theta * e_theta
        self._crossed = dp <= 0.0 or dt_ <= 0.0
        ix, iy, iz = self._I
        oe_p, oe_q, oe_r = pr - a_p, qr - a_q, rr - a_r
        ke0, ke1, ke2 = self._K_e
        # Omega x (I Omega)
        gx = qr * iz * rr - rr * iy * qr
        gy = rr * ix * pr - pr * iz * rr
        gz = pr * iy * qr - qr * ix * pr
        if self._gyro_comp:
            ik = self._ik
            f1, f2, f3, f4 = self._prev_forces
            # w_i = sqrt(max(f_i, 0) / k) (max written out: the builtin is slow here)
            s1, s2, s3, s4 = self._spins
            hr = self._ir * (
                s1 * sqrt((0.0 if f1 < 0.0 else f1) * ik)
                + s2 * sqrt((0.0 if f2 < 0.0 else f2) * ik)
                + s3 * sqrt((0.0 if f3 < 0.0 else f3) * ik)
                + s4 * sqrt((0.0 if f4 < 0.0 else f4) * ik)
            )
            gx += hr * qr
            gy -= hr * pr
        # w1 beta, beta = (e_phi / dp, cf e_theta / dt, (cf / ct) e_psi); w1 = 1 N m (the
        # paper's) multiplies exactly: (1.0 * x) / y is x / y bit for bit
        w1 = self._w1
        tx = gx + ix * ad_p - ke0 * oe_p - w1 * e_phi / dp
        ty = gy + iy * ad_q - ke1 * oe_q - w1 * cf * e_theta / dt_
        tz = gz + iz * ad_r - ke2 * oe_r - w1 * (cf / ct) * e_psi
        # allocation: M^-1 (T, tau) (6.1), as allocate(); the priority (6.2) when it saturates
        if self._plus:
            arm2 = self._arm2  # 2 l
            a = 0.25 * thrust
            fx = tx / arm2
            fy = ty / arm2
            fz = tz / self._kappa4  # 4 kappa
            arm, kappa, f_min, f_max = self._alloc
            r1, r2, r3, r4 = a - fx + fz, a + fy - fz, a + fx + fz, a - fy - fz
            if (
                r1 >= f_min
                and r2 >= f_min
                and r3 >= f_min
                and r4 >= f_min
                and r1 <= f_max
                and r2 <= f_max
                and r3 <= f_max
                and r4 <= f_max
            ):
                forces = (r1, r2, r3, r4)
                sat = 0.0
            else:  # (or a NaN): allocate decides, with its own min/max
                forces, _, saturated = allocate(thrust, tx, ty, tz, arm, kappa, f_min, f_max)
                sat = float(saturated)
        else:  # any other layout: the inverse of its own mixing matrix, same priority
            forces, (r1, r2, r3, r4), saturated = self._allocate(thrust, tx, ty, tz)
            sat = float(saturated)
        self._prev_forces = forces
        # signals of this tick (before the state update): tick_signals() order, the auxiliary
        # position error first; V_p_potential, V_att, barrier_margin come from derive_signals
        self._signals = (
            ex,
            ey,
            ez,
            vx,
            vy,
            vz,
            ux,
            uy,
            uz,
            phi_d,
            theta_d,
            yaw_d,
            phi_c,
            theta_c,
            psi_c,
            e_phi,
            e_theta,
            e_psi,
            a_p,
            a_q,
            a_r,
            oe_p,
            oe_q,
            oe_r,
            thrust,
            tx,
            ty,
            tz,
            r1,
            r2,
            r3,
            r4,
            sat,
            1.0 if guard else 0.0,
        )
        # 8. state update with the inputs held over [t_k, t_k + h)
        hA0, hA1, hA2 = self._hA
        qf[0] -= hA0 * tvx
        qf[1] -= hA1 * tvy
        qf[2] -= hA2 * tvz
        p11, p12, p21, p22, g1, g2 = self._cf_zoh
        x = self._phi_c
        x0 = x[0]
        x[0], x[1] = p11 * x0 + p12 * x[1] + g1 * phi_d, p21 * x0 + p22 * x[1] + g2 * phi_d
        x = self._theta_c
        x0 = x[0]
        x[0], x[1] = p11 * x0 + p12 * x[1] + g1 * theta_d, p21 * x0 + p22 * x[1] + g2 * theta_d
        p11, p12, p21, p22, g1, g2 = self._psi_zoh
        x = self._psi_c
        x0 = x[0]
        # Filter the yaw reference on the branch nearest the filter state, so that a heading that
        # wraps from +pi to -pi is a small step, not a full turn (not in the spec, needed).
        yd = x0 + ((yaw_d - x0 + _PI) % _TWO_PI - _PI)  # wrap_angle
        x[0], x[1] = p11 * x0 + p12 * x[1] + g1 * yd, p21 * x0 + p22 * x[1] + g2 * yd
        if self._dirty:  # the dirty derivative's state (5.2), read only in that mode
            ad_ = self._a_dirty
            dx = self._dx
            dx[0], dx[1] = ad_ * dx[0] + (1 - ad_) * phi_d, ad_ * dx[1] + (1 - ad_) * theta_d
        aa, ba = self._a_alpha, self._b_alpha  # ba = 1 - aa
        self._x_a = (aa * xa0 + ba * a_p, aa * xa1 + ba * a_q, aa * xa2 + ba * a_r)
        return forces

    def signals(self) -> tuple[float, ...]:
        return self._signals

    def derive_signals(
        self, signals: Mapping[str, np.ndarray], names: Sequence[str] | None = None
    ) -> dict[str, np.ndarray]:
        """V_p_potential (4.4 / 4.5), V_att (5.7) and the barrier margins of a chunk of ticks
        (``names``: only those; None: all three).

        From the tick's position error e, filter output v, attitude error and rate error, with
        the expressions the scalar code uses (:meth:`_U`'s potential, :func:`log_cosh`), element
        by element: numpy for the arithmetic (the same IEEE operations) and math's exp, log1p
        and log mapped over the rows (numpy's differ from them in the last bit, and the
        potential's |x| + ln(1 + e^(-2|x|)) - ln 2 cancels near 0: an ulp there is visible).
        """
        want = self.derived_signals if names is None else names
        e_att = signals["attitude_error"]
        e_phi, e_theta, e_psi = e_att[:, 0], e_att[:, 1], e_att[:, 2]
        out: dict[str, np.ndarray] = {}
        if "V_p_potential" in want:
            out["V_p_potential"] = self._potential(signals["position_error"], signals["v"])
        if "V_att" in want:
            out["V_att"] = self._v_att(e_phi, e_theta, e_psi, signals["rate_error"])
        if "barrier_margin" in want:
            out["barrier_margin"] = np.column_stack(
                [1.0 - np.abs(e_phi) / self._kb_phi, 1.0 - np.abs(e_theta) / self._kb_theta]
            )
        return out

    def _potential(self, e: np.ndarray, v: np.ndarray) -> np.ndarray:
        """V_p_potential of :meth:`derive_signals` (rows of e and v)."""
        kp, kd, kd_b = self._kp, self._kd, self._kd_B
        # the arguments of the six log_cosh (x, y, z of e, then of v) and their weights
        if self._xy_levels:
            lp, ld = self._Lp, self._Ld
            pe, pv = self._pot_e, self._pot_v
            xe = [kp[0] * e[:, 0] / lp, kp[1] * e[:, 1] / lp, e[:, 2]]
            xv = [kd[0] * v[:, 0] / ld, kd[1] * v[:, 1] / ld, v[:, 2]]
            we, wv = (pe[0], pe[1], kp[2]), (pv[0], pv[1], kd_b[2])
        else:
            xe, xv = [e[:, 0], e[:, 1], e[:, 2]], [v[:, 0], v[:, 1], v[:, 2]]
            we, wv = kp, kd_b
        # log_cosh(x) = |x| + ln(1 + e^(-2|x|)) - ln 2, all six rows of arguments in one pass
        ax = np.abs(np.stack(xe + xv))
        lc = ax + _mapped(_log1p, _exp, -2.0 * ax) - _LN2
        pot_x = we[0] * lc[0] + wv[0] * lc[3]
        pot_y = we[1] * lc[1] + wv[1] * lc[4]
        pot_z = we[2] * lc[2] + wv[2] * lc[5]
        return pot_x + pot_y + pot_z

    def _v_att(
        self, e_phi: np.ndarray, e_theta: np.ndarray, e_psi: np.ndarray, oe: np.ndarray
    ) -> np.ndarray:
        """V_att of :meth:`derive_signals` (rows of the attitude and rate errors)."""
        kbp2, kbt2 = self._kbp2, self._kbt2
        dp, dt_ = kbp2 - e_phi * e_phi, kbt2 - e_theta * e_theta
        with np.errstate(divide="ignore", invalid="ignore"):
            # ln(kb^2 / (kb^2 - e^2)), +inf once the error is on or past the barrier
            lp_ = _mapped(math.log, np.where(dp > 0, kbp2 / dp, np.inf))
            lt_ = _mapped(math.log, np.where(dt_ > 0, kbt2 / dt_, np.inf))
        ix, iy, iz = self._I
        oe_p, oe_q, oe_r = oe[:, 0], oe[:, 1], oe[:, 2]
        w1 = self._w1  # V_att = w1 V1 + 0.5 Omega_e' I Omega_e ((w1 * 0.5) is 0.5 for w1 = 1)
        return (
            w1 * 0.5 * e_psi * e_psi
            + w1 * 0.5 * lp_
            + (w1 * 0.5 * lt_)
            + 0.5 * (ix * oe_p * oe_p + iy * oe_q * oe_q + iz * oe_r * oe_r)
        )

    def barrier_crossed(self) -> bool:
        return self._crossed
