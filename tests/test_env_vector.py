"""quadmj.gym.QuadmjVectorEnv: registered as the ids' vector_entry_point, and equal, step for step,
to Gymnasium's own SyncVectorEnv over the single QuadmjEnv for the same seeds and actions
(observations, rewards, terminations, truncations and infos, episode ends and autoresets
included); float32 options; bad arguments."""

from __future__ import annotations

import gymnasium
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode, SyncVectorEnv

from quadmj.gym import QuadmjEnv, QuadmjVectorEnv

ID = "quadmj/HoverYaw-v0"
# short episodes (40 control steps) with sensor noise, so that several episodes end and restart
# inside the window; one vehicle drifts off and terminates early (fly-away) at a different time
NOISY = [
    "duration=0.04",
    "sensors.gyro={noise_std: 0.01}",
    "sensors.accelerometer={noise_std: 0.05}",
]


def _pair(n: int, overrides: list[str], mode=AutoresetMode.NEXT_STEP, **kw):
    vec = gymnasium.make_vec(
        ID,
        num_envs=n,
        vectorization_mode="vector_entry_point",
        overrides=overrides,
        autoreset_mode=mode,
        **kw,
    )
    sync = SyncVectorEnv(
        [lambda: QuadmjEnv("hover_yaw", overrides, **kw) for _ in range(n)],
        autoreset_mode=mode,
    )
    return vec, sync


def _actions(env, rng: np.random.Generator, steps: int) -> np.ndarray:
    """Hover thrust plus noise: small for the even envs, large enough for the odd ones to fly
    away early (with a tight ``termination.fly_away_m``)."""
    lo, hi = env.single_action_space.low, env.single_action_space.high
    task = env.unwrapped.batch.tasks[0]
    hover = task.plant.vehicle.mass * task.plant.vehicle.gravity / 4
    if env.unwrapped.normalize_actions:
        hover = 2 * (hover - task.thrust_low) / (task.thrust_high - task.thrust_low) - 1
    span = (hi - lo) / 2
    amp = np.where(np.arange(env.num_envs) % 2 == 0, 0.02, 0.9)[None, :, None]
    a = hover + span * amp * rng.uniform(-1, 1, size=(steps, env.num_envs, 4))
    return np.clip(a, lo, hi).astype(env.single_action_space.dtype)


def _assert_infos_equal(a: dict, b: dict) -> None:
    assert set(a) == set(b), (sorted(a), sorted(b))
    for k in a:
        if isinstance(a[k], dict):
            _assert_infos_equal(a[k], b[k])
        elif a[k].dtype == object:
            assert len(a[k]) == len(b[k])
            for x, y in zip(a[k], b[k], strict=True):
                if isinstance(x, np.ndarray) or isinstance(y, np.ndarray):
                    np.testing.assert_array_equal(x, y)
                else:
                    assert x == y, (k, a[k], b[k])
        else:
            assert a[k].dtype == b[k].dtype, k
            np.testing.assert_array_equal(a[k], b[k], err_msg=k)


def _compare(vec, sync, actions: np.ndarray, seed) -> dict[str, int]:
    ov, iv = vec.reset(seed=seed)
    os_, is_ = sync.reset(seed=seed)
    np.testing.assert_array_equal(ov, os_)
    assert ov.dtype == os_.dtype
    _assert_infos_equal(iv, is_)
    ends = {"terminated": 0, "truncated": 0}
    for a in actions:
        rv = vec.step(a)
        rs = sync.step(a)
        for x, y in zip(rv[:4], rs[:4], strict=True):
            assert x.dtype == y.dtype and x.shape == y.shape
            np.testing.assert_array_equal(x, y)
        _assert_infos_equal(rv[4], rs[4])
        ends["terminated"] += int(rv[2].sum())
        ends["truncated"] += int(rv[3].sum())
    return ends


