"""A Gymnasium environment built from a quadmj scenario (optional extra ``quadmj[gym]``).

``QuadmjEnv`` runs exactly the simulation of ``quadmj NAME`` and of :func:`quadmj.env.make_env`:
it drives the same :class:`quadmj.task.ScenarioTask` (whose physics step is the CLI loop's, through
:func:`quadmj.simulate.episode_streams` and :func:`quadmj.simulate.state_termination`), so for the
same actions and seed its observations equal the dm_env environment's flat observations and the
CLI run's measurements bit for bit. It is not a shimmy conversion: seeding and the
terminated/truncated split are quadmj's own. Importing this module imports neither dm_control
nor an OpenGL library and changes no environment variable (docs/rl.md).

:class:`QuadmjVectorEnv` is the Gymnasium vector env of the same ids
(``gymnasium.make_vec(ID, num_envs=N, vectorization_mode="vector_entry_point")``): N vehicles in one
``step`` call, Gymnasium 1.x autoreset (next step by default), equal to a ``SyncVectorEnv`` of
``QuadmjEnv`` for the same seeds and actions.

Importing this module registers one id per bundled scenario, ``quadmj/<CamelName>-v0``
(``quadmj/HoverYaw-v0``, ``quadmj/StepX-v0``, ``quadmj/Roll0p2-v0``, ...; see :data:`ENV_IDS`)::

    import gymnasium as gym
    import quadmj.gym  # registers the ids (or: gym.make("quadmj.gym:quadmj/HoverYaw-v0"))

    env = gym.make("quadmj/HoverYaw-v0", normalize_actions=True)
    obs, info = env.reset(seed=7)  # the noise and disturbances of `quadmj hover_yaw --set seed=7`
    obs, reward, terminated, truncated, info = env.step(env.action_space.sample())

Interface:

* **action**: the four rotor thrusts [N], ``Box(f_min, f_max, (4,), dtype)`` with the bounds of
  the compiled model's actuators (``ctrlrange`` = k w_min^2 .. k w_max^2); held for one control
  period (``scenario.control_period``). With ``normalize_actions=True``: ``Box(-1, 1, (4,))``,
  mapped affinely onto [f_min, f_max] (-1 -> f_min, 1 -> f_max). Out-of-range values are clamped
  (by MuJoCo in newtons; to [-1, 1] when normalised).
* **dtype**: ``np.float64`` (default) or ``np.float32`` (observations and action space in float32,
  what most PyTorch policies want; the simulation itself stays float64).
* **observation**: one vector, the dm_env observation flattened in the order of
  :func:`quadmj.env.observation_layout`: ``t``, ``position`` (3), ``specific_force`` (3),
  ``angular_rate`` (3) and, with ``reference_observation=True`` (the default here: a policy
  needs its target), the reference at the same instant (position, velocity, acceleration, jerk,
  yaw, yaw rate). No velocity and no attitude (the sensors of a real vehicle; the controllers
  estimate the attitude on board). Bounds: ``t`` in [0, duration]; the other entries are noisy
  measurements or commanded references without a hard limit, so their bounds are infinite
  (Gymnasium warns about that; a made-up finite box would be violated by Gaussian noise).
  :attr:`QuadmjEnv.observation_names` names every entry.
* **reward**: as :mod:`quadmj.env`: -( |p - p_d|^2 + 0.1 wrap(psi - psi_d)^2 ) from the true state.
* **terminated**: the run stopped early (non-finite state, fly-away, ground contact), also on the
  final control step; ``info["termination"]`` says why. **truncated**: ``scenario.duration``
  reached. After either, call ``reset()``.
* **seeding**: ``reset(seed=s)`` draws this episode's sensor noise and disturbances from seed
  ``s``: the streams of the CLI run with ``--set seed=s``. ``reset()`` without a seed: the first
  episode of a never-seeded environment uses ``scenario.seed`` (the CLI run as written); every
  later one takes a new episode seed from ``self.np_random`` (itself seeded by the last
  ``reset(seed=...)``, else by ``scenario.seed``), so a sequence of episodes is reproducible.
  ``info["seed"]`` is the episode's seed.
* **render_mode**: ``None``, ``"rgb_array"`` (``render()`` returns an ``(H, W, 3)`` uint8 image of a
  chase camera, 640 x 480 by default) or ``"human"`` (a MuJoCo viewer window, updated at every
  step; needs a display). Rendering runs in a helper process started at the first ``render()``
  (:mod:`quadmj.render` says why: no OpenGL library in this process, so a later ``import torch``
  cannot clash with it); ``MUJOCO_GL`` need not be set.
"""

