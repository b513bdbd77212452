"""Many runs in one process, advanced together: the batched closed loop (issue 24, part 1).

:func:`run_batch` takes a list of scenarios and returns their :class:`~quadmj.simulate.Result`
in the same order, each equal to ``simulate.run`` of that scenario alone (tests/test_batch.py
holds them equal bit for bit on recorded runs, metrics and series). A batch is formed from
consecutive scenarios of the list (``batch`` at a time), never from a job count, so the
result of a run does not depend on which batch it falls in or on its position in it.

What is batched and what is looped per vehicle (docs/performance.md has the measurements):

* the **stages** of :mod:`quadmj.simulate` are reused per vehicle: :func:`~quadmj.simulate.build`,
  ``_first_state`` and ``_Sinks`` (each run keeps its own plant, its own random streams, its own
  online metrics and, optionally, its own recording), then ``_finish``;
* the **loop** advances every vehicle of the batch by one physics step before any advances by
  two (lockstep). Per step, for each vehicle: reference, sensors, controller on its ticks,
  disturbance, the row; then the physics of every vehicle; then each vehicle's termination.
  A vehicle that stops drops out; the others go on. A full chunk of a vehicle's rows goes to
  its sinks as in the single path;
* the **laws** run as array code over an array group where they have array forms
  (:mod:`quadmj.batch_laws`: the reference once per distinct reference, sensors, estimator,
  ``hierarchical_blf``; vehicles of one branch structure, at least :data:`ARRAY_MIN_GROUP`),
  else in their scalar form, looped per vehicle (the per-vehicle lockstep: a user controller
  needs no batched form);
* the **physics** of an array group is one ``mujoco.batch.Batch`` call per step
  (:class:`quadmj.plant_batch.PlantBatch`: ``step(stage=mjSTAGE_ACC)``, ``mj_step`` then the
  sensors of the new state, bit for bit ``Plant.step``), the commands written through the
  array twin of ``Plant.set_controls`` (:class:`quadmj.plant_batch.RotorArrays`); in the
  per-vehicle lockstep it is ``Plant.set_controls`` and ``Plant.step`` per vehicle.

A run that fails to build (bad input, an initial state outside the barrier) or raises in the
loop (e.g. a controller bug) fails alone: with ``errors="return"`` its slot holds the exception,
the other runs of its batch are unaffected.
"""

from __future__ import annotations

import gc
import math
import struct
import time
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from typing import Any, Literal

import numpy as np

from quadmj.errors import ConfigError
from quadmj.outputs import RunInterrupted
from quadmj.plant import mujoco_warnings
from quadmj.preflight import check_resources
from quadmj.rows import ROW_WIDTH
from quadmj.scenario import Scenario
from quadmj.simulate import (
    CHUNK_ROWS,
    ModelCache,
    Result,
    Termination,
    _End,
    _finish,
    _first_state,
    _FirstState,
    _loop,
    _Sinks,
    build,
    state_termination,
)
from quadmj.types import Oracle

DEFAULT_BATCH = 256
"""The one default batch size: of :func:`run_batch` and :func:`run_many`, and of ``--batch`` on
the sweep, the bench, the tuner and the directory runner (for the seeds of ``statistics:``
verdicts, also ``pytest --quadmj``). The runners group runs by it from the plan
(``quadmj.experiments.engine.batch_groups``, ``quadmj.verdicts.seed_groups``): only runs that
can form array groups (the paper's controller without an oracle) are grouped, a group of fewer
than :data:`ROUTE_MIN_GROUP` runs goes run by run, and inside a batch the runs without array
laws take the single path's loop, so only array groups change the path. The results do not
depend on it (bit-identical), only the speed.

Chosen by measurement (2026-12-20, the project's 2-core machine at load 2-4, interleaved, five
alternations): 100 seeds each of ``noise_mocap`` and ``turbulence`` cut to 3 s (a sweep of 200
runs, ``--jobs 2``) took 22.6, 21.1, 25.2, 30.2, 24.3 s of CPU batched (two array groups of
100) against 25.3, 26.7, 32.2, 30.3, 36.2 s at ``--batch 1`` (wall 12.6-18.9 s against
13.6-20.3 s): about 15 % less CPU, with identical tables. Below about 64 runs an array group
does not beat the single path (docs/performance.md), hence :data:`ROUTE_MIN_GROUP`. Before the
physics went through ``mujoco.batch`` (main at 49c3767) the array path cost 1.14-1.5x the single
path's CPU and the default was 1."""

ROUTE_MIN_GROUP = 64
"""Fewest runs of one kind the runners send out as one batch (``engine.batch_groups``,
``verdicts.seed_groups``); fewer go run by run, spread over the workers. An array group of 64
is about even with the single path, of 100-1024 faster (docs/performance.md)."""

