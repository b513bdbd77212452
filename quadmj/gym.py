"""A Gymnasium environment built from a quadmj scenario (optional extra ``quadmj[gym]``).

``QuadmjEnv`` runs exactly the simulation of ``quadmj NAME`` and of :func:`quadmj.env.make_env`:
it drives the same :class:`quadmj.env.QuadrotorTask` (whose physics step is the CLI loop's, through
:func:`quadmj.simulate.episode_streams` and :func:`quadmj.simulate.state_termination`), so for the
same actions and seed its observations equal the dm_env environment's flat observations and the
CLI run's measurements bit for bit. It is not a shimmy conversion: seeding and the
terminated/truncated split are quadmj's own.

Importing this module registers one id per bundled scenario, ``quadmj/<CamelName>-v0``
(``quadmj/HoverYaw-v0``, ``quadmj/StepX-v0``, ``quadmj/Roll0p2-v0``, ...; see :data:`ENV_IDS`)::

    import gymnasium as gym
    import quadmj.gym  # registers the ids (or: gym.make("quadmj.gym:quadmj/HoverYaw-v0"))

    env = gym.make("quadmj/HoverYaw-v0", normalize_actions=True)
    obs, info = env.reset(seed=7)  # the noise and disturbances of `quadmj hover_yaw --set seed=7`
    obs, reward, terminated, truncated, info = env.step(env.action_space.sample())

Interface:

* **action**: the four rotor thrusts [N], ``Box(f_min, f_max, (4,), float64)`` with the bounds of
  the compiled model's actuators (``ctrlrange`` = k w_min^2 .. k w_max^2); held for one control
  period (``scenario.control_period``). With ``normalize_actions=True``: ``Box(-1, 1, (4,))``,
  mapped affinely onto [f_min, f_max] (-1 -> f_min, 1 -> f_max). Out-of-range values are clamped
  (by MuJoCo in newtons; to [-1, 1] when normalised).
* **observation**: one float64 vector, the dm_env observation flattened in the order of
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
except ImportError as exc:  # the optional extra is not installed
    raise ImportError(
        "quadmj.gym needs gymnasium 1.x: pip install 'quadmj[gym]'", name=exc.name
    ) from exc

from quadmj.env import FLAT_KEY, controller_policy, make_env, observation_layout
from quadmj.resources import bundled_scenarios
from quadmj.scenario import Scenario

__all__ = ["ENV_IDS", "QuadmjEnv", "env_id", "register_envs"]

SEED_BOUND = 2**31 - 1
"""Episode seeds drawn from ``np_random`` lie in [0, SEED_BOUND)."""


class QuadmjEnv(gymnasium.Env[np.ndarray, np.ndarray]):
    """A quadmj scenario as a Gymnasium environment (see the module docstring).

    Args:
      scenario: a scenario file, the name of a bundled scenario (``"hover_yaw"``), or a
        :class:`~quadmj.scenario.Scenario`.
      overrides: ``key.path=value`` strings, as ``--set`` (only with a file or name).
      normalize_actions: actions in [-1, 1] instead of newtons.
      reference_observation: append the reference to the observation (default True).
      render_mode: must be None (quadmj records to Rerun instead; see ``quadmj --spawn``).

    Attributes:
      dm_env: the :func:`quadmj.env.make_env` environment this one steps (flat observation).
      task: its :class:`quadmj.env.QuadrotorTask` (plant, scenario, reference, termination).
      observation_names: one name per observation entry, e.g. ``"position[0]"``.
      thrust_low, thrust_high: the rotor thrust bounds [N] (the un-normalised action bounds).
    """

    metadata: dict[str, Any] = {"render_modes": []}  # noqa: RUF012 (gymnasium's class attribute)

    def __init__(
        self,
        scenario: str | Path | Scenario = "hover_yaw",
        overrides: Sequence[str] = (),
        *,
        normalize_actions: bool = False,
        reference_observation: bool = True,
        render_mode: str | None = None,
    ):
        if render_mode is not None:
            raise ValueError(f"render_mode {render_mode!r} is not supported (only None)")
        self.render_mode = render_mode
        self.dm_env = make_env(
            scenario,
            list(overrides),
            reference_observation=reference_observation,
            flat_observation=True,
        )
        self.task = self.dm_env.task
        self.scenario: Scenario = self.task.scenario
        self.normalize_actions = bool(normalize_actions)
        spec = self.dm_env.action_spec()
        self.thrust_low = np.array(spec.minimum, dtype=np.float64)
        self.thrust_high = np.array(spec.maximum, dtype=np.float64)
        if self.normalize_actions:
            self.action_space = spaces.Box(-1.0, 1.0, shape=(4,), dtype=np.float64)
        else:
            self.action_space = spaces.Box(
                self.thrust_low.copy(), self.thrust_high.copy(), shape=(4,), dtype=np.float64
            )
        layout = observation_layout(reference_observation)
        names: list[str] = []
        low: list[float] = []
        high: list[float] = []
        for key, shape in layout.items():
            n = int(np.prod(shape))
            names += [key] if shape == () else [f"{key}[{i}]" for i in range(n)]
            if key == "t":
                lo, hi = 0.0, float(self.scenario.duration)
            else:
                lo, hi = -math.inf, math.inf
            low += [lo] * n
            high += [hi] * n
        self.observation_names: tuple[str, ...] = tuple(names)
        self.observation_space = spaces.Box(
            np.array(low), np.array(high), shape=(len(names),), dtype=np.float64
        )
        self._seeded = False
        self._episodes = 0
        self._episode_seed = self.scenario.seed
        self._done = True

    # -- gymnasium API ------------------------------------------------------------------------

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        if seed is not None:
            super().reset(seed=seed)
            self._seeded = True
            episode_seed = int(seed)
        else:
            if not self._seeded:  # deterministic without a seed: np_random from the scenario's
                super().reset(seed=self.scenario.seed)
                self._seeded = True
            episode_seed = (
                self.scenario.seed
                if self._episodes == 0
                else int(self.np_random.integers(0, SEED_BOUND))
            )
        if episode_seed < 0:
            raise ValueError(f"seed must be a non-negative integer, got {seed}")
        self.task.reseed(episode_seed)
        self._episode_seed = episode_seed
        self._episodes += 1
        ts = self.dm_env.reset()
        self._done = False
        return self._obs(ts), self._info()

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        if self._done:
            raise RuntimeError("the episode is over (or never started): call reset() first")
        a = np.asarray(action, dtype=np.float64).reshape(4)
        if self.normalize_actions:
            a = self.thrust_from_normalized(a)
        ts = self.dm_env.step(a)
        terminated = bool(ts.last() and ts.discount == 0.0)
        truncated = bool(ts.last() and not terminated)
        self._done = bool(ts.last())
        return self._obs(ts), float(ts.reward), terminated, truncated, self._info()

    # -- helpers ------------------------------------------------------------------------------

    def thrust_from_normalized(self, a: np.ndarray) -> np.ndarray:
        """Maps normalised actions in [-1, 1] onto rotor thrusts in [f_min, f_max] [N]."""
        a = np.clip(np.asarray(a, dtype=np.float64), -1.0, 1.0)
        return self.thrust_low + (a + 1.0) * 0.5 * (self.thrust_high - self.thrust_low)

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
        inner = controller_policy(self.dm_env)
        env = self

        class _TimeStep:  # the two things the dm_env policy reads
            def __init__(self, first: bool, obs: np.ndarray):
                self._first = first
                self.observation = {FLAT_KEY: obs}

            def first(self) -> bool:
                return self._first

        def policy(obs: np.ndarray) -> np.ndarray:
            first = env.task.step_index == 0
            f = inner(_TimeStep(first, obs))
            return env.normalized_from_thrust(f) if env.normalize_actions else f

        return policy

    def _obs(self, ts) -> np.ndarray:
        return np.array(ts.observation[FLAT_KEY], dtype=np.float64)  # a copy: never reused

    def _info(self) -> dict[str, Any]:
        return {
            "t": self.task.step_index * self.scenario.timestep,
            "termination": self.task.termination.value,
            "seed": self._episode_seed,
        }


# ------------------------------------------------------------------------------------------------
# Registration


def env_id(name: str) -> str:
    """The registered id of a bundled scenario: ``hover_yaw`` -> ``quadmj/HoverYaw-v0``."""
    camel = "".join(part[:1].upper() + part[1:] for part in re.split(r"[_\-]+", name) if part)
    return f"quadmj/{camel}-v0"


def register_envs() -> dict[str, str]:
    """Registers one Gymnasium id per bundled scenario (idempotent); returns id -> scenario."""
    ids = {env_id(name): name for name in bundled_scenarios()}
    registry = gymnasium.envs.registration.registry
    for gid, name in ids.items():
        if gid not in registry:
            gymnasium.register(
                id=gid,
                entry_point="quadmj.gym:QuadmjEnv",
                kwargs={"scenario": name},
                nondeterministic=False,
            )
    return ids


ENV_IDS: dict[str, str] = register_envs()
"""Registered id -> bundled scenario name."""
