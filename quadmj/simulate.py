"""The run loop: scenario in, :class:`~quadmj.episode.Episode` and metrics out (the Python API).

What is sampled when (physics step i, time t_i = i dt, state x_i):

1. reference r_i = trajectory(t_i); measurement y_i from the sensors of x_i (after noise, rate
   and latency);
2. on control ticks (i a multiple of the controller's substeps) the controller maps (y_i, r_i) to
   rotor thrust commands u_i, held until the next tick (zero-order hold); otherwise u_i = u_{i-1};
3. the disturbance wrench w_i = disturbance(t_i) and the gyroscopic torque (from x_i's body rates
   and the rotor forces of u_i) are held over [t_i, t_i + dt);
4. row i of the episode is recorded: x_i, r_i, y_i, u_i, w_i and the controller's signals;
5. the physics advances to x_{i+1}; termination is checked on x_{i+1}.

Only this module and :mod:`quadmj.plant` handle ``MjData``. A controller gets ``Measurement`` and
``Reference`` tuples and, when the scenario enables the oracle channel, an ``Oracle``.

:func:`run` is three stages (docs/architecture.md has the picture):

* build: :func:`build` (the scenario's parts: plant, controller with its estimator, reference,
  disturbances, sensors), ``_first_state`` (x_0 and the controller started on it) and
  ``_Sinks`` (the row buffer and what its chunks go to: online metrics, the in-memory episode,
  the ``.rrd`` writer with its live view, the caller's sinks);
* the loop: ``_loop``, whose inner ``for`` body is the hot path (steps 1-5 above), handing each
  chunk of rows to ``_Sinks.flush``;
* finish: ``_finish`` (metrics, thresholds, termination message, final meta, the
  :class:`Result`).
"""

from __future__ import annotations

import functools
import inspect
import math
import struct
import sys
import time
from collections.abc import Callable, Mapping, MutableMapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, Protocol

import mujoco
import numpy as np

from quadmj import __version__
from quadmj.allocation import rotor_tilt
from quadmj.controllers import registry
from quadmj.controllers.base import Controller, VehicleParams
from quadmj.disturbances import build_disturbances
from quadmj.episode import Episode
from quadmj.errors import ConfigError, InitialStateError
from quadmj.estimation import estimate_errors, euler_array
from quadmj.metrics import ONLINE_SERIES, OnlineMetrics, evaluate_thresholds
from quadmj.outputs import RunInterrupted
from quadmj.plant import (
    Plant,
    apply_overrides,
    compile_spec,
    load_spec,
    mujoco_warnings,
    vehicle_extent,
    vehicle_params,
)
from quadmj.preflight import check_resources
from quadmj.rotations import quat_from_euler
from quadmj.rows import AIR_LAYOUT, AIR_WIDTH, ROW_LAYOUT, ROW_WIDTH
from quadmj.scenario import Scenario
from quadmj.sensors import SensorLayer
from quadmj.termination import Termination
from quadmj.trajectories import build_trajectory
from quadmj.types import Measurement, Oracle, Quat, Reference, Vec3

if TYPE_CHECKING:  # rerun is imported only when a run records
    from quadmj.recording.live import LiveView


_MESSAGES = {
    Termination.COMPLETED: "completed the scenario",
    Termination.NON_FINITE: "the state became non-finite (diverged)",
    Termination.FLY_AWAY: "position error exceeded the fly-away bound",
    Termination.GROUND_CONTACT: "the vehicle touched the ground",
    Termination.BARRIER_CROSSED: "an attitude error crossed the controller's barrier",
    Termination.TOUCHED_DOWN: "touched down (termination.touchdown: the scenario's end)",
}


@dataclass
class Result:
    """Everything a run produced.

    Attributes:
      scenario: the resolved scenario.
      episode: the recorded arrays (up to an early stop).
      metrics: metric name -> value.
      violations: the thresholds that failed (rows of :func:`quadmj.metrics.evaluate_thresholds`).
      checks: every threshold row, passed or not.
      termination: why the run ended, and the message.
      passed: all thresholds met and the run completed.
      wall_s: wall time of the run loop [s]; startup_s: building and compiling before it [s].
    """

    scenario: Scenario
    episode: Episode
    metrics: dict[str, Any]
    checks: list[dict[str, Any]]
    termination: Termination
    message: str
    wall_s: float
    startup_s: float
    violations: list[dict[str, Any]] = field(default_factory=list)
    model: Any = None  # the compiled MjModel (for drawing the vehicle in the recording)

    @property
    def passed(self) -> bool:
        return not self.termination.early and not self.violations

    @property
    def exit_code(self) -> int:
        return 0 if self.passed else 1

    def to_json(self) -> dict[str, Any]:
        """The documented ``<name>.metrics.json`` document (docs/metrics.md)."""
        return {
            "scenario": self.scenario.name,
            "passed": self.passed,
            "termination": {
                "reason": self.termination.value,
                "message": self.message,
                "time_s": self.metrics.get("simulated_time_s"),
            },
            "metrics": self.metrics,
            "thresholds": {
                k: list(v) if isinstance(v, tuple) else v
                for k, v in self.scenario.thresholds.items()
            },
            "checks": self.checks,
            "violations": self.violations,
            "seed": self.scenario.seed,
            "controller": self.scenario.controller.name,
            "uses_velocity": self.metrics.get("uses_velocity", False),
            "oracle_channels": list(self.scenario.controller.oracle),
            "velocity_source": self.episode.meta.get("velocity_source", "none"),
            "versions": self.episode.meta.get("versions", {}),
            # only when there is one (e.g. wind on a vehicle without an air model)
            **({"warnings": w} if (w := self.episode.meta.get("warnings")) else {}),
        }


