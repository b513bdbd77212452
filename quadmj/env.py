"""A dm_control (``dm_env``) environment built from a quadmj scenario.

``make_env(scenario)`` returns a :class:`dm_control.rl.control.Environment` whose dynamics are
exactly those of ``python -m quadmj.run`` (:func:`quadmj.simulate.run`): the same compiled model
(the environment wraps the very ``MjData`` of a :class:`quadmj.plant.Plant`), the same sensor
layer with the scenario's noise, rate and latency, the same disturbance wrench and rotor
gyroscopic torque, applied at every physics step in the same order. Driving it with
:func:`controller_policy` reproduces the CLI run bit for bit.

Interface:

* **action**: the four rotor thrust commands [N] (``data.ctrl``), bounds = the actuators'
  ``ctrlrange``; held over one control period (``scenario.control_period``: ``n_sub_steps``
  physics steps). Out-of-range commands are clamped by MuJoCo, as in the CLI run.
* **observation**: exactly the fields of :class:`quadmj.types.Measurement`, as the sensor layer
  produced them: ``t`` (shape ``()``), ``position`` (3), ``specific_force`` (3),
  ``angular_rate`` (3). There is no velocity and no attitude (a policy estimates it, as the
  controllers do with quadmj.estimation). With
  ``reference_observation=True`` the desired flat output at the same instant is added under
  ``reference_position``, ``reference_velocity``, ``reference_acceleration``, ``reference_jerk``
  (3 each), ``reference_yaw``, ``reference_yaw_rate`` (shape ``()``): the reference is a command,
  not a measurement of the vehicle. It is always available as ``env.task.reference()``. With
  ``flat_observation=True`` the observation is one float64 vector under ``"observations"``, the
  values in that order (:func:`observation_layout`), and the spec says so.
* **reward**, after each control step, at the state reached and the reference of that instant:

      r = -( |p - p_d|^2 + 0.1 * wrap(psi - psi_d)^2 )     [m^2, rad^2]

  with p the true CoM position, psi the true yaw (Z-Y-X Euler) and wrap onto [-pi, pi). It uses
  the true state (a reward is the experimenter's score, never an input of the policy).
* **termination**: as the CLI run, checked after every physics step: non-finite position,
  position error beyond ``termination.fly_away_m`` or ground contact end the episode with
  discount 0 (``env.task.termination`` says which), also when it happens on the last step;
  reaching ``duration`` ends it with discount 1. The controller-specific barrier check of the CLI
  run is not the environment's business.

Step semantics (what ``legacy_step=False`` would get wrong): dm_control's ``Physics.step`` calls
``mj_step`` only, which leaves ``data.sensordata`` describing the state the step *started* from.
quadmj's :meth:`~quadmj.plant.Plant.step` is ``mj_step`` + ``mj_forward``, so the sensors describe
the state just reached. The physics class here overrides ``step`` to run, for each physics step,
the same sequence as the CLI loop (disturbance and gyroscopic torque at t_i, ``Plant.step``,
termination checks, then reference and measurement of the new state), so the observation returned
with a time step is the measurement of the state at that time step's ``t``. ``after_reset`` runs a
full ``mj_forward`` (dm_control's disables actuation, which would make the first accelerometer
reading free fall instead of hover).

Every ``reset()`` replays the scenario: the sensor noise and the disturbances restart from the
scenario's seed (change it with an override ``seed=N``, or ``env.task.reseed(N)`` for the
following resets). MuJoCo's warnings are caught while the environment steps (quadmj's handler,
:func:`quadmj.plant.mujoco_warnings`), kept in ``env.task.mujoco_warnings``, never written to
``MUJOCO_LOG.TXT``.

Example::

    from quadmj.env import make_env, controller_policy

    env = make_env("scenarios/step_x.yaml", ["duration=3"])
    policy = controller_policy(env)          # the scenario's own controller
    ts = env.reset()
    while not ts.last():
        ts = env.step(policy(ts))
"""

from __future__ import annotations

import warnings
from collections import OrderedDict
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import mujoco as _mujoco
import numpy as np

from quadmj.plant import mujoco_warnings
from quadmj.scenario import Scenario
from quadmj.simulate import Setup, build
from quadmj.task import (
    MAX_WARNINGS,
    MEASUREMENT_KEYS,
    REFERENCE_KEYS,
    SIZES,
    YAW_WEIGHT,
    ScenarioTask,
    observation_layout,
    resolve_scenario,
    scenario_controller,
)
from quadmj.types import Measurement


def _quiet_glfw() -> None:
    """Ignores the ``glfw`` package's warnings (inside a ``warnings.catch_warnings()`` block)."""
    try:
        from glfw import GLFWError
    except Exception:  # glfw missing or unloadable: dm_control then skips that backend
        return
    warnings.filterwarnings("ignore", category=GLFWError)