def test_make_vec_uses_the_vector_entry_point_with_next_step_autoreset():
    vec = gymnasium.make_vec(ID, num_envs=3, vectorization_mode="vector_entry_point")
    assert isinstance(vec.unwrapped, QuadmjVectorEnv)
    assert vec.metadata["autoreset_mode"] is AutoresetMode.NEXT_STEP
    assert vec.num_envs == 3
    single = QuadmjEnv("hover_yaw")
    assert vec.single_observation_space == single.observation_space
    assert vec.single_action_space == single.action_space
    assert vec.observation_space.shape == (3, single.observation_space.shape[0])
    assert vec.action_space.shape == (3, 4)
    # the default vectorization of these ids is the vector entry point too
    assert isinstance(gymnasium.make_vec(ID, num_envs=2).unwrapped, QuadmjVectorEnv)


def test_vector_env_equals_sync_vector_env_over_hundreds_of_steps():
    # 4 envs x 300 steps: 7 episodes each of 40 steps, plus early fly-aways from the noisy actions
    vec, sync = _pair(4, [*NOISY, "termination.fly_away_m=0.004"])
    actions = _actions(vec, np.random.default_rng(0), 300)
    ends = _compare(vec, sync, actions, seed=11)
    assert ends["truncated"] >= 4, ends  # episodes reached their duration inside the window
    assert ends["terminated"] >= 1, ends  # and some stopped early
    # a second reset with a list of seeds (one per env, None = drawn from np_random) and more steps
    ends = _compare(vec, sync, actions[:120], seed=[3, None, 5, None])
    assert ends["truncated"] + ends["terminated"] >= 4


@pytest.mark.parametrize("mode", [AutoresetMode.SAME_STEP])
def test_vector_env_equals_sync_vector_env_with_same_step_autoreset(mode):
    vec, sync = _pair(3, [*NOISY, "termination.fly_away_m=0.004"], mode=mode)
    assert vec.metadata["autoreset_mode"] is mode
    ends = _compare(vec, sync, _actions(vec, np.random.default_rng(1), 130), seed=2)
    assert ends["truncated"] + ends["terminated"] >= 3


def test_float32_and_normalised_actions_equal_the_sync_vector_env():
    vec, sync = _pair(2, NOISY, dtype=np.float32, normalize_actions=True)
    assert vec.single_observation_space.dtype == np.float32
    assert vec.single_action_space.dtype == np.float32
    assert (vec.single_action_space.low == -1).all() and (vec.single_action_space.high == 1).all()
    ends = _compare(vec, sync, _actions(vec, np.random.default_rng(2), 90), seed=0)
    assert ends["truncated"] == 4  # 2 envs x 2 complete episodes of 40 steps


def test_disabled_autoreset_needs_a_masked_reset():
    vec, sync = _pair(2, NOISY, mode=AutoresetMode.DISABLED)
    vec.reset(seed=1)
    sync.reset(seed=1)
    hover = np.full((2, 4), vec.unwrapped.batch.tasks[0].plant.vehicle.mass * 9.81 / 4)
    for _ in range(40):
        out = vec.step(hover)
        ref = sync.step(hover)
    assert out[3].all() and ref[3].all()
    with pytest.raises(RuntimeError, match="reset_mask"):
        vec.step(hover)
    mask = np.array([True, False])
    ov, _ = vec.reset(options={"reset_mask": mask})
    os_, _ = sync.reset(options={"reset_mask": mask})
    np.testing.assert_array_equal(ov, os_)


@pytest.mark.parametrize("bad", [0, -3, 2.5, True, "4"])
def test_num_envs_below_one_or_not_an_integer_is_refused(bad):
    with pytest.raises(ValueError, match=f"num_envs must be an integer >= 1, got {bad!r}"):
        QuadmjVectorEnv(bad)
    with pytest.raises(ValueError, match="num_envs"):
        gymnasium.make_vec(ID, num_envs=bad, vectorization_mode="vector_entry_point")


def test_bad_vector_arguments_name_the_value():
    with pytest.raises(ValueError, match="'human'"):
        QuadmjVectorEnv(2, render_mode="human")
    with pytest.raises(ValueError, match="'banana'"):
        QuadmjVectorEnv(2, autoreset_mode="banana")
    with pytest.raises(ValueError, match="float16"):
        QuadmjVectorEnv(2, dtype=np.float16)
    vec = QuadmjVectorEnv(2)
    with pytest.raises(RuntimeError, match="reset"):
        vec.step(np.zeros((2, 4)))
    with pytest.raises(ValueError, match="2 seeds, got 3"):
        vec.reset(seed=[1, 2, 3])
