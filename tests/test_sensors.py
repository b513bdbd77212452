"""The sensor layer: noise statistics, bias walk, sample rate, latency, determinism."""

from __future__ import annotations

import numpy as np
import pytest

from quadmj.plant import SensorLayout
from quadmj.scenario import SensorConfig as S
from quadmj.scenario import SensorsConfig as Settings
from quadmj.sensors import SensorLayer, steps_per
from quadmj.types import Measurement

DT = 0.001
LAYOUT = SensorLayout(position=(0, 3), accelerometer=(3, 3), gyro=(6, 3))


def _truth(i: int) -> np.ndarray:
    """A known, time-varying sensordata block (position ramps so latency is visible)."""
    t = i * DT
    return np.array([t, 2 * t, -t, 0, 0, 9.81, 0.1, 0.2, 0.3])


def _run(settings, n: int, seed: int = 0):
    layer = SensorLayer(LAYOUT, settings, DT, np.random.default_rng(seed))
    return [layer.measure(i, i * DT, _truth(i)) for i in range(n)]


def test_ideal_sensors_pass_the_exact_values_through():
    out = _run(None, 5)
    for i, m in enumerate(out):
        assert m.position == tuple(_truth(i)[0:3])
        assert m.specific_force == tuple(_truth(i)[3:6])
        assert m.angular_rate == tuple(_truth(i)[6:9])
        assert m.t == i * DT


def test_white_noise_mean_and_std_match_the_setting():
    sigma = 0.01
    out = _run(Settings(gyro=S(noise_std=sigma)), 20000)
    err = np.array([m.angular_rate for m in out]) - np.array([0.1, 0.2, 0.3])
    np.testing.assert_allclose(err.mean(axis=0), 0.0, atol=4 * sigma / np.sqrt(20000))
    np.testing.assert_allclose(err.std(axis=0), sigma, rtol=0.03)
    # white: consecutive samples are uncorrelated
    assert abs(np.corrcoef(err[:-1, 0], err[1:, 0])[0, 1]) < 0.03


def test_bias_random_walk_grows_like_sqrt_time():
    density = 0.02
    runs = np.array(
        [
            np.array(
                [
                    m.specific_force
                    for m in _run(Settings(accelerometer=S(bias_walk_std=density)), 1001, seed)
                ]
            )[-1]
            - [0, 0, 9.81]
            for seed in range(300)
        ]
    )
    # after 1 s a walk of density d has standard deviation d sqrt(1 s)
    assert runs.std() == pytest.approx(density * 1.0, rel=0.1)


def test_sample_rate_holds_between_samples():
    out = _run(Settings(position=S(rate=100.0)), 50)
    xs = [m.position[0] for m in out]
    for i, x in enumerate(xs):
        assert x == pytest.approx((i // 10) * 10 * DT, abs=1e-15)


def test_latency_delays_by_whole_steps():
    out = _run(Settings(position=S(latency=0.005)), 30)
    xs = [m.position[0] for m in out]
    for i, x in enumerate(xs):
        assert x == pytest.approx(max(i - 5, 0) * DT, abs=1e-15)


def test_rate_and_latency_combine():
    out = _run(Settings(position=S(rate=200.0, latency=0.003)), 40)
    xs = [m.position[0] for m in out]
    for i, x in enumerate(xs):
        j = max(i - 3, 0)
        assert x == pytest.approx((j // 5) * 5 * DT, abs=1e-15)


def test_there_is_no_attitude_sensor_and_the_gyro_bias_is_reported():
    assert Measurement._fields == ("t", "position", "specific_force", "angular_rate")
    layer = SensorLayer(
        LAYOUT, Settings(gyro=S(bias_initial_std=0.01)), DT, np.random.default_rng(1)
    )
    m = layer.measure(0, 0.0, _truth(0))
    # the bias the layer reports is the one in the sample (no noise here)
    np.testing.assert_allclose(np.array(m.angular_rate) - [0.1, 0.2, 0.3], layer.gyro_bias)
    assert max(abs(b) for b in layer.gyro_bias) > 0.0
    assert SensorLayer(LAYOUT, None, DT, np.random.default_rng(1)).gyro_bias == (0.0, 0.0, 0.0)


def test_same_seed_same_samples_other_seed_other_samples():
    s = Settings(position=S(noise_std=1e-4, bias_initial_std=1e-3), gyro=S(noise_std=0.01))
    a, b, c = _run(s, 200, seed=7), _run(s, 200, seed=7), _run(s, 200, seed=8)
    assert a == b
    assert a != c


def test_intervals_must_be_whole_steps():
    assert steps_per(0.005, DT, "x") == 5
    with pytest.raises(ValueError, match="integer multiple"):
        steps_per(0.0015, DT, "latency")
    with pytest.raises(ValueError, match="integer multiple"):
        SensorLayer(LAYOUT, Settings(gyro=S(rate=300.0)), DT, np.random.default_rng(0))