@functools.cache
def git_commit() -> str | None:
    """The repository's HEAD commit, if quadmj runs from a git checkout (None otherwise)."""
    import subprocess

    try:
        out = subprocess.run(
            ["git", "rev-parse", "HEAD"],
            cwd=Path(__file__).resolve().parent,
            capture_output=True,
            text=True,
            timeout=5,
            check=False,
        )
    except (OSError, subprocess.SubprocessError):
        return None
    return out.stdout.strip() or None if out.returncode == 0 else None


@functools.cache
def _distribution_version(name: str) -> str | None:
    # Read from the installed metadata: importing rerun only for its version costs ~0.4 s of
    # start-up on a run that writes no recording.
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version(name)
    except PackageNotFoundError:
        return None


def versions() -> dict[str, Any]:
    return {
        "quadmj": __version__,
        "mujoco": mujoco.__version__,
        "rerun": _distribution_version("rerun-sdk"),
        "numpy": np.__version__,
        "python": sys.version.split()[0],
        "git_commit": git_commit(),
    }


@dataclass
class Setup:
    """A scenario turned into live objects, ready to run (see :func:`build`)."""

    scenario: Scenario
    plant: Plant
    nominal: VehicleParams
    controller: Controller
    trajectory: Any
    disturbances: Any
    sensors: SensorLayer
    initial_quaternion: tuple[float, float, float, float]


def episode_streams(scenario: Scenario, plant: Plant) -> tuple[Any, Any, SensorLayer]:
    """Fresh (trajectory, disturbances, sensor layer) for one episode of a scenario.

    One seed, independent streams: the sensor noise, the disturbances and the sensors' rotor
    vibration draw from three generators spawned from ``scenario.seed`` (children 0, 1, 2), so
    adding a disturbance or vibration changes no other draw. The trajectory is stateful (the
    ``heading`` yaw law), so each episode needs its own.
    """
    sensor_seed, disturbance_seed, vibration_seed = np.random.SeedSequence(scenario.seed).spawn(3)
    trajectory = build_trajectory(dict(scenario.reference), scenario.reference_origin)
    disturbances = build_disturbances(
        dict(scenario.disturbances), scenario.timestep, np.random.default_rng(disturbance_seed)
    )
    sensors = SensorLayer(
        plant.layout,
        scenario.sensors,
        scenario.timestep,
        np.random.default_rng(sensor_seed),
        rotor_speeds=plant.rotor_speeds,
        vibration_rng=np.random.default_rng(vibration_seed),
    )
    return trajectory, disturbances, sensors


def state_termination(
    plant: Plant,
    position: Sequence[float],
    ref_position: Sequence[float],
    fly_away_sq: float,
    ground_z: float | None,
    diverged: bool,
) -> Termination | None:
    """Why the run must stop at the state just reached (None: go on).

    Args:
      plant: the plant (for contacts).
      position: the true CoM position of the new state [m].
      ref_position: the reference of the step just taken [m].
      fly_away_sq: the square of ``termination.fly_away_m`` [m^2].
      ground_z: ``termination.ground_z`` [m], or None.
      diverged: MuJoCo reported a non-finite or huge state during the step (it then resets the
        state to qpos0, so the position alone would not show it).
    """
    x, y, z = position[0], position[1], position[2]
    if diverged or not (math.isfinite(x) and math.isfinite(y) and math.isfinite(z)):
        return Termination.NON_FINITE
    ex, ey, ez = x - ref_position[0], y - ref_position[1], z - ref_position[2]
    if ex * ex + ey * ey + ez * ez > fly_away_sq:
        return Termination.FLY_AWAY
    if ground_z is not None and (z < ground_z or (plant.data.ncon and plant.floor_contact())):
        return Termination.GROUND_CONTACT
    return None


ModelCache = MutableMapping[Any, tuple[VehicleParams, Any]]
"""Compiled models by (plant section, timestep): see :func:`build`."""