from __future__ import annotations

import math
import re
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

try:
    import gymnasium
    from gymnasium import spaces
    from gymnasium.utils import seeding
    from gymnasium.vector import AutoresetMode, VectorEnv
except ImportError as exc:  # the optional extra is not installed
    raise ImportError(
        "quadmj.gym needs gymnasium 1.x: pip install 'quadmj[gym]'", name=exc.name
    ) from exc

from quadmj.render import RENDER_MODES, FrameRenderer, chase_camera
from quadmj.resources import bundled_scenarios
from quadmj.rotations import euler_from_quat
from quadmj.scenario import Scenario
from quadmj.simulate import build
from quadmj.task import ScenarioTask, make_task, scenario_controller

__all__ = ["ENV_IDS", "QuadmjEnv", "QuadmjVectorEnv", "TaskBatch", "env_id", "register_envs"]

SEED_BOUND = 2**31 - 1
"""Episode seeds drawn from ``np_random`` lie in [0, SEED_BOUND)."""

DTYPES = (np.dtype(np.float64), np.dtype(np.float32))
"""The observation/action dtypes on offer."""


def _dtype(dtype: Any) -> np.dtype:
    try:
        dt = np.dtype(dtype)
    except TypeError:
        dt = None
    if dt not in DTYPES:
        raise ValueError(f"dtype {dtype!r} is not supported (np.float64 or np.float32)")
    return dt


def _render_fps(scenario: Scenario) -> int:
    """Frames per second of real time at one frame per control step."""
    return max(1, round(1.0 / scenario.control_period))


def _spaces(
    task: ScenarioTask, normalize_actions: bool, dtype: np.dtype
) -> tuple[spaces.Box, spaces.Box, tuple[str, ...]]:
    """(action space, observation space, observation names) of one environment."""
    if normalize_actions:
        action_space = spaces.Box(-1.0, 1.0, shape=(4,), dtype=dtype)
    else:
        action_space = spaces.Box(
            task.thrust_low.astype(dtype), task.thrust_high.astype(dtype), shape=(4,), dtype=dtype
        )
    names: list[str] = []
    low: list[float] = []
    high: list[float] = []
    for key, shape in task.layout.items():
        n = int(np.prod(shape))
        names += [key] if shape == () else [f"{key}[{i}]" for i in range(n)]
        if key == "t":
            lo, hi = 0.0, float(task.scenario.duration)
        else:
            lo, hi = -math.inf, math.inf
        low += [lo] * n
        high += [hi] * n
    observation_space = spaces.Box(
        np.array(low, dtype=dtype), np.array(high, dtype=dtype), shape=(len(names),), dtype=dtype
    )
    return action_space, observation_space, tuple(names)


def _thrust_from_normalized(task: ScenarioTask, a: np.ndarray) -> np.ndarray:
    """Normalised actions in [-1, 1] (any leading shape) -> rotor thrusts in [f_min, f_max] [N]."""
    a = np.clip(np.asarray(a, dtype=np.float64), -1.0, 1.0)
    return task.thrust_low + (a + 1.0) * 0.5 * (task.thrust_high - task.thrust_low)


def _camera(task: ScenarioTask):
    """The chase camera of the task's current state."""
    d, qa = task.plant.data, task.plant.qpos_adr
    yaw = euler_from_quat(d.qpos[qa + 3 : qa + 7].tolist())[2]
    arm = max(math.hypot(x, y) for x, y, _ in task.plant.vehicle.rotor_positions)
    return chase_camera(d.qpos[qa : qa + 3], yaw, arm)


