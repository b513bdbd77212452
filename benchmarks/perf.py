# ruff: noqa: E402  (quadmj is imported after the sys.path fallback below)
"""Where the time of a quadmj run goes, measured against the bare physics step.

One run of this script times, as microseconds per physics step (median over repeats, after a
warm-up), on the scenario given (default ``scenarios/hover_yaw.yaml``, RK4 at 1 kHz):

  a. ``mj_step`` of the scene alone (same compiled model, from the ``hover`` keyframe, ctrl at
     hover): the yardstick every other number is divided by;
  b. the plant step as quadmj does it (``Plant.set_controls`` + ``Plant.step``);
  c. the sensor layer alone (``SensorLayer.measure``): ideal sensors, the scenario's own, and
     four noisy sensors with bias, sample rate and latency;
  d. the scenario's controller alone (``step``, i.e. onboard estimator + ``update``, on the
     measurements and references of a recorded closed-loop run, per tick and per physics step),
     and the onboard estimator's ``update`` alone, per tick;
  e. the reference ``Trajectory.sample`` and the scenario's ``Disturbances.sample``;
  f. recording: ``write_recording`` of the episode (total / N); the in-loop row buffering (one
     row of the step's floats packed into the preallocated buffer, as the run loop does it); the
     post-loop assembly (episode arrays + metrics: ``simulate.run`` minus build and loop);
  g. the whole closed loop: ``simulate.run`` without file output (the loop alone, and everything
     after the build), and with the ``.rrd`` streamed during the run and the metrics JSON
     written as ``python -m quadmj.run`` does; per step, as a ratio to (a) and as a realtime
     factor. The residual "loop minus (b)-(e)" is what the loop costs beyond its parts timed
     alone: buffering, bookkeeping, termination checks, and the parts running slower together
     than alone (shared caches);
  i. the air (issue 21): the loop with every aerodynamic term on (the Hummingbird hovering in a
     steady 5 m/s wind) against the same loop with ``plant.aerodynamics=off`` and the wind's
     steady force as a disturbance (the same tilted hover; target at most 1.15x), against the
     level air-off hover, and the same in a 5 m/s Dryden wind; 40 alternations of 4 s loops, in
     process CPU time (:func:`air_cost`);
  h. the headline ratios, interleaved: the bare step (a), the closed loop alone (g, loop only,
     no episode kept) and the closed loop with recording (the CLI's path after its imports: the
     ``.rrd`` streamed during the run, the metrics written, both renamed into place; the model
     compiled once beforehand) timed one after the other in this process, ``--alternations``
     times (7; 3 with ``--quick``); per alternation the ratios to the bare step, then their median
     and spread, in wall time and in process CPU time of all threads. On a shared machine the
     load drifts; a ratio of timings taken back to back drifts far less than either timing. The
     issue-13 target is the closed loop with recording at most 5x bare in wall time (Rerun
     encodes on background threads, which run beside the loop on a second core); the CPU ratio,
     what a core-hour buys, is printed beside it.

Start-up (importing quadmj and rerun in a fresh interpreter, and compiling the scenario's model)
is reported separately and is not part of any per-step number.

Every number is printed as us/step, as a ratio to (a) and (for whole runs) as a realtime factor,
and written as JSON (``--out``, default ``benchmarks/results.json``). ``--quick`` is a CI smoke
run (a 2 s episode, few repeats; well under 30 s). Nothing here asserts on timings: the numbers
depend on the machine and on what else runs on it. See ``benchmarks/README.md``.

Usage::

    python benchmarks/perf.py [--quick] [--out PATH] [--scenario PATH] [--repeats N]
"""

from __future__ import annotations

import argparse
import contextlib
import gc
import json
import os
import platform
import statistics
import struct
import subprocess
import sys
import tempfile
import time
import types
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path
from typing import Any

REPO = Path(__file__).resolve().parent.parent
try:
    import quadmj
except ImportError:  # running from a checkout without an install
    sys.path.insert(0, str(REPO))
    import quadmj

import mujoco
import numpy as np

from quadmj.outputs import RunOutputs
from quadmj.plant import apply_overrides, compile_spec, load_spec
from quadmj.recording import write_recording
from quadmj.scenario import SensorConfig, SensorsConfig, load_scenario
from quadmj.sensors import SensorLayer
from quadmj.simulate import build, run
from quadmj.trajectories import build_trajectory
from quadmj.types import Measurement

DEFAULT_SCENARIO = REPO / "scenarios" / "hover_yaw.yaml"
DEFAULT_OUT = REPO / "benchmarks" / "results.json"
TARGET_RATIO = 5.0
"""Issue 13: the closed loop with recording at most this many bare RK4 steps (wall, interleaved)."""
QUICK_DURATION_S = 2.0


# ---------------------------------------------------------------------------------------------
# Timing helpers
# ---------------------------------------------------------------------------------------------