def compile_models(scenario: Scenario, models: ModelCache | None = None):
    """The nominal vehicle parameters and the compiled, overridden model of a scenario's plant.

    Args:
      scenario: the scenario (its ``plant`` section and ``timestep`` decide the model).
      models: a cache to reuse compiled models from and store them in (a sweep worker keeps one
        across runs). A model is never modified after compiling, and every run gets a fresh
        ``MjData``, so a cached model gives the same results as a fresh compile.

    Raises:
      ConfigError: the overridden model does not compile.
    """
    key = (scenario.plant, scenario.timestep)
    if models is not None and key in models:
        return models[key]
    spec = load_spec(scenario.plant.model, scenario.plant.vehicle)
    nominal = vehicle_params(compile_spec(spec))
    apply_overrides(spec, scenario.plant, scenario.timestep)
    try:
        model = compile_spec(spec)
    except ValueError as exc:  # e.g. scaled inertia that violates the triangle inequality
        raise ConfigError("plant", f"the overridden model does not compile: {exc}") from exc
    if models is not None:
        models[key] = (nominal, model)
    return nominal, model


def build(scenario: Scenario, models: ModelCache | None = None) -> Setup:
    """Compiles the plant, the nominal model, the controller, reference, disturbances, sensors.

    Args:
      scenario: a validated scenario.
      models: optional cache of compiled models (see :func:`compile_models`).

    Raises:
      ConfigError: for inconsistent settings found only now (e.g. a scaled inertia that no
        longer compiles).
    """
    nominal, model = compile_models(scenario, models)
    plant = Plant(model)
    told = plant.vehicle if scenario.plant.controller_model == "actual" else nominal
    # The scenario loader has checked the oracle channels against the controller's declaration.
    cls = registry.get(scenario.controller.name)
    gains = cls.validate_gains(dict(scenario.controller.gains))
    controller = cls(
        told,
        gains,
        scenario.control_period,
        estimator=scenario.estimator,
        oracle=scenario.controller.oracle,
    )
    trajectory, disturbances, sensors = episode_streams(scenario, plant)
    quat = quat_from_euler(*scenario.initial.attitude)
    return Setup(scenario, plant, nominal, controller, trajectory, disturbances, sensors, quat)


CHUNK_ROWS = 4096
"""Rows the run loop fills before it hands them to its sinks (recording, metrics, episode)."""


class Sink(Protocol):
    """Receives the rows of a run, chunk by chunk, while it runs (see :func:`run`)."""

    def write(self, start: int, t: np.ndarray, series: Mapping[str, np.ndarray]) -> None:
        """Rows ``start .. start + len(t) - 1``: times [s] and the series of an Episode.

        The arrays are views into the loop's buffer, valid only during the call: copy what
        must outlive it.
        """


class EpisodeSink:
    """Keeps every row of a run, to assemble the in-memory :class:`Episode` at the end.

    Args:
      rows: the episode's length (the run's step count): each series is copied once, into an
        array of that length allocated at its first chunk (an early stop fills fewer rows).
    """

    def __init__(self, rows: int) -> None:
        self._rows = rows
        self._full: dict[str, np.ndarray] = {}

    def write(self, start: int, t: np.ndarray, series: Mapping[str, np.ndarray]) -> None:
        stop = start + t.shape[0]
        full = self._full
        for key, value in series.items():
            out = full.get(key)
            if out is None:
                value = np.asarray(value)
                out = full[key] = np.empty((self._rows, *value.shape[1:]), dtype=value.dtype)
            out[start:stop] = value

    def episode(self, name: str, n: int, dt: float, empty: Mapping[str, np.ndarray], meta):
        t = np.arange(n, dtype=float) * dt
        if not self._full:
            return Episode(name, t, dict(empty), meta)
        # an early stop keeps only its n rows (a copy, to free the rest)
        series = {k: v if v.shape[0] == n else v[:n].copy() for k, v in self._full.items()}
        return Episode(name, t, series, meta)


def _progress_bar(total_s: float, progress: bool | None, name: str) -> Any:
    """A tqdm bar on stderr (simulated seconds), shown at once when ``progress`` is True, after
    about 2 s of wall time when None, never when False or when stderr is not a terminal (or is
    closed: ``sys.stderr`` is None when the process was started with ``2>&-``)."""
    if progress is False or sys.stderr is None or not sys.stderr.isatty():
        return None
    from tqdm import tqdm

    return tqdm(
        total=total_s,
        desc=f"  {name}",
        unit="s",
        delay=0.0 if progress else 2.0,
        leave=False,
        mininterval=0.5,
        bar_format="{desc}: {percentage:3.0f}%|{bar:30}| {n:.2f}/{total:.2f} s sim "
        "[{elapsed}<{remaining}]",
    )


def record_every(scenario: Scenario, record_rate: float | None) -> int:
    """Physics steps per recorded row for a recording rate [Hz] (None: every step).

    Raises:
      ConfigError: the rate does not divide the physics rate 1/timestep.
    """
    if record_rate is None:
        return 1
    dt = scenario.timestep
    rate = float(record_rate)
    every = round(1.0 / (rate * dt)) if rate > 0 and math.isfinite(rate) else 0
    if every < 1 or abs(every * rate * dt - 1.0) > 1e-9:
        raise ConfigError(
            "record_rate",
            f"{rate:g} Hz does not divide the physics rate 1/timestep = {1 / dt:g} Hz; use "
            f"1/(n*timestep) Hz, e.g. {1 / dt:g}, {1 / (10 * dt):g}, {1 / (100 * dt):g}",
        )
    return every