def _episode_seed(seed: int | None, episodes: int, rng: np.random.Generator, default: int) -> int:
    """The seed of an episode's streams (the rule of :meth:`QuadmjEnv.reset`).

    ``rng`` is the environment's ``np_random``, already re-seeded with ``seed`` (or with the
    scenario's seed ``default`` if the environment was never seeded).
    """
    if seed is not None:
        return int(seed)
    return default if episodes == 0 else int(rng.integers(0, SEED_BOUND))


class QuadmjEnv(gymnasium.Env[np.ndarray, np.ndarray]):
    """A quadmj scenario as a Gymnasium environment (see the module docstring).

    Args:
      scenario: a scenario file, the name of a bundled scenario (``"hover_yaw"``), or a
        :class:`~quadmj.scenario.Scenario`.
      overrides: ``key.path=value`` strings, as ``--set`` (only with a file or name).
      normalize_actions: actions in [-1, 1] instead of newtons.
      reference_observation: append the reference to the observation (default True).
      render_mode: None, ``"rgb_array"`` or ``"human"``.
      dtype: ``np.float64`` (default) or ``np.float32`` for observations and actions.
      render_width, render_height: the ``"rgb_array"`` image size [px].

    Attributes:
      task: the :class:`quadmj.task.ScenarioTask` this environment steps (plant, scenario,
        reference, termination).
      observation_names: one name per observation entry, e.g. ``"position[0]"``.
      thrust_low, thrust_high: the rotor thrust bounds [N] (the un-normalised action bounds).
    """

    metadata: dict[str, Any] = {  # noqa: RUF012 (gymnasium's class attribute)
        "render_modes": list(RENDER_MODES),
        "render_fps": 1000,  # per instance: one frame per control step (1 kHz by default)
    }

    def __init__(
        self,
        scenario: str | Path | Scenario = "hover_yaw",
        overrides: Sequence[str] = (),
        *,
        normalize_actions: bool = False,
        reference_observation: bool = True,
        render_mode: str | None = None,
        dtype: Any = np.float64,
        render_width: int = 640,
        render_height: int = 480,
    ):
        if render_mode is not None and render_mode not in RENDER_MODES:
            raise ValueError(
                f"render_mode {render_mode!r} is not supported "
                f"(one of {', '.join(RENDER_MODES)} or None)"
            )
        self.dtype = _dtype(dtype)
        self.task = make_task(
            scenario, list(overrides), reference_observation=reference_observation
        )
        self.scenario: Scenario = self.task.scenario
        self.render_mode = render_mode
        self.metadata = {**type(self).metadata, "render_fps": _render_fps(self.scenario)}
        self._renderer = (
            None
            if render_mode is None
            else FrameRenderer(self.task.plant.model, render_mode, render_width, render_height)
        )
        self.normalize_actions = bool(normalize_actions)
        self.thrust_low = self.task.thrust_low.copy()
        self.thrust_high = self.task.thrust_high.copy()
        self.action_space, self.observation_space, self.observation_names = _spaces(
            self.task, self.normalize_actions, self.dtype
        )
        self._seeded = False
        self._episodes = 0
        self._episode_seed = self.scenario.seed
        self._done = True

    @property
    def dm_env(self):
        raise AttributeError(
            "QuadmjEnv no longer steps a dm_env environment (so that quadmj.gym does not import "
            "dm_control); it drives env.task (quadmj.task.ScenarioTask) directly. For the dm_env "
            "form use quadmj.env.make_env(scenario, overrides, reference_observation=True, "
            "flat_observation=True): same observations bit for bit."
        )

    # -- gymnasium API ------------------------------------------------------------------------

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        if seed is not None:
            super().reset(seed=seed)
            self._seeded = True
        elif not self._seeded:  # deterministic without a seed: np_random from the scenario's
            super().reset(seed=self.scenario.seed)
            self._seeded = True
        episode_seed = _episode_seed(seed, self._episodes, self.np_random, self.scenario.seed)
        if episode_seed < 0:
            raise ValueError(f"seed must be a non-negative integer, got {seed}")
        self.task.reseed(episode_seed)
        self._episode_seed = episode_seed
        self._episodes += 1
        self.task.reset()
        self._done = False
        if self.render_mode == "human":
            self.render()
        return self._obs(), self._info()

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        if self._done:
            raise RuntimeError("the episode is over (or never started): call reset() first")
        a = np.asarray(action, dtype=np.float64).reshape(4)
        if self.normalize_actions:
            a = self.thrust_from_normalized(a)
        task = self.task
        task.step(a)
        terminated = task.terminated
        truncated = task.truncated
        self._done = terminated or truncated
        if self.render_mode == "human":
            self.render()
        return self._obs(), float(task.reward()), terminated, truncated, self._info()

    def render(self) -> np.ndarray | None:
        """The chase camera's image (``"rgb_array"``) or a viewer update (``"human"``)."""
        if self._renderer is None:
            gymnasium.logger.warn(
                "render() without a render mode: make the environment with "
                "render_mode='rgb_array' or 'human'"
            )
            return None
        return self._renderer.frame(self.task.plant.data.qpos, _camera(self.task))

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
        super().close()

    # -- helpers ------------------------------------------------------------------------------

    def thrust_from_normalized(self, a: np.ndarray) -> np.ndarray:
        """Maps normalised actions in [-1, 1] onto rotor thrusts in [f_min, f_max] [N]."""
        return _thrust_from_normalized(self.task, a)

    def normalized_from_thrust(self, f: np.ndarray) -> np.ndarray:
        """The inverse of :meth:`thrust_from_normalized` (thrusts [N] -> [-1, 1])."""
        f = np.asarray(f, dtype=np.float64)
        return 2.0 * (f - self.thrust_low) / (self.thrust_high - self.thrust_low) - 1.0

    def controller_policy(self):
        """The scenario's own controller as a policy ``obs -> action`` for this environment.

        It reads the task's measurement and reference (the very values in ``obs``), as
        :func:`quadmj.env.controller_policy` does, and returns actions in this environment's
        units (normalised if ``normalize_actions``). Call it right after each ``reset``/``step``.
        """
        inner = scenario_controller(self.task)
        env = self

        def policy(obs: np.ndarray) -> np.ndarray:
            task = env.task
            f = inner(task.measurement, task.step_index == 0)
            return env.normalized_from_thrust(f) if env.normalize_actions else f

        return policy

    def _obs(self) -> np.ndarray:
        obs = self.task.observation()  # a new array: never reused
        return obs if self.dtype == np.float64 else obs.astype(self.dtype)

    def _info(self) -> dict[str, Any]:
        return {
            "t": self.task.step_index * self.scenario.timestep,
            "termination": self.task.termination.value,
            "seed": self._episode_seed,
        }