def time_per_step(
    body: Callable[[], int], repeats: int, warmup: int = 1, setup: Callable[[], Any] | None = None
) -> dict[str, Any]:
    """Runs ``body`` (which returns how many steps it did) ``warmup + repeats`` times.

    ``setup`` (not timed) runs before each call. Returns the median, minimum and every repeat in
    microseconds per step.
    """
    samples = []
    for k in range(warmup + repeats):
        if setup is not None:
            setup()
        gc.collect()
        t0 = time.perf_counter()
        n = body()
        dt = time.perf_counter() - t0
        if k >= warmup:
            samples.append(dt / n * 1e6)
    return _summary(samples)


def _summary(samples: list[float]) -> dict[str, Any]:
    return {
        "us_per_step": statistics.median(samples),
        "min_us": min(samples),
        "repeats_us": [round(s, 4) for s in samples],
    }


# ---------------------------------------------------------------------------------------------
# The parts
# ---------------------------------------------------------------------------------------------


def bare_step(model: mujoco.MjModel, n: int, repeats: int) -> dict[str, Any]:
    """(a) ``mj_step`` alone, from the hover keyframe with ctrl at hover."""
    data = mujoco.MjData(model)
    key = model.key("hover").id
    step = mujoco.mj_step

    def reset() -> None:
        mujoco.mj_resetDataKeyframe(model, data, key)
        mujoco.mj_forward(model, data)

    def body() -> int:
        for _ in range(n):
            step(model, data)
        return n

    return time_per_step(body, repeats, setup=reset)


def bare_forward(model: mujoco.MjModel, n: int, repeats: int) -> dict[str, Any]:
    """``mj_forward`` alone (for reference: what the sensor refresh after a step costs)."""
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key("hover").id)
    fwd = mujoco.mj_forward

    def body() -> int:
        for _ in range(n):
            fwd(model, data)
        return n

    return time_per_step(body, repeats)


def plant_step(sc, n: int, repeats: int) -> dict[str, Any]:
    """(b) ``Plant.set_controls`` + ``Plant.step`` at hover thrust."""
    setup = build(sc)
    plant = setup.plant
    vh = plant.vehicle
    cmd = (vh.mass * vh.gravity / 4.0,) * 4
    init = sc.initial

    def reset() -> None:
        plant.reset(init.position, setup.initial_quaternion, init.velocity, init.angular_velocity)

    def body() -> int:
        set_controls, step = plant.set_controls, plant.step
        for _ in range(n):
            set_controls(cmd)
            step()
        return n

    return time_per_step(body, repeats, setup=reset)


NOISY = SensorsConfig(
    position=SensorConfig(noise_std=1e-4, bias_walk_std=1e-5, rate=200.0, latency=0.005),
    accelerometer=SensorConfig(noise_std=0.02, bias_initial_std=0.05, bias_walk_std=1e-3),
    gyro=SensorConfig(noise_std=1e-3, bias_initial_std=1e-3, bias_walk_std=1e-4, latency=0.002),
)
"""Every sensor noisy with a bias walk; position with a sample rate; two delayed."""


def sensors(sc, n: int, repeats: int) -> dict[str, dict[str, Any]]:
    """(c) ``SensorLayer.measure`` on the sensordata of the initial state."""
    setup = build(sc)
    plant = setup.plant
    init = sc.initial
    plant.reset(init.position, setup.initial_quaternion, init.velocity, init.angular_velocity)
    sd = plant.data.sensordata
    dt = sc.timestep
    out = {}
    for label, settings in (("ideal", None), ("scenario", sc.sensors), ("noisy", NOISY)):
        holder: dict[str, SensorLayer] = {}

        def fresh(settings=settings, holder=holder) -> None:
            holder["s"] = SensorLayer(plant.layout, settings, dt, np.random.default_rng(0))

        def body(holder=holder) -> int:
            measure = holder["s"].measure
            for i in range(n):
                measure(i, i * dt, sd)
            return n

        out[label] = time_per_step(body, repeats, setup=fresh)
    return out