def run(
    scenario: Scenario,
    progress: bool | None = None,
    *,
    models: ModelCache | None = None,
    keep_episode: bool = True,
    recording: str | Path | None = None,
    record_rate: float | None = None,
    sinks: Sequence[Sink] = (),
    interrupt: Callable[[], int | None] | None = None,
    chunk_rows: int = CHUNK_ROWS,
    run_id: str | None = None,
    live: LiveView | None = None,
) -> Result:
    """Runs a scenario to completion or to an early stop and scores it.

    The loop fills a buffer of ``chunk_rows`` rows and hands each full chunk (and the last,
    partial one) to its sinks: the online metrics (:class:`quadmj.metrics.OnlineMetrics`,
    identical to :func:`quadmj.metrics.compute_metrics` of the whole episode), the ``.rrd``
    writer when ``recording`` is given, the in-memory episode when ``keep_episode``, and
    ``sinks``. Memory then does not depend on the duration unless the episode is kept.

    Args:
      scenario: a validated scenario (``quadmj.scenario.load_scenario``).
      progress: True shows a progress bar on stderr from the start, False never; None (default)
        shows it once the run has taken about two seconds. Only when stderr is a terminal.
      models: optional cache of compiled models, reused across runs (see
        :func:`compile_models`); None compiles afresh.
      keep_episode: keep every row in ``Result.episode`` (the Python API's default). False:
        ``Result.episode`` has the meta but no rows.
      recording: write the ``.rrd`` to this path during the run (the file is removed if the run
        raises or is interrupted; renaming it into place is the caller's, see quadmj.outputs).
      record_rate: rows per second in the recording [Hz]; default ``scenario.record_rate``
        (None: every physics step). Metrics always use every step.
      sinks: more receivers of the chunks (:class:`Sink`).
      interrupt: polled once per chunk; a signal number stops the run with
        :class:`RunInterrupted`.
      chunk_rows: rows per chunk.
      run_id: stored as ``meta["run_id"]`` (the CLI's id of the output pair, quadmj.outputs).
      live: with ``recording``, also stream the recording to this Rerun viewer as the run goes
        (:mod:`quadmj.recording.live`; the CLI's ``--spawn`` / ``--connect``).

    Raises:
      ConfigError, InitialStateError: bad input found while building (nothing has run yet),
        or, with ``keep_episode``, an episode that cannot fit in the available memory.
      RunInterrupted: ``interrupt`` asked to stop.
    """
    # The stages of a run: build (the scenario's parts, the first state, the sinks), the loop
    # (the physics steps, a chunk of rows at a time to the sinks), finish (metrics, thresholds,
    # termination, the Result).
    t_start = time.perf_counter()
    if keep_episode:  # every row stays in memory: refuse at once an episode that cannot fit
        check_resources([scenario], [scenario.source_path.name], None, in_memory=True)
    setup = build(scenario, models)
    if record_rate is None:
        record_rate = getattr(scenario, "record_rate", None)
    every = record_every(scenario, record_rate)
    first = _first_state(setup)
    out = _Sinks(setup, chunk_rows, keep_episode, recording, every, sinks, run_id, live)
    startup_s = time.perf_counter() - t_start
    bar = _progress_bar(scenario.duration, progress, scenario.name)
    try:
        end = _loop(setup, first, out, bar, interrupt)
        if bar is not None:
            bar.close()
            bar = None
        result = _finish(setup, out, end, startup_s)
    except BaseException:
        if bar is not None:
            bar.close()
        out.abort()
        raise
    return result


@dataclass
class _FirstState:
    """Row 0 before the loop: the reset state's reference, measurement and the started
    controller's first tick inputs (see :func:`_first_state`)."""

    ref: Reference
    meas: Measurement
    oracle: Oracle | None
    tick_q: Quat  # the true attitude at the last controller tick
    tick_b: Vec3  # the true gyro bias at the last controller tick


def _first_state(setup: Setup) -> _FirstState:
    """Resets the plant to the scenario's initial state and starts the controller on it."""
    sc, plant, ctrl = setup.scenario, setup.plant, setup.controller
    init = sc.initial
    plant.reset(init.position, setup.initial_quaternion, init.velocity, init.angular_velocity)
    d = plant.data
    qa, va = plant.qpos_adr, plant.dof_adr
    ref = setup.trajectory.sample(0.0)
    meas = setup.sensors.measure(0, 0.0, d.sensordata)
    q0 = d.qpos[qa + 3 : qa + 7].tolist()
    tick_q = (q0[0], q0[1], q0[2], q0[3])
    oracle_on = bool(ctrl.enabled_oracle)
    oracle = Oracle(tuple(d.qvel[va : va + 3].tolist()), tick_q) if oracle_on else None
    # The true initial attitude, handed over once as the estimator's alignment (quadmj.estimation).
    ctrl.start(meas, ref, setup.initial_quaternion, oracle)
    tick_b = setup.sensors.gyro_bias_getter()()
    return _FirstState(ref, meas, oracle, tick_q, tick_b)


