"""The dm_control environment (quadmj.env): spec, random policy, and bit-exact CLI agreement."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from quadmj.env import MEASUREMENT_KEYS, REFERENCE_KEYS, controller_policy, make_env
from quadmj.scenario import load_scenario
from quadmj.simulate import Termination, run
from quadmj.types import Measurement

SCENARIOS = Path(__file__).resolve().parent.parent / "scenarios"


def _rollout(env, policy):
    """Runs one episode; returns true positions and references at every observed state."""
    task = env.task
    qa = task.plant.qpos_adr
    pos, ref, obs, rewards = [], [], [], []
    ts = env.reset()
    while True:
        pos.append(env.physics.data.qpos[qa : qa + 3].copy())
        ref.append(task.reference().position)
        obs.append(ts.observation)
        if ts.last():
            break
        ts = env.step(policy(ts))
        rewards.append(ts.reward)
    return np.array(pos), np.array(ref), obs, rewards


def test_observation_spec_is_the_measurement_without_velocity_or_attitude():
    env = make_env(SCENARIOS / "hover_yaw.yaml", ["duration=0.01"])
    spec = env.observation_spec()
    assert tuple(spec) == MEASUREMENT_KEYS == Measurement._fields
    assert not any("velocity" in k or "quaternion" in k or "attitude" in k for k in spec)
    assert spec["t"].shape == ()
    for k in ("position", "specific_force", "angular_rate"):
        assert spec[k].shape == (3,)
    ts = env.reset()
    assert set(ts.observation) == set(spec)
    # the reference is opt-in, under its own keys; still no vehicle velocity
    env2 = make_env(SCENARIOS / "hover_yaw.yaml", ["duration=0.01"], reference_observation=True)
    extra = set(env2.observation_spec()) - set(MEASUREMENT_KEYS)
    assert extra == set(REFERENCE_KEYS)
    assert all(k.startswith("reference_") for k in extra)


def test_random_policy_runs_an_episode_within_bounds():
    env = make_env(SCENARIOS / "step_x.yaml", ["duration=0.5", "control_period=0.002"])
    aspec = env.action_spec()
    lo, hi = env.physics.model.actuator_ctrlrange[:4].T
    np.testing.assert_array_equal(aspec.minimum, lo)
    np.testing.assert_array_equal(aspec.maximum, hi)
    assert env.control_timestep() == pytest.approx(0.002)
    rng = np.random.default_rng(0)
    hover = env.task.plant.vehicle.mass * env.task.plant.vehicle.gravity / 4
    ts = env.reset()
    n = 0
    while not ts.last():
        a = np.clip(hover + rng.normal(0.0, 0.5, 4), aspec.minimum, aspec.maximum)
        aspec.validate(a)
        ts = env.step(a)
        n += 1
        assert np.isfinite(ts.reward)
        for v in ts.observation.values():
            assert np.all(np.isfinite(v))
    assert n == 250 or env.task.termination.early
    assert ts.discount == (0.0 if env.task.termination.early else 1.0)


def test_observation_is_fresh_after_a_step():
    """The sensors describe the state reached (mj_forward after mj_step), as in quadmj."""
    env = make_env(SCENARIOS / "step_x.yaml", ["duration=0.1"])
    ts = env.reset()
    site = env.physics.model.ptr.site("imu").id
    for _ in range(20):
        ts = env.step(np.full(4, 3.5))
        np.testing.assert_array_equal(ts.observation["position"], env.physics.data.site_xpos[site])
        assert float(ts.observation["t"]) == pytest.approx(env.physics.data.time, abs=1e-12)


def test_paper_controller_reproduces_the_cli_run():
    overrides = ["duration=5"]
    sc = load_scenario(SCENARIOS / "hover_yaw.yaml", overrides)
    result = run(sc, progress=False)
    env = make_env(SCENARIOS / "hover_yaw.yaml", overrides)
    pos, ref, _, rewards = _rollout(env, controller_policy(env))
    assert env.task.termination is Termination.COMPLETED
    n = len(result.episode)
    # The CLI records the states before each step; the env also observes the final state.
    assert len(pos) == n + 1
    np.testing.assert_array_equal(pos[:n], result.episode["truth/position"])  # bit-identical
    np.testing.assert_array_equal(ref[:n], result.episode["reference/position"])
    en = np.linalg.norm(pos[:n] - ref[:n], axis=1)
    assert en.max() == result.metrics["position_error_max_m"]
    assert math.sqrt(np.mean(en**2)) == pytest.approx(result.metrics["position_error_rms_m"], 1e-12)
    # reward: -|e_p|^2 - 0.1 e_yaw^2 <= 0, dominated by the position error here
    assert all(r <= 0 for r in rewards)
    assert -rewards[-1] >= en[-1] ** 2 * 0.999


def test_substeps_noise_disturbances_and_oracle_match_the_cli_run():
    overrides = [
        "duration=1",
        "control_period=0.004",
        "controller.name=lee_oracle",
        "controller.gains={}",
        "controller.oracle=[velocity]",
        "sensors.gyro={noise_std: 0.01, rate: 500.0, latency: 0.002}",
    ]
    path = SCENARIOS / "turbulence.yaml"
    result = run(load_scenario(path, overrides), progress=False)
    env = make_env(path, overrides)
    assert env.control_timestep() == pytest.approx(0.004)
    policy = controller_policy(env)
    pos, _, obs, _ = _rollout(env, policy)
    ep = result.episode
    np.testing.assert_array_equal(pos[:-1], ep["truth/position"][::4])
    gyro = np.array([o["angular_rate"] for o in obs[:-1]])
    np.testing.assert_array_equal(gyro, ep["measurement/angular_rate"][::4])
    # a second episode replays the scenario exactly
    pos2, *_ = _rollout(env, policy)
    np.testing.assert_array_equal(pos, pos2)


def test_the_example_in_docs_benchmark_runs(capsys):
    import re

    text = (SCENARIOS.parent / "docs" / "benchmark.md").read_text()
    code = re.findall(r"```python\n(.*?)```", text, flags=re.S)[0]
    code = code.replace('"scenarios/', f'"{SCENARIOS}/').replace("duration=2", "duration=0.2")
    namespace: dict = {}
    exec(compile(code, "docs/benchmark.md", "exec"), namespace)
    assert namespace["env"].task.termination is Termination.COMPLETED
    assert namespace["total"] <= 0.0


def test_a_diverging_state_ends_the_episode_as_non_finite(tmp_path, monkeypatch):
    """MuJoCo resets a diverged state to qpos0; the environment must stop, not teleport."""
    monkeypatch.chdir(tmp_path)  # MuJoCo's own warning log lands here, not in the repository
    env = make_env(SCENARIOS / "step_x.yaml", ["initial.angular_velocity=[1.0e+12, 0, 0]"])
    env.reset()
    ts = env.step(np.full(4, 2.8669725))
    assert ts.last() and ts.discount == 0.0
    assert env.task.termination is Termination.NON_FINITE
