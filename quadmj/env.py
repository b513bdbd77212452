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

import dataclasses
import os
from collections import OrderedDict
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

os.environ.setdefault("MUJOCO_GL", "disable")  # dm_control warns about GLFW without a display

import mujoco as _mujoco
import numpy as np
from dm_control import mujoco as dm_mujoco
from dm_control.mujoco import wrapper
from dm_control.rl import control
from dm_control.suite import base
from dm_env import specs

from quadmj.controllers import registry
from quadmj.plant import mujoco_warnings
from quadmj.resources import resolve_scenario_target
from quadmj.rotations import euler_from_quat, wrap_angle
from quadmj.scenario import Scenario, load_scenario
from quadmj.simulate import Setup, Termination, build, episode_streams, state_termination
from quadmj.trajectories import build_trajectory
from quadmj.types import Measurement, Oracle, Reference

# MuJoCo warnings raised when it finds a non-finite or huge state and resets it to qpos0.
_DIVERGENCE_WARNINGS = (
    _mujoco.mjtWarning.mjWARN_BADQPOS,
    _mujoco.mjtWarning.mjWARN_BADQVEL,
    _mujoco.mjtWarning.mjWARN_BADQACC,
)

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

MEASUREMENT_KEYS: tuple[str, ...] = Measurement._fields
"""Observation keys: the :class:`~quadmj.types.Measurement` fields, in order."""

REFERENCE_KEYS: tuple[str, ...] = tuple(f"reference_{f}" for f in Reference._fields)
"""Extra observation keys with ``reference_observation=True``."""

YAW_WEIGHT = 0.1
"""Weight of the squared yaw error in the reward [m^2/rad^2]."""

_SIZES = {"t": (), "position": (3,), "specific_force": (3,), "angular_rate": (3,)}
_REF_SCALARS = ("yaw", "yaw_rate")

FLAT_KEY: str = control.FLAT_OBSERVATION_KEY
"""The one key of a flat observation (``flat_observation=True``)."""

MAX_WARNINGS = 100
"""MuJoCo warning messages kept per episode in ``env.task.mujoco_warnings`` (the first ones)."""


def observation_layout(reference_observation: bool = False) -> OrderedDict[str, tuple[int, ...]]:
    """Observation key -> shape, in the order of the observation (and of its flat vector)."""
    out: OrderedDict[str, tuple[int, ...]] = OrderedDict((k, _SIZES[k]) for k in MEASUREMENT_KEYS)
    if reference_observation:
        for f, k in zip(Reference._fields, REFERENCE_KEYS, strict=True):
            out[k] = () if f in _REF_SCALARS else (3,)
    return out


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