class _Sinks:
    """The row buffer of a run and everything its chunks go to.

    Row i of the episode is packed straight from the step's floats into one preallocated
    float64 chunk (columns: :data:`quadmj.rows.ROW_LAYOUT`, then the controller's signals), so
    the loop keeps no per-step Python objects alive. :meth:`flush` turns a chunk into episode
    series and hands it to the online metrics (:class:`quadmj.metrics.OnlineMetrics`), the
    in-memory episode (``keep_episode``), the ``.rrd`` writer (``recording``, with its live
    view) and the caller's sinks; the buffer is then reused.
    """

    def __init__(
        self,
        setup: Setup,
        chunk_rows: int,
        keep_episode: bool,
        recording: str | Path | None,
        every: int,
        sinks: Sequence[Sink],
        run_id: str | None,
        live: LiveView | None,
    ) -> None:
        sc, plant, ctrl, traj = setup.scenario, setup.plant, setup.controller, setup.trajectory
        self.setup = setup
        self.dt = dt = sc.timestep
        self.n_steps = n_steps = round(sc.duration / dt)
        self.n_signals = sum(size for _, size in ctrl.tick_signals())  # floats of signals()
        # (+ the air columns, quadmj.rows.AIR_LAYOUT, after the signals: only with an air model)
        width = ROW_WIDTH + self.n_signals + (AIR_WIDTH if plant.air is not None else 0)
        self.chunk = max(1, min(int(chunk_rows), n_steps))
        self.rows = np.empty((self.chunk, width))
        self.pack_row = struct.Struct(f"{width}d").pack_into
        self.row_bytes = 8 * width
        self.meta = meta = _episode_meta(setup)
        if run_id is not None:
            meta["run_id"] = run_id
        self.empty = _chunk_series(setup, np.zeros((0, width)))
        self.online = OnlineMetrics(
            traj.path.step_times,
            traj.yaw_law.step_times,
            sc.control_substeps,
            plant.vehicle.mass * plant.vehicle.gravity / 4.0,
        )
        self.keeper = EpisodeSink(n_steps) if keep_episode else None
        self.writer = None
        if recording is not None:
            from quadmj.recording.context import RecordingContext
            from quadmj.recording.vehicle import pose_stride
            from quadmj.recording.writer import RecordingWriter

            shapes = {k: v.shape[1:] for k, v in _chunk_series(setup, np.zeros((1, width))).items()}
            self.writer = RecordingWriter(
                Path(recording),
                sc.name,
                meta,
                shapes,
                plant.model,
                empty=n_steps == 0,
                every=every,
                pose_stride=pose_stride(dt, every),
                thrust_reference=meta["hover_force_n"],
                live=live,
                context=RecordingContext.from_scenario(sc, meta),
            )
        self.outputs: list[Any] = [s for s in (self.keeper, self.writer, *sinks) if s is not None]
        self.ticks_ns: list[int] = []  # controller tick times since the last flush
        self.sink_ns = 0  # time spent in flush, taken out of the loop's wall time

    def flush(self, start: int, m: int) -> None:
        """Rows ``start .. start + m - 1`` (the buffer's first m rows) to every sink."""
        t0 = time.perf_counter_ns()
        t = np.arange(start, start + m, dtype=float) * self.dt
        # with no sink but the online metrics, only the series they read (ONLINE_SERIES)
        only = None if self.outputs else ONLINE_SERIES
        series = _chunk_series(self.setup, self.rows[:m], start, only)
        self.online.add(start, t, series)
        self.online.add_ticks(self.ticks_ns)
        self.ticks_ns.clear()
        for out in self.outputs:
            out.write(start, t, series)
        self.sink_ns += time.perf_counter_ns() - t0

    def close(self, meta: Mapping[str, Any]) -> None:
        """The run is over and scored: the recording gets the final meta and is finished."""
        if self.writer is not None:
            self.writer.close(meta)

    def abort(self) -> None:
        """The run raised: the recording's file is removed."""
        if self.writer is not None:
            self.writer.abort()

    def episode(self, n_rows: int) -> Episode:
        """The in-memory episode of the run's ``n_rows`` rows (without ``keep_episode``: the
        meta alone)."""
        name = self.setup.scenario.name
        if self.keeper is not None:
            return self.keeper.episode(name, n_rows, self.dt, self.empty, self.meta)
        return Episode(name, np.zeros(0), {}, self.meta)


@dataclass
class _End:
    """How the loop ended: why, after how many rows, MuJoCo's warnings, and its wall time [s]
    without the time spent in the sinks."""

    reason: Termination
    n_rows: int
    warned: list[str]
    wall_s: float


