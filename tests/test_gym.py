"""quadmj.gym: Gymnasium's env checker, registered ids, action bounds, seeding, terminated vs
truncated, and bit-for-bit agreement with the dm_env environment and the CLI run."""

from __future__ import annotations

import warnings
from pathlib import Path

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from quadmj.env import make_env
from quadmj.gym import ENV_IDS, QuadmjEnv, env_id
from quadmj.resources import bundled_scenarios
from quadmj.scenario import load_scenario
from quadmj.simulate import Termination, run

HOVER = Path(__file__).resolve().parent.parent / "scenarios" / "hover_yaw.yaml"
TURB = HOVER.parent / "turbulence.yaml"  # Dryden turbulence: a seeded disturbance stream
NOISY = ["sensors.gyro={noise_std: 0.01}", "sensors.accelerometer={noise_std: 0.05}"]
DRIFT = ["initial.velocity=[5.0, 0, 0]", "termination.fly_away_m=0.05"]


def _hover(env: QuadmjEnv) -> np.ndarray:
    v = env.task.plant.vehicle
    f = np.full(4, v.mass * v.gravity / 4)
    return env.normalized_from_thrust(f) if env.normalize_actions else f


@pytest.mark.parametrize("normalize", [False, True])
@pytest.mark.parametrize("reference", [True, False])
def test_gymnasium_env_checker_passes(normalize, reference):
    env = gymnasium.make(
        "quadmj/HoverYaw-v0",
        overrides=["duration=0.05", *NOISY],
        normalize_actions=normalize,
        reference_observation=reference,
    )
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env.unwrapped, skip_render_check=True)
    # the one warning expected: infinite observation bounds (noisy measurements have no hard
    # limit; see quadmj.gym); nothing about determinism, dtypes, seeding or the API
    unexpected = [
        str(w.message)
        for w in caught
        if "infinity" not in str(w.message)
        and not (normalize is False and "symmetric and normalized" in str(w.message))
    ]
    assert not unexpected, unexpected


def test_every_bundled_scenario_has_a_registered_id():
    assert set(ENV_IDS.values()) == set(bundled_scenarios())
    assert env_id("hover_yaw") == "quadmj/HoverYaw-v0" and "quadmj/HoverYaw-v0" in ENV_IDS
    assert env_id("roll_0p2") == "quadmj/Roll0p2-v0" and env_id("step_x") == "quadmj/StepX-v0"
    for gid in ENV_IDS:
        assert gid in gymnasium.envs.registration.registry
    env = gymnasium.make("quadmj/StepX-v0", overrides=["duration=0.01"])
    assert env.unwrapped.scenario.name == "step_x"


def test_action_space_is_the_compiled_rotor_thrust_range():
    env = QuadmjEnv(HOVER, ["duration=0.01", "plant.rotor_speed_max=900"])
    lo, hi = env.task.plant.model.actuator_ctrlrange[:4].T
    np.testing.assert_array_equal(env.action_space.low, lo)
    np.testing.assert_array_equal(env.action_space.high, hi)
    k = env.task.plant.vehicle.thrust_factor
    assert hi[0] == pytest.approx(k * 900.0**2, rel=1e-12)
    norm = QuadmjEnv(HOVER, ["duration=0.01"], normalize_actions=True)
    assert (norm.action_space.low == -1).all() and (norm.action_space.high == 1).all()
    f = norm.thrust_from_normalized(np.array([-1.0, 1.0, 0.0, 0.5]))
    lo, hi = norm.thrust_low, norm.thrust_high
    np.testing.assert_allclose(f, [lo[0], hi[1], (lo[2] + hi[2]) / 2, lo[3] + 0.75 * (hi - lo)[3]])
    np.testing.assert_allclose(norm.normalized_from_thrust(f), [-1.0, 1.0, 0.0, 0.5])


