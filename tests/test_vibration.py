"""Rotor vibration on the accelerometer and the gyro (quadmj.sensors, issue 21 point 6) against
independent truths: the spectrum of the recorded accelerometer in hover peaks at the rotor speed
of the model's own hover (m g = 4 k w^2, read from the MJCF as XML) and at twice it, with the
amplitudes set; the phases follow the documented draw rule; the other random streams do not move;
the vibration passes through the sample-and-hold and the latency like every other error."""

from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path

import aero_reference as ref
import numpy as np
import pytest

from quadmj.plant import SensorLayout
from quadmj.scenario import SensorConfig as S
from quadmj.scenario import SensorsConfig as Settings
from quadmj.scenario import VibrationConfig as V
from quadmj.scenario import load_scenario
from quadmj.sensors import SensorLayer
from quadmj.simulate import run

DT = 0.001
LAYOUT = SensorLayout(position=(0, 3), accelerometer=(3, 3), gyro=(6, 3))
ZERO = np.zeros(9)
REPO = Path(__file__).resolve().parent.parent
HOVER = REPO / "scenarios" / "hover_yaw.yaml"


def _phases(seed_or_rng) -> np.ndarray:
    """The documented draw: 48 uniforms in [0, 2 pi), (sensor, harmonic, rotor, axis)."""
    rng = (
        seed_or_rng
        if isinstance(seed_or_rng, np.random.Generator)
        else np.random.default_rng(np.random.SeedSequence(seed_or_rng).spawn(3)[2])
    )
    return rng.uniform(0.0, 2.0 * math.pi, 48).reshape(2, 2, 4, 3)


def _layer(settings, speeds, seed=0, vib_seed=1):
    return SensorLayer(
        LAYOUT,
        settings,
        DT,
        np.random.default_rng(seed),
        rotor_speeds=lambda: speeds,
        vibration_rng=np.random.default_rng(vib_seed),
    )


def test_the_signal_is_the_documented_sum_of_rotor_sinusoids():
    speeds = (400.0, 430.0, 470.0, 520.0)
    a1, a2 = (1.0, 2.0, 0.5), (0.3, 0.0, 0.7)
    g1, g2 = (0.02, 0.01, 0.03), (0.005, 0.004, 0.0)
    layer = _layer(
        Settings(
            accelerometer=S(vibration=V(amplitude=a1, harmonic2=a2)),
            gyro=S(vibration=V(amplitude=g1, harmonic2=g2)),
        ),
        speeds,
    )
    theta = _phases(np.random.default_rng(1))
    for i in range(300):
        m = layer.measure(i, i * DT, ZERO)
        phi = np.array(speeds) * DT * i
        for k, (got, amp1, amp2) in enumerate(
            ((m.specific_force, a1, a2), (m.angular_rate, g1, g2))
        ):
            want = [
                sum(
                    amp1[j] * math.sin(phi[r] + theta[k, 0, r, j])
                    + amp2[j] * math.sin(2.0 * phi[r] + theta[k, 1, r, j])
                    for r in range(4)
                )
                for j in range(3)
            ]
            np.testing.assert_allclose(got, want, rtol=0, atol=1e-9)  # phi: summed, not w i dt
        assert m.position == (0.0, 0.0, 0.0)


def test_the_phase_is_the_integral_of_a_varying_speed():
    """phi_i += w_i dt with the speed of each step, not w(t) t: a speed ramp."""
    holder = {"w": 0.0}
    layer = SensorLayer(
        LAYOUT,
        Settings(accelerometer=S(vibration=V(amplitude=(1.0, 0.0, 0.0)))),
        DT,
        np.random.default_rng(0),
        rotor_speeds=lambda: (holder["w"],) * 4,
        vibration_rng=np.random.default_rng(3),
    )
    theta = _phases(np.random.default_rng(3))[0, 0, :, 0]
    phi = 0.0
    for i in range(2000):
        if i:
            phi += holder["w"] * DT  # the speed held over the step just taken
        got = layer.measure(i, i * DT, ZERO).specific_force[0]
        assert got == pytest.approx(sum(math.sin(phi + t) for t in theta), abs=1e-9)
        holder["w"] = 100.0 + 0.5 * i  # the next step's speed
    assert phi != pytest.approx(holder["w"] * 2000 * DT, rel=0.1)  # not w(t) t