# dm_control picks its OpenGL backend once, when first imported: from MUJOCO_GL if set, else it
# calls glfw.init(), which on a machine without a display makes the glfw package warn "The DISPLAY
# environment variable is missing" (a GLFWError warning). quadmj never renders through dm_control,
# so that warning is filtered out during this import only; MUJOCO_GL is neither read nor set here
# (a user's setting keeps its effect) and no OpenGL library is loaded (GLFW loads one only when it
# creates a window). Importing quadmj.env is thus the only way quadmj imports dm_control.
with warnings.catch_warnings():
    _quiet_glfw()
    from dm_control import mujoco as dm_mujoco
    from dm_control.mujoco import wrapper
    from dm_control.rl import control
    from dm_control.suite import base
    from dm_env import specs

__all__ = [
    "FLAT_KEY",
    "MAX_WARNINGS",
    "MEASUREMENT_KEYS",
    "REFERENCE_KEYS",
    "YAW_WEIGHT",
    "QuadrotorPhysics",
    "QuadrotorTask",
    "controller_policy",
    "make_env",
    "observation_layout",
]

_SIZES = SIZES  # the old private name

FLAT_KEY: str = control.FLAT_OBSERVATION_KEY
"""The one key of a flat observation (``flat_observation=True``)."""


class QuadrotorPhysics(dm_mujoco.Physics):
    """``dm_control`` physics around a quadmj plant's ``MjData``; stepping is delegated.

    :meth:`step` runs ``nstep`` physics steps through the task's ``physics_step`` hook (one CLI
    loop iteration each, see the module docstring) and stops early when the hook says the episode
    ended. Built by :func:`make_env`; not meant to be used on its own.
    """

    _hook: Callable[[], bool] | None = None
    _messages: list[str] | None = None  # where MuJoCo's warnings go (the task's list)

    def _keep(self, caught: list[str]) -> None:
        sink = self._messages
        if caught and sink is not None:
            sink.extend(caught[: max(0, MAX_WARNINGS - len(sink))])

    def step(self, nstep: int = 1) -> None:
        # quadmj's handler, not MuJoCo's default (which appends to MUJOCO_LOG.TXT in the working
        # directory) nor dm_control's (absl log lines): the messages are kept on the task.
        with mujoco_warnings() as caught:
            hook = self._hook
            if hook is None:  # no task attached: plain quadmj stepping
                for _ in range(nstep):
                    _mujoco.mj_step(self.model.ptr, self.data.ptr)
                    _mujoco.mj_forward(self.model.ptr, self.data.ptr)
            else:
                for _ in range(nstep):
                    if not hook():
                        break
        self._keep(caught)

    def reset(self, keyframe_id: int | None = None) -> None:
        with mujoco_warnings() as caught:
            super().reset(keyframe_id)
        self._keep(caught)

    def after_reset(self) -> None:
        # A full forward (actuation on): the sensors must see the hover command that
        # Plant.reset set, exactly as the CLI run's first measurement does.
        with mujoco_warnings() as caught:
            _mujoco.mj_forward(self.model.ptr, self.data.ptr)
        self._keep(caught)


class QuadrotorTask(ScenarioTask, base.Task):
    """The quadmj scenario as a ``dm_control`` task (see the module docstring for the API).

    The dynamics, observation, reward and termination are :class:`quadmj.task.ScenarioTask`'s
    (the one implementation, shared with :mod:`quadmj.gym`); this class adds dm_control's task
    interface and the specs.

    Attributes:
      scenario: the resolved scenario.
      setup: what :func:`quadmj.simulate.build` made of it (plant, nominal model, ...).
      plant: the plant whose ``MjData`` the physics wraps.
      termination: why the current episode ended (``COMPLETED`` while it runs or at its end).
      step_index: physics steps taken in the current episode.
      seed: the seed of the sensor and disturbance streams of the episodes from the next reset on
        (``scenario.seed`` unless :meth:`reseed` changed it).
      mujoco_warnings: MuJoCo's warning messages of the current episode (the first
        :data:`MAX_WARNINGS`), caught by quadmj's handler instead of MuJoCo's log file.
    """

    def __init__(
        self,
        scenario: Scenario,
        setup: Setup,
        reference_observation: bool = False,
        flat_observation: bool = False,
    ):
        ScenarioTask.__init__(self, scenario, setup, reference_observation)
        base.Task.__init__(self, random=scenario.seed)
        self.flat_observation = bool(flat_observation)
        self._action_spec = specs.BoundedArray(
            (4,), np.float64, self.thrust_low.copy(), self.thrust_high.copy(), name="rotor_thrust"
        )

    def initialize_episode(self, physics: QuadrotorPhysics) -> None:
        self.begin_episode()
        base.Task.initialize_episode(self, physics)

    def before_step(self, action, physics: QuadrotorPhysics) -> None:
        self.set_command(getattr(action, "continuous_actions", action))

    def action_spec(self, physics) -> specs.BoundedArray:
        return self._action_spec

    def observation_spec(self, physics) -> OrderedDict[str, specs.Array]:
        # dm_control flattens the observation but not a spec the task defines: do it here.
        if self.flat_observation:
            n = self.observation_size
            return OrderedDict([(FLAT_KEY, specs.Array((n,), np.float64, name=FLAT_KEY))])
        return OrderedDict(
            (k, specs.Array(shape, np.float64, name=k)) for k, shape in self.layout.items()
        )

    def get_observation(self, physics) -> OrderedDict[str, np.ndarray]:
        return self.observation_dict()

    def get_reward(self, physics) -> float:
        return self.reward()

    def get_termination(self, physics) -> float | None:
        # The only end-of-episode test: make_env gives dm_control no time limit, because its own
        # check runs first and would report a crash on the last step as a time limit.
        if self.terminated:
            return 0.0
        if self.truncated:
            return 1.0
        return None