class QuadrotorTask(base.Task):
    """The quadmj scenario as a ``dm_control`` task (see the module docstring for the API).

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
        super().__init__(random=scenario.seed)
        self.scenario = scenario
        self.setup = setup
        self.plant = setup.plant
        self.reference_observation = bool(reference_observation)
        self.flat_observation = bool(flat_observation)
        self.seed = scenario.seed
        self.mujoco_warnings: list[str] = []
        self._layout = observation_layout(self.reference_observation)
        self.n_steps = round(scenario.duration / scenario.timestep)
        self.termination = Termination.COMPLETED
        self.step_index = 0
        self._lookahead = build_trajectory(dict(scenario.reference), scenario.reference_origin)
        self._traj = setup.trajectory
        self._dist = setup.disturbances
        self._sens = setup.sensors
        self._meas: Measurement | None = None
        self._ref: Reference | None = None
        self._cmd: tuple[float, float, float, float] = (0.0,) * 4  # type: ignore[assignment]
        self._fresh = True  # setup.sensors/disturbances are unused: the first episode uses them
        lo, hi = self.plant.model.actuator_ctrlrange[:4].T
        self._action_spec = specs.BoundedArray(
            (4,), np.float64, lo.copy(), hi.copy(), name="rotor_thrust"
        )

    # -- episode -------------------------------------------------------------------------------

    def reseed(self, seed: int | None) -> None:
        """Draws the sensor noise and the disturbances of the following episodes from ``seed``.

        Takes effect at the next ``reset()``; every reset replays the same seed until the next
        call. ``None`` goes back to ``scenario.seed``. The streams are exactly those of a CLI run
        of the scenario with ``--set seed=<seed>``.
        """
        seed = self.scenario.seed if seed is None else int(seed)
        if seed < 0:
            raise ValueError(f"seed must be a non-negative integer, got {seed}")
        if seed != self.seed:
            self.seed = seed
            self._fresh = False  # setup's streams were drawn from the old seed

    def _fresh_streams(self) -> None:
        """New reference, disturbances and sensor layer from :attr:`seed`."""
        sc = self.scenario
        if self.seed != sc.seed:
            sc = dataclasses.replace(sc, seed=self.seed)
        self._traj, self._dist, self._sens = episode_streams(sc, self.plant)

    def initialize_episode(self, physics: QuadrotorPhysics) -> None:
        if not self._fresh:
            self._fresh_streams()
        self._fresh = False
        self.mujoco_warnings.clear()
        init = self.scenario.initial
        self.plant.reset(
            init.position, self.setup.initial_quaternion, init.velocity, init.angular_velocity
        )
        self._cmd = (0.0, 0.0, 0.0, 0.0)
        self.step_index = 0
        self.termination = Termination.COMPLETED
        self._arrive()
        super().initialize_episode(physics)

    def _arrive(self) -> None:
        """Reference and measurement of the state at the current step (once per state)."""
        i = self.step_index
        t = i * self.scenario.timestep
        self._ref = self._traj.sample(t)
        self._meas = self._sens.measure(i, t, self.plant.data.sensordata)

    def before_step(self, action, physics: QuadrotorPhysics) -> None:
        action = getattr(action, "continuous_actions", action)
        a = np.asarray(action, dtype=float).reshape(4)
        self._cmd = tuple(a.tolist())  # type: ignore[assignment]

    def physics_step(self) -> bool:
        """One iteration of the CLI run loop; False when the episode is over."""
        if self.termination is not Termination.COMPLETED or self.step_index >= self.n_steps:
            return False
        sc = self.scenario
        plant = self.plant
        d = plant.data
        t = self.step_index * sc.timestep
        dist = self._dist
        wrench = ((0.0, 0.0, 0.0), (0.0, 0.0, 0.0)) if dist.is_zero else dist.sample(t)
        if dist.has_wind and plant.air is not None:  # moving air, as the CLI loop
            plant.wind = dist.sample_wind(t)
        plant.set_controls(self._cmd)
        plant.set_disturbance(*wrench)
        warnings_before = self._warning_count()
        plant.step()
        self.step_index += 1
        qa = plant.qpos_adr
        term = sc.termination
        stop = state_termination(
            plant,
            d.qpos[qa : qa + 3].tolist(),
            self._current()[1].position,  # the reference of the step just taken, as in the CLI loop
            term.fly_away_m**2,
            term.ground_z,
            self._warning_count() > warnings_before,
        )
        if stop is not None:
            if stop is Termination.GROUND_CONTACT and term.touchdown:
                stop = Termination.TOUCHED_DOWN  # a landing: the episode's end, not a crash
            self.termination = stop
        self._arrive()
        return self.termination is Termination.COMPLETED and self.step_index < self.n_steps

    def _current(self) -> tuple[Measurement, Reference]:
        """The measurement and reference of the current step (set by ``reset``)."""
        if self._meas is None or self._ref is None:
            raise RuntimeError("the environment has not been reset yet")
        return self._meas, self._ref

    def _warning_count(self) -> int:
        """MuJoCo's counters of the warnings that mean a diverged (and reset) state."""
        w = self.plant.data.warning
        return sum(w[k].number for k in _DIVERGENCE_WARNINGS)

    # -- interface -----------------------------------------------------------------------------

    def reference(self, t: float | None = None) -> Reference:
        """The reference at the current step (``t=None``), or at any time ``t`` [s].

        An explicit ``t`` is evaluated on a separate copy of the trajectory, so looking ahead never
        changes the episode (the ``heading`` yaw law keeps state).
        """
        if t is None:
            return self._current()[1]
        return self._lookahead.sample(float(t))

    @property
    def measurement(self) -> Measurement:
        """The measurement of the current step (what the observation holds)."""
        return self._current()[0]

    def action_spec(self, physics) -> specs.BoundedArray:
        return self._action_spec

    def observation_spec(self, physics) -> OrderedDict[str, specs.Array]:
        # dm_control flattens the observation but not a spec the task defines: do it here.
        if self.flat_observation:
            n = sum(int(np.prod(shape)) for shape in self._layout.values())
            return OrderedDict([(FLAT_KEY, specs.Array((n,), np.float64, name=FLAT_KEY))])
        return OrderedDict(
            (k, specs.Array(shape, np.float64, name=k)) for k, shape in self._layout.items()
        )

    def get_observation(self, physics) -> OrderedDict[str, np.ndarray]:
        # An OrderedDict: dm_control's flattening keeps its order (a dict would be sorted).
        m, ref = self._current()
        obs = OrderedDict(
            (k, np.asarray(v, dtype=np.float64)) for k, v in zip(MEASUREMENT_KEYS, m, strict=True)
        )
        if self.reference_observation:
            for k, v in zip(REFERENCE_KEYS, ref, strict=True):
                obs[k] = np.asarray(v, dtype=np.float64)
        return obs

    def get_reward(self, physics) -> float:
        d = self.plant.data
        qa = self.plant.qpos_adr
        ref = self._current()[1]
        p = d.qpos[qa : qa + 3]
        e2 = sum((float(p[k]) - ref.position[k]) ** 2 for k in range(3))
        yaw = euler_from_quat(d.qpos[qa + 3 : qa + 7].tolist())[2]
        return -(e2 + YAW_WEIGHT * wrap_angle(yaw - ref.yaw) ** 2)

    def get_termination(self, physics) -> float | None:
        # The only end-of-episode test: make_env gives dm_control no time limit, because its own
        # check runs first and would report a crash on the last step as a time limit.
        if self.termination.early:
            return 0.0
        if self.termination is Termination.TOUCHED_DOWN:  # landed: the episode's end
            return 1.0
        if self.step_index >= self.n_steps:
            return 1.0
        return None


