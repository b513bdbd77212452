"""dm_env's own conformance suite (dm_env.test_utils.EnvironmentTestMixin) on every configuration of
quadmj.env, plus the two contracts it does not check: a flat spec that matches the flat
observation, and a crash on the last control step reported as a termination (discount 0)."""

from __future__ import annotations

import os
from pathlib import Path

import mujoco
import numpy as np
import pytest
from absl.testing import absltest
from dm_env import test_utils

from quadmj.env import FLAT_KEY, controller_policy, make_env, observation_layout
from quadmj.scenario import load_scenario
from quadmj.simulate import Termination, run

SCENARIOS = Path(__file__).resolve().parent.parent / "scenarios"
HOVER = SCENARIOS / "hover_yaw.yaml"
# Drifting off at 5 m/s from a hover: the position error passes 5 cm after about 10 ms.
DRIFT = ["initial.velocity=[5.0, 0, 0]", "termination.fly_away_m=0.05"]


def _crash_step(overrides: list[str]) -> int:
    """Physics steps until the drifting vehicle (CLI run, hover thrusts) flies away."""
    result = run(load_scenario(HOVER, [*overrides, "duration=0.2"]), progress=False)
    assert result.termination is Termination.FLY_AWAY
    return len(result.episode)


def _last_step_crash(control_period: float | None = None) -> list[str]:
    """Overrides whose run flies away within the final control step."""
    extra = [] if control_period is None else [f"control_period={control_period}"]
    k = _crash_step([*DRIFT, *extra])  # the physics step in which it crashes (1-based)
    sub = 1 if control_period is None else round(control_period / 1e-3)
    n_control = -(-k // sub)  # the control step holding physics step k
    return [*DRIFT, *extra, f"duration={n_control * sub * 1e-3:.6f}"]


CONFIGS: dict[str, tuple[list[str], dict]] = {
    "default": (["duration=0.02"], {}),
    "flat_observation": (["duration=0.02"], {"flat_observation": True}),
    "reference_observation": (["duration=0.02"], {"reference_observation": True}),
    "flat_reference_observation": (
        ["duration=0.02"],
        {"flat_observation": True, "reference_observation": True},
    ),
    "control_period_4_steps": (["duration=0.032", "control_period=0.004"], {}),
    "early_termination": ([*DRIFT, "duration=1"], {}),
}


class _QuadmjEnvConformance(test_utils.EnvironmentTestMixin):
    overrides: list[str]
    kwargs: dict

    def make_object_under_test(self):
        return make_env(HOVER, self.overrides, **self.kwargs)

    def make_action_sequence(self):
        # hover thrusts, for long enough to end the episode twice (and start the next)
        env = self.environment
        hover = env.task.plant.vehicle.mass * env.task.plant.vehicle.gravity / 4
        n = round(env.task.scenario.duration / env.control_timestep())
        for _ in range(2 * n + 3):
            yield np.full(4, hover)

    def test_episode_ends_and_restarts(self):
        self.reset_environment()
        last = None
        for action in self.make_action_sequence():
            ts = self.step_environment(action)
            if ts.last():
                last = ts
                break
        assert last is not None
        task = self.environment.task
        assert last.discount == (0.0 if task.termination.early else 1.0)
        assert self.step_environment().first()


def _conformance_class(name: str, overrides: list[str], kwargs: dict) -> type:
    return type(
        f"TestConformance_{name}",
        (_QuadmjEnvConformance, absltest.TestCase),
        {"overrides": overrides, "kwargs": kwargs, "__module__": __name__},
    )


for _name, (_ov, _kw) in CONFIGS.items():
    globals()[f"TestConformance_{_name}"] = _conformance_class(_name, _ov, _kw)


class TestConformance_crash_on_the_last_step(_QuadmjEnvConformance, absltest.TestCase):
    kwargs: dict = {}  # noqa: RUF012

    def setUp(self):
        self.overrides = _last_step_crash()
        super().setUp()


class TestConformance_crash_in_the_last_control_period(_QuadmjEnvConformance, absltest.TestCase):
    kwargs: dict = {}  # noqa: RUF012

    def setUp(self):
        self.overrides = _last_step_crash(control_period=0.004)
        super().setUp()


# ------------------------------------------------------------------------------------------------
# The two defects of issue 14, directly


@pytest.mark.parametrize("reference", [False, True])
def test_the_flat_spec_matches_the_flat_observation(reference):
    flat = make_env(
        HOVER, ["duration=0.01"], flat_observation=True, reference_observation=reference
    )
    plain = make_env(HOVER, ["duration=0.01"], reference_observation=reference)
    spec = flat.observation_spec()
    assert list(spec) == [FLAT_KEY]
    n = sum(int(np.prod(s)) for s in observation_layout(reference).values())
    assert spec[FLAT_KEY].shape == (n,) and spec[FLAT_KEY].dtype == np.float64
    a, b = flat.reset(), plain.reset()
    hover = np.full(4, flat.task.plant.vehicle.mass * flat.task.plant.vehicle.gravity / 4)
    for _ in range(5):
        spec[FLAT_KEY].validate(a.observation[FLAT_KEY])
        # the flat vector is the structured observation, in the layout's order, bit for bit
        want = np.concatenate([np.ravel(b.observation[k]) for k in observation_layout(reference)])
        np.testing.assert_array_equal(a.observation[FLAT_KEY], want)
        assert list(b.observation) == list(observation_layout(reference))
        a, b = flat.step(hover), plain.step(hover)


def test_the_paper_controller_runs_on_the_flat_observation():
    env = make_env(HOVER, ["duration=0.05"], flat_observation=True)
    policy = controller_policy(env)
    ts = env.reset()
    while not ts.last():
        ts = env.step(policy(ts))
    assert env.task.termination is Termination.COMPLETED and ts.discount == 1.0


@pytest.mark.parametrize("control_period", [None, 0.004])
def test_a_crash_on_the_last_control_step_is_a_termination(control_period):
    overrides = _last_step_crash(control_period)
    cli = run(load_scenario(HOVER, overrides), progress=False)
    assert cli.termination is Termination.FLY_AWAY  # the CLI run crashes in its last period
    env = make_env(HOVER, overrides)
    hover = np.full(4, env.task.plant.vehicle.mass * env.task.plant.vehicle.gravity / 4)
    n_control = round(env.task.scenario.duration / env.control_timestep())
    ts = env.reset()
    steps = 0
    while not ts.last():
        ts = env.step(hover)
        steps += 1
    assert steps == n_control  # it is the final control step ...
    assert ts.discount == 0.0  # ... and a termination, not a time limit
    assert env.task.termination is Termination.FLY_AWAY
    # one step less: the time limit (discount 1), the vehicle still within 5 cm
    shorter = [*overrides[:-1], f"duration={(n_control - 1) * env.control_timestep():.6f}"]
    env2 = make_env(HOVER, shorter)
    ts = env2.reset()
    while not ts.last():
        ts = env2.step(hover)
    assert ts.discount == 1.0 and env2.task.termination is Termination.COMPLETED


def test_the_env_never_writes_mujoco_log(tmp_path, monkeypatch):
    """A diverging state: MuJoCo warns; quadmj's handler keeps the message, no MUJOCO_LOG.TXT."""
    monkeypatch.chdir(tmp_path)
    before = mujoco.get_mju_user_warning()
    env = make_env(HOVER, ["initial.angular_velocity=[1.0e+12, 0, 0]"])
    env.reset()
    ts = env.step(np.full(4, 2.8669725))
    assert ts.last() and ts.discount == 0.0
    assert env.task.termination is Termination.NON_FINITE
    assert any("unstable" in m.lower() or "nan" in m.lower() for m in env.task.mujoco_warnings)
    assert not os.path.exists(tmp_path / "MUJOCO_LOG.TXT")
    assert mujoco.get_mju_user_warning() is before  # the process-global handler is restored
    env.reset()
    assert env.task.mujoco_warnings == []  # per episode