def controller(sc, episode, repeats: int) -> dict[str, Any]:
    """(d) The controller's ``update`` alone, on the measurements of a recorded run.

    The references are re-sampled from a fresh trajectory at the tick times. Per tick, and per
    physics step (per tick / control substeps).
    """
    rows = list(range(0, len(episode), episode.meta["control_substeps"]))  # the tick rows
    s = episode.series
    cols = [
        s[k][rows].tolist()
        for k in (
            "measurement/position",
            "measurement/specific_force",
            "measurement/angular_rate",
        )
    ]
    dt = sc.timestep
    meas = [
        Measurement(j * dt, tuple(p), tuple(a), tuple(g))
        for j, p, a, g in zip(rows, *cols, strict=True)
    ]
    traj = build_trajectory(dict(sc.reference), sc.reference_origin)
    refs = [traj.sample(j * dt) for j in rows]
    holder: dict[str, Any] = {}

    def fresh() -> None:
        setup = build(sc)
        ctrl = setup.controller
        ctrl.start(meas[0], refs[0], setup.initial_quaternion)
        holder["c"] = ctrl

    def body() -> int:
        step = holder["c"].step
        for m, r in zip(meas, refs, strict=True):
            step(m, r)
        return len(meas)

    per_tick = time_per_step(body, repeats, setup=fresh)
    sub = sc.control_substeps
    per_step = {k: v / sub for k, v in per_tick.items() if k != "repeats_us"}
    per_step["repeats_us"] = [round(v / sub, 4) for v in per_tick["repeats_us"]]
    per_step["per_tick_us"] = per_tick["us_per_step"]
    per_step["ticks"] = len(meas)

    # (d2) the onboard estimator alone (its share of the controller tick above)
    def fresh_estimator() -> None:
        setup = build(sc)
        est = setup.controller.estimator
        est.reset(meas[0], setup.initial_quaternion)
        holder["e"] = est

    def body_estimator() -> int:
        update = holder["e"].update
        for m in meas:
            update(m)
        return len(meas)

    est_tick = time_per_step(body_estimator, repeats, setup=fresh_estimator)
    per_step["estimator_per_tick_us"] = est_tick["us_per_step"]
    return per_step


def reference(sc, n: int, repeats: int) -> dict[str, Any]:
    """(e) ``Trajectory.sample`` at the physics steps of the run."""
    dt = sc.timestep
    holder: dict[str, Any] = {}

    def fresh() -> None:
        holder["t"] = build_trajectory(dict(sc.reference), sc.reference_origin)

    def body() -> int:
        sample = holder["t"].sample
        for i in range(n):
            sample(i * dt)
        return n

    return time_per_step(body, repeats, setup=fresh)


def disturbance(sc, n: int, repeats: int) -> dict[str, Any]:
    """(e) The scenario's ``Disturbances.sample`` (zero, and not called, without disturbances)."""
    holder: dict[str, Any] = {}

    def fresh() -> None:
        holder["d"] = build(sc).disturbances

    def body() -> int:
        dist = holder["d"]
        if not dist.is_zero:
            sample, dt = dist.sample, sc.timestep
            for i in range(n):
                sample(i * dt)
        return n

    return time_per_step(body, repeats, setup=fresh)


def recording(result, repeats: int, tmp: Path) -> dict[str, Any]:
    """(f) ``write_recording`` of the episode, per step (total / N)."""
    n = len(result.episode)
    path = tmp / "perf.rrd"

    def body() -> int:
        write_recording(path, result.episode, result.model)
        return n

    out = time_per_step(body, repeats)
    out["bytes"] = path.stat().st_size
    return out


def row_buffering(sc, n: int, repeats: int) -> dict[str, Any]:
    """(f) The run loop's per-step buffering: one row of the step's floats packed into a
    preallocated float64 array with ``struct.pack_into``, exactly as ``simulate.run`` does it
    (row layout: state, reference, measurement, command, forces, wrench, gyro torque, signals).
    """
    setup = build(sc)
    plant, ctrl, sens, traj = setup.plant, setup.controller, setup.sensors, setup.trajectory
    init = sc.initial
    plant.reset(init.position, setup.initial_quaternion, init.velocity, init.angular_velocity)
    d = plant.data
    ref = traj.sample(0.0)
    meas = sens.measure(0, 0.0, d.sensordata)
    ctrl.start(meas, ref, setup.initial_quaternion)
    cmd = ctrl.step(meas, ref)
    sig = ctrl.signals()
    est = ctrl.estimator
    gyro_truth = sens.gyro_bias_getter()
    plant.set_controls(cmd)
    qa, va = plant.qpos_adr, plant.dof_adr
    pos, vel = d.qpos[qa : qa + 7].tolist(), d.qvel[va : va + 6].tolist()
    force = torque = (0.0, 0.0, 0.0)
    width = 13 + 10 + 9 + 10 + 3 + 4 + 4 + 6 + 3 + len(sig)
    rows = np.empty((n, width))
    pack_row = struct.Struct(f"{width}d").pack_into
    row_bytes = 8 * width

    def body() -> int:
        for i in range(n):
            pack_row(
                rows,
                i * row_bytes,
                *pos,
                *vel,
                *ref.position,
                *ref.velocity,
                *ref.acceleration,
                ref.yaw,
                *meas.position,
                *meas.specific_force,
                *meas.angular_rate,
                *est.quaternion,
                *est.bias,
                *est.innovation,
                *gyro_truth(),
                *cmd,
                *plant.forces,
                *force,
                *torque,
                *plant.gyro_torque,
                *sig,
            )
        return n

    out = time_per_step(body, repeats)
    out["row_width"] = width
    return out