# ------------------------------------------------------------------------------------------------
# Vector environment


class TaskBatch:
    """N episodes of one scenario stepped together: the inside of :class:`QuadmjVectorEnv`.

    This version loops over N :class:`~quadmj.task.ScenarioTask` in this process; a batched
    closed loop can replace it behind the same four members (``reset``, ``step``, the result
    arrays, ``tasks`` for rendering), so that the vector env's seeding, autoreset and spaces do
    not change.

    Attributes:
      observations: ``(N, D)`` float64, the observation of every episode's current step.
      rewards: ``(N,)`` float64, the reward of each episode's last step.
      terminated, truncated: ``(N,)`` bool, after each episode's last step.
      times: ``(N,)`` float64, each episode's time [s].
    """

    def __init__(self, tasks: Sequence[ScenarioTask]):
        self.tasks = list(tasks)
        n, d = len(self.tasks), self.tasks[0].observation_size
        self.observations = np.zeros((n, d), dtype=np.float64)
        self.rewards = np.zeros(n, dtype=np.float64)
        self.terminated = np.zeros(n, dtype=np.bool_)
        self.truncated = np.zeros(n, dtype=np.bool_)
        self.times = np.zeros(n, dtype=np.float64)

    def reset(self, index: Sequence[int], seeds: Sequence[int]) -> None:
        """New episodes for the envs in ``index``, with the streams of ``seeds``."""
        for i, s in zip(index, seeds, strict=True):
            task = self.tasks[i]
            task.reseed(s)
            task.reset()
            task.observation(self.observations[i])
            self.rewards[i] = 0.0
            self.terminated[i] = self.truncated[i] = False
            self.times[i] = 0.0

    def step(self, thrusts: np.ndarray, index: Sequence[int]) -> None:
        """One control step of the envs in ``index`` with rotor thrusts ``thrusts[i]`` [N]."""
        for i in index:
            task = self.tasks[i]
            task.step(thrusts[i])
            task.observation(self.observations[i])
            self.rewards[i] = task.reward()
            self.terminated[i] = task.terminated
            self.truncated[i] = task.truncated
            self.times[i] = task.step_index * task.scenario.timestep

    def terminations(self) -> list[str]:
        """Why each episode ended (``"completed"`` while it runs)."""
        return [t.termination.value for t in self.tasks]


