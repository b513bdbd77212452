"""Tests for quadmj.disturbances: deterministic profiles, Dryden turbulence, validation."""

from __future__ import annotations

import math

import numpy as np
import pytest

from quadmj.disturbances import DISTURBANCE_TYPES, Turbulence, _e_n, build_disturbances
from quadmj.errors import ConfigError

DT = 1e-3


def _rng(seed=0):
    return np.random.default_rng(seed)


def _run(dist, n, dt=DT):
    forces, torques = zip(*(dist.sample(k * dt) for k in range(n)), strict=True)
    return np.array(forces), np.array(torques)


@pytest.mark.parametrize("cfg", [None, {}, {"force": [], "torque": None}])
def test_empty_is_zero(cfg):
    dist = build_disturbances(cfg, DT, _rng())
    assert dist.is_zero
    assert dist.sample(0.0) == ((0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    assert dist.describe() == "no disturbances"


def test_constant_step_and_sum():
    cfg = {
        "force": [
            {"type": "constant", "value": [1, 2, 3]},
            {"type": "step", "value": [0.5, 0, -1], "time": 2.0, "end": 4.0},
        ],
        "torque": [{"type": "step", "value": [0, 0, 0.1], "time": 1.0}],
    }
    dist = build_disturbances(cfg, DT, _rng())
    assert not dist.is_zero
    expect = {
        0.0: ((1, 2, 3), (0, 0, 0)),
        1.999: ((1, 2, 3), (0, 0, 0.1)),
        2.0: ((1.5, 2, 2), (0, 0, 0.1)),
        3.999: ((1.5, 2, 2), (0, 0, 0.1)),
        4.0: ((1, 2, 3), (0, 0, 0.1)),
        100.0: ((1, 2, 3), (0, 0, 0.1)),
    }
    for t, (force, torque) in expect.items():
        f, tq = dist.sample(t)
        assert f == pytest.approx(force, abs=1e-15)
        assert tq == pytest.approx(torque, abs=1e-15)
        assert all(type(x) is float for x in (*f, *tq))
    assert "step" in dist.describe() and "constant" in dist.describe()


def test_gust_values():
    cfg = {
        "force": [
            {
                "type": "gust",
                "amplitude": [1.0, 0.0, -2.0],
                "frequency": 0.5,
                "phase": 0.5,
                "offset": [0.1, 0.2, 0.3],
                "start": 1.0,
                "end": 5.0,
            }
        ]
    }
    dist = build_disturbances(cfg, DT, _rng())
    assert dist.sample(0.999)[0] == (0.0, 0.0, 0.0)
    assert dist.sample(5.0)[0] == (0.0, 0.0, 0.0)
    for t in (1.0, 1.5, 2.7, 4.99):
        s = math.sin(2 * math.pi * 0.5 * (t - 1.0) + 0.5)
        assert dist.sample(t)[0] == pytest.approx((0.1 + s, 0.2, 0.3 - 2 * s), abs=1e-14)
    # Default window: from 0 on, sine phase measured from start -> zero at t = 0.
    plain = build_disturbances(
        {"torque": [{"type": "gust", "amplitude": [0, 0, 1], "frequency": 2}]}, DT, _rng()
    )
    assert plain.sample(0.0)[1] == (0.0, 0.0, 0.0)
    assert plain.sample(0.125)[1] == pytest.approx((0.0, 0.0, 1.0))
    assert plain.sample(1000.375)[1] == pytest.approx((0.0, 0.0, -1.0), abs=1e-9)


def test_one_minus_cosine():
    cfg = {
        "force": [{"type": "one_minus_cosine", "amplitude": [2, 0, 4], "start": 1, "duration": 2}]
    }
    dist = build_disturbances(cfg, DT, _rng())
    assert dist.sample(0.99)[0] == (0.0, 0.0, 0.0)
    assert dist.sample(1.0)[0] == pytest.approx((0.0, 0.0, 0.0), abs=1e-15)
    assert dist.sample(2.0)[0] == pytest.approx((2.0, 0.0, 4.0))  # peak at mid-gust
    assert dist.sample(1.5)[0] == pytest.approx((1.0, 0.0, 2.0))
    assert dist.sample(3.0)[0] == pytest.approx((0.0, 0.0, 0.0), abs=1e-15)
    assert dist.sample(3.01)[0] == (0.0, 0.0, 0.0)


TURB = {
    "type": "turbulence",
    "sigma": [1.0, 2.0, 0.5],
    "length_scale": [2.0, 2.0, 1.0],
    "airspeed": 10.0,
    "drag_coefficient": 1.0,  # force == wind velocity
}


@pytest.fixture(scope="module")
def long_run():
    n = 200_000  # 200 s at 1 kHz
    dist = build_disturbances({"force": [TURB]}, DT, _rng(42))
    forces, torques = _run(dist, n)
    return forces, torques


def test_turbulence_standard_deviation(long_run):
    forces, torques = long_run
    assert np.all(torques == 0.0)
    std = forces.std(axis=0)
    assert np.allclose(std, TURB["sigma"], rtol=0.15), std
    assert np.all(np.abs(forces.mean(axis=0)) < 0.25 * np.asarray(TURB["sigma"]))


def test_turbulence_autocorrelation_is_dryden(long_run):
    forces, _ = long_run
    for axis in range(3):
        a = TURB["airspeed"] / TURB["length_scale"][axis]
        x = forces[:, axis] - forces[:, axis].mean()
        for tau in (0.05, 0.1, 0.2):
            lag = round(tau / DT)
            rho = float(np.mean(x[:-lag] * x[lag:]) / x.var())
            # longitudinal: exp(-a tau); lateral / vertical: (1 - a tau / 2) exp(-a tau)
            expect = (1.0 if axis == 0 else 1 - a * tau / 2) * math.exp(-a * tau)
            assert abs(rho - expect) < 0.06, (axis, tau, rho, expect)


def test_turbulence_coarse_step_statistics_are_exact():
    # With V dt / L = 1 the filters are far from their continuous limit; the exact discretisation
    # must still reproduce the Dryden variance and autocorrelation at lags of 1 and 2 steps.
    dt, n = 0.05, 40_000
    cfg = {**TURB, "length_scale": [0.5, 0.5, 0.5]}  # a = V / L = 20 1/s
    forces, _ = _run(build_disturbances({"force": [cfg]}, dt, _rng(11)), n, dt)
    assert np.allclose(forces.std(axis=0), TURB["sigma"], rtol=0.03)
    for axis in range(3):
        x = forces[:, axis] - forces[:, axis].mean()
        for lag in (1, 2):
            at = 20.0 * lag * dt
            expect = (1.0 if axis == 0 else 1 - at / 2) * math.exp(-at)
            rho = float(np.mean(x[:-lag] * x[lag:]) / x.var())
            assert abs(rho - expect) < 0.02, (axis, lag, rho, expect)


def test_turbulence_starts_stationary(monkeypatch):
    # Across independent realisations, the velocity at t = 0 already has variance sigma^2 and the
    # Dryden correlation with the velocity 0.1 s later: no start-up transient.
    monkeypatch.setattr(Turbulence, "BLOCK", 128)
    sigma = np.asarray(TURB["sigma"])
    first, later = [], []
    rng = _rng(99)
    for _ in range(2000):
        turb = Turbulence(tuple(sigma), (2.0, 2.0, 1.0), 10.0, DT, rng, drag=(1.0, 1.0, 1.0))
        first.append(turb.velocity())
        for k in range(100):
            turb.evaluate(k * DT)
        later.append(turb.velocity())
    first_a, later_a = np.array(first), np.array(later)
    assert np.allclose(first_a.std(axis=0), sigma, rtol=0.04)
    assert np.allclose(later_a.std(axis=0), sigma, rtol=0.04)
    for axis, length in enumerate((2.0, 2.0, 1.0)):
        at = 10.0 / length * 0.1
        expect = (1.0 if axis == 0 else 1 - at / 2) * math.exp(-at)
        rho = np.mean(first_a[:, axis] * later_a[:, axis]) / sigma[axis] ** 2
        assert abs(rho - expect) < 0.06, (axis, rho, expect)


def test_turbulence_is_deterministic_given_rng():
    a, _ = _run(build_disturbances({"force": [TURB]}, DT, _rng(7)), 5000)
    b, _ = _run(build_disturbances({"force": [TURB]}, DT, _rng(7)), 5000)
    c, _ = _run(build_disturbances({"force": [TURB]}, DT, _rng(8)), 5000)
    assert np.array_equal(a, b)
    assert not np.allclose(a, c)
    assert np.all(np.abs(a).max(axis=0) > 0)


def test_turbulence_window_does_not_change_the_sequence():
    n = 6000
    full, _ = _run(build_disturbances({"force": [TURB]}, DT, _rng(3)), n)
    windowed_cfg = {**TURB, "start": 2.0, "end": 4.0, "mean_wind": [1.0, -2.0, 0.0]}
    windowed, _ = _run(build_disturbances({"force": [windowed_cfg]}, DT, _rng(3)), n)
    assert np.all(windowed[:2000] == 0.0)  # zero before start
    assert np.all(windowed[4000:] == 0.0)  # and from end on
    # Inside the window: the same turbulence, plus drag * mean wind.
    assert np.allclose(
        windowed[2000:4000], full[2000:4000] + np.array([1.0, -2.0, 0.0]), atol=1e-12
    )


def test_turbulence_drag_and_mean_wind_scale_the_force():
    base, _ = _run(build_disturbances({"force": [TURB]}, DT, _rng(5)), 1000)
    cfg = {**TURB, "drag_coefficient": [0.5, 2.0, 0.0], "mean_wind": [3.0, 0.0, 1.0]}
    scaled, _ = _run(build_disturbances({"force": [cfg]}, DT, _rng(5)), 1000)
    assert np.allclose(scaled, base * [0.5, 2.0, 0.0] + [1.5, 0.0, 0.0], atol=1e-12)
    default = build_disturbances(
        {"force": [{k: v for k, v in TURB.items() if k != "drag_coefficient"}]}, DT, _rng(5)
    )
    d, _ = _run(default, 1000)
    assert np.allclose(d, 0.5 * base, atol=1e-12)  # documented default 0.5 N s/m


def test_turbulence_must_be_sampled_once_per_step_in_order():
    dist = build_disturbances({"force": [TURB]}, DT, _rng())
    dist.sample(0.0)
    dist.sample(DT)
    with pytest.raises(RuntimeError, match="once per physics step"):
        dist.sample(DT)  # repeated
    dist2 = build_disturbances({"force": [TURB]}, DT, _rng())
    dist2.sample(0.0)
    with pytest.raises(RuntimeError, match="expected step 1"):
        dist2.sample(3 * DT)  # skipped


@pytest.mark.parametrize("x", [0.0, 1e-9, 1e-4, 0.3, 0.999, 1.0, 1.001, 5.0, 80.0])
def test_e_n_integrals(x):
    # Composite Gauss-Legendre quadrature of int_0^1 u^n exp(-x u) du (40 panels x 20 nodes).
    nodes, weights = np.polynomial.legendre.leggauss(20)
    edges = np.linspace(0.0, 1.0, 41)
    half = 0.5 * np.diff(edges)
    u = (edges[:-1, None] + half[:, None] * (nodes + 1)).ravel()
    w = (half[:, None] * weights).ravel()
    expect = [float(np.sum(w * u**n * np.exp(-x * u))) for n in range(3)]
    assert np.allclose(_e_n(x), expect, rtol=1e-13, atol=0)


@pytest.mark.parametrize(("length", "dt"), [(2.0, 1e-3), (500.0, 1e-3), (0.05, 0.02)])
def test_turbulence_discretisation_preserves_stationary_variance(length, dt):
    # Exact discretisation: the continuous stationary covariance P solves P = A P A' + Q, and the
    # output variance c' P c is sigma^2 (checked on the filter constants, small and large a dt).
    sigma, airspeed = 1.7, 10.0
    turb = Turbulence((sigma, sigma, sigma), (length, length, length), airspeed, dt, _rng())
    e, e_dt, l11, l21, l22, c1, c2 = turb._lat[0]
    a_mat = np.array([[e, e_dt], [0.0, e]])
    chol = np.array([[l11, 0.0], [l21, l22]])
    b = 2 * airspeed / length
    p = np.array([[2 / b**3, 1 / b**2], [1 / b**2, 1 / b]])
    assert np.allclose(a_mat @ p @ a_mat.T + chol @ chol.T, p, rtol=1e-10, atol=0)
    c = np.array([c1, c2])
    assert math.isclose(c @ p @ c, sigma**2, rel_tol=1e-12)
    assert math.isclose(turb._phi_u**2 * sigma**2 + turb._q_u**2, sigma**2, rel_tol=1e-12)


def test_registry_documents_every_type():
    assert set(DISTURBANCE_TYPES) == {"constant", "step", "gust", "one_minus_cosine", "turbulence"}
    for cls in DISTURBANCE_TYPES.values():
        assert "Params:" in cls.__doc__


BAD = [
    ({"forces": []}, "forces", "unknown key; valid keys: force, torque"),
    ({"force": {"type": "constant"}}, "force", "expected a list of profiles"),
    ({"force": [3]}, "force[0]", "expected a mapping"),
    (
        {"force": [{"value": [0, 0, 0]}]},
        "force[0].type",
        "missing required key; expected one of constant",
    ),
    (
        {"force": [{"type": "constant", "value": [0, 0, 0]}, {"type": "wind"}]},
        "force[1].type",
        "expected one of constant, step, gust, .*got 'wind'$",
    ),
    ({"force": [{"type": "constant"}]}, "force[0].value", "missing required key"),
    (
        {"force": [{"type": "constant", "value": [1, 2]}]},
        "force[0].value",
        r"expected 3 numbers, got \[1, 2\]",
    ),
    (
        {"force": [{"type": "constant", "value": [0, 0, 0], "time": 1}]},
        "force[0].time",
        "unknown key; valid keys: type, value",
    ),
    ({"force": [{"type": "step", "value": [0, 0, 1]}]}, "force[0].time", "missing required key"),
    (
        {"force": [{"type": "step", "value": [0, 0, 1], "time": 2, "end": 1}]},
        "force[0].end",
        r"greater than time \(2\)",
    ),
    (
        {"force": [{}, {"type": "gust", "amplitude": [1, 0, 0], "frequency": -1}]},
        "force[0].type",
        "missing required key",
    ),
    (
        {
            "force": [
                {"type": "constant", "value": [0, 0, 0]},
                {"type": "gust", "amplitude": [1, 0, 0], "frequency": -1},
            ]
        },
        "force[1].frequency",
        "expected a number > 0, got -1",
    ),
    (
        {
            "torque": [
                {"type": "gust", "amplitude": [1, 0, 0], "frequency": 1, "start": 3, "end": 2}
            ]
        },
        "torque[0].end",
        r"greater than start \(3\)",
    ),
    (
        {"force": [{"type": "one_minus_cosine", "amplitude": [1, 0, 0], "duration": 0}]},
        "force[0].duration",
        "expected a number > 0, got 0",
    ),
    ({"torque": [dict(TURB)]}, "torque[0].type", "only valid under 'force'"),
    (
        {"force": [{**TURB, "sigma": [1, -1, 1]}]},
        "force[0].sigma",
        r"expected 3 numbers >= 0, got \[1, -1, 1\]",
    ),
    (
        {"force": [{**TURB, "length_scale": [1, 0, 1]}]},
        "force[0].length_scale",
        "expected 3 numbers > 0, got",
    ),
    ({"force": [{**TURB, "end": float("inf")}]}, "force[0].end", "expected a number, got inf"),
    ({"force": [{**TURB, "airspeed": 0}]}, "force[0].airspeed", "expected a number > 0, got 0"),
    (
        {"force": [{**TURB, "drag_coefficient": -0.1}]},
        "force[0].drag_coefficient",
        "expected a number >= 0, got -0.1",
    ),
    (
        {"force": [{**TURB, "gain": 1}]},
        "force[0].gain",
        "unknown key; valid keys: type, sigma, length_scale, airspeed",
    ),
    ({"force": [{k: v for k, v in TURB.items() if k != "sigma"}]}, "force[0].sigma", "missing"),
]


@pytest.mark.parametrize(("cfg", "key", "message"), BAD)
def test_validation_errors(cfg, key, message):
    with pytest.raises(ConfigError, match=message) as info:
        build_disturbances(cfg, DT, _rng())
    assert info.value.key == key
    assert str(info.value.under("disturbances")).startswith(f"disturbances.{key}: ")


def test_bad_dt():
    with pytest.raises(ValueError, match="dt"):
        build_disturbances({}, 0.0, _rng())
