"""One quadmj scenario as a stepped episode, free of any RL library.

:class:`ScenarioTask` is the one implementation of the learning environments' dynamics:
:class:`quadmj.env.QuadrotorTask` (the ``dm_env`` task) is this class plus dm_control's task
interface, and :mod:`quadmj.gym` drives it directly, so ``import quadmj.gym`` never imports
dm_control (nor, through it, an OpenGL backend). Each physics step runs the CLI loop's iteration
(:func:`quadmj.simulate.episode_streams`, :func:`quadmj.simulate.state_termination`), so a policy
that drives the task with the scenario's controller (:func:`scenario_controller`) reproduces
``python -m quadmj.run`` bit for bit. The interface (observation, reward, termination, seeding)
is described in :mod:`quadmj.env`.
"""

from __future__ import annotations

import dataclasses
from collections import OrderedDict
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import mujoco
import numpy as np

from quadmj.controllers import registry
from quadmj.plant import mujoco_warnings
from quadmj.resources import resolve_scenario_target
from quadmj.rotations import euler_from_quat, wrap_angle
from quadmj.scenario import Scenario, load_scenario
from quadmj.simulate import Setup, Termination, build, episode_streams, state_termination
from quadmj.trajectories import build_trajectory
from quadmj.types import Measurement, Oracle, Reference

__all__ = [
    "MAX_WARNINGS",
    "MEASUREMENT_KEYS",
    "REFERENCE_KEYS",
    "YAW_WEIGHT",
    "ScenarioTask",
    "make_task",
    "observation_layout",
    "resolve_scenario",
    "scenario_controller",
]

MEASUREMENT_KEYS: tuple[str, ...] = Measurement._fields
"""Observation keys: the :class:`~quadmj.types.Measurement` fields, in order."""

REFERENCE_KEYS: tuple[str, ...] = tuple(f"reference_{f}" for f in Reference._fields)
"""Extra observation keys with ``reference_observation=True``."""

YAW_WEIGHT = 0.1
"""Weight of the squared yaw error in the reward [m^2/rad^2]."""

MAX_WARNINGS = 100
"""MuJoCo warning messages kept per episode in ``task.mujoco_warnings`` (the first ones)."""

SIZES: dict[str, tuple[int, ...]] = {
    "t": (),
    "position": (3,),
    "specific_force": (3,),
    "angular_rate": (3,),
}
_REF_SCALARS = ("yaw", "yaw_rate")

# MuJoCo warnings raised when it finds a non-finite or huge state and resets it to qpos0.
_DIVERGENCE_WARNINGS = (
    mujoco.mjtWarning.mjWARN_BADQPOS,
    mujoco.mjtWarning.mjWARN_BADQVEL,
    mujoco.mjtWarning.mjWARN_BADQACC,
)


def observation_layout(reference_observation: bool = False) -> OrderedDict[str, tuple[int, ...]]:
    """Observation key -> shape, in the order of the observation (and of its flat vector)."""
    out: OrderedDict[str, tuple[int, ...]] = OrderedDict((k, SIZES[k]) for k in MEASUREMENT_KEYS)
    if reference_observation:
        for f, k in zip(Reference._fields, REFERENCE_KEYS, strict=True):
            out[k] = () if f in _REF_SCALARS else (3,)
    return out


def resolve_scenario(scenario_or_path: Scenario | str | Path, overrides: Sequence[str]) -> Scenario:
    """A :class:`Scenario` as given, else loaded from a file or a bundled scenario's name."""
    if isinstance(scenario_or_path, Scenario):
        if overrides:
            raise ValueError("overrides apply to a scenario file; pass a path, or none")
        return scenario_or_path
    # a path, else the name of a bundled scenario (quadmj.resources.resolve_scenario_target)
    return load_scenario(resolve_scenario_target(scenario_or_path), overrides)