def _num_envs(num_envs: Any) -> int:
    ok = isinstance(num_envs, int | np.integer) and not isinstance(num_envs, bool)
    if not ok or num_envs < 1:
        raise ValueError(f"num_envs must be an integer >= 1, got {num_envs!r}")
    return int(num_envs)


class QuadmjVectorEnv(VectorEnv):
    """N copies of a quadmj scenario as one Gymnasium vector environment.

    ``gymnasium.make_vec("quadmj/HoverYaw-v0", num_envs=N,
    vectorization_mode="vector_entry_point")`` (or ``QuadmjVectorEnv(N, "hover_yaw", ...)``).
    Observations ``(N, D)``, actions ``(N, 4)``, rewards/terminations/truncations ``(N,)``;
    each sub-environment behaves exactly as
    :class:`QuadmjEnv` with the same arguments (seeding included: ``reset(seed=s)`` seeds env
    ``i`` with ``s + i``, a list gives one seed each), so the results equal those of
    ``gymnasium.vector.SyncVectorEnv`` over ``QuadmjEnv`` for the same seeds and actions.

    Autoreset (``metadata["autoreset_mode"]``): ``AutoresetMode.NEXT_STEP`` by default (the step
    after an episode's end resets that env, returning its first observation, reward 0 and
    ``terminated = truncated = False``; its action is ignored), or ``SAME_STEP`` (reset at once;
    the last observation and info in ``info["final_obs"]``, ``info["final_info"]``) or
    ``DISABLED`` (``reset(options={"reset_mask": ...})`` yourself).

    Args:
      num_envs: N >= 1.
      scenario, overrides, normalize_actions, reference_observation, dtype: as :class:`QuadmjEnv`.
      render_mode: None or ``"rgb_array"`` (``render()`` returns a tuple of N images).
      autoreset_mode: an :class:`gymnasium.vector.AutoresetMode` or its value.

    Attributes:
      batch: the :class:`TaskBatch` doing the stepping.
    """

    metadata: dict[str, Any] = {  # noqa: RUF012 (gymnasium's class attribute)
        "render_modes": ["rgb_array"],
        "render_fps": 1000,
        "autoreset_mode": AutoresetMode.NEXT_STEP,
    }

    def __init__(
        self,
        num_envs: int = 1,
        scenario: str | Path | Scenario = "hover_yaw",
        overrides: Sequence[str] = (),
        *,
        normalize_actions: bool = False,
        reference_observation: bool = True,
        render_mode: str | None = None,
        dtype: Any = np.float64,
        render_width: int = 640,
        render_height: int = 480,
        autoreset_mode: AutoresetMode | str = AutoresetMode.NEXT_STEP,
    ):
        n = _num_envs(num_envs)
        if render_mode not in (None, "rgb_array"):
            raise ValueError(
                f"render_mode {render_mode!r} is not supported by the vector env "
                "('rgb_array' or None)"
            )
        try:
            mode = AutoresetMode(autoreset_mode)
        except ValueError:
            raise ValueError(
                f"autoreset_mode {autoreset_mode!r} is not one of "
                f"{', '.join(m.value for m in AutoresetMode)}"
            ) from None
        self.dtype = _dtype(dtype)
        self.num_envs = n
        first = make_task(scenario, list(overrides), reference_observation=reference_observation)
        sc = first.scenario
        tasks = [first] + [ScenarioTask(sc, build(sc), reference_observation) for _ in range(n - 1)]
        self.batch = TaskBatch(tasks)
        self.scenario: Scenario = sc
        self.normalize_actions = bool(normalize_actions)
        self.autoreset_mode = mode
        self.render_mode = render_mode
        self.metadata = {
            **type(self).metadata,
            "render_fps": _render_fps(sc),
            "autoreset_mode": mode,
        }
        self.single_action_space, self.single_observation_space, self.observation_names = _spaces(
            first, self.normalize_actions, self.dtype
        )
        self.action_space = gymnasium.vector.utils.batch_space(self.single_action_space, n)
        self.observation_space = gymnasium.vector.utils.batch_space(
            self.single_observation_space, n
        )
        self._renderer = (
            None
            if render_mode is None
            else FrameRenderer(first.plant.model, render_mode, render_width, render_height)
        )
        # per sub-environment, as each QuadmjEnv keeps them
        self._rngs: list[np.random.Generator | None] = [None] * n
        self._episodes = np.zeros(n, dtype=np.int64)
        self._seeds = np.full(n, sc.seed, dtype=np.int64)
        self._autoreset = np.zeros(n, dtype=np.bool_)
        self._started = False

    # -- seeding, as QuadmjEnv.reset ------------------------------------------------------------

    def _next_seeds(self, index: Sequence[int], seeds: Sequence[int | None]) -> list[int]:
        out = []
        default = self.scenario.seed
        for i, s in zip(index, seeds, strict=True):
            if s is not None or self._rngs[i] is None:
                self._rngs[i] = seeding.np_random(default if s is None else s)[0]
            rng = self._rngs[i]
            assert rng is not None
            episode_seed = _episode_seed(s, int(self._episodes[i]), rng, default)
            if episode_seed < 0:
                raise ValueError(f"seed must be a non-negative integer, got {s}")
            self._episodes[i] += 1
            self._seeds[i] = episode_seed
            out.append(episode_seed)
        return out

    # -- gymnasium API ------------------------------------------------------------------------

    def reset(
        self,
        *,
        seed: int | Sequence[int | None] | None = None,
        options: dict[str, Any] | None = None,
    ) -> tuple[np.ndarray, dict[str, Any]]:
        n = self.num_envs
        if seed is None:
            seeds: list[int | None] = [None] * n
        elif isinstance(seed, int | np.integer):
            seeds = [int(seed) + i for i in range(n)]
        else:
            seeds = list(seed)
            if len(seeds) != n:
                raise ValueError(f"reset(seed=[...]) needs num_envs={n} seeds, got {len(seeds)}")
        mask = None if options is None else options.get("reset_mask")
        if mask is None:
            index = list(range(n))
        else:
            mask = np.asarray(mask)
            if mask.shape != (n,) or mask.dtype != np.bool_ or not mask.any():
                raise ValueError(
                    f"options['reset_mask'] must be a bool array of shape ({n},) with a True "
                    f"value, got {mask!r}"
                )
            index = [int(i) for i in np.flatnonzero(mask)]
        if isinstance(seed, int | np.integer):
            super().reset(seed=int(seed))  # the vector env's own np_random, as Gymnasium's
        self.batch.reset(index, self._next_seeds(index, [seeds[i] for i in index]))
        self._autoreset[index] = False
        self._started = True
        return self._obs(), self._info(index)

    def step(
        self, actions: Any
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        if not self._started:
            raise RuntimeError("call reset() before step()")
        n = self.num_envs
        a = np.asarray(actions, dtype=np.float64).reshape(n, 4)
        thrusts = _thrust_from_normalized(self.batch.tasks[0], a) if self.normalize_actions else a
        batch = self.batch
        infos: dict[str, Any] = {}
        if self.autoreset_mode == AutoresetMode.NEXT_STEP:
            again = [int(i) for i in np.flatnonzero(self._autoreset)]
            go = [int(i) for i in np.flatnonzero(~self._autoreset)]
            batch.step(thrusts, go)
            if again:
                batch.reset(again, self._next_seeds(again, [None] * len(again)))
        elif self.autoreset_mode == AutoresetMode.DISABLED:
            if self._autoreset.any():
                done = np.flatnonzero(self._autoreset).tolist()
                raise RuntimeError(
                    f"sub-environments {done} ended: reset them with "
                    "reset(options={'reset_mask': ...}) first (autoreset is disabled)"
                )
            batch.step(thrusts, range(n))
        else:  # SAME_STEP
            batch.step(thrusts, range(n))
            ended = [int(i) for i in np.flatnonzero(batch.terminated | batch.truncated)]
            if ended:
                final_obs = np.full(n, None, dtype=object)
                for i in ended:
                    final_obs[i] = self._cast(batch.observations[i].copy())
                infos["final_obs"] = final_obs
                infos["_final_obs"] = np.isin(np.arange(n), ended)
                infos["final_info"] = self._info(ended)
                infos["_final_info"] = infos["_final_obs"].copy()
                rewards = batch.rewards.copy()
                term, trunc = batch.terminated.copy(), batch.truncated.copy()
                batch.reset(ended, self._next_seeds(ended, [None] * len(ended)))
                batch.rewards[:] = rewards
                batch.terminated[:] = term
                batch.truncated[:] = trunc
        self._autoreset = batch.terminated | batch.truncated
        if self.autoreset_mode == AutoresetMode.SAME_STEP:
            self._autoreset[:] = False
        infos.update(self._info(range(n)))
        return (
            self._obs(),
            batch.rewards.copy(),
            batch.terminated.copy(),
            batch.truncated.copy(),
            infos,
        )

    def render(self) -> tuple[np.ndarray, ...] | None:
        """One chase-camera image per sub-environment (``render_mode="rgb_array"``)."""
        if self._renderer is None:
            gymnasium.logger.warn("render() without a render mode: use render_mode='rgb_array'")
            return None
        r = self._renderer
        return tuple(r.frame(t.plant.data.qpos, _camera(t)) for t in self.batch.tasks)  # type: ignore[misc]

    def close_extras(self, **kwargs: Any) -> None:
        if self._renderer is not None:
            self._renderer.close()

    # -- helpers ------------------------------------------------------------------------------

    def _cast(self, x: np.ndarray) -> np.ndarray:
        return x if self.dtype == np.float64 else x.astype(self.dtype)

    def _obs(self) -> np.ndarray:
        return self._cast(self.batch.observations.copy())

    def _info(self, index: Sequence[int] | range) -> dict[str, Any]:
        """The sub-environments' ``info`` in Gymnasium's vector layout (key, ``_key`` mask)."""
        n = self.num_envs
        idx = list(index)
        have = np.zeros(n, dtype=np.bool_)
        have[idx] = True
        t = np.zeros(n, dtype=np.float64)
        t[idx] = self.batch.times[idx]
        why = np.full(n, None, dtype=object)
        names = self.batch.terminations()
        for i in idx:
            why[i] = names[i]
        seeds = np.zeros(n, dtype=np.int64)
        seeds[idx] = self._seeds[idx]
        return {
            "t": t,
            "_t": have,
            "termination": why,
            "_termination": have.copy(),
            "seed": seeds,
            "_seed": have.copy(),
        }


# ------------------------------------------------------------------------------------------------
# Registration


def env_id(name: str) -> str:
    """The registered id of a bundled scenario: ``hover_yaw`` -> ``quadmj/HoverYaw-v0``."""
    camel = "".join(part[:1].upper() + part[1:] for part in re.split(r"[_\-]+", name) if part)
    return f"quadmj/{camel}-v0"


def register_envs() -> dict[str, str]:
    """Registers one Gymnasium id per bundled scenario (idempotent); returns id -> scenario.

    Each id has an ``entry_point`` (:class:`QuadmjEnv`) and a ``vector_entry_point``
    (:class:`QuadmjVectorEnv`).
    """
    ids = {env_id(name): name for name in bundled_scenarios()}
    registry = gymnasium.envs.registration.registry
    for gid, name in ids.items():
        if gid not in registry:
            gymnasium.register(
                id=gid,
                entry_point="quadmj.gym:QuadmjEnv",
                vector_entry_point="quadmj.gym:QuadmjVectorEnv",
                kwargs={"scenario": name},
                nondeterministic=False,
            )
    return ids


ENV_IDS: dict[str, str] = register_envs()
"""Registered id -> bundled scenario name."""