ARRAY_MIN_GROUP = 32
"""Fewest vehicles that run as an array group: below it the numpy calls' fixed cost exceeds
what they save and the vehicles run in the per-vehicle lockstep (docs/performance.md; both
give the same numbers)."""

ROW_BUDGET_BYTES = 256 << 20
"""Row buffers of one batch together (a run's chunk is cut to fit, never below
:data:`MIN_CHUNK_ROWS`): the chunk size changes when the sinks get the rows, never what they
get."""

MIN_CHUNK_ROWS = 1024
"""Fewest rows per chunk in a batch: a chunk's sinks (series, online metrics) cost mostly per
chunk, so shorter chunks cost more per row (measured per vehicle-step on one run: 32 us at 256
rows, 15 us at 1024, under load; docs/performance.md). About 0.8 MB per vehicle."""


def check_batch(value: Any, flag: str = "--batch") -> int:
    """A batch size: an integer >= 1 (1: every run alone, the single path).

    Raises:
      ConfigError: naming ``flag`` and the value (exit 2 on the command lines).
    """
    if isinstance(value, bool) or not isinstance(value, int) or value < 1:
        raise ConfigError(flag, f"expected an integer >= 1 (1 = off), got {value!r}")
    return value


class _Vehicle:
    """One run inside a batch: its stages' objects and the loop's locals of
    :func:`quadmj.simulate._loop` (the same names, the same order of operations)."""

    __slots__ = (
        "check_barrier",
        "cmd",
        "ctrl",
        "d",
        "dist",
        "dist_zero",
        "est",
        "fly2",
        "force",
        "ground",
        "gyro_truth",
        "i_done",
        "index",
        "meas",
        "measure",
        "oracle",
        "oracle_on",
        "out",
        "plant",
        "pos",
        "qpos",
        "qvel",
        "reason",
        "ref",
        "sample",
        "sensordata",
        "setup",
        "sig",
        "start",
        "startup_s",
        "sub",
        "tick_b",
        "tick_q",
        "torque",
        "touchdown",
        "wall_ns",
        "warned",
        "wind_at",
        "wind_on",
    )

    def __init__(self, index: int, setup, first, out: _Sinks, startup_s: float) -> None:
        sc, plant, ctrl = setup.scenario, setup.plant, setup.controller
        self.index = index
        self.setup, self.out, self.plant, self.ctrl = setup, out, plant, ctrl
        self.startup_s = startup_s
        self.d = d = plant.data
        qa, va = plant.qpos_adr, plant.dof_adr
        self.sub = sc.control_substeps
        fly = sc.termination.fly_away_m
        self.fly2 = fly * fly
        self.ground = sc.termination.ground_z
        self.check_barrier = sc.termination.check_barrier and ctrl.has_barrier
        self.dist = setup.disturbances
        self.dist_zero = self.dist.is_zero
        self.touchdown = sc.termination.touchdown
        # wind without an air model does nothing (the result warns: simulate._episode_meta)
        self.wind_on = self.dist.has_wind and plant.air is not None
        self.wind_at = self.dist.sample_wind
        self.oracle_on = bool(ctrl.enabled_oracle)
        self.ref, self.meas, self.oracle = first.ref, first.meas, first.oracle
        self.tick_q, self.tick_b = first.tick_q, first.tick_b
        self.est = ctrl.estimator
        self.gyro_truth = setup.sensors.gyro_bias_getter()
        zero3 = (0.0, 0.0, 0.0)
        self.force = self.torque = zero3
        self.cmd: tuple = (0.0, 0.0, 0.0, 0.0)
        self.sig: tuple = ()
        self.reason: Termination | None = None
        self.sample, self.measure = setup.trajectory.sample, setup.sensors.measure
        self.sensordata = d.sensordata
        self.qpos = d.qpos[qa : qa + 7]
        self.qvel = d.qvel[va : va + 6]
        self.pos = self.qpos.tolist()
        self.start = 0  # the first row of the chunk being filled
        self.warned: list[str] = []
        self.i_done = -1  # the last row recorded
        self.wall_ns = 0  # time spent on this vehicle alone (its laws and its physics)

    def before_physics(self, i: int, dt: float) -> bool:
        """Row i (``simulate._loop``'s steps 1-4); False: the barrier was crossed (stop)."""
        t = i * dt
        pos = self.pos
        ctrl = self.ctrl
        vel = self.qvel.tolist()
        if i:
            self.ref = self.sample(t)
            self.meas = self.measure(i, t, self.sensordata)
        if i % self.sub == 0:
            self.tick_q = (pos[3], pos[4], pos[5], pos[6])
            if self.oracle_on:
                self.oracle = Oracle((vel[0], vel[1], vel[2]), self.tick_q)
            t0 = time.perf_counter_ns()
            self.cmd = ctrl.step(self.meas, self.ref, self.oracle)
            self.out.ticks_ns.append(time.perf_counter_ns() - t0)
            self.sig = ctrl.signals()
            self.tick_b = self.gyro_truth()
        plant = self.plant
        if not self.dist_zero:
            self.force, self.torque = self.dist.sample(t)
            plant.set_disturbance(self.force, self.torque)
        if self.wind_on:  # set_controls applies the air of this wind (Plant.set_air)
            plant.wind = self.wind_at(t)
        cmd = self.cmd
        plant.set_controls(cmd)
        rp, rv, ra, _, ryaw, _ = self.ref
        _, mp, mf, mw = self.meas
        est = self.est
        out = self.out
        out.pack_row(
            out.rows,  # type: ignore[arg-type]  # an ndarray is a writable buffer
            (i - self.start) * out.row_bytes,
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
            *self.tick_b,
            *self.tick_q,
            *cmd,
            *plant.forces,
            *self.force,
            *self.torque,
            *plant.gyro_torque,
            *self.sig,
            *plant.air_row,  # empty without an air model
        )
        self.i_done = i
        if self.check_barrier and ctrl.barrier_crossed():
            self.reason = Termination.BARRIER_CROSSED
            return False
        return True

    def after_physics(self) -> bool:
        """Termination on x_{i+1} (``simulate._loop``'s step 5); False: stop."""
        self.pos = pos = self.qpos.tolist()
        rp = self.ref[0]
        ex, ey, ez = pos[0] - rp[0], pos[1] - rp[1], pos[2] - rp[2]
        e2 = ex * ex + ey * ey + ez * ez
        ground = self.ground
        warned = self.warned
        if (
            warned
            or not (e2 <= self.fly2 and e2 - e2 == 0.0)
            or (ground is not None and (pos[2] < ground or self.d.ncon))
        ):
            stop = state_termination(self.plant, pos, rp, self.fly2, ground, bool(warned))
            if stop is not None:
                if stop is Termination.GROUND_CONTACT and self.touchdown:
                    stop = Termination.TOUCHED_DOWN
                self.reason = stop
                return False
        return True

    def flush_to(self, i: int) -> None:
        """Rows ``start .. i`` to the sinks; the next chunk starts at i + 1."""
        self.out.flush(self.start, i + 1 - self.start)  # (outside the vehicle's loop time)
        self.start = i + 1