def _resolve(scenario_or_path: Scenario | str | Path, overrides: Sequence[str]) -> Scenario:
    if isinstance(scenario_or_path, Scenario):
        if overrides:
            raise ValueError("overrides apply to a scenario file; pass a path, or none")
        return scenario_or_path
    # a path, else the name of a bundled scenario (quadmj.resources.resolve_scenario_target)
    return load_scenario(resolve_scenario_target(scenario_or_path), overrides)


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
    sc = task.scenario if scenario is None else _resolve(scenario, ())
    cls = registry.get(sc.controller.name)
    gains = cls.validate_gains(dict(sc.controller.gains))
    told = task.plant.vehicle if sc.plant.controller_model == "actual" else task.setup.nominal
    oracle_on = bool(sc.controller.oracle) or bool(cls.oracle_channels)
    plant = task.plant
    va, qa = plant.dof_adr, plant.qpos_adr
    state: dict[str, Any] = {"ctrl": None}

    def truth() -> Oracle:
        d = plant.data
        q = d.qpos[qa + 3 : qa + 7].tolist()
        return Oracle(tuple(d.qvel[va : va + 3].tolist()), (q[0], q[1], q[2], q[3]))

    def policy(timestep) -> np.ndarray:
        obs = timestep.observation
        if isinstance(obs, dict) and FLAT_KEY not in obs:
            meas = Measurement._make(
                float(obs[k]) if _SIZES[k] == () else tuple(obs[k].tolist())
                for k in MEASUREMENT_KEYS
            )
        else:  # flat observation: take the task's copy
            meas = task.measurement
        ref = task.reference()
        ctrl = state["ctrl"]
        oracle = truth() if oracle_on else None
        if timestep.first() or ctrl is None:
            ctrl = state["ctrl"] = cls(
                told,
                gains,
                sc.control_period,
                estimator=sc.estimator,
                oracle=sc.controller.oracle,
            )
            # the true initial attitude once, as the estimator's alignment (as the CLI run)
            ctrl.start(meas, ref, task.setup.initial_quaternion, oracle)
        return np.asarray(ctrl.step(meas, ref, oracle), dtype=np.float64)

    policy.controller = lambda: state["ctrl"]  # type: ignore[attr-defined]
    return policy