def _loop(
    setup: Setup,
    first: _FirstState,
    out: _Sinks,
    bar: Any,
    interrupt: Callable[[], int | None] | None,
) -> _End:
    """The physics steps (module docstring: what is sampled when), a chunk of rows at a time.

    The body of the inner ``for`` is the hot path: one function, no calls beyond the parts'
    own (reference, sensors, controller, disturbances, plant) and packing the row. A full chunk
    (and the last one, and the rows before an early stop) goes to :meth:`_Sinks.flush`; the
    progress bar and ``interrupt`` are polled between steps and between chunks.
    """
    sc, plant, ctrl, dist = setup.scenario, setup.plant, setup.controller, setup.disturbances
    d = plant.data
    qa, va = plant.qpos_adr, plant.dof_adr
    dt = sc.timestep
    n_steps = out.n_steps
    sub = sc.control_substeps
    chunk = out.chunk
    rows, pack_row, row_bytes, flush = out.rows, out.pack_row, out.row_bytes, out.flush
    fly = sc.termination.fly_away_m
    fly2 = fly * fly
    ground = sc.termination.ground_z
    touchdown = sc.termination.touchdown
    check_barrier = sc.termination.check_barrier and ctrl.has_barrier
    dist_zero = dist.is_zero
    # wind without an air model does nothing (the result warns: _episode_meta)
    wind_on = dist.has_wind and plant.air is not None
    wind_at = dist.sample_wind
    oracle_on = bool(ctrl.enabled_oracle)
    ref, meas, oracle = first.ref, first.meas, first.oracle
    tick_q, tick_b = first.tick_q, first.tick_b
    est = ctrl.estimator
    gyro_truth = setup.sensors.gyro_bias_getter()
    zero3 = (0.0, 0.0, 0.0)
    force = torque = zero3
    cmd = (0.0, 0.0, 0.0, 0.0)
    sig: tuple = ()
    reason = Termination.COMPLETED
    perf = time.perf_counter_ns
    tick = out.ticks_ns.append
    # Resolved once: bound methods and views into MjData (its buffers never move).
    sample, measure = setup.trajectory.sample, setup.sensors.measure
    update, signals = ctrl.step, ctrl.signals
    set_controls, step = plant.set_controls, plant.step
    sensordata = d.sensordata
    qpos = d.qpos[qa : qa + 7]
    qvel = d.qvel[va : va + 6]
    pos = qpos.tolist()  # x_i's position and attitude, read once per step
    t_loop = time.perf_counter()
    i = 0
    start = 0
    with mujoco_warnings() as warned:
        try:
            while start < n_steps:
                end = min(start + chunk, n_steps)
                for i in range(start, end):
                    t = i * dt
                    vel = qvel.tolist()
                    if i:
                        ref = sample(t)
                        meas = measure(i, t, sensordata)
                    if i % sub == 0:
                        tick_q = (pos[3], pos[4], pos[5], pos[6])
                        if oracle_on:
                            oracle = Oracle((vel[0], vel[1], vel[2]), tick_q)
                        t0 = perf()
                        cmd = update(meas, ref, oracle)
                        tick(perf() - t0)
                        sig = signals()
                        tick_b = gyro_truth()
                    if not dist_zero:  # otherwise xfrc_applied stays zero from the reset
                        force, torque = dist.sample(t)
                        plant.set_disturbance(force, torque)
                    if wind_on:  # set_controls applies the air of this wind (Plant.set_air)
                        plant.wind = wind_at(t)
                    set_controls(cmd)
                    rp, rv, ra, _, ryaw, _ = ref
                    _, mp, mf, mw = meas
                    pack_row(
                        rows,  # type: ignore[arg-type]  # an ndarray is a writable buffer
                        (i - start) * row_bytes,
                        *pos,
                        *vel,
                        *rp,
                        *rv,
                        *ra,
                        ryaw,
                        *mp,
                        *mf,
                        *mw,
                        *est.quaternion,
                        *est.bias,
                        *est.innovation,
                        *tick_b,
                        *tick_q,
                        *cmd,
                        *plant.forces,
                        *force,
                        *torque,
                        *plant.gyro_torque,
                        *sig,
                        *plant.air_row,  # empty without an air model
                    )
                    if check_barrier and ctrl.barrier_crossed():
                        reason = Termination.BARRIER_CROSSED
                        break
                    step()
                    pos = qpos.tolist()
                    # state_termination's checks, in a fast path for the usual case: a finite
                    # squared error within the fly-away bound means a finite position, and
                    # with no warning, no contact and z above the ground nothing stops
                    ex, ey, ez = pos[0] - rp[0], pos[1] - rp[1], pos[2] - rp[2]
                    e2 = ex * ex + ey * ey + ez * ez
                    if (
                        warned
                        or not (e2 <= fly2 and e2 - e2 == 0.0)
                        or (ground is not None and (pos[2] < ground or d.ncon))
                    ):
                        stop = state_termination(plant, pos, rp, fly2, ground, bool(warned))
                        if stop is not None:
                            if stop is Termination.GROUND_CONTACT and touchdown:
                                stop = Termination.TOUCHED_DOWN
                            reason = stop
                            break
                    if bar is not None and i % 2000 == 0:
                        bar.update(t - bar.n)
                else:  # a full chunk (or the last one): to the sinks
                    flush(start, end - start)
                    start = end
                    if interrupt is not None and (signum := interrupt()):
                        raise RunInterrupted(signum, start * dt)
                    continue
                flush(start, i + 1 - start)  # stopped early: every row so far
                break
        except struct.error as exc:
            # a value of the row is not a float, or the controller's signals have the wrong size
            raise ValueError(
                f"step {i}: cannot record the row ({exc}); controller '{ctrl.name}' must "
                f"return {out.n_signals} floats from signals() (signal_sizes, see tick_signals) "
                "and 4 from update()"
            ) from exc
    wall_s = time.perf_counter() - t_loop - out.sink_ns / 1e9
    n_rows = i + 1 if n_steps else 0  # every iteration records its row before it can stop
    return _End(reason, n_rows, list(warned), wall_s)