@contextmanager
def _no_cyclic_gc() -> Iterator[None]:
    """Python's cyclic garbage collector paused over a lockstep (as ``timeit`` does): the loop
    makes no reference cycles, its garbage goes by reference counting, and a collection would
    walk every object of the batch's runs again and again (measured: 13-27 % of the loop at
    B = 256, docs/performance.md). Restored on exit, as it was."""
    was = gc.isenabled()
    gc.disable()
    try:
        yield
    finally:
        if was:
            gc.enable()


def _lockstep(
    vehicles: list[_Vehicle],
    dt: float,
    interrupt: Callable[[], int | None] | None,
) -> dict[int, BaseException]:
    """Advances the vehicles together to their ends; returns the exceptions of those that raised
    (by vehicle index). Sets each vehicle's ``reason`` (None: it raised)."""
    failed: dict[int, BaseException] = {}
    active = [v for v in vehicles if v.out.n_steps > 0]
    for v in vehicles:
        if v.out.n_steps == 0:
            v.reason = Termination.COMPLETED
    perf = time.perf_counter_ns
    i = 0
    with mujoco_warnings() as warned, _no_cyclic_gc():
        while active:
            stepping: list[_Vehicle] = []
            for v in active:
                t0 = perf()
                try:
                    go = v.before_physics(i, dt)
                except struct.error as exc:
                    failed[v.index] = ValueError(
                        f"step {i}: cannot record the row ({exc}); controller '{v.ctrl.name}' "
                        f"must return {v.out.n_signals} floats from signals() (signal_sizes, see "
                        "tick_signals) and 4 from update()"
                    )
                    go = None
                except Exception as exc:  # this run fails alone
                    failed[v.index] = exc
                    go = None
                v.wall_ns += perf() - t0
                if go:
                    stepping.append(v)
                elif go is False:
                    v.flush_to(i)
            survivors: list[_Vehicle] = []
            for v in stepping:
                t0 = perf()
                n_warned = len(warned)
                v.plant.step()
                if len(warned) > n_warned:  # MuJoCo's warnings of this vehicle's step
                    v.warned.extend(warned[n_warned:])
                    del warned[n_warned:]
                go = v.after_physics()
                v.wall_ns += perf() - t0
                if not go:
                    v.flush_to(i)
                    continue
                if i + 1 == v.out.n_steps:  # the last row: the last chunk
                    v.reason = Termination.COMPLETED
                    v.flush_to(i)
                    continue
                if i + 1 - v.start == v.out.chunk:
                    v.flush_to(i)
                survivors.append(v)
            active = survivors
            i += 1
            if interrupt is not None and i % CHUNK_ROWS == 0 and (signum := interrupt()):
                raise RunInterrupted(signum, i * dt)
    return failed


