"""The onboard attitude estimator, open loop, on synthetic data with an analytic truth.

The truths are generated from closed-form attitude trajectories (constant-rate rotations, circles
whose attitude follows from the physics), never from the estimator's own model: the specific
force is f = R^T (a + g e3) with a the analytic second derivative of the position, and the gyro
reads the analytic body rate. Nothing here runs MuJoCo.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from quadmj.estimation import AttitudeEstimator, EstimatorSettings, level_attitude
from quadmj.rotations import (
    euler_from_quat,
    quat_from_euler,
    rotation_from_quat,
    wrap_angle,
)
from quadmj.types import Measurement

G = 9.81
H = 1e-3


def _qmul(a, b):
    w1, x1, y1, z1 = a
    w2, x2, y2, z2 = b
    return (
        w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
        w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
        w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
        w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2,
    )


def _qexp(v):
    a = math.sqrt(v[0] ** 2 + v[1] ** 2 + v[2] ** 2)
    if a == 0.0:
        return (1.0, 0.0, 0.0, 0.0)
    s = math.sin(0.5 * a) / a
    return (math.cos(0.5 * a), s * v[0], s * v[1], s * v[2])


def _R(q) -> np.ndarray:
    return np.array(rotation_from_quat(q))


# ---------------------------------------------------------------------------------------------
# Analytic truths: t -> (position, quaternion, body rate, specific force in B)


def spin(rate=(0.3, -0.2, 0.5), q0=(1.0, 0.0, 0.0, 0.0), p0=(0.0, 0.0, 1.0)):
    """At rest, rotating at a constant body rate: R(t) = R0 Exp(rate t), f = R^T g e3."""

    def truth(t):
        q = _qmul(q0, _qexp(tuple(r * t for r in rate)))
        f = tuple(_R(q).T @ np.array([0.0, 0.0, G]))
        return p0, q, tuple(rate), f

    return truth


def circle(radius=1.0, omega=2.0, ramp=2.0, yaw=0.3, z=2.0):
    """A horizontal circle at constant yaw, its angular speed ramped from rest over ``ramp``.

    The phase is phi(t) with phi_dot = omega (1 - cos(pi t/ramp))/2 during the ramp, omega after.
    The attitude follows from the physics without external force: the thrust axis is
    b3 = (a + g e3)/|a + g e3| (f = |a + g e3| e3 in B), yaw constant; roll and pitch from b3 in
    the yaw-rotated frame, the body rate from the analytic derivative of b3 (it needs the jerk).
    """
    w, T = omega, ramp

    def phase(t):
        if t >= T:
            ph = w * (t - T) + w * T / 2.0
            return ph, w, 0.0, 0.0
        c, s = math.cos(math.pi * t / T), math.sin(math.pi * t / T)
        ph = 0.5 * w * (t - T / math.pi * s)
        return ph, 0.5 * w * (1.0 - c), 0.5 * w * math.pi / T * s, 0.5 * w * (math.pi / T) ** 2 * c

    cy, sy = math.cos(yaw), math.sin(yaw)

    def truth(t):
        ph, d1, d2, d3 = phase(t)
        c, s = math.cos(ph), math.sin(ph)
        r = radius
        p = (r * c, r * s, z)
        # derivatives of (r cos ph, r sin ph)
        ax = r * (-d1 * d1 * c - d2 * s)
        ay = r * (-d1 * d1 * s + d2 * c)
        jx = r * (-3.0 * d1 * d2 * c + d1**3 * s - d3 * s)
        jy = r * (-3.0 * d1 * d2 * s - d1**3 * c + d3 * c)
        # into the yaw frame (the body heading), where roll/pitch are read off b3
        ux, uy = cy * ax + sy * ay, -sy * ax + cy * ay
        vx, vy = cy * jx + sy * jy, -sy * jx + cy * jy
        n = math.sqrt(ux * ux + uy * uy + G * G)
        b = np.array([ux, uy, G]) / n
        db = (np.array([vx, vy, 0.0]) - b * (b @ np.array([vx, vy, 0.0]))) / n
        roll = math.asin(-b[1])
        pitch = math.atan2(b[0], b[2])
        droll = -db[1] / math.cos(roll)
        dpitch = (db[0] * b[2] - b[0] * db[2]) / (b[0] ** 2 + b[2] ** 2)
        q = quat_from_euler(roll, pitch, yaw)
        # Omega = W^-1 (roll_dot, pitch_dot, 0)
        rate = (droll, math.cos(roll) * dpitch, -math.sin(roll) * dpitch)
        return p, q, rate, (0.0, 0.0, n)

    return truth


DEFAULTS = EstimatorSettings()


def run_estimator(truth, duration, settings=DEFAULTS, gyro_bias=(0, 0, 0), est=None):
    """Feeds the estimator the truth; returns t, euler error (N,3), tilt error (N,), bias (N,3)."""
    n = round(duration / H)
    est = est or AttitudeEstimator(settings, H, G)
    out = np.empty((n + 1, 8))
    for k in range(n + 1):
        t = k * H
        p, q, w, f = truth(t)
        wm = (w[0] + gyro_bias[0], w[1] + gyro_bias[1], w[2] + gyro_bias[2])
        meas = Measurement(t, p, f, wm)
        if k == 0:
            est.reset(meas, q)
        else:
            est.update(meas)
        eh, et = euler_from_quat(est.quaternion), euler_from_quat(q)
        out[k, 0:3] = [wrap_angle(eh[i] - et[i]) for i in range(3)]
        out[k, 3] = tilt_error(est.quaternion, q)
        out[k, 4:7] = est.bias
        out[k, 7] = t
    return out[:, 7], out[:, 0:3], out[:, 3], out[:, 4:7]


def tilt_error(q_hat, q) -> float:
    """Angle between the estimated and the true vertical seen from the body (heading-free)."""
    a, b = _R(q_hat)[2], _R(q)[2]
    return math.acos(min(1.0, float(a @ b)))


# ---------------------------------------------------------------------------------------------


def test_truth_generators_obey_the_physics():
    # the circle's body rate integrates to its attitude, and f = R^T (a + g e3) with a from p
    truth = circle()
    t0, dt = 3.0, 1e-4
    p0, q0, w0, f0 = truth(t0)
    p1, q1, _, _ = truth(t0 + dt)
    pm, _, _, _ = truth(t0 - dt)
    q_pred = _qmul(q0, _qexp(tuple(dt * x for x in w0)))
    assert np.allclose(q_pred, q1, atol=1e-6)
    acc = (np.array(p1) - 2 * np.array(p0) + np.array(pm)) / dt**2
    assert np.allclose(_R(q0).T @ (acc + np.array([0.0, 0.0, G])), f0, atol=1e-4)


def test_exact_data_aligned_estimate_stays_exact_on_a_brisk_circle():
    # 4 m/s^2 centripetal (0.39 rad of tilt); the accelerometer reads (0, 0, |a + g e3|) throughout
    _, err, tilt, bias = run_estimator(circle(), 20.0)
    assert tilt.max() < 2e-4
    assert np.abs(err).max() < 3e-4
    assert np.abs(bias).max() < 2e-4


def complementary_filter(truth, duration, k=2.0):
    """The accelerometer taken for gravity (plain Mahony without bias): the tilt it settles at."""
    n = round(duration / H)
    _, q, _, _ = truth(0.0)
    qh = q
    for i in range(1, n + 1):
        _, _, w, f = truth(i * H)
        gb = _R(qh).T @ np.array([0.0, 0.0, 1.0])
        fu = np.array(f) / np.linalg.norm(f)
        sigma = k * np.cross(fu, gb)
        qh = _qmul(qh, _qexp(tuple(H * (np.array(w) + sigma))))
    return tilt_error(qh, truth(n * H)[1])


def test_circle_tilt_is_not_pulled_toward_level_unlike_a_gravity_filter():
    radius, omega = 1.0, 2.0
    a = radius * omega**2
    lean = math.atan(a / G)  # 0.387 rad
    truth = circle(radius, omega)
    # the contrast: a filter that takes f for gravity ends up level, atan(a/g) off when its gain
    # is well above the circle's rate (and still most of the way at this estimator's gain)
    assert complementary_filter(truth, 10.0, k=20.0) == pytest.approx(lean, rel=0.02)
    assert complementary_filter(truth, 10.0, k=2.0) > 0.5 * lean
    # this estimator, from a misaligned start, converges to the true lean
    s = EstimatorSettings(misalignment=(0.05, -0.05, 0.0))
    t, _, tilt, _ = run_estimator(truth, 20.0, s)
    assert tilt[0] > 0.05
    assert tilt[t > 15.0].max() < 2e-3 < lean / 100


def test_tilt_converges_from_misalignment_where_observable():
    # level, turning in yaw: the roll/pitch misalignment converges, the heading part is not
    # observed (f along body z carries no heading) and stays
    truth = spin(rate=(0.0, 0.0, 0.2))
    s = EstimatorSettings(misalignment=(0.15, -0.1, 0.3))
    t, err, tilt, _ = run_estimator(truth, 20.0, s)
    assert tilt[0] > 0.15
    assert tilt[t > 15.0].max() < 1e-4
    assert np.abs(err[t > 15.0, 2] - 0.3).max() < 0.01
    # tumbling slowly at rest (f sweeps through the body), without bias learning: the tilt
    # converges to within the discretisation's assumption of a body-fixed specific force over a
    # tick (the held thrust of a flying vehicle); at rest f is world-fixed and that costs
    # (h/2) |omega x f| / g = 3e-5 rad here
    s = EstimatorSettings(misalignment=(0.15, -0.1, 0.3), k_bias=1e-9)
    t, _, tilt, _ = run_estimator(spin(rate=(0.05, -0.04, 0.2)), 10.0, s)
    assert tilt[t > 8.0].max() < 5e-5


def test_tilt_error_decays_at_the_designed_rate():
    # small misalignment at rest, no bias: the tilt error decays like exp(-k1 t)
    s = EstimatorSettings(misalignment=(0.01, 0.0, 0.0), k_bias=1e-9)
    t, _, tilt, _ = run_estimator(spin(rate=(0.0, 0.0, 0.0)), 3.0, s)
    i1, i2 = np.searchsorted(t, 1.0), np.searchsorted(t, 2.0)
    rate = math.log(tilt[i1] / tilt[i2])
    assert rate == pytest.approx(s.k_attitude, rel=0.05)


def test_roll_pitch_gyro_biases_converge():
    bias = (0.01, -0.008, 0.0)
    t, err, tilt, b = run_estimator(spin(rate=(0.0, 0.0, 0.3)), 40.0, gyro_bias=bias)
    late = t > 30.0
    assert np.abs(b[late, 0] - bias[0]).max() < 2e-4
    assert np.abs(b[late, 1] - bias[1]).max() < 2e-4
    assert tilt[late].max() < 1e-4
    # without a z bias the heading error settles (it does not drift)
    slope = np.polyfit(t[late], err[late, 2], 1)[0]
    assert abs(slope) < 1e-5


def test_yaw_drifts_at_the_z_bias_rate():
    bz = 0.004
    t, err, tilt, b = run_estimator(spin(rate=(0.0, 0.0, 0.3)), 30.0, gyro_bias=(0.0, 0.0, bz))
    slope = np.polyfit(t, np.unwrap(err[:, 2]), 1)[0]
    assert slope == pytest.approx(bz, rel=1e-3)
    assert tilt.max() < 1e-9  # level, f along body z: the z bias never leaks into the tilt
    assert np.abs(b).max() < 1e-12  # and is left alone: it is not observable here


def test_bias_estimate_stays_in_its_ball():
    s = EstimatorSettings(bias_max=0.02)
    _, _, _, b = run_estimator(spin(rate=(0.1, 0.0, 0.2)), 20.0, s, gyro_bias=(0.1, 0.1, 0.0))
    assert np.linalg.norm(b, axis=1).max() <= 0.02 * (1 + 1e-12)


def _lyapunov_run(bias, k_bias, misalignment=(0.3, -0.2, 0.0), steps=20000):
    s = EstimatorSettings(misalignment=misalignment, k_bias=k_bias)
    p, q, w, f = spin(rate=(0.0, 0.0, 0.0))(0.0)
    wm = tuple(np.array(w) + bias)
    est = AttitudeEstimator(s, H, G)
    est.reset(Measurement(0.0, p, f, wm), q)
    # the exact reference: start the TMO at the true world specific force g e3 (at rest), as if
    # it had converged; a misaligned reset otherwise starts it at R_hat f_B
    r = _R(est.quaternion) @ np.array(f)
    est._xi = (-r[0], -r[1], G - r[2])
    fu = np.array(f) / np.linalg.norm(f)
    values, sig2 = [], []
    for k in range(steps + 1):
        if k:
            est.update(Measurement(k * H, p, f, wm))
        bt = bias - np.array(est.bias)
        v = 1.0 - float((_R(est.quaternion) @ fu)[2])
        values.append(v + float(bt @ bt) / (2 * s.k_attitude * s.k_bias))
        sig2.append(float(np.dot(est._sig, est._sig)))
    return s, np.array(values), np.array(sig2)


def test_lyapunov_function_of_the_attitude_observer():
    # Mahony/Grip attitude subsystem with an exact reference vector: at rest fW_hat = g e3, and
    # L = 1 - (R_hat f_B/|f_B|) . e3 + |b_tilde|^2 / (2 k1 kI) has L' = -|sigma|^2 / k1.
    # (a) no bias, no bias learning: the reference stays exact; L falls by h |sigma|^2 / k1 a step
    s, v, sig2 = _lyapunov_run(np.zeros(3), k_bias=1e-12)
    d = np.diff(v)
    assert d.max() <= 1e-15 * v[0]
    big = sig2[1:-1] > 1e-6  # the decrement of step k uses sigma computed at step k - 1
    pred = -H * sig2[1:-1][big] / s.k_attitude
    assert np.allclose(d[1:][big], pred, rtol=0.02)
    # (b) with a gyro bias and its estimate: the TMO is dragged by R_hat S(b_tilde) f until the
    # position shows it, so L is not strictly monotone in the coupled system; it still falls by
    # three decades and its increases add up to a few per cent of L(0)
    s, v, _ = _lyapunov_run(np.array([0.02, -0.01, 0.0]), k_bias=EstimatorSettings().k_bias)
    d = np.diff(v)
    assert v[-1] < 1e-3 * v[0]
    assert d[d > 0].sum() < 0.05 * v[0]  # measured: 0.037 L(0)


def test_level_alignment_reads_roll_and_pitch_from_the_accelerometer():
    roll, pitch = 0.2, -0.3
    q = quat_from_euler(roll, pitch, 1.0)
    f = tuple(_R(q).T @ np.array([0.0, 0.0, G]))
    assert level_attitude(f) == pytest.approx((roll, pitch, 0.0), abs=1e-12)
    est = AttitudeEstimator(EstimatorSettings(alignment="level"), H, G)
    est.reset(Measurement(0.0, (0, 0, 1), f, (0, 0, 0)))
    assert euler_from_quat(est.quaternion) == pytest.approx((roll, pitch, 0.0), abs=1e-12)


def test_aligned_needs_the_initial_attitude():
    est = AttitudeEstimator(EstimatorSettings(), H, G)
    with pytest.raises(ValueError, match="initial attitude"):
        est.reset(Measurement(0.0, (0, 0, 1), (0, 0, G), (0, 0, 0)))


def test_accelerometer_bias_shows_as_tilt_as_the_physics_says():
    # an accelerometer bias b_a along body x is indistinguishable from a tilt of -b_a/g about y
    # (the position cannot tell them apart at rest): the estimate settles there
    ba = 0.05
    truth = spin(rate=(0.0, 0.0, 0.0))

    def biased(t):
        p, q, w, f = truth(t)
        return p, q, w, (f[0] + ba, f[1], f[2])

    _, err, _, _ = run_estimator(biased, 20.0)
    assert err[-1, 1] == pytest.approx(-math.atan2(ba, G), rel=1e-3)


def test_a_non_finite_sample_is_dropped_not_kept_forever():
    # one NaN position and one inf accelerometer sample must not freeze the correction: the
    # estimate ends where the clean run ends
    truth = spin(rate=(0.0, 0.0, 0.2))

    def run(faulty):
        est = AttitudeEstimator(EstimatorSettings(misalignment=(0.1, 0.0, 0.0)), H, G)
        for k in range(8001):
            p, q, w, f = truth(k * H)
            if faulty and k == 500:
                p = (math.nan, 0.0, 1.0)
            if faulty and k == 700:
                f = (math.inf, 0.0, G)
            meas = Measurement(k * H, p, f, w)
            if k == 0:
                est.reset(meas, q)
            else:
                est.update(meas)
            assert all(math.isfinite(x) for x in (*est.velocity, *est.innovation, *est.bias))
        return tilt_error(est.quaternion, q)

    clean, faulty = run(False), run(True)
    assert faulty == pytest.approx(clean, rel=0.05)
    assert faulty < 1e-3


def test_aligned_start_is_exactly_the_alignment_even_at_gimbal_lock():
    q = quat_from_euler(0.3, math.pi / 2, 0.5)
    est = AttitudeEstimator(EstimatorSettings(), H, G)
    est.reset(Measurement(0.0, (0, 0, 1), (0, 0, G), (0, 0, 0)), q)
    assert np.allclose(_R(est.quaternion), _R(q), atol=1e-15)


def test_euler_array_exact_is_the_scalar_conversion_bit_for_bit():
    """``euler_array(q, exact=True)`` (the recording's truth/euler) is euler_from_quat of each
    row to the bit, gimbal lock and non-unit rounding included; the default numpy one agrees to
    round-off."""
    from quadmj.estimation import euler_array
    from quadmj.rotations import euler_from_quat, quat_from_euler

    rng = np.random.default_rng(3)
    q = rng.normal(size=(2000, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    special = [quat_from_euler(0.3, s * np.pi / 2, -1.0) for s in (-1, 1)]  # gimbal lock
    special += [(1.0, 0.0, 0.0, 0.0), (0.0, 0.0, 0.0, 1.0), (1.0 + 1e-15, 0.0, 0.0, 0.0)]
    q = np.vstack([q, np.array(special)])
    want = np.array([euler_from_quat(row) for row in q.tolist()])
    got = euler_array(q, exact=True)
    assert got.dtype == np.float64 and got.shape == (len(q), 3)
    assert np.array_equal(got.view(np.uint64), want.view(np.uint64))
    np.testing.assert_allclose(euler_array(q), want, rtol=0, atol=1e-12)
    assert euler_array(np.zeros((0, 4)), exact=True).shape == (0, 3)