def _finish(setup: Setup, out: _Sinks, end: _End, startup_s: float) -> Result:
    """Scores the run: metrics, thresholds, the termination message, the final meta (which
    finishes the recording), and the Result with the episode."""
    sc, ctrl = setup.scenario, setup.controller
    sim_time = end.n_rows * sc.timestep
    metrics = out.online.result(
        sim_time, end.wall_s, ctrl.uses_velocity, ctrl.enabled_oracle, ctrl.velocity_source
    )
    checks = evaluate_thresholds(metrics, sc.thresholds)
    violations = [c for c in checks if not c["passed"]]
    msg = _MESSAGES[end.reason]
    if end.reason.early or end.reason is Termination.TOUCHED_DOWN:
        msg = f"{msg} at t = {sim_time:.3f} s"
    if end.warned:
        msg = f"{msg} (MuJoCo: {end.warned[0].strip()})"
    out.meta.update(
        {
            "simulated_time_s": sim_time,
            "control_substeps": sc.control_substeps,  # the controller ticked at 0, sub, 2 sub ...
            "termination": {"reason": end.reason.value, "message": msg},
            "metrics": metrics,
        }
    )
    out.close(out.meta)
    return Result(
        sc,
        out.episode(end.n_rows),
        metrics,
        checks,
        end.reason,
        msg,
        end.wall_s,
        startup_s,
        violations,
        setup.plant.model,
    )


_ROW_LAYOUT = ROW_LAYOUT  # the old names (quadmj.rows holds the layout)
_ROW_WIDTH = ROW_WIDTH


def _chunk_series(
    setup: Setup, rows: np.ndarray, start: int = 0, only: frozenset[str] | None = None
) -> dict[str, np.ndarray]:
    """The episode series of a chunk of the row buffer (n rows of ``ROW_LAYOUT`` + signals),
    derived series included; ``start``: the episode row of the chunk's first row. Row by row,
    so chunks concatenate to the whole episode's series.

    ``only``: the series a caller reads (e.g. :data:`quadmj.metrics.ONLINE_SERIES`, when the
    online metrics are a run's only sink): the controller's derived signals (and ``V_p``)
    outside it are then not computed. Every other series is still there (they cost slices)."""
    plant = setup.plant
    ctrl = setup.controller
    n = rows.shape[0]
    col: dict[str, np.ndarray] = {}
    c = 0
    for key, k in ROW_LAYOUT:
        col[key] = rows[:, c] if k == 1 else rows[:, c : c + k]
        c += k
    # The series in their documented order (quadmj.episode), derived ones in between.
    s: dict[str, np.ndarray] = {key: col[key] for key, _ in ROW_LAYOUT[:4]}  # truth/...
    # bit for bit euler_from_quat of each row (the controller's own conversion)
    s["truth/euler"] = euler_array(col["truth/quaternion"], exact=True)
    for key, _ in ROW_LAYOUT[4:11]:  # reference/... and measurement/...
        s[key] = col[key]
    s["error/position"] = s["truth/position"] - s["reference/position"]
    for key in ("estimator/quaternion", "estimator/gyro_bias", "estimator/innovation"):
        s[key] = col[key]
    s["truth/gyro_bias"] = col["truth/gyro_bias"]
    # The estimate is held between controller ticks: its errors are against the truth of the
    # tick that produced it, carried in the row.
    s.update(
        estimate_errors(
            col["_tick/quaternion"],
            col["estimator/quaternion"],
            col["truth/gyro_bias"],
            col["estimator/gyro_bias"],
        )
    )
    cmd = col["rotor/command"]
    force = col["rotor/force"]
    s["rotor/command"] = cmd
    s["rotor/force"] = force
    vh = plant.vehicle
    s["rotor/speed"] = np.sqrt(np.maximum(force, 0.0) / vh.thrust_factor)
    lo, hi = plant.model.actuator_ctrlrange[0]
    tol = 1e-9 * max(abs(hi), 1.0)
    s["rotor/saturated"] = np.any((cmd <= lo + tol) | (cmd >= hi - tol), axis=1).astype(float)
    for key in ("disturbance/force", "disturbance/torque", "plant/gyroscopic_torque"):
        s[key] = col[key]
    if plant.air is not None:
        c = rows.shape[1] - AIR_WIDTH
        for key, k in AIR_LAYOUT:
            s[key] = rows[:, c : c + k]
            c += k
    if sum(ctrl.signal_sizes) and n:
        c = ROW_WIDTH
        sig: dict[str, np.ndarray] = {}
        for name, size in ctrl.tick_signals():
            sig[name] = rows[:, c] if size == 1 else rows[:, c : c + size]
            c += size
        derived = ctrl.derived_signals
        if only is not None:
            derived = tuple(name for name in derived if f"controller/{name}" in only)
        if derived:
            sub = setup.scenario.control_substeps
            sig.update(_derived_signals(ctrl, sig, n, start, sub, derived))
        for name in ctrl.signal_names:
            if name in sig:  # (a derived signal outside ``only`` is left out)
                s[f"controller/{name}"] = sig[name]
        if "V_p_potential" in sig:
            # V_p (CONTROL_SPEC 4.4) = kinetic part from ground truth + the controller's potential
            de = s["truth/velocity"] - s["reference/velocity"]
            s["controller/V_p"] = 0.5 * np.sum(de**2, axis=1) + s["controller/V_p_potential"]
    return s


