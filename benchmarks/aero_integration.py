# ruff: noqa: E402  (quadmj and the tests' reference are imported after the sys.path setup)
"""Where to compute the aerodynamic wrench inside MuJoCo (AERO_SPEC 6), measured.

Two ways, each against a tight integration of the same equations (``tests/aero_reference.py``:
an implementation independent of quadmj, scipy DOP853 at rtol 1e-10):

  per_step   the wrench of the step's start state, held over the RK4 step (``Plant.set_air``:
             ``qfrc_applied``, one evaluation per physics step; what quadmj does);
  per_stage  the wrench of every RK4 stage, through MuJoCo's passive-force callback
             (``mujoco.set_mjcb_passive``, four Python calls per step; process-global).

The case: the AscTec Hummingbird (``assets/hummingbird.xml``, every aerodynamic term of the file
on, ground effect far from the floor), open loop with four unequal constant thrusts (ideal
motors), from a moving (3.4 m/s), rotating (1.1 rad/s), tilted (0.3 rad) start in a constant wind,
0.6 s, at the vehicle's 1 kHz and at 500 and 250 Hz. Printed per way and step: the largest error
of position, velocity, attitude (quaternion) and body rates along the run, as a fraction of the
aerodynamic effect itself (the largest difference between the reference with and without the
air), and the cost of a physics step (median of 5 runs, interleaved).

Usage::

    python benchmarks/aero_integration.py
"""

from __future__ import annotations

import statistics
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "tests"))
sys.path.insert(0, str(ROOT))

import aero_reference as ref
import mujoco

from quadmj import aero
from quadmj.plant import Plant, compile_spec, load_spec
from quadmj.resources import bundled_vehicles

P0 = np.array([0.0, 0.0, 5.0])
V0 = np.array([3.0, 1.5, -0.5])
OM0 = np.array([0.8, -0.6, 0.4])
_AXIS = np.array([1.0, 0.5, 0.0]) / np.linalg.norm([1.0, 0.5, 0.0])
Q0 = np.concatenate([[np.cos(0.15)], np.sin(0.15) * _AXIS])
WIND = np.array([1.0, -0.5, 0.2])
DURATION = 0.6


def _state(d: mujoco.MjData) -> np.ndarray:
    return np.concatenate([d.qpos[:3], d.qvel[:3], d.qpos[3:7], d.qvel[3:6]])


def _plant(dt: float, gyroscopics: bool) -> Plant:
    spec = load_spec(vehicle=bundled_vehicles()["hummingbird"])
    spec.option.timestep = dt
    if not gyroscopics:
        spec.numeric("rotor_inertia").data = [0.0]
    return Plant(compile_spec(spec))


def run(way: str, dt: float, thrusts: np.ndarray, gyroscopics: bool) -> tuple[np.ndarray, float]:
    """States at every step and the wall time per step [us]."""
    plant = _plant(dt, gyroscopics)
    n = round(DURATION / dt)
    d = plant.data
    wind = tuple(float(x) for x in WIND)
    if way == "per_stage":
        p = plant.air
        assert p is not None
        hubs = plant.vehicle.rotor_positions
        k = plant.vehicle.thrust_factor

        def passive(m: mujoco.MjModel, data: mujoco.MjData) -> None:
            q = data.qpos
            fs = plant.forces
            speeds = [(f / k) ** 0.5 for f in fs]
            quat = (q[3], q[4], q[5], q[6])
            force, torque, _ = aero.body_wrench(
                p,
                hubs,
                quat,
                (q[0], q[1], q[2]),
                tuple(data.qvel[:3]),
                tuple(data.qvel[3:6]),
                wind,
                speeds,
                fs,
            )
            r = np.empty(9)
            mujoco.mju_quat2Mat(r, np.asarray(quat))
            data.qfrc_passive[0:3] += r.reshape(3, 3) @ force
            data.qfrc_passive[3:6] += torque

        mujoco.set_mjcb_passive(passive)
        # (installed before the reset, whose mj_forward then computes the first state's passive
        # force: the first RK4 stage of the first step uses it)
        plant.air = None  # the plant's own per-step wrench stays off
    plant.reset(P0, Q0, V0, OM0, controls=thrusts)
    out = [_state(d)]
    t0 = time.perf_counter()
    try:
        for _ in range(n):
            plant.wind = wind  # (per_step: set_controls applies the air of the step's start)
            plant.set_controls(thrusts)
            plant.step()
            out.append(_state(d))
    finally:
        mujoco.set_mjcb_passive(None)
    return np.array(out), (time.perf_counter() - t0) / n * 1e6


def main() -> None:
    veh = ref.read_vehicle("hummingbird")
    hover = veh.mass * veh.g / 4
    thrusts = np.array([1.1, 0.95, 1.05, 0.9]) * hover
    x0 = np.concatenate([P0, V0, Q0, OM0])
    parts = {
        "position": slice(0, 3),
        "velocity": slice(3, 6),
        "quaternion": slice(6, 10),
        "body rates": slice(10, 13),
    }
    for gyro, dt in ((True, 0.001), (True, 0.002), (True, 0.004), (False, 0.001)):
        v = veh if gyro else replace(veh, ir=0.0)
        n = round(DURATION / dt)
        times = np.arange(n + 1) * dt
        air = ref.integrate(v, x0, thrusts, WIND, times)
        vac = ref.integrate(v.vacuum(), x0, thrusts, WIND, times)
        costs: dict[str, list[float]] = {"per_step": [], "per_stage": []}
        states = {}
        for _ in range(5):
            for way in costs:
                states[way], us = run(way, dt, thrusts, gyro)
                costs[way].append(us)
        what = (
            ""
            if gyro
            else ", rotor inertia 0 (no gyroscopic torque, which the plant holds per step)"
        )
        print(f"dt = {dt * 1e3:g} ms ({n} steps){what}")
        for way in costs:
            errs = []
            for name, sl in parts.items():
                effect = np.max(np.linalg.norm(air[:, sl] - vac[:, sl], axis=1))
                err = np.max(np.linalg.norm(states[way][:, sl] - air[:, sl], axis=1))
                errs.append(f"{name} {err:.2e} ({100 * err / effect:.3f} %)")
            print(f"  {way:9s} {statistics.median(costs[way]):6.1f} us/step; " + ", ".join(errs))
    print("(error: largest along the run; in brackets as a fraction of the aerodynamic effect)")


if __name__ == "__main__":
    main()