def test_observations_equal_the_dm_env_and_the_cli_run_bit_for_bit():
    overrides = ["duration=0.5", *NOISY]
    seed = 7
    cli = run(load_scenario(HOVER, [*overrides, f"seed={seed}"]), progress=False)
    gym_env = QuadmjEnv(HOVER, overrides)
    policy = gym_env.controller_policy()
    obs, info = gym_env.reset(seed=seed)
    assert info["seed"] == seed
    names = gym_env.observation_names
    rows, actions = [obs], []
    while True:
        a = policy(obs)
        actions.append(a)
        obs, _, terminated, truncated, _ = gym_env.step(a)
        rows.append(obs)
        if terminated or truncated:
            break
    assert truncated and not terminated
    o = np.array(rows)
    n = len(cli.episode)
    assert len(o) == n + 1  # the CLI records the state before each step; gym also the last one

    def cols(prefix: str) -> np.ndarray:
        return o[:n, [i for i, k in enumerate(names) if k.startswith(prefix + "[")]]

    ep = cli.episode
    for key in ("position", "specific_force", "angular_rate"):
        np.testing.assert_array_equal(cols(key), ep[f"measurement/{key}"])
    np.testing.assert_array_equal(cols("reference_position"), ep["reference/position"])
    # the dm_env environment (flat), driven by the same actions, sees the same vectors
    dm = make_env(
        HOVER, [*overrides, f"seed={seed}"], reference_observation=True, flat_observation=True
    )
    ts = dm.reset()
    got = [ts.observation["observations"]]
    for a in actions:
        ts = dm.step(a)
        got.append(ts.observation["observations"])
    np.testing.assert_array_equal(np.array(got), o)


def test_reset_seed_reseeds_sensors_and_disturbances_deterministically():
    overrides = ["duration=0.05", *NOISY]
    env = QuadmjEnv(TURB, overrides)

    def episode(seed=None):
        obs, info = env.reset(seed=seed)
        out = [obs]
        done = False
        while not done:
            obs, _, term, trunc, _ = env.step(_hover(env))
            out.append(obs)
            done = term or trunc
        return np.array(out), info["seed"]

    a, sa = episode(3)
    b, sb = episode(3)
    c, sc = episode(4)
    assert sa == sb == 3 and sc == 4
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)
    # unseeded resets after a seed: new episode seeds drawn from np_random, reproducibly
    _, sd = episode()
    _, se = episode()
    assert len({sa, sd, se}) == 3
    env2 = QuadmjEnv(TURB, overrides)
    env2.reset(seed=4)
    assert env2.reset()[1]["seed"] == sd
    # a never-seeded env starts with the scenario's own seed: the CLI run as written
    fresh = QuadmjEnv(TURB, overrides)
    assert fresh.reset()[1]["seed"] == fresh.scenario.seed == 0


def test_disturbance_streams_follow_the_seed_like_the_cli():
    overrides = ["duration=0.2"]
    env = QuadmjEnv(TURB, overrides)
    qa = env.task.plant.qpos_adr
    policy = env.controller_policy()
    for seed in (1, 2):
        cli = run(load_scenario(TURB, [*overrides, f"seed={seed}"]), progress=False)
        obs, _ = env.reset(seed=seed)
        pos = [env.task.plant.data.qpos[qa : qa + 3].copy()]
        done = False
        while not done:
            obs, _, term, trunc, _ = env.step(policy(obs))
            pos.append(env.task.plant.data.qpos[qa : qa + 3].copy())
            done = term or trunc
        np.testing.assert_array_equal(np.array(pos)[:-1], cli.episode["truth/position"])


def test_terminated_versus_truncated():
    done = QuadmjEnv(HOVER, ["duration=0.01"])
    done.reset()
    for _ in range(9):
        assert done.step(_hover(done))[2:4] == (False, False)
    _, _, term, trunc, info = done.step(_hover(done))
    assert (term, trunc) == (False, True) and info["termination"] == "completed"
    with pytest.raises(RuntimeError, match="reset"):
        done.step(_hover(done))
    crash = QuadmjEnv(HOVER, [*DRIFT, "duration=1"])
    crash.reset()
    n = 0
    while True:
        _, _, term, trunc, info = crash.step(_hover(crash))
        n += 1
        if term or trunc:
            break
    assert (term, trunc) == (True, False) and info["termination"] == Termination.FLY_AWAY.value
    # the same crash on the final control step is still a termination, not a truncation
    last = QuadmjEnv(HOVER, [*DRIFT, f"duration={n * 1e-3:.6f}"])
    last.reset()
    for _ in range(n - 1):
        assert last.step(_hover(last))[2:4] == (False, False)
    assert last.step(_hover(last))[2:4] == (True, False)


def test_the_gym_example_in_docs_benchmark_runs():
    import re

    text = (HOVER.parent.parent / "docs" / "benchmark.md").read_text()
    code = [b for b in re.findall(r"```python\n(.*?)```", text, flags=re.S) if "quadmj.gym" in b]
    assert code, "docs/benchmark.md has no Gymnasium example"
    namespace: dict = {}
    exec(compile(code[0].replace("duration=5", "duration=0.2"), "benchmark.md", "exec"), namespace)
    assert namespace["truncated"] and not namespace["terminated"]
    assert namespace["info"]["termination"] == "completed"