def closed_loop(sc, repeats: int, tmp: Path) -> tuple[dict[str, Any], Any]:
    """(g) ``simulate.run`` without and with file output; returns the numbers and a result.

    "loop" is ``Result.wall_s`` (the physics loop without its sinks); "run" is everything after
    the build with the episode kept in memory (the Python API's default); "with files" is the
    CLI's path: no episode, the ``.rrd`` streamed to a temporary file during the run, then the
    metrics written and both renamed into place (quadmj.outputs).
    """
    loop, whole, post, files = [], [], [], []
    result = None
    for k in range(1 + repeats):
        gc.collect()
        t0 = time.perf_counter()
        result = run(sc, progress=False)
        t1 = time.perf_counter()
        with RunOutputs(tmp, sc.name) as outputs:
            streamed = run(sc, progress=False, keep_episode=False, recording=outputs.rrd_tmp)
            outputs.commit(streamed.to_json())
        t2 = time.perf_counter()
        n = len(result.episode)
        if k == 0:
            continue
        loop.append(result.wall_s / n * 1e6)
        whole.append((t1 - t0 - result.startup_s) / n * 1e6)
        post.append((t1 - t0 - result.startup_s - result.wall_s) / n * 1e6)
        files.append((t2 - t1 - streamed.startup_s) / n * 1e6)
    assert result is not None
    return {
        "loop": _summary(loop),
        "run": _summary(whole),
        "post_loop": _summary(post),
        "run_with_files": _summary(files),
        "steps": len(result.episode),
        "termination": result.termination.value,
    }, result


@contextlib.contextmanager
def _cpu_clock() -> Any:
    """Makes ``simulate.run`` time its loop in process CPU time (all threads) instead of wall
    time: on a shared machine other processes then slow the numbers much less."""
    import quadmj.simulate as simulate

    real = simulate.time
    simulate.time = types.SimpleNamespace(  # type: ignore[assignment]
        perf_counter=time.process_time, perf_counter_ns=time.process_time_ns
    )
    try:
        yield
    finally:
        simulate.time = real


def interleaved(sc, model: mujoco.MjModel, alternations: int, tmp: Path) -> dict[str, Any]:
    """(h) The bare step and the closed loop, alternately, in this process: median ratios.

    Each alternation times, back to back:

    * ``mj_step`` over as many steps as the scenario has (from the ``hover`` keyframe);
    * the loop alone: one ``simulate.run`` without an episode or files (its ``wall_s``: the loop,
      without the per-chunk sinks), its clock switched to process CPU time;
    * the closed loop with recording, as ``python -m quadmj.run`` does it after its imports:
      ``simulate.run`` with the ``.rrd`` streamed to a file during the run, the metrics JSON
      written and both renamed into place (quadmj.outputs), everything included (the run's
      set-up, the writer's blueprint, the read-back check) except compiling the model, which is
      compiled once beforehand as a sweep worker does.

    Every part is timed in both clocks: wall time (what a user waits for; Rerun encodes the file
    on background threads, which run beside the loop on a second core) and process CPU time of
    all threads (what a core-hour buys; other processes on a loaded machine disturb it far less).
    The ratios are per alternation, then the median over the alternations, with its spread. One
    warm-up alternation is not counted.
    """
    from quadmj.simulate import compile_models

    data = mujoco.MjData(model)
    key = model.key("hover").id
    step = mujoco.mj_step
    n = round(sc.duration / sc.timestep)
    models: dict[Any, Any] = {}
    compile_models(sc, models)
    clocks = {"wall": time.perf_counter, "cpu": time.process_time}
    samples: dict[str, list[float]] = {
        k: [] for k in ("bare_wall", "bare_cpu", "loop_cpu", "rec_wall", "rec_cpu")
    }
    for k in range(1 + alternations):
        mujoco.mj_resetDataKeyframe(model, data, key)
        mujoco.mj_forward(model, data)
        gc.collect()
        w0, c0 = clocks["wall"](), clocks["cpu"]()
        for _ in range(n):
            step(model, data)
        bare_w, bare_c = (clocks["wall"]() - w0) / n * 1e6, (clocks["cpu"]() - c0) / n * 1e6
        gc.collect()
        with _cpu_clock():
            result = run(sc, progress=False, keep_episode=False, models=models)
        steps = round(result.metrics["simulated_time_s"] / sc.timestep)
        loop_c = result.wall_s / steps * 1e6
        gc.collect()
        w0, c0 = clocks["wall"](), clocks["cpu"]()
        with RunOutputs(tmp, sc.name) as outputs:
            streamed = run(
                sc, progress=False, keep_episode=False, recording=outputs.rrd_tmp, models=models
            )
            outputs.commit(streamed.to_json())
        rec_w, rec_c = (clocks["wall"]() - w0) / steps * 1e6, (clocks["cpu"]() - c0) / steps * 1e6
        if k == 0:
            continue
        for name, value in zip(samples, (bare_w, bare_c, loop_c, rec_w, rec_c), strict=True):
            samples[name].append(value)

    return {
        "alternations": alternations,
        "us": {k: [round(x, 4) for x in v] for k, v in samples.items()},
        "us_median": {k: statistics.median(v) for k, v in samples.items()},
        "loop_cpu": _paired_ratio(samples["loop_cpu"], samples["bare_cpu"]),
        "recording_wall": _paired_ratio(samples["rec_wall"], samples["bare_wall"]),
        "recording_cpu": _paired_ratio(samples["rec_cpu"], samples["bare_cpu"]),
    }


