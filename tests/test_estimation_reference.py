"""An independent reference check of the onboard attitude estimator (quadmj.estimation).

Written by a reviewer who did not write the estimator, against the physics only. Nothing here is
taken from quadmj/estimation.py or quadmj/rotations.py: the truths come from this file's own
rigid-body generator and its own rotation algebra (numpy), and every expected value follows from
the physics of the three sensors or from the linear theory of the gains:

* the vehicle's attitude R(t) (body -> world, z up) and position p(t) are analytic; the body rate
  is the exact derivative of R (Omega = vee(R^T dR/dt), central difference of the analytic R with
  a step of 1e-5 s, error ~1e-10), checked here by integrating it back into R;
* the accelerometer reads the exact specific force f_B = R^T (a + g e3), a = p'' (analytic); for a
  physical vehicle (thrust along body z) R follows from the thrust direction
  (a + g e3 - F_ext/m) / |.| and the heading, so that f_B = (T/m) e3 + R^T F_ext/m;
* the gyro reads Omega + b (a constant bias b), optionally with white noise; the position sensor
  reads p, optionally with white noise or a zero-order hold.

What the physics says must hold, and what is checked:

* tilt (the vertical seen from the body, R^T e3) converges from a misalignment; for small angles,
  with bias learning off, like exp(-k1 t); with it on, the tilt/bias loop is s^2 + k1 s + k1 kI;
* the gyro bias perpendicular to the vertical seen from the body is learned; the part along it is
  not: the heading then drifts at exactly b . (R^T e3), and not at all for a bias perpendicular
  to it (steady wind included: there the vertical is not the body z axis);
* the accelerometer is not a gravity sensor: on a brisk circle (3 m/s^2 centripetal, 0.30 rad of
  lean) the tilt estimate stays on the true lean, where a filter that takes f_B for gravity would
  settle atan(a/g) off;
* steady wind with a held tilt: tilt error below 1 mrad;
* robustness: free fall (f_B = 0), a large initial misalignment, 180-degree heading turns, the
  sign of the alignment quaternion, and non-finite input.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from quadmj.estimation import AttitudeEstimator, EstimatorSettings
from quadmj.types import Measurement

G = 9.81
H = 1e-3  # controller tick [s]
E3 = np.array([0.0, 0.0, 1.0])

# ---------------------------------------------------------------------------------------------
# Rotation algebra of our own (numpy, vectorised over a leading time axis)


def rot_x(a):
    a = np.asarray(a, dtype=float)
    c, s, o, z = np.cos(a), np.sin(a), np.ones_like(a), np.zeros_like(a)
    return np.stack(
        [np.stack([o, z, z], -1), np.stack([z, c, -s], -1), np.stack([z, s, c], -1)], -2
    )


def rot_y(a):
    a = np.asarray(a, dtype=float)
    c, s, o, z = np.cos(a), np.sin(a), np.ones_like(a), np.zeros_like(a)
    return np.stack(
        [np.stack([c, z, s], -1), np.stack([z, o, z], -1), np.stack([-s, z, c], -1)], -2
    )


def rot_z(a):
    a = np.asarray(a, dtype=float)
    c, s, o, z = np.cos(a), np.sin(a), np.ones_like(a), np.zeros_like(a)
    return np.stack(
        [np.stack([c, -s, z], -1), np.stack([s, c, z], -1), np.stack([z, z, o], -1)], -2
    )


def matrix_of_quaternion(q):
    """R of unit quaternions (..., 4) in (w, x, y, z), body -> world: v_W = q v_B q*."""
    q = np.asarray(q, dtype=float)
    w, x, y, z = np.moveaxis(q, -1, 0)
    return np.stack(
        [
            np.stack([w * w + x * x - y * y - z * z, 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),
            np.stack([2 * (x * y + w * z), w * w - x * x + y * y - z * z, 2 * (y * z - w * x)], -1),
            np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), w * w - x * x - y * y + z * z], -1),
        ],
        -2,
    )


def quaternion_of_matrix(r):
    """One unit quaternion (w, x, y, z) of a rotation matrix (Shepperd's method)."""
    r = np.asarray(r, dtype=float)
    tr = np.trace(r)
    i = int(np.argmax([tr, r[0, 0], r[1, 1], r[2, 2]]))
    if i == 0:
        s = 2.0 * math.sqrt(1.0 + tr)
        q = [0.25 * s, (r[2, 1] - r[1, 2]) / s, (r[0, 2] - r[2, 0]) / s, (r[1, 0] - r[0, 1]) / s]
    elif i == 1:
        s = 2.0 * math.sqrt(1.0 + r[0, 0] - r[1, 1] - r[2, 2])
        q = [(r[2, 1] - r[1, 2]) / s, 0.25 * s, (r[0, 1] + r[1, 0]) / s, (r[0, 2] + r[2, 0]) / s]
    elif i == 2:
        s = 2.0 * math.sqrt(1.0 + r[1, 1] - r[0, 0] - r[2, 2])
        q = [(r[0, 2] - r[2, 0]) / s, (r[0, 1] + r[1, 0]) / s, 0.25 * s, (r[1, 2] + r[2, 1]) / s]
    else:
        s = 2.0 * math.sqrt(1.0 + r[2, 2] - r[0, 0] - r[1, 1])
        q = [(r[1, 0] - r[0, 1]) / s, (r[0, 2] + r[2, 0]) / s, (r[1, 2] + r[2, 1]) / s, 0.25 * s]
    q = np.array(q)
    return q / np.linalg.norm(q)


def rodrigues(axis_angle):
    """exp(S(v)) of rotation vectors (..., 3)."""
    v = np.asarray(axis_angle, dtype=float)
    a = np.linalg.norm(v, axis=-1)[..., None, None]
    k = np.zeros((*v.shape[:-1], 3, 3))
    k[..., 0, 1], k[..., 0, 2], k[..., 1, 2] = -v[..., 2], v[..., 1], -v[..., 0]
    k[..., 1, 0], k[..., 2, 0], k[..., 2, 1] = v[..., 2], -v[..., 1], v[..., 0]
    safe = np.where(a > 0, a, 1.0)
    s1 = np.where(a > 0, np.sin(safe) / safe, 1.0)
    s2 = np.where(a > 0, (1 - np.cos(safe)) / safe**2, 0.5)
    return np.eye(3) + s1 * k + s2 * (k @ k)


def tilt_error(r_hat, r):
    """Angle between the estimated and the true vertical seen from the body (heading-free)."""
    u_hat = r_hat[..., 2, :]  # R^T e3
    u = r[..., 2, :]
    return np.arccos(np.clip(np.sum(u_hat * u, axis=-1), -1.0, 1.0))


def heading_error(r_hat, r):
    """Rotation about world z of R_hat R^T (exact when the tilt is right), unwrapped in time."""
    e = r_hat @ np.swapaxes(r, -1, -2)
    return np.unwrap(np.arctan2(e[..., 1, 0] - e[..., 0, 1], e[..., 0, 0] + e[..., 1, 1]))


# ---------------------------------------------------------------------------------------------
# The truth generator


class Truth:
    """Sampled truth of a rigid body: t (N,), p (N,3), R (N,3,3), omega (N,3) body, f (N,3) body.

    ``attitude(t) -> R (N,3,3)`` and ``motion(t) -> (p, a)`` are analytic and vectorised. The body
    rate is the exact derivative of the attitude, the specific force f_B = R^T (a + g e3).
    """

    DELTA = 1e-5

    def __init__(self, t, attitude, motion):
        self.t = np.asarray(t, dtype=float)
        self.attitude = attitude
        self.R = attitude(self.t)
        d = self.DELTA
        rdot = (attitude(self.t + d) - attitude(self.t - d)) / (2 * d)
        s = np.swapaxes(self.R, -1, -2) @ rdot  # S(omega) + O(d^2)
        self.omega = 0.5 * np.stack(
            [s[:, 2, 1] - s[:, 1, 2], s[:, 0, 2] - s[:, 2, 0], s[:, 1, 0] - s[:, 0, 1]], -1
        )
        self.p, self.a = motion(self.t)
        self.f = np.einsum("nji,nj->ni", self.R, self.a + G * E3)


def physical_attitude(motion, heading, wind=None):
    """R(t) of a quadrotor (thrust along body z) flying ``motion`` at heading ``heading(t)``.

    Newton: m a = T R e3 - m g e3 + F_ext, so R e3 = (a + g e3 - F_ext/m) / |.|; the body x axis
    is the heading direction projected perpendicular to the thrust axis.
    """

    def attitude(t):
        _, a = motion(t)
        thrust = a + G * E3
        if wind is not None:
            thrust = thrust - wind(t)
        b3 = thrust / np.linalg.norm(thrust, axis=-1, keepdims=True)
        psi = heading(t)
        c = np.stack([np.cos(psi), np.sin(psi), np.zeros_like(psi)], -1)
        b2 = np.cross(b3, c)
        b2 /= np.linalg.norm(b2, axis=-1, keepdims=True)
        b1 = np.cross(b2, b3)
        return np.stack([b1, b2, b3], -1)

    return attitude


def hover(p0=(0.0, 0.0, 1.0)):
    p0 = np.asarray(p0, dtype=float)

    def motion(t):
        return np.broadcast_to(p0, (*t.shape, 3)).copy(), np.zeros((*t.shape, 3))

    return motion


def circle(radius, speed_rate, ramp=2.0, z=1.0):
    """Horizontal circle about the origin, angular speed ramped smoothly from 0 to ``speed_rate``.

    (Positions and accelerations are analytic.)
    """
    w, T = speed_rate, ramp

    def motion(t):
        t = np.asarray(t, dtype=float)
        inr = t < T
        x = np.pi * np.minimum(t, T) / T
        ph = np.where(inr, 0.5 * w * (t - T / np.pi * np.sin(x)), w * (t - T) + 0.5 * w * T)
        d1 = np.where(inr, 0.5 * w * (1 - np.cos(x)), w)
        d2 = np.where(inr, 0.5 * w * np.pi / T * np.sin(x), 0.0)
        c, s = np.cos(ph), np.sin(ph)
        p = np.stack([radius * c, radius * s, np.full_like(t, z)], -1)
        a = np.stack(
            [radius * (-d1 * d1 * c - d2 * s), radius * (-d1 * d1 * s + d2 * c), np.zeros_like(t)],
            -1,
        )
        return p, a

    return motion


def figure_eight(ax, ay, nu, ramp=2.0, z=1.0):
    """Lissajous (ax sin(nu s), ay sin(2 nu s)) with s(t) ramped smoothly from rest."""
    T = ramp

    def motion(t):
        t = np.asarray(t, dtype=float)
        inr = t < T
        x = np.pi * np.minimum(t, T) / T
        s = np.where(inr, 0.5 * (t - T / np.pi * np.sin(x)), t - 0.5 * T)
        s1 = np.where(inr, 0.5 * (1 - np.cos(x)), 1.0)
        s2 = np.where(inr, 0.5 * np.pi / T * np.sin(x), 0.0)
        px, ddx = ax * np.sin(nu * s), -ax * nu * nu * np.sin(nu * s)
        dx = ax * nu * np.cos(nu * s)
        py, ddy = ay * np.sin(2 * nu * s), -4 * ay * nu * nu * np.sin(2 * nu * s)
        dy = 2 * ay * nu * np.cos(2 * nu * s)
        p = np.stack([px, py, np.full_like(t, z)], -1)
        a = np.stack([ddx * s1**2 + dx * s2, ddy * s1**2 + dy * s2, np.zeros_like(t)], -1)
        return p, a

    return motion


def accelerating_climb(az=3.0, ax=1.0, onset=1.0, rise=1.0):
    """From hover, a smooth step of acceleration (ax, 0, az), held: a forward accelerating climb."""

    def motion(t):
        t = np.asarray(t, dtype=float)
        u = np.clip((t - onset) / rise, 0.0, 1.0)
        # smooth step s(u) = u^2 (3 - 2u); integrate twice analytically
        sm = u * u * (3 - 2 * u)
        i1 = rise * (u**3 - 0.5 * u**4)  # int s dt over [onset, t] while u <= 1
        i2 = rise * rise * (0.25 * u**4 - 0.1 * u**5)
        after = t > onset + rise
        tau = t - onset - rise
        i1 = np.where(after, rise * 0.5 + tau, i1)
        i2 = np.where(after, rise * rise * 0.15 + rise * 0.5 * tau + 0.5 * tau * tau, i2)
        k = np.array([ax, 0.0, az])
        p = np.array([0.0, 0.0, 1.0]) + i2[:, None] * k
        return p, sm[:, None] * k

    return motion


def constant(value):
    return lambda t: np.full(np.shape(t), float(value))


def times(duration):
    return np.arange(round(duration / H) + 1) * H


# ---------------------------------------------------------------------------------------------
# Driving the estimator


def measurement(t, p, f, w):
    """A Measurement from python floats, whatever extra fields the contract still carries."""
    extra = (math.nan,) * 4  # an attitude field, if present, must not be needed: NaN
    if "quaternion" in Measurement._fields:
        return Measurement(t, p, f, w, extra)
    return Measurement(t, p, f, w)


DEFAULTS = EstimatorSettings()


def run(
    truth,
    settings=DEFAULTS,
    *,
    misalign=None,
    gyro_bias=(0.0, 0.0, 0.0),
    gyro_noise=0.0,
    accel_noise=0.0,
    position_noise=0.0,
    position_hold=1,
    seed=0,
    alignment_quaternion=None,
):
    """Feeds the estimator the (perturbed) truth; returns (R_hat (N,3,3), b_hat (N,3))."""
    rng = np.random.default_rng(seed)
    n = len(truth.t)
    w = truth.omega + np.asarray(gyro_bias) + gyro_noise * rng.standard_normal((n, 3))
    f = truth.f + accel_noise * rng.standard_normal((n, 3))
    p = truth.p + position_noise * rng.standard_normal((n, 3))
    if position_hold > 1:
        p = p[(np.arange(n) // position_hold) * position_hold]
    r0 = truth.R[0] if misalign is None else truth.R[0] @ rodrigues(misalign)
    q0 = quaternion_of_matrix(r0) if alignment_quaternion is None else alignment_quaternion
    est = AttitudeEstimator(settings, H, G)
    ts, ps, fs, ws = truth.t.tolist(), p.tolist(), f.tolist(), w.tolist()
    quats, biases = [], []
    for k in range(n):
        m = measurement(ts[k], tuple(ps[k]), tuple(fs[k]), tuple(ws[k]))
        if k == 0:
            est.reset(m, tuple(q0))
        else:
            est.update(m)
        quats.append(est.quaternion)
        biases.append(est.bias)
    return matrix_of_quaternion(np.array(quats)), np.array(biases)


def at(truth, series, t):
    return series[np.searchsorted(truth.t, t)]


def level_hover(duration, heading=0.7, wind=None):
    wind_fn = (
        None
        if wind is None
        else (lambda t: np.broadcast_to(np.asarray(wind, float), (*np.shape(t), 3)))
    )
    return Truth(times(duration), physical_attitude(hover(), constant(heading), wind_fn), hover())


def coupled_linear_tilt(t, settings, x0=1.0):
    """Tilt error of the linearised observer at rest, about one horizontal axis, from the
    continuous-time equations (not from the code), with the TMO in the loop.

    States: tilt error x, bias error bt = b - b_hat, TMO position/velocity estimate (p, v) and
    horizontal world specific-force estimate F (truth: p = v = F = 0). With sigma = -k1 (x - F/g):
    x' = bt + sigma, bt' = kI sigma (b_hat' = -kI sigma), and for f_hat_W = R_hat f + xi with
    xi' = -R_hat (sigma x f) + k_xi p~: F' = g bt + k_xi p~ (the bias error rotates R_hat f, the
    correction does not move f_hat_W); p' = v + kp p~, v' = F + kv p~, p~ = -p.
    """
    k1, ki, w = settings.k_attitude, settings.k_bias, settings.position_bandwidth
    kp, kv, kx = 3 * w, 3 * w * w, w**3
    sig = np.array([-k1, 0.0, 0.0, 0.0, k1 / G])
    a = np.zeros((5, 5))
    a[0] = sig + np.array([0.0, 1.0, 0.0, 0.0, 0.0])
    a[1] = ki * sig
    a[2, 2], a[2, 3] = -kp, 1.0
    a[3, 2], a[3, 4] = -kv, 1.0
    a[4, 1], a[4, 2] = G, -kx
    lam, vec = np.linalg.eig(a)
    # the reset starts the TMO at f_hat_W = R_hat f (xi = 0): F(0) = g x0, sigma(0) = 0
    # (estimator's change at 00:40, from an at-rest prior f_hat_W = g e3, i.e. F(0) = 0)
    c = np.linalg.solve(vec, np.array([x0, 0.0, 0.0, 0.0, G * x0]))
    return np.real(vec[0] @ (c[:, None] * np.exp(np.outer(lam, np.atleast_1d(t))))), lam


# ---------------------------------------------------------------------------------------------
# The generator itself


def test_truth_generator_is_a_rigid_body_obeying_newton():
    # integrating the generated body rate gives back the generated attitude, p'' is a, and a
    # physical attitude puts the specific force on body z (plus R^T F_ext/m with wind)
    motion = figure_eight(2.0, 1.0, 1.2, ramp=1.0)
    heading = lambda t: 0.5 * np.sin(0.7 * t)  # noqa: E731
    step = 5e-4
    t = np.arange(0.0, 3.0 + step / 2, step)
    truth = Truth(t, physical_attitude(motion, heading), motion)
    mid = Truth(t[:-1] + step / 2, physical_attitude(motion, heading), motion)
    increments = rodrigues(step * mid.omega)
    r = truth.R[0]
    for k in range(len(t) - 1):
        r = r @ increments[k]
    assert np.abs(r - truth.R[-1]).max() < 1e-6
    assert np.abs(np.linalg.norm(truth.omega, axis=1)).max() > 0.5  # it really turns
    acc = (truth.p[2:] - 2 * truth.p[1:-1] + truth.p[:-2]) / step**2
    assert np.abs(acc - truth.a[1:-1]).max() < 1e-3
    assert np.abs(truth.f[:, :2]).max() < 1e-12
    assert np.linalg.norm(truth.a, axis=1).max() > 4.0
    wind = np.array([2.0, 1.0, 0.0])
    windy = level_hover(0.1, heading=0.3, wind=wind)
    thrust = np.linalg.norm(G * E3 - wind)
    assert np.allclose(windy.f, thrust * E3 + np.einsum("nji,j->ni", windy.R, wind))
    assert np.allclose(windy.omega, 0.0, atol=1e-9)
    assert np.arccos(windy.R[0, 2, 2]) == pytest.approx(
        math.atan(np.linalg.norm(wind) / G), abs=1e-12
    )


# ---------------------------------------------------------------------------------------------
# Convergence and the meaning of the gains


def test_tilt_decays_at_k1_when_bias_learning_is_off():
    settings = EstimatorSettings(k_bias=1e-9)
    truth = level_hover(3.0)
    r_hat, _ = run(truth, settings, misalign=(0.16, -0.12, 0.0))
    tilt = tilt_error(r_hat, truth.R)
    assert tilt[0] == pytest.approx(0.2, rel=1e-6)
    rate = math.log(at(truth, tilt, 1.0) / at(truth, tilt, 2.5)) / 1.5
    assert rate == pytest.approx(settings.k_attitude, rel=0.01)


def test_tilt_and_bias_follow_the_linearised_coupled_observer():
    # default gains: the tilt/bias loop with the TMO in it; the misalignment is small (linear)
    settings = EstimatorSettings()
    d0 = 0.02
    truth = level_hover(8.0)
    r_hat, b_hat = run(truth, settings, misalign=(d0, 0.0, 0.0))
    tilt = tilt_error(r_hat, truth.R)
    probe = np.array([0.5, 2.0, 3.0, 5.0, 8.0])  # away from the zero crossing near 1.2 s
    model, poles = coupled_linear_tilt(probe, settings, d0)
    measured = np.array([at(truth, tilt, x) for x in probe])
    assert measured == pytest.approx(np.abs(model), rel=0.02)
    # the coupled loop is not the critically damped (s + 1)^2: it overshoots twice as far
    assert at(truth, tilt, 2.0) / d0 > 1.5 * abs((1 - 2.0) * math.exp(-2.0))
    assert max(p.real for p in poles) < 0
    # the bias estimate absorbs part of the misalignment, then gives it back
    assert np.abs(b_hat[:, 0]).max() > 0.2 * settings.k_attitude * settings.k_bias * d0
    assert abs(b_hat[-1, 0]) < 0.01 * np.abs(b_hat[:, 0]).max()


@pytest.mark.parametrize(
    ("wind", "bias"),
    [(None, (0.01, -0.008, 0.004)), ((2.0, 1.0, 0.0), (0.004, -0.003, 0.004))],
    ids=["level-hover", "steady-wind-held-tilt"],
)
def test_bias_is_learned_except_along_the_vertical_which_drifts_the_heading(wind, bias):
    # the part of b along the vertical seen from the body (R^T e3; body z only when level) is
    # unobservable: the heading drifts at exactly b . R^T e3, the rest of b is learned
    truth = level_hover(12.0, heading=0.3, wind=wind)
    b = np.array(bias)
    u = truth.R[0, 2, :]
    r_hat, b_hat = run(truth, misalign=(0.1, -0.1, 0.0), gyro_bias=b)
    late = truth.t > 9.0
    tilt = tilt_error(r_hat, truth.R)
    assert tilt[late].max() < 1e-3  # wind: the steady tilt estimate error below 1 mrad
    assert np.abs(b_hat[-1] - (b - (b @ u) * u)).max() < 3e-5
    drift = np.polyfit(truth.t[late], heading_error(r_hat, truth.R)[late], 1)[0]
    assert drift == pytest.approx(b @ u, rel=1e-3)
    if wind is not None:
        assert np.arccos(u[2]) > 0.2  # the held tilt is real and the vertical is not body z
        assert abs(drift - b[2]) > 2e-4  # so a body-z reading of the rule would be wrong


def test_a_bias_perpendicular_to_the_vertical_does_not_drift_the_heading():
    truth = level_hover(12.0, heading=-2.0)
    r_hat, b_hat = run(truth, gyro_bias=(0.006, 0.004, 0.0))
    late = truth.t > 9.0
    heading = heading_error(r_hat, truth.R)
    assert abs(np.polyfit(truth.t[late], heading[late], 1)[0]) < 1e-6
    assert np.abs(b_hat[-1] - (0.006, 0.004, 0.0)).max() < 3e-5


# ---------------------------------------------------------------------------------------------
# The accelerometer is not a gravity sensor


@pytest.mark.parametrize(
    ("motion", "heading"),
    [
        (circle(1.2, math.sqrt(3.0 / 1.2)), constant(0.3)),  # 3 m/s^2 centripetal
        (figure_eight(2.0, 1.0, 1.2), lambda t: 0.4 * np.sin(0.5 * t)),  # up to 4.8 m/s^2
        (accelerating_climb(az=3.0, ax=1.0), constant(-0.4)),
    ],
    ids=["brisk-circle", "figure-8", "accelerating-climb"],
)
def test_manoeuvres_leave_no_tilt_error(motion, heading):
    truth = Truth(times(8.0), physical_attitude(motion, heading), motion)
    # what a filter taking f for gravity would be off by: the angle between f_B and the vertical
    f_dir = truth.f / np.linalg.norm(truth.f, axis=1, keepdims=True)
    gravity_filter_error = np.arccos(np.clip(np.sum(f_dir * truth.R[:, 2, :], axis=1), -1, 1))
    r_hat, _ = run(truth)
    tilt = tilt_error(r_hat, truth.R)
    assert gravity_filter_error.max() > 0.07
    assert tilt.max() < 2e-4  # the largest during the ramp from rest (a jerk the TMO lags)
    # discretisation: the TMO takes the accelerometer sample at t_k as the specific force over
    # [t_{k-1}, t_k] (the plant's zero-order-hold thrust); on this continuous truth that costs
    # about h |f_dot| / 2 (estimator, 00:45: was < 2e-5 with the trapezoid of two samples)
    assert tilt[truth.t > 4.0].max() < 4e-5
    assert tilt.max() < 2e-3 * gravity_filter_error.max()


def test_brisk_circle_steady_lean_is_the_physical_one():
    # on the circle (after its ramp) the accelerometer reads (0, 0, |a + g e3|) while the vehicle
    # leans atan(a/g) = 0.297 rad; the estimate must hold that lean, not level
    motion = circle(1.2, math.sqrt(3.0 / 1.2))
    truth = Truth(times(8.0), physical_attitude(motion, constant(0.3)), motion)
    r_hat, _ = run(truth, misalign=(0.1, 0.1, 0.0))
    late = truth.t > 6.0
    lean = np.arccos(truth.R[late, 2, 2])
    lean_hat = np.arccos(r_hat[late, 2, 2])
    assert lean == pytest.approx(math.atan(3.0 / G), abs=1e-9)
    assert np.abs(lean_hat - lean).max() < 1e-3


# ---------------------------------------------------------------------------------------------
# Robustness


def free_fall_truth(duration=5.0):
    """Hover, 0.6 s of free fall (thrust 0: f_B = 0), 0.6 s of braking at +g, hover again.

    The attitude turns slowly (heading) and rocks a little in roll throughout.
    """

    def motion(t):
        t = np.asarray(t, float)
        z = np.full_like(t, 10.0)
        az = np.zeros_like(t)
        for t0, t1, acc in ((1.0, 1.6, -G), (1.6, 2.2, G)):
            inside = (t >= t0) & (t < t1)
            az = np.where(inside, acc, az)
            u = np.clip(t, t0, t1) - t0
            z = z + 0.5 * acc * u * u + acc * (t1 - t0) * np.maximum(t - t1, 0.0)
        return np.stack([np.zeros_like(t), np.zeros_like(t), z], -1), np.stack(
            [0 * t, 0 * t, az], -1
        )

    attitude = lambda t: rot_z(0.2 * np.asarray(t)) @ rot_x(0.05 * np.sin(np.asarray(t)))  # noqa: E731
    return Truth(times(duration), attitude, motion)


def test_free_fall_has_no_direction_to_align_and_is_survived():
    truth = free_fall_truth()
    falling = (truth.t > 1.0) & (truth.t < 1.6)
    assert np.abs(truth.f[falling]).max() < 1e-9  # the accelerometer reads exactly nothing
    r_hat, b_hat = run(truth)
    tilt = tilt_error(r_hat, truth.R)
    assert np.isfinite(r_hat).all() and np.isfinite(b_hat).all()
    # the jumps of f into and out of free fall fall between samples; the TMO's zero-order-hold
    # reading of the accelerometer (estimator, 00:45) gives a one-tick velocity error there
    assert tilt.max() < 5e-5
    # with accelerometer noise the direction of f is noise while falling: bounded, then recovered
    r_hat, b_hat = run(truth, accel_noise=0.05, seed=3)
    tilt = tilt_error(r_hat, truth.R)
    assert tilt.max() < 0.05
    assert at(truth, tilt, 4.5) < 5e-3


def test_large_misalignment_converges():
    settings = EstimatorSettings()
    truth = level_hover(15.0)
    r_hat, b_hat = run(truth, settings, misalign=(3.0, 0.0, 0.0))
    tilt = tilt_error(r_hat, truth.R)
    assert tilt[0] == pytest.approx(3.0, abs=1e-9)
    assert tilt[truth.t > 14.0].max() < 1e-3
    assert np.linalg.norm(b_hat, axis=1).max() <= settings.bias_max * (1 + 1e-12)


def smooth_half_turns(t):
    """Heading: +pi in 1 s, back in 1 s, then 2 pi in 1.5 s (smoothstep profiles)."""

    def step(t0, rise):
        u = np.clip((np.asarray(t, float) - t0) / rise, 0.0, 1.0)
        return u * u * u * (10 - 15 * u + 6 * u * u)

    return math.pi * step(0.5, 1.0) - math.pi * step(2.0, 1.0) + 2 * math.pi * step(3.5, 1.5)


@pytest.mark.parametrize(
    "motion", [hover(), circle(1.2, math.sqrt(3.0 / 1.2))], ids=["hover", "circle"]
)
def test_half_turns_in_heading(motion):
    truth = Truth(times(6.0), physical_attitude(motion, smooth_half_turns), motion)
    assert np.abs(truth.omega[:, 2]).max() > 5.0
    r_hat, _ = run(truth)
    assert tilt_error(r_hat, truth.R).max() < 2e-4
    assert np.abs(heading_error(r_hat, truth.R)).max() < 1e-4


def test_sign_of_the_alignment_quaternion_is_irrelevant():
    truth = level_hover(1.0, heading=2.9)
    q0 = quaternion_of_matrix(truth.R[0] @ rodrigues((0.1, 0.05, 0.0)))
    r_a, _ = run(truth, alignment_quaternion=q0)
    r_b, _ = run(truth, alignment_quaternion=-q0)
    assert np.abs(r_a - r_b).max() < 1e-12
    assert tilt_error(r_a, truth.R)[0] == pytest.approx(math.hypot(0.1, 0.05), rel=1e-9)


def test_a_non_finite_position_sample_is_rejected_or_survived():
    truth = level_hover(4.0)
    est = AttitudeEstimator(EstimatorSettings(), H, G)
    q0 = quaternion_of_matrix(truth.R[0] @ rodrigues((0.1, 0.0, 0.0)))
    est.reset(measurement(0.0, tuple(truth.p[0]), tuple(truth.f[0]), (0.0, 0.0, 0.0)), tuple(q0))
    for k in range(1, len(truth.t)):
        p = (math.nan,) * 3 if k == 500 else tuple(truth.p[k].tolist())
        m = measurement(float(truth.t[k]), p, tuple(truth.f[k].tolist()), (0.0, 0.0, 0.0))
        try:
            est.update(m)
        except ValueError:
            return  # loud rejection is an acceptable contract
    assert np.isfinite(est.velocity).all()
    r_hat = matrix_of_quaternion(np.array(est.quaternion))
    # still corrected after the bad sample: as far as the clean run (the estimator's reset now
    # starts f_hat_W at R_hat f, so 0.1 rad takes longer than 4 s to fall below 1e-3)
    clean = AttitudeEstimator(EstimatorSettings(), H, G)
    clean.reset(measurement(0.0, tuple(truth.p[0]), tuple(truth.f[0]), (0.0, 0.0, 0.0)), tuple(q0))
    for k in range(1, len(truth.t)):
        clean.update(
            measurement(
                float(truth.t[k]),
                tuple(truth.p[k].tolist()),
                tuple(truth.f[k].tolist()),
                (0.0, 0.0, 0.0),
            )
        )
    r_clean = matrix_of_quaternion(np.array(clean.quaternion))
    assert tilt_error(r_hat, truth.R[-1]) == pytest.approx(
        tilt_error(r_clean, truth.R[-1]), rel=1e-3
    )