@functools.cache
def _takes_names(derive_signals: Callable[..., Any]) -> bool:
    """Whether a controller class's ``derive_signals`` takes the keyword ``names`` (cached per
    implementation)."""
    try:
        return "names" in inspect.signature(derive_signals).parameters
    except (TypeError, ValueError):
        return False


def _derived_signals(
    ctrl: Controller,
    sig: Mapping[str, np.ndarray],
    n: int,
    start: int,
    sub: int,
    names: tuple[str, ...] | None = None,
) -> dict[str, np.ndarray]:
    """The controller's ``derived_signals`` (``names``: those of them; None: all) of n rows
    from its other signals (``derive_signals``, asked for ``names`` where it takes them).

    The signals are held between controller ticks (rows ``0, sub, 2 sub, ...``), so with
    ``sub > 1`` only the chunk's first row and its tick rows are derived, then held.
    """
    wanted = ctrl.derived_signals if names is None else names

    def derive(signals: Mapping[str, np.ndarray]) -> Mapping[str, np.ndarray]:
        if names is not None and _takes_names(type(ctrl).derive_signals):
            return ctrl.derive_signals(signals, names=names)  # type: ignore[call-arg]
        return ctrl.derive_signals(signals)

    if sub > 1 and n > 1:
        first = (-start) % sub
        keep = np.arange(first, n, sub)
        if first:
            keep = np.concatenate([[0], keep])
        hold = np.searchsorted(keep, np.arange(n), side="right") - 1
        derived = derive({k: v[keep] for k, v in sig.items()})
        out = {k: np.asarray(v)[hold] for k, v in derived.items() if k in wanted}
    else:
        out = {k: np.asarray(v) for k, v in derive(sig).items() if k in wanted}
    sizes = dict(zip(ctrl.signal_names, ctrl.signal_sizes, strict=True))
    for name in wanted:
        size = sizes[name]
        want = (n,) if size == 1 else (n, size)
        if name not in out or out[name].shape != want:
            raise ValueError(
                f"controller '{ctrl.name}': derive_signals() must return '{name}' of shape {want}"
            )
    return out


def _episode_meta(setup: Setup) -> dict[str, Any]:
    """The episode's meta known before the run (the run adds its end and metrics)."""
    sc = setup.scenario
    ctrl = setup.controller
    vh = setup.plant.vehicle
    meta: dict[str, Any] = {
        "scenario": sc.to_dict(),
        "seed": sc.seed,
        "controller": ctrl.name,
        "uses_velocity": ctrl.uses_velocity,
        "oracle_channels": list(ctrl.enabled_oracle),
        "velocity_source": ctrl.velocity_source,
        "versions": versions(),
        "timestep": sc.timestep,
        "rotor_speed_limits": [vh.rotor_speed_min, vh.rotor_speed_max],
        "hover_force_n": vh.mass * vh.gravity / 4.0,
        "vehicle_extent_m": vehicle_extent(setup.plant.model),
    }
    warnings = []
    if setup.disturbances.has_wind and setup.plant.air is None:
        warnings.append(
            "disturbances.wind has no effect: the vehicle has no air model (every "
            "plant.aerodynamics term is zero), and wind acts only through it (docs/plant.md, Air)"
        )
    tilt = rotor_tilt(vh)
    if tilt > 0.0:
        warnings.append(
            f"the vehicle's rotor axes are tilted up to {math.degrees(tilt):.3g} deg from its "
            f"body z axis: their sideways force (up to {math.sin(tilt):.3g} of each rotor's "
            "thrust) is not allocated, every controller flies it as an unmodelled disturbance "
            '(docs/vehicles.md, "Tilted rotors")'
        )
    if warnings:
        meta["warnings"] = warnings
    if ctrl.has_barrier:
        g = ctrl.gains
        meta["barrier_widths"] = {"roll": g.get("kb_phi"), "pitch": g.get("kb_theta")}
    return meta


__all__ = [
    "CHUNK_ROWS",
    "EpisodeSink",
    "InitialStateError",
    "Result",
    "RunInterrupted",
    "Sink",
    "Termination",
    "build",
    "record_every",
    "run",
]