def _paired_ratio(num: list[float], den: list[float]) -> dict[str, Any]:
    """Per-alternation ratios of two timings taken back to back: median, quartiles, min, max,
    spread, and the ratio of the two fastest (``min_ratio``: load only adds time)."""
    r = [a / b for a, b in zip(num, den, strict=True)]
    med = statistics.median(r)
    return {
        "median": med,
        "quartiles": statistics.quantiles(r, n=4) if len(r) > 1 else [r[0]] * 3,
        "min": min(r),
        "max": max(r),
        "spread_pct": 100.0 * (max(r) - min(r)) / med,
        "per_alternation": [round(x, 4) for x in r],
        "min_ratio": min(num) / min(den),
    }


AIR_OVERRIDES = (
    "plant.vehicle=hummingbird",
    "disturbances.wind=[{type: constant, value: [5.0, 0.0, 0.0]}]",
)
"""(i): the scenario on the Hummingbird, hovering in a steady 5 m/s wind (every air term of its
MJCF on: the airspeed is never zero), against the same with ``plant.aerodynamics=off``."""

AIR_TURBULENT_OVERRIDES = (
    "plant.vehicle=hummingbird",
    "disturbances.wind=[{type: turbulence, sigma: [1.0, 1.0, 0.5], length_scale: [50, 50, 20], "
    "airspeed: 5.0, mean_wind: [5.0, 0.0, 0.0]}]",
)
"""(i), last comparison: the same in a 5 m/s Dryden wind."""

AIR_DURATION_S = 4.0
"""Length of each loop of (i) [s]: many short alternations pair loops that ran within a second
of each other, so that a load that comes and goes over seconds hits both sides of a ratio (with
7 whole 40 s runs the ratios spread from 0.87 to 1.39 on the project's shared machine; with 40
of 4 s their quartiles spread by about 0.1)."""

AIR_ALTERNATIONS = 40
"""Alternations of (i) (``--quick``: 3)."""


def _mean_world_aero_force(result: Any, after_s: float) -> list[float]:
    """The mean aerodynamic force in W [N] of a recorded run, over its rows after ``after_s``."""
    from quadmj.rotations import rotation_from_quat

    s = result.episode.series
    first = round(after_s / result.scenario.timestep)
    f = np.zeros(3)
    rows = range(first, s["aero/force"].shape[0])
    for k in rows:
        r = np.array(rotation_from_quat(s["truth/quaternion"][k].tolist()))
        f += r @ s["aero/force"][k]
    return (f / len(rows)).tolist()


def air_cost(scenario_path: Path, quick: bool, alternations: int) -> dict[str, Any]:
    """(i) The closed loop with every aerodynamic term on, against the same loop with the air
    off, alternately in this process (loop only, process CPU time): median ratios and quartiles.

    Four loops per alternation, back to back:

    * ``air_on``: the air on in a steady wind (:data:`AIR_OVERRIDES`);
    * ``air_off_force``: the air off, with the steady force that wind exerts (the mean
      aerodynamic force in W of a first air-on run, over its second half) as a constant force
      disturbance: the same tilted hover, without the air model;
    * ``air_off``: the air off, nothing else (hover_yaw then never tilts the vehicle);
    * ``air_on_turbulent``: the air on in Dryden turbulence (:data:`AIR_TURBULENT_OVERRIDES`).

    ``ratio`` (the issue's target) is air_on against air_off_force: the same flight with and
    without the air model. ``ratio_level`` is air_on against the level air-off hover, which
    also charges the cost of flying tilted (the laws' and MuJoCo's trigonometry away from
    zero; ``tilt_ratio`` is air_off_force against air_off) to the air; ``ratio_turbulent``
    is the Dryden loop against that level hover (it also charges the wind generator, which the
    air-off loops do not run). Each gives ``min_ratio`` too, the ratio of the fastest loops.
    """
    from quadmj.simulate import compile_models

    extra = [f"duration={QUICK_DURATION_S if quick else AIR_DURATION_S}"]
    on = load_scenario(scenario_path, [*AIR_OVERRIDES, *extra])
    off = [*AIR_OVERRIDES, *extra, "plant.aerodynamics=off"]
    probe = run(on, progress=False, keep_episode=True)
    force = _mean_world_aero_force(probe, 0.5 * probe.metrics["simulated_time_s"])
    steady = "[" + ", ".join(repr(round(c, 6)) for c in force) + "]"
    loops = {
        "air_on_cpu": on,
        "air_off_force_cpu": load_scenario(
            scenario_path, [*off, f"disturbances.force=[{{type: constant, value: {steady}}}]"]
        ),
        "air_off_cpu": load_scenario(scenario_path, off),
        "air_on_turbulent_cpu": load_scenario(scenario_path, [*AIR_TURBULENT_OVERRIDES, *extra]),
    }
    models: dict[Any, Any] = {}
    for sc in loops.values():
        compile_models(sc, models)
    samples: dict[str, list[float]] = {name: [] for name in loops}
    for k in range(1 + alternations):
        for name, sc in loops.items():
            gc.collect()
            with _cpu_clock():
                result = run(sc, progress=False, keep_episode=False, models=models)
            steps = round(result.metrics["simulated_time_s"] / sc.timestep)
            if k:  # the first alternation warms up
                samples[name].append(result.wall_s / steps * 1e6)

    def ratio(num: str, den: str) -> dict[str, Any]:
        return _paired_ratio(samples[num], samples[den])

    return {
        "alternations": alternations,
        "loop_duration_s": on.duration,
        "scenario_overrides": list(AIR_OVERRIDES),
        "turbulent_overrides": list(AIR_TURBULENT_OVERRIDES),
        "steady_force_n": force,
        "us": {k: [round(x, 4) for x in v] for k, v in samples.items()},
        "us_median": {k: statistics.median(v) for k, v in samples.items()},
        "ratio": ratio("air_on_cpu", "air_off_force_cpu"),
        "ratio_level": ratio("air_on_cpu", "air_off_cpu"),
        "tilt_ratio": ratio("air_off_force_cpu", "air_off_cpu"),
        "ratio_turbulent": ratio("air_on_turbulent_cpu", "air_off_cpu"),
        "limit_ratio": AIR_TARGET_RATIO,
    }