def test_each_rotor_shows_at_its_speed_and_twice_it_with_the_amplitude_set():
    """Four distinct speeds on FFT bin centres: eight peaks, each of the amplitude set, whatever
    the (random) phases."""
    n = 4000  # 4 s: bins of 0.25 Hz
    freqs = np.array([60.0, 67.5, 75.0, 82.25])  # Hz, on bins; 2P at 120..164.5 Hz
    speeds = tuple(2.0 * math.pi * freqs)
    a1, a2 = 0.8, 0.3
    layer = _layer(
        Settings(accelerometer=S(vibration=V(amplitude=(a1,) * 3, harmonic2=(a2,) * 3))), speeds
    )
    x = np.array([layer.measure(i, i * DT, ZERO).specific_force for i in range(n)])
    spec = np.abs(np.fft.rfft(x, axis=0)) * 2.0 / n
    f = np.fft.rfftfreq(n, DT)
    for j in range(3):
        peaks = set(np.argsort(spec[:, j])[-8:])
        assert peaks == {round(v / 0.25) for v in (*freqs, *(2 * freqs))}
        for v, a in [*((v, a1) for v in freqs), *((2 * v, a2) for v in freqs)]:
            k = int(np.argmin(abs(f - v)))
            assert spec[k, j] == pytest.approx(a, rel=1e-6)


def test_hover_spectrum_peaks_at_the_models_rotor_speed_and_twice_it():
    """Closed loop, the Hummingbird hovering (air on): the recorded accelerometer's two largest
    peaks sit at the hover rotor speed of m g = 4 k w^2 (numbers read from the MJCF as XML) and
    at twice it, each as high as the documented phases make four rotors at one speed."""
    hb = ref.read_vehicle("hummingbird")
    w_hover = math.sqrt(hb.mass * hb.g / (4.0 * hb.k))  # about 469 rad/s, 74.7 Hz
    a1, a2, seed = 0.5, 0.2, 3
    sc = load_scenario(
        HOVER,
        [
            "plant.vehicle=hummingbird",
            "duration=4",
            f"seed={seed}",
            "reference={type: hover}",
            "initial.position=[0, 0, 2]",
            f"sensors.accelerometer.vibration={{amplitude: {a1}, harmonic2: {a2}}}",
        ],
    )
    res = run(sc, progress=False)
    acc = np.asarray(res.episode.series["measurement/specific_force"])[500:]  # after 0.5 s
    n = len(acc)
    win = np.hanning(n)
    pad = 16 * n  # zero padding: the peak's height without scalloping
    spec = np.abs(np.fft.rfft((acc - acc.mean(axis=0)) * win[:, None], pad, axis=0))
    spec *= 2.0 / win.sum()
    f = np.fft.rfftfreq(pad, DT)
    f1 = w_hover / (2.0 * math.pi)
    theta = _phases(seed)
    for j in range(3):
        low = (f > 0.6 * f1) & (f < 1.4 * f1)
        high = (f > 1.6 * f1) & (f < 2.4 * f1)
        k1 = np.flatnonzero(low)[np.argmax(spec[low, j])]
        k2 = np.flatnonzero(high)[np.argmax(spec[high, j])]
        assert f[k1] == pytest.approx(f1, abs=0.3)  # 0.3 Hz: the window's resolution
        assert f[k2] == pytest.approx(2.0 * f1, abs=0.6)
        # the largest peak anywhere above 5 Hz is one of the two
        above = f > 5.0
        top = np.flatnonzero(above)[np.argmax(spec[above, j])]
        assert top in (k1, k2)
        # the four rotors turn at one speed from one angle: amplitudes a |sum_i e^(i theta_i)|
        want1 = a1 * abs(np.exp(1j * theta[0, 0, :, j]).sum())
        want2 = a2 * abs(np.exp(1j * theta[0, 1, :, j]).sum())
        assert spec[k1, j] == pytest.approx(want1, rel=0.05, abs=0.01)
        assert spec[k2, j] == pytest.approx(want2, rel=0.05, abs=0.01)


def _hover_run(extra=(), seed=4):
    sets = ["plant.vehicle=hummingbird", "duration=0.5", f"seed={seed}", *extra]
    return run(load_scenario(HOVER, sets), progress=False)


def test_seeded_runs_repeat_and_seeds_differ():
    vib = "sensors.gyro.vibration={amplitude: [0.02, 0.02, 0.01], harmonic2: 0.01}"
    a, b, c = _hover_run([vib]), _hover_run([vib]), _hover_run([vib], seed=5)
    key = "measurement/angular_rate"
    assert np.array_equal(a.episode.series[key], b.episode.series[key])
    assert not np.array_equal(a.episode.series[key], c.episode.series[key])


def test_zero_amplitude_is_no_vibration_bit_for_bit():
    base = _hover_run()
    zero = _hover_run(["sensors.accelerometer.vibration={amplitude: 0, harmonic2: 0}"])
    for key, value in base.episode.series.items():
        assert np.array_equal(value, zero.episode.series[key]), key


