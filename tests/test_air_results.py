"""docs/make_air_results.py's closed forms (the steady tilt of hovering in a wind or of level
flight, from AERO_SPEC 2) against tests/aero_reference.py, the independent implementation that
imports nothing from quadmj, solved by scipy; and its offsets against the position laws."""

from __future__ import annotations

import importlib.util
import math
from dataclasses import replace
from pathlib import Path

import aero_reference as ref
import numpy as np
import pytest
from scipy.optimize import fsolve

REPO = Path(__file__).resolve().parent.parent


def _script():
    spec = importlib.util.spec_from_file_location(
        "make_air_results", REPO / "docs" / "make_air_results.py"
    )
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _reference_equilibrium(veh: ref.RefVehicle, air_x: float) -> tuple[float, float]:
    def residual(x):
        theta, t = x
        q = np.array([math.cos(theta / 2), 0.0, math.sin(theta / 2), 0.0])
        fb, _ = ref.wrench(veh, np.array([0, 0, 50.0]), np.array([air_x, 0, 0]), q, np.zeros(3),
                           np.full(4, t), np.zeros(3))  # fmt: skip
        fw = ref.rot(q) @ fb - np.array([0, 0, veh.mass * veh.g])
        return [fw[0], fw[2]]

    theta, t = fsolve(residual, [-0.1, veh.mass * veh.g / 4], xtol=1e-14)
    return float(theta), float(t)


@pytest.mark.parametrize("vehicle", ["hummingbird", "crazyflie", "px4_quadx"])
@pytest.mark.parametrize("air_x", [-5.0, 3.0])  # hovering in a 5 m/s wind; flying at 3 m/s
def test_equilibrium_is_the_independent_one(vehicle, air_x):
    m = _script()
    veh = replace(ref.read_vehicle(vehicle), radius=0.0)  # no ground effect (the runs: 20 m up)
    theta, t = m.equilibrium(m._vehicle(vehicle), air_x)
    theta_ref, t_ref = _reference_equilibrium(veh, air_x)
    assert abs(theta_ref) > 5e-3  # the air tilts every one of them
    assert theta == pytest.approx(theta_ref, abs=1e-10)
    assert t == pytest.approx(t_ref, rel=1e-10)


def test_steady_offsets_follow_the_position_laws():
    m = _script()
    veh = m._vehicle("hummingbird")
    theta, t = m.equilibrium(veh, -m.WIND)
    a_x = float(m._aero_world(veh, theta, t, -m.WIND)[0])
    assert a_x > 0.0  # the wind pushes along +x
    kp = veh["gains"]["paper"]["kp"][0]
    e = m.steady_offset(veh, "paper", theta, t)
    assert veh["mass"] * kp * math.tanh(e) == pytest.approx(a_x, rel=1e-12)
    e_lee = m.steady_offset(veh, "lee_oracle", theta, t)
    assert veh["mass"] * veh["gains"]["lee_oracle"]["kx"][0] * e_lee == pytest.approx(
        a_x, rel=1e-12
    )