AIR_TARGET_RATIO = 1.15
"""Issue 21: the closed loop with every aerodynamic term on, at most 1.15 x the air off."""


STARTUP_SNIPPET = r"""
import json, sys, time
t0 = time.perf_counter()
import quadmj.simulate
t1 = time.perf_counter()
import quadmj.recording, quadmj.run
t2 = time.perf_counter()
from quadmj.scenario import load_scenario
sc = load_scenario(sys.argv[1])
t3 = time.perf_counter()
quadmj.simulate.build(sc)
t4 = time.perf_counter()
print(json.dumps({"import_quadmj_s": t1 - t0, "import_recording_s": t2 - t1,
                  "load_scenario_s": t3 - t2, "build_compile_s": t4 - t3, "total_s": t4 - t0}))
"""


def startup(scenario_path: Path, repeats: int) -> dict[str, Any]:
    """Start-up in fresh interpreters: imports, scenario loading, model compile (build)."""
    env = dict(os.environ)
    # the quadmj this process imported, ahead of whatever PYTHONPATH says
    root = str(Path(quadmj.__file__).resolve().parent.parent)
    env["PYTHONPATH"] = os.pathsep.join(p for p in (root, env.get("PYTHONPATH")) if p)
    runs = []
    for _ in range(repeats):
        out = subprocess.run(
            [sys.executable, "-c", STARTUP_SNIPPET, str(scenario_path)],
            capture_output=True,
            text=True,
            env=env,
            check=True,
        )
        runs.append(json.loads(out.stdout.strip().splitlines()[-1]))
    return {k: statistics.median(r[k] for r in runs) for k in runs[0]}


# ---------------------------------------------------------------------------------------------
# Report
# ---------------------------------------------------------------------------------------------


def model_layout(sc):
    """Where the sensors sit in ``sensordata`` for this scenario's model."""
    return build(sc).plant.layout


def _euler_model(sc) -> mujoco.MjModel:
    spec = load_spec(sc.plant.model, sc.plant.vehicle)
    apply_overrides(spec, replace(sc.plant, integrator="Euler"), sc.timestep)
    return compile_spec(spec)