_resolve = resolve_scenario  # the old private name


def make_env(
    scenario_or_path: Scenario | str | Path,
    overrides: Sequence[str] = (),
    *,
    reference_observation: bool = False,
    flat_observation: bool = False,
) -> control.Environment:
    """The scenario as a ``dm_env`` environment (see the module docstring).

    Args:
      scenario_or_path: a validated :class:`~quadmj.scenario.Scenario`, a scenario file, or the
        name of a bundled scenario (``"hover_yaw"``; used when no such file exists).
      overrides: ``key.path=value`` strings, as ``--set`` (only with a file).
      reference_observation: add the ``reference_*`` keys to the observation.
      flat_observation: one flat float64 array under the key ``"observations"``
        (:data:`FLAT_KEY`): the observation's values in the order of :func:`observation_layout`,
        the spec to match.

    Returns:
      The environment; ``env.task`` is the :class:`QuadrotorTask`, ``env.physics`` the
      :class:`QuadrotorPhysics` wrapping ``env.task.plant.data``.

    Raises:
      ConfigError: bad scenario or overrides (as the CLI).
    """
    scenario = _resolve(scenario_or_path, overrides)
    setup = build(scenario)
    physics = QuadrotorPhysics(wrapper.MjData(setup.plant.data))
    task = QuadrotorTask(scenario, setup, reference_observation, flat_observation)
    physics._hook = task.physics_step
    physics._messages = task.mujoco_warnings
    return control.Environment(
        physics,
        task,
        time_limit=float("inf"),  # the task ends the episode at scenario.duration (see above)
        n_sub_steps=scenario.control_substeps,
        flat_observation=flat_observation,
        legacy_step=False,
    )


def controller_policy(
    env: control.Environment, scenario: Scenario | str | Path | None = None
) -> Callable[[Any], np.ndarray]:
    """A quadmj controller as a policy ``timestep -> action`` for :func:`make_env`'s environment.

    The controller is built as :func:`quadmj.simulate.build` builds it (registry class, validated
    gains, told the nominal or the actual vehicle per ``plant.controller_model``, ticking at
    ``control_period``); a fresh instance is made at every ``FIRST`` time step and reset from the
    first measurement, as the CLI run does (its onboard estimator aligned once with the true
    initial attitude). It reads only the observation's measurement fields and
    ``env.task.reference()``. With oracle channels enabled by the scenario (``velocity`` for the
    ``lee_oracle`` baseline, ``attitude`` for an ablation) it additionally reads the true velocity
    and attitude from ``env.physics``: that policy uses privileged information, just as its CLI
    runs list ``oracle_channels``.

    Args:
      env: an environment from :func:`make_env`.
      scenario: whose ``controller`` section to use (default: the environment's scenario).

    Raises:
      ConfigError: the controller section does not validate.
      InitialStateError: (when called on a ``FIRST`` step) the controller refuses the start.
    """
    task: QuadrotorTask = env.task
    inner = scenario_controller(task, scenario)

    def policy(timestep) -> np.ndarray:
        obs = timestep.observation
        if isinstance(obs, dict) and FLAT_KEY not in obs:
            meas = Measurement._make(
                float(obs[k]) if SIZES[k] == () else tuple(obs[k].tolist())
                for k in MEASUREMENT_KEYS
            )
        else:  # flat observation: take the task's copy
            meas = task.measurement
        return inner(meas, bool(timestep.first()))

    policy.controller = inner.controller  # type: ignore[attr-defined]
    return policy
