"""The streaming run loop: online metrics equal the array-based reference, chunking changes
nothing, the .rrd written during the run holds the episode, and a decimated recording."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from quadmj.episode import Episode
from quadmj.metrics import (
    ONLINE_SERIES,
    TIMING_METRICS,
    ExactSum,
    OnlineMetrics,
    compute_metrics,
    tick_metrics,
)
from quadmj.recording import read_recording
from quadmj.rows import ROW_WIDTH
from quadmj.scenario import load_scenario
from quadmj.simulate import _chunk_series, build, run

SCENARIOS = Path(__file__).resolve().parent.parent / "scenarios"


def _same(a: dict, b: dict) -> dict:
    """Keys whose values differ (repr compares floats bit for bit, NaN == NaN, -0.0 != 0.0)."""
    return {k: (a[k], b.get(k)) for k in a if repr(a[k]) != repr(b.get(k))}


# --- ExactSum and ticks -----------------------------------------------------------------------


def test_exact_sum_is_correctly_rounded_and_independent_of_splitting():
    rng = np.random.default_rng(3)
    x = rng.standard_normal(5000) * 10.0 ** rng.integers(-300, 300, 5000)
    x[:3] = [5e-324, -5e-324, 1e308]
    want = math.fsum(x.tolist())
    assert ExactSum().add(x).value() == want
    s = ExactSum()
    for piece in np.array_split(x[rng.permutation(x.size)], 37):
        s.add(piece)
    assert s.value() == want
    assert math.isnan(ExactSum().add(np.array([1.0, np.nan])).value())
    assert math.isnan(ExactSum().add(np.array([np.inf, -np.inf])).value())
    assert ExactSum().add(np.array([np.inf, 1.0])).value() == math.inf
    assert ExactSum().add(np.array([1e308, 1e308])).value() == math.inf
    assert ExactSum().value() == 0.0


def test_tick_metrics_match_numpy():
    ticks = np.random.default_rng(0).integers(900, 40000, 1001)
    values, counts = np.unique(ticks, return_counts=True)
    got = tick_metrics(values, counts)
    us = ticks / 1e3
    assert got["controller_step_us_mean"] == pytest.approx(us.mean(), rel=1e-14)
    assert got["controller_step_us_p99"] == pytest.approx(np.percentile(us, 99), rel=1e-14)
    one = tick_metrics(np.array([1500]), np.array([1]))
    assert one == {"controller_step_us_mean": 1.5, "controller_step_us_p99": 1.5}


# --- OnlineMetrics against compute_metrics ------------------------------------------------------


def _synthetic(rng: np.random.Generator, n: int):
    """An episode whose errors decay after steps (settling times > 0), with NaNs, duplicated
    step times, steps exactly at row times, before the start and after the end."""
    dt = 0.01
    t = np.arange(n, dtype=float) * dt
    pd = np.cumsum(rng.standard_normal((n, 3)) * (rng.random((n, 1)) < 0.01), axis=0)
    decay = np.exp(-np.mod(t, 1.7) * rng.uniform(0.5, 5))[:, None]
    p = pd + rng.standard_normal((n, 3)) * 0.05 * decay
    yd = np.cumsum((rng.random(n) < 0.005) * rng.standard_normal(n))
    eul = np.column_stack(
        [rng.standard_normal((n, 2)) * 0.01, yd + rng.standard_normal(n) * 0.02 * decay[:, 0]]
    )
    if n > 10 and rng.random() < 0.3:
        p[rng.integers(n)] = np.nan
    q = rng.standard_normal((n, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    f = rng.uniform(1, 3, (n, 4))
    series = {
        "truth/position": p,
        "truth/quaternion": q,
        "truth/euler": eul,
        "reference/position": pd,
        "reference/yaw": yd,
        "error/position": p - pd,
        "rotor/force": f,
        "rotor/speed": np.sqrt(f / 1e-5),
        "rotor/saturated": (rng.random(n) < 0.1).astype(float),
        "controller/saturated": (rng.random(n) < 0.3).astype(float),
        "controller/guard": rng.random(n),
        "controller/barrier_margin": rng.random(n),
    }
    if rng.random() < 0.7:  # the onboard estimator's errors (a yaw error drifting through +-pi)
        yaw_err = np.mod(0.9 * t + rng.standard_normal(n) * 0.01 + np.pi, 2 * np.pi) - np.pi
        series["error/attitude_estimate"] = np.column_stack(
            [rng.standard_normal((n, 2)) * 1e-3, yaw_err]
        )
        series["error/tilt_estimate"] = np.abs(rng.standard_normal(n)) * 1e-3
        series["error/gyro_bias_estimate"] = rng.standard_normal((n, 3)) * 1e-4
    steps_p = sorted(rng.uniform(-1, n * dt * 1.2, rng.integers(0, 6)).tolist())
    steps_y = sorted(rng.uniform(-1, n * dt * 1.2, rng.integers(0, 6)).tolist())
    if n and rng.random() < 0.5:
        steps_p += [float(t[rng.integers(n)])] * 2
        steps_y += [float(t[rng.integers(n)]), float(rng.integers(n)) * dt]
    meta = {"control_substeps": int(rng.integers(1, 5))}
    return Episode("synthetic", t, series, meta), steps_p, steps_y


def _online(ep: Episode, steps_p, steps_y, chunk: int, ticks, reuse: bool) -> dict:
    acc = OnlineMetrics(steps_p, steps_y, ep.meta["control_substeps"], 2.0)
    acc.add_ticks(ticks.tolist())
    buffers = {k: np.empty((chunk, *v.shape[1:])) for k, v in ep.series.items()}
    for a in range(0, len(ep), chunk):
        part = {k: v[a : a + chunk] for k, v in ep.series.items()}
        if reuse:  # like the run loop: views into one buffer, overwritten by the next chunk
            for k, v in part.items():
                buffers[k][: len(v)] = v
            part = {k: buffers[k][: len(v)] for k, v in part.items()}
        acc.add(a, ep.t[a : a + chunk], part)
    return acc.result(ep.meta.get("simulated_time_s", ep.t[-1] if len(ep) else 0.0), 0.5)


@pytest.mark.parametrize("seed", range(6))
def test_online_metrics_equal_compute_metrics_on_synthetic_episodes(seed):
    rng = np.random.default_rng(seed)
    for _ in range(25):
        ep, steps_p, steps_y = _synthetic(rng, int(rng.integers(0, 2500)))
        ticks = rng.integers(100, 3000, int(rng.integers(0, 50)))
        want = compute_metrics(ep, steps_p, steps_y, tick_ns=ticks, wall_s=0.5, hover_force=2.0)
        chunk = int(rng.integers(1, 400))
        got = _online(ep, steps_p, steps_y, chunk, ticks, reuse=bool(rng.random() < 0.5))
        assert not _same(want, got), (chunk, steps_p, steps_y)


@pytest.mark.parametrize(
    "name, overrides",
    [
        ("hover_yaw", ["duration=22"]),  # yaw step at 20 s, descent from t = 0
        ("step_x", ["duration=4"]),  # a position step
        ("circle", ["duration=3", "control_period=0.004"]),  # control period > timestep
        # an early stop (the filter loses its damping and the vehicle flies away)
        ("step_x", ["controller.gains.A=0.001", "termination.check_barrier=false"]),
        ("step_x", ["initial.angular_velocity=[1.0e+12, 0, 0]"]),  # diverges at once
    ],
)
def test_run_metrics_equal_compute_metrics_of_its_episode(name, overrides):
    sc = load_scenario(SCENARIOS / f"{name}.yaml", overrides)
    r = run(sc, chunk_rows=1000)  # chunks end inside settling windows
    setup = build(sc)
    want = compute_metrics(
        r.episode,
        setup.trajectory.path.step_times,
        setup.trajectory.yaw_law.step_times,
        hover_force=r.episode.meta["hover_force_n"],
        uses_velocity=setup.controller.uses_velocity,
    )
    strip = lambda m: {k: v for k, v in m.items() if k not in TIMING_METRICS}  # noqa: E731
    assert not _same(strip(want), strip(r.metrics))
    assert r.metrics["controller_step_us_mean"] > 0


def test_chunk_size_and_keep_episode_change_nothing(tmp_path):
    sc = load_scenario(SCENARIOS / "hover_yaw.yaml", ["duration=21"])
    a = run(sc)
    b = run(sc, chunk_rows=777, keep_episode=False)
    assert len(b.episode) == 0 and b.episode.meta["termination"] == a.episode.meta["termination"]
    strip = lambda m: {k: v for k, v in m.items() if k not in TIMING_METRICS}  # noqa: E731
    assert not _same(strip(a.metrics), strip(b.metrics))
    short = load_scenario(SCENARIOS / "step_x.yaml", ["duration=0.3"])
    c, d = run(short), run(short, chunk_rows=1)
    for key, value in c.episode.series.items():
        np.testing.assert_array_equal(value, d.episode[key], err_msg=key)


def test_online_series_is_everything_the_online_metrics_read():
    # fed only the ONLINE_SERIES of a real run's series (a dict without the others: reading one
    # of them would raise), the online metrics are those of the full series, bit for bit
    sc = load_scenario(SCENARIOS / "noise_mocap.yaml", ["duration=1.5", "control_period=0.002"])
    r = run(sc)
    setup = build(sc)
    ep = r.episode
    assert set(ep.series) | {"controller/attitude_commanded", "controller/guard"} >= ONLINE_SERIES
    got = {}
    for keys in (set(ep.series), ONLINE_SERIES):
        acc = OnlineMetrics(
            setup.trajectory.path.step_times,
            setup.trajectory.yaw_law.step_times,
            sc.control_substeps,
            ep.meta["hover_force_n"],
        )
        for a in range(0, len(ep), 400):
            acc.add(
                a, ep.t[a : a + 400], {k: v[a : a + 400] for k, v in ep.series.items() if k in keys}
            )
        got[len(keys)] = acc.result(len(ep) * sc.timestep)
    full, only = got.values()
    assert not _same(full, only)


@pytest.mark.parametrize("period", [None, 0.003])
def test_a_run_scored_only_online_computes_less_and_scores_the_same(period):
    # no episode, no recording, no sink: the run derives only what its metrics read (the BLF's
    # barrier margins, not its Lyapunov functions), and its metrics are bit for bit those of the
    # run that derives everything; control_period: the derived signals of tick rows, held
    extra = [] if period is None else [f"control_period={period}"]
    sc = load_scenario(SCENARIOS / "noise_mocap.yaml", ["duration=2.2", *extra])
    full = run(sc, chunk_rows=700)
    lean = run(sc, chunk_rows=700, keep_episode=False)
    strip = lambda m: {k: v for k, v in m.items() if k not in TIMING_METRICS}  # noqa: E731
    assert not _same(strip(full.metrics), strip(lean.metrics))
    assert "controller/V_att" in full.episode.series
    setup = build(sc)
    width = ROW_WIDTH + sum(size for _, size in setup.controller.tick_signals())
    series = _chunk_series(setup, np.zeros((5, width)), 0, ONLINE_SERIES)
    assert "controller/barrier_margin" in series
    assert not {"controller/V_att", "controller/V_p_potential", "controller/V_p"} & set(series)


def test_derive_signals_names_gives_the_same_arrays():
    sc = load_scenario(SCENARIOS / "noise_mocap.yaml", ["duration=0.5"])
    ctrl = build(sc).controller
    rng = np.random.default_rng(3)
    sig = {
        name: rng.standard_normal((300,) if size == 1 else (300, size)) * 0.1
        for name, size in ctrl.tick_signals()
    }
    every = ctrl.derive_signals(sig)
    for name in ctrl.derived_signals:
        one = ctrl.derive_signals(sig, names=(name,))
        assert set(one) == {name}
        np.testing.assert_array_equal(one[name], every[name])


# --- the recording written during the run -------------------------------------------------------


def test_streamed_recording_holds_the_episode_bit_for_bit(tmp_path):
    sc = load_scenario(SCENARIOS / "step_x.yaml", ["duration=2.5"])
    path = tmp_path / "step_x.rrd"
    r = run(sc, recording=path, chunk_rows=1000)
    back = read_recording(path)
    assert list(back.series) == list(r.episode.series)
    for key, value in r.episode.series.items():
        np.testing.assert_array_equal(back[key], value, err_msg=key)
    np.testing.assert_allclose(back.t, r.episode.t, atol=1e-9, rtol=0)
    assert back.meta["metrics"] == r.metrics
    assert back.meta["termination"]["reason"] == "completed"


def test_decimated_recording_keeps_every_nth_row_and_the_last(tmp_path):
    sc = load_scenario(SCENARIOS / "step_x.yaml", ["duration=1.236", "record_rate=100"])
    path = tmp_path / "dec.rrd"
    r = run(sc, recording=path, chunk_rows=333)
    back = read_recording(path)
    rows = np.rint(back.t / sc.timestep).astype(int)
    n = len(r.episode)
    assert n == 1236
    np.testing.assert_array_equal(rows, [*range(0, n, 10), n - 1])
    for key, value in r.episode.series.items():
        np.testing.assert_array_equal(back[key], value[rows], err_msg=key)
    # the metrics come from every physics step, not from the recorded rows
    full = run(load_scenario(SCENARIOS / "step_x.yaml", ["duration=1.236"]), keep_episode=False)
    strip = lambda m: {k: v for k, v in m.items() if k not in TIMING_METRICS}  # noqa: E731
    assert not _same(strip(full.metrics), strip(r.metrics))


def test_a_failing_sink_removes_the_streamed_file(tmp_path):
    class Boom:
        def write(self, start, t, series):
            if start >= 1000:
                raise OSError("disk full")

    sc = load_scenario(SCENARIOS / "step_x.yaml", ["duration=2"])
    path = tmp_path / "x.rrd"
    with pytest.raises(OSError, match="disk full"):
        run(sc, recording=path, sinks=[Boom()], chunk_rows=500)
    assert not path.exists()


def test_interrupt_stops_at_a_chunk_and_removes_the_file(tmp_path):
    from quadmj.outputs import RunInterrupted

    sc = load_scenario(SCENARIOS / "step_x.yaml", ["duration=3"])
    path = tmp_path / "x.rrd"
    polls = []

    def interrupt():
        polls.append(1)
        return 15 if len(polls) == 2 else None

    with pytest.raises(RunInterrupted) as info:
        run(sc, recording=path, interrupt=interrupt, chunk_rows=500)
    assert info.value.signum == 15 and info.value.exit_code == 143
    assert info.value.time_s == pytest.approx(1.0)
    assert not path.exists()