def measure_all(
    scenario_path: Path, quick: bool, repeats: int | None, alternations: int | None = None
) -> dict[str, Any]:
    overrides = [f"duration={QUICK_DURATION_S}"] if quick else []
    sc = load_scenario(scenario_path, overrides)
    reps = repeats or (3 if quick else 7)
    reps_slow = repeats or (2 if quick else 5)  # whole runs and recordings
    n_steps = round(sc.duration / sc.timestep)
    n_micro = 2000 if quick else 20000
    model = build(sc).plant.model

    with tempfile.TemporaryDirectory() as tmpdir:
        tmp = Path(tmpdir)
        loop, result = closed_loop(sc, reps_slow, tmp)
        parts: dict[str, Any] = {}
        parts["a_bare_mj_step"] = bare_step(model, n_micro, reps)
        parts["b_plant_step"] = plant_step(sc, n_micro, reps)
        for label, r in sensors(sc, n_micro, reps).items():
            parts[f"c_sensors_{label}"] = r
        parts["d_controller"] = controller(sc, result.episode, reps)
        parts["e_reference_sample"] = reference(sc, n_micro, reps)
        parts["e_disturbance_sample"] = disturbance(sc, n_micro, reps)
        parts["f_write_recording"] = recording(result, reps_slow, tmp)
        parts["f_in_loop_row_buffering"] = row_buffering(sc, n_micro, reps)
        parts["f_post_loop_assembly"] = loop["post_loop"]
        parts["g_closed_loop_loop_only"] = loop["loop"]
        parts["g_closed_loop_run"] = loop["run"]
        parts["g_closed_loop_with_files"] = loop["run_with_files"]
        info = {
            "bare_mj_step_euler": bare_step(_euler_model(sc), n_micro, reps),
            "bare_mj_forward": bare_forward(model, n_micro, reps),
        }
        inter = interleaved(sc, model, alternations or (3 if quick else 7), tmp)
        air = air_cost(scenario_path, quick, 3 if quick else AIR_ALTERNATIONS)
    # What the loop spends beyond the parts (b)-(e) timed on their own: row buffering,
    # termination checks, tick bookkeeping, the loop itself, and the parts running slower in the
    # loop than alone (caches shared with MuJoCo and with each other).
    ideal = SensorLayer(model_layout(sc), sc.sensors, sc.timestep, np.random.default_rng()).ideal
    accounted = (
        parts["b_plant_step"]["us_per_step"]
        + parts["c_sensors_ideal" if ideal else "c_sensors_scenario"]["us_per_step"]
        + parts["d_controller"]["us_per_step"]
        + parts["e_reference_sample"]["us_per_step"]
        + parts["e_disturbance_sample"]["us_per_step"]
    )
    residual = parts["g_closed_loop_loop_only"]["us_per_step"] - accounted
    parts["g_loop_residual"] = {"us_per_step": residual}
    bare = parts["a_bare_mj_step"]["us_per_step"]
    for key, p in list(parts.items()) + list(info.items()):
        p["ratio_to_bare"] = p["us_per_step"] / bare
        if key in WHOLE_STEPS:  # simulated time / wall time
            p["realtime_factor"] = sc.timestep * 1e6 / p["us_per_step"]
    return {
        "scenario": sc.name,
        "quick": quick,
        "steps": n_steps,
        "timestep_s": sc.timestep,
        "integrator": sc.plant.integrator,
        "control_substeps": sc.control_substeps,
        "repeats": reps,
        "repeats_whole_runs": reps_slow,
        "termination": loop["termination"],
        "parts": parts,
        "info": info,
        "interleaved": inter,
        "air": air,
        "startup": startup(scenario_path, 1 if quick else 3),
        "target": {
            "closed_loop_with_recording_ratio_wall": inter["recording_wall"]["median"],
            "closed_loop_with_recording_ratio_cpu": inter["recording_cpu"]["median"],
            "limit_ratio": TARGET_RATIO,
        },
        "machine": {
            "python": sys.version.split()[0],
            "platform": platform.platform(),
            "processor": platform.processor() or platform.machine(),
            "cpu_count": os.cpu_count(),
            "mujoco": mujoco.__version__,
            "numpy": np.__version__,
        },
        "unix_time": time.time(),
    }


WHOLE_STEPS = frozenset(
    {
        "a_bare_mj_step",
        "b_plant_step",
        "g_closed_loop_loop_only",
        "g_closed_loop_run",
        "g_closed_loop_with_files",
        "bare_mj_step_euler",
    }
)
"""The numbers that are a whole physics step (they get a realtime factor)."""

LABELS = {
    "a_bare_mj_step": "(a) bare mj_step",
    "b_plant_step": "(b) plant step (set_controls + step)",
    "c_sensors_ideal": "(c) sensors, ideal",
    "c_sensors_scenario": "(c) sensors, the scenario's",
    "c_sensors_noisy": "(c) sensors, noisy + rate + latency",
    "d_controller": "(d) controller update (per step)",
    "e_reference_sample": "(e) reference sample()",
    "e_disturbance_sample": "(e) disturbance sample()",
    "f_write_recording": "(f) write_recording (total/N)",
    "f_in_loop_row_buffering": "(f) in-loop row buffering",
    "f_post_loop_assembly": "(f) post-loop episode + metrics",
    "g_loop_residual": "(g) loop minus (b)-(e) (residual)",
    "g_closed_loop_loop_only": "(g) closed loop, run loop only",
    "g_closed_loop_run": "(g) closed loop, simulate.run (no start-up)",
    "g_closed_loop_with_files": "(g) closed loop, streamed .rrd + metrics",
}