def _array_key(v: _Vehicle) -> tuple | None:
    """What vehicles must share to run with the array laws (quadmj.batch_laws); None: this
    vehicle's laws have no array form (it runs in the per-vehicle lockstep)."""
    from quadmj.batch_laws import blf_signature, sensor_signature

    blf = blf_signature(v.ctrl)
    sc = v.setup.scenario
    if blf is None or v.plant.air is not None or sc.termination.touchdown:
        return None  # (an air model, wind and touchdown: the per-vehicle lockstep)
    try:
        sens = sensor_signature(sc.sensors, sc.timestep)
    except ValueError:
        return None
    pl = v.plant.layout
    return (blf, sens, (pl.position, pl.accelerometer, pl.gyro), v.out.n_steps, v.out.chunk, v.sub)


def _ref_key(v: _Vehicle) -> Any:
    sc = v.setup.scenario
    try:
        return (repr(sorted(dict(sc.reference).items())), repr(sc.reference_origin))
    except TypeError:
        return ("own", v.index)


def _array_lockstep(
    vehicles: list[_Vehicle], dt: float, interrupt: Callable[[], int | None] | None
) -> dict[int, BaseException]:
    """The lockstep of vehicles that share an :func:`_array_key`: the reference (once per
    distinct reference), the sensors, the estimator, the controller, the rows and the
    termination as array code over the batch; the command write and the physics as array code
    and one native call per step (:class:`_Physics`); the disturbances per disturbed vehicle.
    Every vehicle's rows, order of operations and random draws are those of
    ``simulate._loop``."""

    from quadmj.batch_laws import ArrayEstimator, ArrayHierarchicalBLF, ArraySensors

    B = len(vehicles)
    v0 = vehicles[0]
    n_steps, chunk, sub = v0.out.n_steps, v0.out.chunk, v0.sub
    failed: dict[int, BaseException] = {}
    if n_steps == 0:
        for v in vehicles:
            v.reason = Termination.COMPLETED
        return failed
    scs = [v.setup.scenario for v in vehicles]
    pl = v0.plant.layout
    (pa, pn), (aa, an), (ga, gn) = pl.position, pl.accelerometer, pl.gyro
    sensors = ArraySensors([sc.sensors for sc in scs], [sc.seed for sc in scs], dt, _sig(v0, dt))
    est = ArrayEstimator([v.ctrl.estimator for v in vehicles])
    ctrl = ArrayHierarchicalBLF([v.ctrl for v in vehicles])
    # one trajectory per distinct reference (it is a function of time alone)
    keys: dict[Any, int] = {}
    trajs: list[Any] = []
    inv = []
    for v in vehicles:
        k = _ref_key(v)
        if k not in keys:
            keys[k] = len(trajs)
            trajs.append(v)
        inv.append(keys[k])
    inv_a = np.array(inv)
    n_sig = v0.out.n_signals
    width = ROW_WIDTH + n_sig
    rows3 = np.empty((B, chunk, width))
    for b, v in enumerate(vehicles):
        v.out.rows = rows3[b]
    fly2 = np.array([v.fly2 for v in vehicles])
    ground = np.array([-math.inf if v.ground is None else v.ground for v in vehicles])
    has_ground = np.array([v.ground is not None for v in vehicles])
    any_ground = bool(has_ground.any())
    check_barrier = np.array([v.check_barrier for v in vehicles])
    disturbed = [b for b, v in enumerate(vehicles) if not v.dist_zero]
    active = np.ones(B, dtype=bool)
    F = np.zeros((B, 3))
    T = np.zeros((B, 3))
    cmd = np.zeros((B, 4))
    tick_q = np.zeros((B, 4))
    tick_b = np.zeros((B, 3))
    sig = np.zeros((B, n_sig))
    # the physics: one PlantBatch per MjData layout (one native call each per step)
    phys = _Physics([v.plant for v in vehicles])
    forces = np.zeros((B, 4))  # Plant.forces / gyro_torque of the step, per vehicle
    gyro = np.zeros((B, 3))
    Q = phys.qpos()
    # controller tick times since the last flush, the same for every vehicle still active
    ticks: list[int] = []
    warned_any = np.zeros(B, dtype=bool)
    perf = time.perf_counter_ns
    start = 0
    t_wall = perf()

    def stop(b: int, i: int, why: Termination) -> None:
        v = vehicles[b]
        v.reason = why
        v.i_done = i
        v.start = start
        v.out.ticks_ns.extend(ticks)
        v.flush_to(i)
        phys.sync(b, forces[b], gyro[b])
        active[b] = False

    with mujoco_warnings() as warned, np.errstate(all="ignore"), _no_cyclic_gc(), phys:
        for i in range(n_steps):
            t = i * dt
            Vl = phys.qvel()
            P, A, G = phys.sensors(i == 0, (pa, pn), (aa, an), (ga, gn))
            refs = [w.sample(t) for w in trajs] if i else [w.ref for w in trajs]
            RP = np.array([r[0] for r in refs])[inv_a]
            RV = np.array([r[1] for r in refs])[inv_a]
            RA = np.array([r[2] for r in refs])[inv_a]
            RY = np.array([r[4] for r in refs])[inv_a]
            RYR = np.array([r[5] for r in refs])[inv_a]
            mp, mf, mw = sensors.measure(i, P, A, G)
            if i % sub == 0:
                tick_q = Q[:, 3:7]
                t0 = perf()
                est.update(t, mp, mf, mw)
                cmd = ctrl.update(mp, RP, RA, RY, RYR, est.q, est.rate, active)
                ticks.append((perf() - t0) // max(int(active.sum()), 1))
                sig = ctrl.signals[:, :n_sig]
                tick_b = sensors.gyro_bias
            for b in disturbed:
                if active[b]:
                    force, torque = vehicles[b].dist.sample(t)
                    phys.set_disturbance(b, force, torque)
                    F[b] = force
                    T[b] = torque
            # a vehicle whose controller crossed the barrier records this row and stops
            stop_b = active & check_barrier & ctrl.crossed
            stepping = active & ~stop_b
            # the command (Plant.set_controls as array code), then the physics of every
            # vehicle that does not stop here: one native call per layout
            phys.set_controls(cmd, forces, gyro)
            for b, msgs in phys.step(stepping, warned).items():
                vehicles[b].warned.extend(msgs)
                warned_any[b] = True
            j = i - start
            rows3[:, j, :ROW_WIDTH] = np.concatenate(
                [Q, Vl, RP, RV, RA, RY[:, None], mp, mf, mw, est.q, est.b, est.innovation,
                 tick_b, tick_q, cmd, forces, F, T, gyro],
                axis=1,
            )  # fmt: skip
            if n_sig:
                rows3[:, j, ROW_WIDTH:] = sig
            if stop_b.any():
                for b in np.flatnonzero(stop_b).tolist():
                    stop(b, i, Termination.BARRIER_CROSSED)
            Q = phys.qpos()
            e = Q[:, 0:3] - RP
            e2 = e[:, 0] * e[:, 0] + e[:, 1] * e[:, 1] + e[:, 2] * e[:, 2]
            slow = ~((e2 <= fly2) & (e2 - e2 == 0.0))
            if any_ground:
                slow |= has_ground & ((Q[:, 2] < ground) | (phys.ncon() > 0))
            slow |= warned_any
            slow &= active
            if slow.any():
                for b in np.flatnonzero(slow).tolist():
                    v = vehicles[b]
                    phys.sync(b, forces[b], gyro[b])  # state_termination reads the contacts
                    why = state_termination(
                        v.plant, Q[b, :3].tolist(), RP[b].tolist(), v.fly2, v.ground,
                        bool(v.warned),
                    )  # fmt: skip
                    if why is not None:
                        stop(b, i, why)
            if not active.any():
                break
            if i + 1 == n_steps or i + 1 - start == chunk:
                for b in np.flatnonzero(active).tolist():
                    v = vehicles[b]
                    v.i_done = i
                    v.start = start
                    v.out.ticks_ns.extend(ticks)
                    v.flush_to(i)
                    if i + 1 == n_steps:
                        v.reason = Termination.COMPLETED
                        phys.sync(b, forces[b], gyro[b])
                ticks.clear()
                start = i + 1
                if interrupt is not None and (signum := interrupt()):
                    raise RunInterrupted(signum, start * dt)
    wall = (perf() - t_wall) // B
    for v in vehicles:
        v.wall_ns = wall
    return failed


class _Physics:
    """The physics of an array group: its vehicles split by MjData layout
    (:func:`quadmj.plant_batch.layout_key`), one :class:`~quadmj.plant_batch.PlantBatch` per
    layout, gathered in the group's order (one layout, the usual case: plain views)."""

    def __init__(self, plants: list) -> None:
        from quadmj.plant_batch import PlantBatch, layout_key

        keys: dict[Any, list[int]] = {}
        for b, p in enumerate(plants):
            keys.setdefault(layout_key(p), []).append(b)
        self.parts = [
            (np.array(idx), PlantBatch([plants[b] for b in idx])) for idx in keys.values()
        ]
        self.n = len(plants)
        self.one = len(self.parts) == 1
        self.where = {}  # vehicle -> (its part, its row)
        for part, (idx, _) in enumerate(self.parts):
            for row, b in enumerate(idx.tolist()):
                self.where[b] = (part, row)

    def _gather(self, get, width: int) -> np.ndarray:
        if self.one:
            return get(self.parts[0][1]).copy()
        out = np.empty((self.n, width))
        for idx, pb in self.parts:
            out[idx] = get(pb)
        return out

    def qpos(self) -> np.ndarray:
        return self._gather(lambda pb: pb.qpos, 7)

    def qvel(self) -> np.ndarray:
        return self._gather(lambda pb: pb.qvel, 6)

    def ncon(self) -> np.ndarray:
        if self.one:
            return self.parts[0][1].ncon.copy()
        out = np.empty(self.n, dtype=int)
        for idx, pb in self.parts:
            out[idx] = pb.ncon
        return out

    def sensors(self, first: bool, *blocks: tuple[int, int]) -> list[np.ndarray]:
        """Sensor blocks (address, size) of every vehicle; ``first``: of the initial states."""
        out = []
        for a, n in blocks:
            if first:
                out.append(self._gather(lambda pb, a=a, n=n: pb.sensordata0[:, a : a + n], n))
            else:
                out.append(self._gather(lambda pb, a=a, n=n: pb.sensordata[:, a : a + n], n))
        return out

    def set_controls(self, cmd: np.ndarray, forces: np.ndarray, gyro: np.ndarray) -> None:
        """Writes the commands; fills ``forces`` and ``gyro`` (the rows' columns)."""
        if self.one:
            f, g = self.parts[0][1].set_controls(cmd)
            forces[...] = f
            gyro[...] = g
            return
        for idx, pb in self.parts:
            f, g = pb.set_controls(cmd[idx])
            forces[idx] = f
            gyro[idx] = g

    def step(self, stepping: np.ndarray, warned: list[str]) -> dict[int, list[str]]:
        out: dict[int, list[str]] = {}
        for idx, pb in self.parts:
            rows = stepping if self.one else stepping[idx]
            if rows.all():
                got = pb.step(None, warned)
            elif rows.any():
                got = pb.step(rows, warned)
            else:
                continue
            for row, msgs in got.items():
                out[int(idx[row])] = msgs
        return out

    def set_disturbance(self, b: int, force, torque) -> None:
        part, row = self.where[b]
        self.parts[part][1].set_disturbance(row, force, torque)

    def sync(self, b: int, forces: np.ndarray, gyro: np.ndarray) -> None:
        part, row = self.where[b]
        self.parts[part][1].sync(row, forces, gyro)

    def restore(self) -> None:
        """Every vehicle's own model as it came (``PlantBatch.restore``)."""
        for _, pb in self.parts:
            pb.restore()

    def __enter__(self) -> _Physics:
        return self

    def __exit__(self, *exc: object) -> None:
        self.restore()  # also when the loop raises: the models may serve later runs


def _sig(v: _Vehicle, dt: float) -> tuple:
    from quadmj.batch_laws import sensor_signature

    return sensor_signature(v.setup.scenario.sensors, dt)


def _one_by_one(
    vehicles: list[_Vehicle],
    interrupt: Callable[[], int | None] | None,
    failed: dict[int, BaseException],
) -> dict[int, _End]:
    """The vehicles each alone, one after the other, in the single path's loop
    (``simulate._loop``, on the stages already built for the batch); the ends by vehicle index
    (a vehicle that raised goes into ``failed``)."""
    ends: dict[int, _End] = {}
    for v in vehicles:
        first = _FirstState(v.ref, v.meas, v.oracle, v.tick_q, v.tick_b)
        try:
            ends[v.index] = _loop(v.setup, first, v.out, None, interrupt)
        except RunInterrupted:
            raise
        except Exception as exc:  # this run fails alone
            failed[v.index] = exc
    return ends


def _end(v: _Vehicle) -> _End:
    assert v.reason is not None
    n_rows = v.i_done + 1 if v.out.n_steps else 0
    return _End(v.reason, n_rows, list(v.warned), max(v.wall_ns, 0) / 1e9)


def _run_one_batch(
    scenarios: Sequence[Scenario],
    models: ModelCache | None,
    keep_episode: bool,
    recordings: Sequence[Any] | None,
    run_ids: Sequence[str | None] | None,
    interrupt: Callable[[], int | None] | None,
    chunk_rows: int,
    arrays: bool = True,
    array_min: int = ARRAY_MIN_GROUP,
    lockstep: bool = True,
) -> list[Result | BaseException]:
    slots: list[Result | BaseException | None] = [None] * len(scenarios)
    vehicles: list[_Vehicle] = []
    for k, sc in enumerate(scenarios):
        t_start = time.perf_counter()
        try:
            if keep_episode:
                check_resources([sc], [sc.source_path.name], None, in_memory=True)
            setup = build(sc, models)
            every = 1
            if recordings is not None and recordings[k] is not None:
                from quadmj.simulate import record_every

                every = record_every(sc, getattr(sc, "record_rate", None))
            first = _first_state(setup)
            rec = None if recordings is None else recordings[k]
            width = 8 * (ROW_WIDTH + sum(s for _, s in setup.controller.tick_signals()))
            fit = ROW_BUDGET_BYTES // (width * len(scenarios))
            rows = min(chunk_rows, max(MIN_CHUNK_ROWS, fit))
            run_id = None if run_ids is None else run_ids[k]
            out = _Sinks(setup, rows, keep_episode, rec, every, (), run_id, None)
        except Exception as exc:
            slots[k] = exc
            continue
        vehicles.append(_Vehicle(k, setup, first, out, time.perf_counter() - t_start))
    dts = {v.setup.scenario.timestep for v in vehicles}
    # vehicles of one lockstep share the physics step (their rows are the same instants)
    for dt in sorted(dts):
        group = [v for v in vehicles if v.setup.scenario.timestep == dt]
        by_key: dict[Any, list[_Vehicle]] = {}
        rest: list[_Vehicle] = []
        for v in group:
            key = _array_key(v) if arrays else None
            if key is None:
                rest.append(v)
            else:
                by_key.setdefault(key, []).append(v)
        failed: dict[int, BaseException] = {}
        alone: dict[int, _End] = {}
        for key in [k for k, members in by_key.items() if len(members) < array_min]:
            rest.extend(by_key.pop(key))
        rest.sort(key=lambda v: v.index)
        redo: list[_Vehicle] = []
        try:
            for members in by_key.values():
                try:
                    failed.update(_array_lockstep(members, dt, interrupt))
                except RunInterrupted:
                    raise
                except Exception:
                    # something the array laws do not handle: these runs again, each alone
                    # (the single path), so that the batch never gives other numbers
                    for v in members:
                        v.out.abort()
                    redo.extend(members)
            if rest and lockstep:
                failed.update(_lockstep(rest, dt, interrupt))
            elif rest:
                alone.update(_one_by_one(rest, interrupt, failed))
        except BaseException:
            for v in vehicles:
                if slots[v.index] is None:
                    v.out.abort()
            raise
        for v in group:
            if v in redo:
                continue
            if v.index in failed:
                v.out.abort()
                slots[v.index] = failed[v.index]
                continue
            try:
                end = alone[v.index] if v.index in alone else _end(v)
                slots[v.index] = _finish(v.setup, v.out, end, v.startup_s)
            except Exception as exc:
                v.out.abort()
                slots[v.index] = exc
        for v in redo:
            from quadmj.simulate import run

            k = v.index
            try:
                slots[k] = run(
                    scenarios[k],
                    progress=False,
                    models=models,
                    keep_episode=keep_episode,
                    recording=None if recordings is None else recordings[k],
                    interrupt=interrupt,
                    chunk_rows=chunk_rows,
                    run_id=None if run_ids is None else run_ids[k],
                )
            except RunInterrupted:
                raise
            except Exception as exc:
                slots[k] = exc
    assert all(s is not None for s in slots)
    return slots  # type: ignore[return-value]


def run_batch(
    scenarios: Sequence[Scenario],
    *,
    batch: int = DEFAULT_BATCH,
    models: ModelCache | None = None,
    keep_episode: bool = False,
    recordings: Sequence[Any] | None = None,
    run_ids: Sequence[str | None] | None = None,
    errors: Literal["raise", "return"] = "raise",
    interrupt: Callable[[], int | None] | None = None,
    chunk_rows: int = CHUNK_ROWS,
    arrays: bool = True,
    array_min: int = ARRAY_MIN_GROUP,
    lockstep: bool = True,
) -> list[Any]:
    """Runs many scenarios, ``batch`` at a time advanced together; their results in order.

    Args:
      scenarios: validated scenarios (``quadmj.scenario.load_scenario``), in any mix.
      batch: runs advanced together (>= 1; 1: one after the other, each by ``simulate.run``).
      models: optional cache of compiled models shared by the runs (``simulate.compile_models``);
        None: a cache for this call (every plant compiles once).
      keep_episode: keep every row in each ``Result.episode`` (False, the default: the meta
        only; the metrics never need the rows).
      recordings: optional per-scenario ``.rrd`` paths (None entries: no recording), written
        at each scenario's ``record_rate``.
      run_ids: optional per-scenario ``meta["run_id"]`` (quadmj.outputs).
      errors: ``"raise"``: the first failed run's exception is raised after its batch (the
        results of the batch are lost); ``"return"``: its slot holds the exception.
      interrupt: polled every ``CHUNK_ROWS`` steps; a signal number raises ``RunInterrupted``.
      chunk_rows: rows per chunk handed to a run's sinks.
      arrays: use the array laws (quadmj.batch_laws) where the vehicles allow; False: every
        law in its scalar form, looped per vehicle (the reference the tests compare with).
      array_min: fewest vehicles that share an array group (smaller groups run per vehicle;
        tests set 1 to exercise the array laws on few vehicles).
      lockstep: the runs that form no array group (another controller, an oracle, air, a group
        under ``array_min``): True, advanced together in the per-vehicle lockstep; False, each
        alone in the single path's loop (``simulate._loop``) on the stages built for the batch,
        which is faster per vehicle today (docs/performance.md). The same numbers either way.

    Returns:
      One :class:`~quadmj.simulate.Result` (or, with ``errors="return"``, an exception) per
      scenario, in order, each equal to ``simulate.run`` of that scenario.

    Raises:
      ValueError: ``batch`` is not an integer >= 1, or ``errors`` is unknown.
    """
    try:
        check_batch(batch, "batch")
    except ConfigError as exc:
        raise ValueError(f"batch: {exc.message}") from None
    if errors not in ("raise", "return"):
        raise ValueError(f"errors: expected 'raise' or 'return', got {errors!r}")
    for what, per in (("recordings", recordings), ("run_ids", run_ids)):
        if per is not None and len(per) != len(scenarios):
            raise ValueError(f"{what}: expected one entry per scenario, got {len(per)}")
    cache: ModelCache = {} if models is None else models
    results: list[Any] = []
    for lo in range(0, len(scenarios), batch):
        part = scenarios[lo : lo + batch]
        recs = None if recordings is None else recordings[lo : lo + batch]
        ids = None if run_ids is None else run_ids[lo : lo + batch]
        if batch == 1:  # the single path, exactly
            from quadmj.simulate import run

            out: list[Any] = []
            for k, sc in enumerate(part):
                try:
                    out.append(
                        run(
                            sc,
                            progress=False,
                            models=cache,
                            keep_episode=keep_episode,
                            recording=None if recs is None else recs[k],
                            interrupt=interrupt,
                            run_id=None if ids is None else ids[k],
                            chunk_rows=chunk_rows,
                        )
                    )
                except RunInterrupted:
                    raise
                except Exception as exc:
                    out.append(exc)
        else:
            out = _run_one_batch(
                part,
                cache,
                keep_episode,
                recs,
                ids,
                interrupt,
                chunk_rows,
                arrays,
                array_min,
                lockstep,
            )
        if errors == "raise":
            for r in out:
                if isinstance(r, BaseException):
                    raise r
        results.extend(out)
    return results


def run_many(
    scenarios: Sequence[Scenario],
    *,
    batch: int = DEFAULT_BATCH,
    models: ModelCache | None = None,
    keep_episode: bool = False,
    recordings: Sequence[Any] | None = None,
    run_ids: Sequence[str | None] | None = None,
    errors: Literal["raise", "return"] = "raise",
    interrupt: Callable[[], int | None] | None = None,
) -> list[Any]:
    """Runs a list of scenarios and returns their results, in order: the public entry point
    (``from quadmj.batch import run_many``), as the command lines run them.

    ``batch`` consecutive scenarios at a time are built together; those whose laws have array
    forms and that form a group of at least :data:`ARRAY_MIN_GROUP` advance together as arrays,
    the others run each alone in the single path's loop. Every result equals
    ``quadmj.simulate.run`` of its scenario alone, bit for bit (timing metrics aside), for any
    ``batch``; ``batch=1`` is that single path.

    Example::

        from quadmj.batch import run_many
        from quadmj.scenario import load_scenario

        scenarios = [load_scenario("scenarios/noise_mocap.yaml", [f"seed={s}"]) for s in range(64)]
        results = run_many(scenarios)             # list of quadmj.simulate.Result
        print(sum(r.passed for r in results), "of", len(results), "passed")

    Args:
      scenarios: validated scenarios (:func:`quadmj.scenario.load_scenario`), in any mix.
      batch: scenarios built and advanced together (>= 1; default :data:`DEFAULT_BATCH`).
      models, keep_episode, recordings, run_ids, errors, interrupt: as for :func:`run_batch`.

    Returns:
      One :class:`~quadmj.simulate.Result` per scenario (with ``errors="return"``, the
      exception of a run that failed), in order.

    Raises:
      ValueError: ``batch`` is not an integer >= 1 (naming it), or a bad ``errors``.
    """
    return run_batch(
        scenarios,
        batch=batch,
        models=models,
        keep_episode=keep_episode,
        recordings=recordings,
        run_ids=run_ids,
        errors=errors,
        interrupt=interrupt,
        lockstep=False,
    )


__all__ = [
    "ARRAY_MIN_GROUP",
    "DEFAULT_BATCH",
    "ROUTE_MIN_GROUP",
    "check_batch",
    "run_batch",
    "run_many",
]