class ScenarioTask:
    """A quadmj scenario as an episode stepped one control period at a time.

    Attributes:
      scenario: the resolved scenario.
      setup: what :func:`quadmj.simulate.build` made of it (plant, nominal model, ...).
      plant: the plant whose ``MjData`` is stepped.
      reference_observation: whether the observation includes the reference.
      termination: why the current episode ended (``COMPLETED`` while it runs or at its end).
      step_index: physics steps taken in the current episode.
      n_steps: physics steps of a full episode (``duration / timestep``).
      seed: the seed of the sensor and disturbance streams of the episodes from the next reset on
        (``scenario.seed`` unless :meth:`reseed` changed it).
      mujoco_warnings: MuJoCo's warning messages of the current episode (the first
        :data:`MAX_WARNINGS`), caught by quadmj's handler instead of MuJoCo's log file.
    """

    def __init__(self, scenario: Scenario, setup: Setup, reference_observation: bool = False):
        self.scenario = scenario
        self.setup = setup
        self.plant = setup.plant
        self.reference_observation = bool(reference_observation)
        self.seed = scenario.seed
        self.mujoco_warnings: list[str] = []
        self.layout = observation_layout(self.reference_observation)
        self.observation_size = sum(int(np.prod(s)) for s in self.layout.values())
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
        self.thrust_low: np.ndarray = np.array(lo, dtype=np.float64)
        self.thrust_high: np.ndarray = np.array(hi, dtype=np.float64)

    # -- episode -------------------------------------------------------------------------------

    def reseed(self, seed: int | None) -> None:
        """Draws the sensor noise and the disturbances of the following episodes from ``seed``.

        Takes effect at the next reset; every reset replays the same seed until the next call.
        ``None`` goes back to ``scenario.seed``. The streams are exactly those of a CLI run of the
        scenario with ``--set seed=<seed>``.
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

    def begin_episode(self) -> None:
        """Puts the vehicle at the scenario's initial state with this episode's streams."""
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

    def reset(self) -> None:
        """A new episode: the same sequence as the ``reset`` of :func:`quadmj.env.make_env`.

        That is: MuJoCo's ``mj_resetData``, :meth:`begin_episode`, then a full ``mj_forward``
        (actuation on), each with MuJoCo's warnings caught.
        """
        m, d = self.plant.model, self.plant.data
        with mujoco_warnings() as caught:
            mujoco.mj_resetData(m, d)
        self.keep_warnings(caught)
        self.begin_episode()  # clears the warnings of the previous episode
        with mujoco_warnings() as caught:
            mujoco.mj_forward(m, d)
        self.keep_warnings(caught)

    def keep_warnings(self, caught: list[str]) -> None:
        """Adds MuJoCo's messages to :attr:`mujoco_warnings` up to :data:`MAX_WARNINGS`."""
        sink = self.mujoco_warnings
        if caught:
            sink.extend(caught[: max(0, MAX_WARNINGS - len(sink))])

    def _arrive(self) -> None:
        """Reference and measurement of the state at the current step (once per state)."""
        i = self.step_index
        t = i * self.scenario.timestep
        self._ref = self._traj.sample(t)
        self._meas = self._sens.measure(i, t, self.plant.data.sensordata)

    def set_command(self, action: Any) -> None:
        """The rotor thrusts [N] held over the next control period."""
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

    def step(self, action: Any) -> None:
        """One control period: the command, then ``control_substeps`` physics steps (fewer when
        the episode ends inside the period), MuJoCo's warnings caught."""
        self.set_command(action)
        with mujoco_warnings() as caught:
            for _ in range(self.scenario.control_substeps):
                if not self.physics_step():
                    break
        self.keep_warnings(caught)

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

    def observation_dict(self) -> OrderedDict[str, np.ndarray]:
        """The observation, key by key in the order of :func:`observation_layout`."""
        # An OrderedDict: dm_control's flattening keeps its order (a dict would be sorted).
        m, ref = self._current()
        obs = OrderedDict(
            (k, np.asarray(v, dtype=np.float64)) for k, v in zip(MEASUREMENT_KEYS, m, strict=True)
        )
        if self.reference_observation:
            for k, v in zip(REFERENCE_KEYS, ref, strict=True):
                obs[k] = np.asarray(v, dtype=np.float64)
        return obs

    def observation(self, out: np.ndarray | None = None) -> np.ndarray:
        """The observation as one vector (the values of :meth:`observation_dict`, in order).

        Written into ``out`` (any float dtype, shape ``(observation_size,)``) when given.
        """
        m, ref = self._current()
        values = [m.t, *m.position, *m.specific_force, *m.angular_rate]
        if self.reference_observation:
            values += [*ref.position, *ref.velocity, *ref.acceleration, *ref.jerk]
            values += [ref.yaw, ref.yaw_rate]
        if out is None:
            return np.array(values, dtype=np.float64)
        out[:] = values
        return out

    def reward(self) -> float:
        """-( |p - p_d|^2 + YAW_WEIGHT wrap(psi - psi_d)^2 ) at the current state (true state)."""
        d = self.plant.data
        qa = self.plant.qpos_adr
        ref = self._current()[1]
        p = d.qpos[qa : qa + 3]
        e2 = sum((float(p[k]) - ref.position[k]) ** 2 for k in range(3))
        yaw = euler_from_quat(d.qpos[qa + 3 : qa + 7].tolist())[2]
        return -(e2 + YAW_WEIGHT * wrap_angle(yaw - ref.yaw) ** 2)

    @property
    def terminated(self) -> bool:
        """The episode stopped before its duration (non-finite state, fly-away, ground contact;
        or a landing, ``touched_down``, with ``termination.touchdown``)."""
        return self.termination is not Termination.COMPLETED

    @property
    def truncated(self) -> bool:
        """The episode reached ``scenario.duration`` without stopping early."""
        return self.termination is Termination.COMPLETED and self.step_index >= self.n_steps


def make_task(
    scenario_or_path: Scenario | str | Path,
    overrides: Sequence[str] = (),
    *,
    reference_observation: bool = False,
) -> ScenarioTask:
    """The scenario as a :class:`ScenarioTask` (built by :func:`quadmj.simulate.build`)."""
    scenario = resolve_scenario(scenario_or_path, overrides)
    return ScenarioTask(scenario, build(scenario), reference_observation)


def scenario_controller(
    task: ScenarioTask, scenario: Scenario | str | Path | None = None
) -> Callable[[Measurement, bool], np.ndarray]:
    """The scenario's controller as ``policy(measurement, first) -> rotor thrusts [N]``.

    Built as :func:`quadmj.simulate.build` builds it (registry class, validated gains, told the
    nominal or the actual vehicle per ``plant.controller_model``, ticking at ``control_period``); a
    fresh instance is made when ``first`` is true and reset from that measurement with the true
    initial attitude (the estimator's alignment), as the CLI run does. It reads
    ``task.reference()``; with oracle channels (``lee_oracle``, ablations) also the true velocity
    and attitude from the plant. ``policy.controller()`` returns the current instance.

    Raises:
      ConfigError: the controller section does not validate.
      InitialStateError: (when called with ``first``) the controller refuses the start.
    """
    sc = task.scenario if scenario is None else resolve_scenario(scenario, ())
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

    def policy(meas: Measurement, first: bool) -> np.ndarray:
        ref = task.reference()
        ctrl = state["ctrl"]
        oracle = truth() if oracle_on else None
        if first or ctrl is None:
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