def report(res: dict[str, Any]) -> str:
    lines = [
        f"quadmj perf: scenario {res['scenario']}, {res['steps']} steps of "
        f"{res['timestep_s'] * 1e3:g} ms, {res['integrator']}, control every "
        f"{res['control_substeps']} step(s){' (quick)' if res['quick'] else ''}",
        f"{'part':<42} {'us/step':>9} {'x bare':>8} {'realtime':>9}",
    ]
    lines.append("-" * len(lines[-1]))
    for key, label in LABELS.items():
        p = res["parts"][key]
        rtf = p.get("realtime_factor")
        rtf_s = f"{rtf:9.1f}" if rtf is not None else ""
        lines.append(f"{label:<42} {p['us_per_step']:9.2f} {p['ratio_to_bare']:8.2f} {rtf_s:>9}")
    d = res["parts"]["d_controller"]
    lines.append(f"{'    controller per tick':<42} {d['per_tick_us']:9.2f}")
    lines.append(
        f"{'    of which onboard estimator per tick':<42} {d['estimator_per_tick_us']:9.2f}"
    )
    for key, label in (
        ("bare_mj_step_euler", "bare mj_step, Euler"),
        ("bare_mj_forward", "bare mj_forward"),
    ):
        p = res["info"][key]
        lines.append(f"{'(info) ' + label:<42} {p['us_per_step']:9.2f} {p['ratio_to_bare']:8.2f}")
    s = res["startup"]
    lines.append(
        "start-up (fresh interpreter, not per step): "
        f"import quadmj.simulate {s['import_quadmj_s'] * 1e3:.0f} ms, "
        f"+ recording/rerun {s['import_recording_s'] * 1e3:.0f} ms, "
        f"load scenario {s['load_scenario_s'] * 1e3:.0f} ms, "
        f"build + compile {s['build_compile_s'] * 1e3:.0f} ms"
    )
    h = res["interleaved"]
    us = h["us_median"]

    def line(label: str, r: dict[str, Any], num: str, den: str) -> str:
        return (
            f"{label} = {r['median']:.3f} (median; min {r['min']:.3f}, max {r['max']:.3f}, "
            f"spread {r['spread_pct']:.1f} %); {us[num]:.2f} / {us[den]:.2f} us/step"
        )

    lines.append(
        f"(h) interleaved, {h['alternations']} alternations of bare / loop / recorded run:"
    )
    lines.append(line("    loop only / bare, CPU time", h["loop_cpu"], "loop_cpu", "bare_cpu"))
    lines.append(
        line(
            "    closed loop with recording / bare, wall",
            h["recording_wall"],
            "rec_wall",
            "bare_wall",
        )
    )
    lines.append(
        line(
            "    closed loop with recording / bare, CPU", h["recording_cpu"], "rec_cpu", "bare_cpu"
        )
    )
    a = res["air"]
    air_us = a["us_median"]
    lines.append(
        f"(i) air, {a['alternations']} alternations of {a['loop_duration_s']:g} s loops, the "
        "Hummingbird hovering; loop / loop, CPU, median (quartiles; of the fastest loops):"
    )
    fx, fy, fz = a["steady_force_n"]
    for key, label, num, den in (
        ("ratio", f"steady 5 m/s wind / air off + its force ({fx:.3f}, {fy:.3f}, {fz:.3f}) N",
         "air_on_cpu", "air_off_force_cpu"),
        ("ratio_level", "steady 5 m/s wind / air off, level", "air_on_cpu", "air_off_cpu"),
        ("tilt_ratio", "air off + the force / air off, level", "air_off_force_cpu",
         "air_off_cpu"),
        ("ratio_turbulent", "5 m/s Dryden wind / air off, level", "air_on_turbulent_cpu",
         "air_off_cpu"),
    ):  # fmt: skip
        ar = a[key]
        q1, _, q3 = ar["quartiles"]
        lines.append(
            f"    {label} = {ar['median']:.3f} ({q1:.3f}-{q3:.3f}; {ar['min_ratio']:.3f}); "
            f"{air_us[num]:.2f} / {air_us[den]:.2f} us/step"
            + (f" (target <= {a['limit_ratio']:g} x)" if key == "ratio" else "")
        )
    tgt = res["target"]
    lines.append(
        f"closed loop with recording = {tgt['closed_loop_with_recording_ratio_wall']:.2f} x the "
        f"bare {res['integrator']} step in wall time, "
        f"{tgt['closed_loop_with_recording_ratio_cpu']:.2f} x in CPU time of all threads "
        f"(target <= {tgt['limit_ratio']:g} x in wall time; informational, not asserted)"
    )
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--quick", action="store_true", help="CI smoke run: short episode, few repeats")
    p.add_argument("--out", type=Path, default=DEFAULT_OUT, help="JSON output path")
    p.add_argument("--scenario", type=Path, default=DEFAULT_SCENARIO, help="scenario YAML")
    p.add_argument("--repeats", type=int, default=None, help="timed repeats per part")
    p.add_argument(
        "--alternations", type=int, default=None, help="bare/loop alternations for (h) (7)"
    )
    args = p.parse_args(argv)
    res = measure_all(args.scenario, args.quick, args.repeats, args.alternations)
    print(report(res))
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(res, indent=2, allow_nan=False) + "\n")
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