def test_vibration_changes_no_other_draw():
    """Noise and biases on all three sensors: with vibration on the accelerometer, the position
    and gyro readings are the same bits and the accelerometer's differs by the vibration alone."""
    noisy = {
        "position": S(noise_std=0.01, bias_initial_std=0.02),
        "accelerometer": S(noise_std=0.03, bias_walk_std=1e-3, bias_initial_std=0.02),
        "gyro": S(noise_std=0.005, bias_walk_std=1e-4, bias_initial_std=0.01),
    }
    shaken = dict(
        noisy,
        accelerometer=S(
            noise_std=0.03,
            bias_walk_std=1e-3,
            bias_initial_std=0.02,
            vibration=V(amplitude=(1.0,) * 3),
        ),
    )
    speeds = (450.0, 460.0, 470.0, 480.0)
    plain, vib = _layer(Settings(**noisy), speeds), _layer(Settings(**shaken), speeds)
    only = _layer(Settings(accelerometer=S(vibration=V(amplitude=(1.0,) * 3))), speeds)
    for i in range(500):
        m0, m1, mv = (x.measure(i, i * DT, ZERO) for x in (plain, vib, only))
        assert m1.position == m0.position and m1.angular_rate == m0.angular_rate
        np.testing.assert_allclose(
            np.subtract(m1.specific_force, m0.specific_force), mv.specific_force, atol=1e-12
        )
    # a sensor whose only setting is vibration draws no normals: the gyro's noise is unchanged
    g_only = _layer(Settings(gyro=noisy["gyro"]), speeds)
    g_vib = _layer(
        Settings(gyro=noisy["gyro"], accelerometer=S(vibration=V(amplitude=(1.0,) * 3))), speeds
    )
    for i in range(500):
        assert g_only.measure(i, 0.0, ZERO).angular_rate == g_vib.measure(i, 0.0, ZERO).angular_rate


def test_vibration_is_sampled_held_and_delayed_like_the_rest():
    speeds = (500.0, 510.0, 520.0, 530.0)
    vib = V(amplitude=(1.0, 0.5, 0.2), harmonic2=(0.1, 0.1, 0.1))
    every = _layer(Settings(accelerometer=S(vibration=vib)), speeds)
    slow = _layer(Settings(accelerometer=S(vibration=vib, rate=250.0, latency=0.002)), speeds)
    direct = [every.measure(i, i * DT, ZERO).specific_force for i in range(200)]
    held = [slow.measure(i, i * DT, ZERO).specific_force for i in range(200)]
    for i in range(200):
        src = max(i - 2, 0) // 4 * 4  # sampled every 4 steps, seen 2 steps later
        assert held[i] == direct[src]


@pytest.mark.parametrize(
    ("value", "key"),
    [
        ("{amplitude: -1.0}", "sensors.accelerometer.vibration.amplitude"),
        ("{amplitude: [1, 2]}", "sensors.accelerometer.vibration.amplitude"),
        ("{harmonic2: [0, -0.1, 0]}", "sensors.accelerometer.vibration.harmonic2"),
        ("{amplitud: 1.0}", "sensors.accelerometer.vibration.amplitud"),
        ("2.0", "sensors.accelerometer.vibration"),
    ],
)
def test_bad_vibration_exits_2_in_one_line(value, key):
    out = subprocess.run(
        [
            sys.executable,
            "-m",
            "quadmj.run",
            str(HOVER),
            "--no-record",
            "--set",
            f"sensors.accelerometer.vibration={value}",
        ],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert out.returncode == 2, out.stderr
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and key in lines[0], lines


def test_the_position_sensor_has_no_vibration():
    from quadmj.errors import ConfigError

    with pytest.raises(ConfigError, match=r"sensors\.position\.vibration"):
        load_scenario(HOVER, ["sensors.position.vibration={amplitude: 1.0}"])


def test_vibration_round_trips_and_is_absent_from_old_scenarios():
    from quadmj.scenario import load_scenario_dict

    sc = load_scenario(HOVER, ["sensors.gyro.vibration={amplitude: 0.01, harmonic2: [0, 0, 0.02]}"])
    d = sc.to_dict()
    assert d["sensors"]["gyro"]["vibration"] == {
        "amplitude": [0.01, 0.01, 0.01],
        "harmonic2": [0.0, 0.0, 0.02],
    }
    assert "vibration" not in d["sensors"]["accelerometer"]
    assert load_scenario_dict(d, "x", HOVER.parent) == sc
    assert all("vibration" not in s for s in load_scenario(HOVER).to_dict()["sensors"].values())


def test_batched_runs_with_vibration_equal_single_runs():
    """quadmj.batch: vibration has no array form, so those runs take the per-vehicle lockstep,
    and each equals its single run bit for bit (the paper's vehicle and the Hummingbird)."""
    from quadmj.batch import run_batch

    vib = "sensors.accelerometer.vibration={amplitude: 2.0, harmonic2: 1.0}"
    common = ["duration=0.3", "statistics=null"]
    scs = [
        load_scenario(REPO / "scenarios" / "hummingbird_vibration.yaml", [*common, "seed=1"]),
        *(
            load_scenario(REPO / "scenarios" / "imu_mems.yaml", [*common, f"seed={s}", vib])
            for s in (0, 1, 2)
        ),
    ]
    single = [run(s, progress=False) for s in scs]
    for a, b in zip(single, run_batch(scs, batch=4, keep_episode=True, array_min=2), strict=True):
        for key, value in a.episode.series.items():
            assert np.array_equal(value, b.episode.series[key]), key
