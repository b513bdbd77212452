"""The air (quadmj.aero, Plant.set_air, plant.aerodynamics, disturbances.wind) against
independent truths: closed forms, and tests/aero_reference.py (an implementation of AERO_SPEC 2
and 3 that imports nothing from quadmj, integrated by scipy's DOP853 at rtol 1e-10)."""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import aero_reference as ref
import numpy as np
import pytest
from scipy.optimize import fsolve

from quadmj import aero
from quadmj.errors import ConfigError
from quadmj.plant import (
    Plant,
    aero_params,
    compile_spec,
    load_model,
    load_spec,
    vehicle_params,
)
from quadmj.resources import bundled_vehicles

HB = ref.read_vehicle("hummingbird")
REPO = Path(__file__).resolve().parent.parent


def _plant(vehicle: str = "hummingbird", keep: tuple[str, ...] | None = None, **numerics) -> Plant:
    """The vehicle's plant (ideal motors, its own 1 kHz RK4); ``keep``: the only aerodynamic
    numerics left on (the others set to 0); ``numerics``: values to write."""
    spec = load_spec(vehicle=bundled_vehicles()[vehicle])
    if keep is not None:
        for name in (*aero.AERO_NUMERICS, "rotor_radius"):
            if name not in keep and spec.numeric(name) is not None:
                spec.numeric(name).data = [0.0] * len(spec.numeric(name).data)
    for name, value in numerics.items():
        spec.numeric(name).data = list(np.atleast_1d(value))
    return Plant(compile_spec(spec))


def _state(plant: Plant) -> np.ndarray:
    d = plant.data
    return np.concatenate([d.qpos[:3], d.qvel[:3], d.qpos[3:7], d.qvel[3:6]])


def _open_loop(plant: Plant, x0: np.ndarray, thrusts, wind, n: int) -> np.ndarray:
    plant.reset(x0[0:3], x0[6:10], x0[3:6], x0[10:13], controls=thrusts)
    out = [_state(plant)]
    w = tuple(float(x) for x in wind)
    for _ in range(n):
        plant.wind = w  # held over the step: set_controls applies its air
        plant.set_controls(thrusts)
        plant.step()
        out.append(_state(plant))
    return np.array(out)


# ------------------------------------------------------------------ the model's parts


def test_paper_vehicle_has_no_air():
    assert aero_params(load_model()) is None
    assert Plant(load_model()).air is None


def test_hummingbird_coefficients_come_from_its_mjcf():
    p = Plant.from_file(vehicle=bundled_vehicles()["hummingbird"]).air
    assert p == aero.AeroParams(
        rotor_drag=HB.k_d,
        induced_inflow=HB.k_z,
        translational_lift=HB.k_h,
        flapping=HB.k_flap,
        frame_drag=tuple(HB.c_d),
        rotor_radius=HB.radius,
    )


def test_steady_h_force_at_constant_airspeed():
    # level, not rotating, airspeed (V, 0, 0): every rotor sees u_i = v_a, so the H forces add
    # to (-(sum w_i) k_d V, 0, 0) and their moments cancel on a symmetric vehicle
    p = aero.AeroParams(rotor_drag=1.19e-4)
    hubs = ((0.17, 0, 0), (0, 0.17, 0), (-0.17, 0, 0), (0, -0.17, 0))
    speeds = (470.0, 460.0, 470.0, 460.0)
    f, m, v_a = aero.body_wrench(
        p, hubs, (1.0, 0, 0, 0), (0, 0, 5), (3.0, 0, 0), (0, 0, 0), (0, 0, 0), speeds, (0,) * 4
    )
    assert v_a == (3.0, 0.0, 0.0)
    assert f[0] == pytest.approx(-sum(speeds) * 1.19e-4 * 3.0, rel=1e-15)
    assert f[1] == 0.0 and f[2] == 0.0
    assert m == pytest.approx((0.0, 0.0, 0.0), abs=1e-18)
    # the wind is moving air: still vehicle in a 3 m/s headwind = the same airspeed
    f2, _, _ = aero.body_wrench(
        p, hubs, (1.0, 0, 0, 0), (0, 0, 5), (0, 0, 0), (0, 0, 0), (-3.0, 0, 0), speeds, (0,) * 4
    )
    assert f2 == f


@pytest.mark.parametrize("height_in_radii", [0.1, 0.5, 0.75, 1.0, 2.0, 4.0, -1.0])
def test_ground_effect_ratio(height_in_radii):
    radius = 0.1
    z = max(height_in_radii, 0.5)  # the documented cap: hub height held at >= R/2
    want = 1.0 / (1.0 - (1.0 / (4.0 * z)) ** 2)
    assert aero.ground_effect_ratio(height_in_radii * radius, radius) == pytest.approx(want)
    assert aero.ground_effect_ratio(height_in_radii * radius, radius) <= aero.GROUND_EFFECT_CAP


def test_ground_effect_in_the_plant():
    # level hover with the hubs 1 rotor radius above the floor: each thrust times 16/15
    plant = _plant(keep=("rotor_radius",))
    hover = plant.hover_controls
    plant.reset((0.0, 0.0, HB.radius), (1, 0, 0, 0), controls=hover)
    assert plant.aero_force[2] == pytest.approx(sum(hover) * (16.0 / 15.0 - 1.0), rel=1e-12)
    assert plant.aero_force[:2] == (0.0, 0.0)


def test_flapping_moment_and_translational_lift_closed_forms():
    u = (2.0, -1.0, 0.5)
    assert aero.flapping_moment(400.0, u, 1e-6) == pytest.approx(
        tuple(-1e-6 * 400.0 * c for c in np.cross(u, (0, 0, 1)))
    )
    assert aero.translational_lift(u, 3.39e-3) == pytest.approx(3.39e-3 * 5.0)
    assert aero.frame_drag((3.0, 4.0, 0.0), (0.1, 0.2, 0.3)) == pytest.approx((-1.5, -4.0, 0.0))


# ------------------------------------------------------------------ the sensors see the air


def test_accelerometer_carries_the_rotor_drag():
    # steady level flight at V through still air, rotor drag only: f_x = -(sum w_i) k_d V / m
    plant = _plant(keep=("rotor_drag",))
    hover = plant.hover_controls
    v = 3.0
    plant.reset((0, 0, 5), (1, 0, 0, 0), velocity=(v, 0, 0), controls=hover)
    w = [math.sqrt(f / HB.k) for f in hover]
    acc = plant.data.sensordata[plant.layout.accelerometer[0] :][:3]
    assert acc[0] == pytest.approx(-sum(w) * HB.k_d * v / HB.mass, rel=1e-9)
    assert acc[1] == pytest.approx(0.0, abs=1e-12)
    assert acc[2] == pytest.approx(HB.g, rel=1e-9)


# ------------------------------------------------------------------ closed forms in motion


def test_terminal_velocity_with_frame_drag():
    # rotors stopped, frame drag only, falling: m g = c_Dz v_t^2
    plant = _plant(keep=("frame_drag",))
    plant.reset((0, 0, 2000.0), (1, 0, 0, 0), controls=(0.0,) * 4)
    for _ in range(20000):  # 20 s, about 9 time constants v_t/g
        plant.set_controls((0.0,) * 4)
        plant.step()
    v_t = math.sqrt(HB.mass * HB.g / HB.c_d[2])
    assert plant.data.qvel[2] == pytest.approx(-v_t, rel=1e-6)


def _level_equilibrium(veh: ref.RefVehicle, airspeed: float) -> tuple[float, float]:
    """Pitch theta and the thrust per rotor that hold the vehicle in equilibrium with the air
    moving at ``-airspeed`` along world x relative to it (level flight at ``airspeed`` along x
    in still air, or hovering in that headwind), from the reference's wrench."""

    def residual(x):
        theta, t = x
        q = np.array([math.cos(theta / 2), 0.0, math.sin(theta / 2), 0.0])
        fb, _ = ref.wrench(
            veh,
            np.array([0, 0, 50.0]),
            np.array([airspeed, 0, 0]),
            q,
            np.zeros(3),
            np.full(4, t),
            np.zeros(3),
        )
        fw = ref.rot(q) @ fb - np.array([0, 0, veh.mass * veh.g])
        return [fw[0], fw[2]]

    theta, t = fsolve(residual, [-0.1, veh.mass * veh.g / 4], xtol=1e-14)
    return float(theta), float(t)


def test_steady_tilt_of_level_flight_at_constant_speed():
    # in the equilibrium of the closed form the plant keeps its speed and attitude, open loop
    v = 4.0
    theta, t = _level_equilibrium(HB, v)
    assert 0.1 < theta < 0.3  # nose down (+y) into the flight direction: 0.197 rad at 4 m/s
    plant = _plant(rotor_radius=0.0)
    x0 = np.concatenate(
        [[0, 0, 50.0], [v, 0, 0], [math.cos(theta / 2), 0, math.sin(theta / 2), 0], np.zeros(3)]
    )
    xs = _open_loop(plant, x0, (t,) * 4, (0, 0, 0), 500)
    # (measured 1e-6 m/s after 0.5 s: the equilibrium is not asymptotically stable, and the
    # per-step wrench is first order in the step)
    assert np.abs(xs[-1, 3:6] - [v, 0, 0]).max() < 1e-5
    assert np.abs(xs[-1, 6:10] - x0[6:10]).max() < 1e-5
    # the same numbers without the air would not hold: 0.5 s of the vacuum plant drifts
    vac = _open_loop(_plant(keep=()), x0, (t,) * 4, (0, 0, 0), 500)
    assert np.abs(vac[-1, 3:6] - [v, 0, 0]).max() > 0.5


# ------------------------------------------------------------------ an independent simulator


@pytest.mark.parametrize("case", ["hummingbird", "hummingbird_flapping"])
def test_plant_follows_the_independent_implementation_open_loop(case):
    veh = HB
    numerics = {}
    if case == "hummingbird_flapping":  # the term the Hummingbird's set leaves at 0
        veh = replace(HB, k_flap=2e-6)
        numerics = {"flapping": 2e-6}
    plant = _plant(**numerics)
    axis = np.array([1.0, 0.5, 0.0]) / math.hypot(1.0, 0.5)
    q0 = np.concatenate([[math.cos(0.15)], math.sin(0.15) * axis])  # tilted 0.3 rad
    x0 = np.concatenate([[0, 0, 5.0], [3.0, 1.5, -0.5], q0, [0.8, -0.6, 0.4]])
    hover = veh.mass * veh.g / 4
    thrusts = np.array([1.1, 0.95, 1.05, 0.9]) * hover
    wind = np.array([1.0, -0.5, 0.2])
    n = 600  # 0.6 s at 1 kHz
    times = np.arange(n + 1) * plant.dt
    air = ref.integrate(veh, x0, thrusts, wind, times)
    vac = ref.integrate(veh.vacuum(), x0, thrusts, wind, times)
    mj = _open_loop(plant, x0, tuple(thrusts), wind, n)
    for sl in (slice(0, 3), slice(3, 6), slice(6, 10), slice(10, 13)):
        effect = np.linalg.norm(air[:, sl] - vac[:, sl], axis=1).max()
        err = np.linalg.norm(mj[:, sl] - air[:, sl], axis=1).max()
        assert effect > 0.05
        # acceptance: within 3 % of the aerodynamic effect; measured 0.03-0.1 % (per-step
        # wrench, first order in the step: docs/plant.md, "Air")
        assert err < 0.005 * effect


def test_wind_does_nothing_without_air():
    x0 = np.concatenate([[0, 0, 5.0], [1.0, 0, 0], [1, 0, 0, 0], [0.1, 0, 0]])
    plant = _plant(keep=())
    assert plant.air is None
    still = _open_loop(plant, x0, plant.hover_controls, (0, 0, 0), 200)
    windy = _open_loop(plant, x0, plant.hover_controls, (5, 0, 0), 200)
    assert np.array_equal(still, windy)


# ------------------------------------------------------------------ closed loop in a wind


def _scenario(doc, overrides=()):
    from quadmj.scenario import load_scenario_dict

    return load_scenario_dict(doc, "aero_test.yaml", REPO, overrides)


def test_hovering_in_a_constant_wind_steady_tilt_and_offset():
    from quadmj.simulate import build, run

    wind = 3.0
    doc = {
        "duration": 12.0,
        "plant": {"vehicle": "hummingbird"},
        "initial": {"position": [0.0, 0.0, 2.0]},
        "reference": {"type": "hover"},
        "controller": {"name": "hierarchical_blf"},
        "disturbances": {"wind": [{"type": "constant", "value": [wind, 0.0, 0.0]}]},
    }
    sc = _scenario(doc)
    res = run(sc, keep_episode=True)
    s = res.episode.series
    theta, t = _level_equilibrium(replace(HB, radius=0.0), -wind)  # airspeed -wind along x
    q = s["truth/quaternion"][-1]
    pitch = math.asin(2 * (q[0] * q[2] - q[3] * q[1]))
    assert pitch == pytest.approx(theta, abs=2e-4)
    # the offset where the position law's kp tanh(e) (or Lp tanh(kp e / Lp) with xy_levels)
    # balances the aerodynamic force
    g = build(sc).controller.gains
    qe = np.array([math.cos(theta / 2), 0, math.sin(theta / 2), 0])
    fb, _ = ref.wrench(
        HB.vacuum(), np.zeros(3), np.zeros(3), qe, np.zeros(3), np.full(4, t), np.zeros(3)
    )
    fa, _ = ref.wrench(
        replace(HB, radius=0.0),
        np.zeros(3),
        np.zeros(3),
        qe,
        np.zeros(3),
        np.full(4, t),
        np.array([wind, 0, 0]),
    )
    aero_x = (ref.rot(qe) @ (fa - fb))[0]
    kp = g["kp"][0]
    if g["xy_levels"]:
        lp = g["Lp"]
        e_x = lp / kp * math.atanh(aero_x / (HB.mass * lp))
    else:
        e_x = math.atanh(aero_x / (HB.mass * kp))
    assert e_x > 0.0
    assert s["error/position"][-1, 0] == pytest.approx(e_x, rel=2e-3)
    assert s["aero/force"].shape == (len(s["truth/position"]), 3)
    assert s["disturbance/wind"][-1].tolist() == [wind, 0.0, 0.0]


def test_dryden_wind_is_a_velocity():
    from quadmj.disturbances import build_disturbances

    prof = {
        "type": "turbulence",
        "sigma": [1.0, 1.0, 0.5],
        "length_scale": [5, 5, 2],
        "airspeed": 5.0,
        "mean_wind": [5.0, 0.0, 0.0],
    }
    d = build_disturbances({"wind": [prof]}, 0.01, np.random.default_rng(1))
    assert d.is_zero and d.has_wind
    w = np.array([d.sample_wind(i * 0.01) for i in range(100000)])
    # 1000 s, 1000 correlation times L/V: the mean within 0.2 m/s (about 4 sigma)
    assert w.mean(axis=0) == pytest.approx([5.0, 0.0, 0.0], abs=0.2)
    assert w.std(axis=0) == pytest.approx([1.0, 1.0, 0.5], rel=0.1)
    # the very velocity that the force profile turned into a drag force (coefficient 1)
    f = build_disturbances(
        {"force": [{**prof, "drag_coefficient": 1.0}]}, 0.01, np.random.default_rng(1)
    )
    assert np.array_equal(w[:1000], [f.sample(i * 0.01)[0] for i in range(1000)])


# ------------------------------------------------------------------ scenario keys


@pytest.mark.parametrize(
    ("aerodynamics", "key"),
    [
        ({"rotor_drag": -1e-4}, "plant.aerodynamics.rotor_drag"),
        ({"frame_drag": [0.1, 0.1]}, "plant.aerodynamics.frame_drag"),
        ({"frame_drag": [0.1, -0.1, 0.1]}, "plant.aerodynamics.frame_drag"),
        ({"rotor_dragg": 1e-4}, "plant.aerodynamics"),
        ({"ground_effect": 1}, "plant.aerodynamics.ground_effect"),
        ("on", "plant.aerodynamics"),
    ],
)
def test_bad_aerodynamics_named(aerodynamics, key):
    doc = {
        "plant": {"vehicle": "hummingbird", "aerodynamics": aerodynamics},
        "reference": {"type": "hover"},
        "duration": 1.0,
    }
    with pytest.raises(ConfigError) as info:
        _scenario(doc)
    assert key in str(info.value)
    assert "\n" not in str(info.value)


@pytest.mark.parametrize(
    ("wind", "key"),
    [
        (5.0, "disturbances.wind"),
        ([{"type": "constant", "value": [1, 2]}], "disturbances.wind[0].value"),
        (
            [
                {
                    "type": "turbulence",
                    "sigma": [1, 1, 1],
                    "length_scale": [1, 1, 1],
                    "airspeed": 1,
                    "drag_coefficient": 0.5,
                }
            ],
            "disturbances.wind[0].drag_coefficient",
        ),
        ([{"type": "breeze"}], "disturbances.wind[0].type"),
    ],
)
def test_bad_wind_named(wind, key):
    doc = {
        "plant": {"vehicle": "hummingbird"},
        "reference": {"type": "hover"},
        "duration": 1.0,
        "disturbances": {"wind": wind},
    }
    with pytest.raises(ConfigError) as info:
        _scenario(doc)
    assert key in str(info.value)


def test_aerodynamics_overrides_reach_the_plant_and_round_trip():
    from quadmj.simulate import build

    doc = {
        "plant": {
            "vehicle": "hummingbird",
            "aerodynamics": {
                "rotor_drag": 2e-4,
                "frame_drag": [0.0, 0.0, 0.02],
                "ground_effect": False,
            },
        },
        "reference": {"type": "hover"},
        "duration": 1.0,
    }
    sc = _scenario(doc)
    p = build(sc).plant.air
    assert p == aero.AeroParams(2e-4, HB.k_z, HB.k_h, 0.0, (0.0, 0.0, 0.02), 0.0)
    assert _scenario(sc.to_dict()) == sc
    off = _scenario(doc, ["plant.aerodynamics=off"])
    assert build(off).plant.air is None
    assert off.to_dict()["plant"]["aerodynamics"] == "off"
    assert _scenario(off.to_dict()) == off
    # the paper's scenario documents carry no aerodynamics key (their results stay as they were)
    paper = _scenario({"reference": {"type": "hover"}, "duration": 1.0})
    assert "aerodynamics" not in paper.to_dict()["plant"]


def test_cli_bad_aerodynamics_exits_2_in_one_line(tmp_path):
    import subprocess
    import sys

    path = tmp_path / "bad.yaml"
    path.write_text(
        "plant: {vehicle: hummingbird, aerodynamics: {frame_drag: [1, 2]}}\n"
        "reference: {type: hover}\nduration: 1.0\n"
    )
    out = subprocess.run(
        [sys.executable, "-m", "quadmj.run", str(path), "--out", str(tmp_path / "o")],
        capture_output=True,
        text=True,
        check=False,
    )
    assert out.returncode == 2
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and "plant.aerodynamics.frame_drag" in lines[0]


def test_the_plants_specialised_wrench_is_body_wrench():
    rng = np.random.default_rng(7)
    p = aero.AeroParams(1.2e-4, 2.3e-4, 3.4e-3, 2e-6, (5e-3, 6e-3, 1e-2), 0.1)
    hubs = ((0.17, 0.01, -0.02), (-0.01, 0.17, 0.0), (-0.17, 0.0, 0.01), (0.0, -0.16, 0.0))
    fast = aero.wrench_function(p, hubs)
    for _ in range(50):
        q = rng.normal(size=4)
        q = tuple(q / np.linalg.norm(q))
        pos = (0.0, 0.0, float(rng.uniform(-0.1, 0.6)))  # through the cap and the floor
        v, om, wind = (tuple(rng.normal(scale=3.0, size=3)) for _ in range(3))
        speeds = tuple(rng.uniform(0, 800, size=4))
        thrusts = tuple(HB.k * s * s for s in speeds)
        f, m, v_a = aero.body_wrench(p, hubs, q, pos, v, om, wind, speeds, thrusts)
        got = fast(*q, pos[2], *v, *om, *wind, *speeds, *thrusts)
        np.testing.assert_allclose(got, (*f, *m, *v_a), rtol=1e-12, atol=1e-15)


@pytest.mark.parametrize("touchdown", [True, False])
def test_touching_down_is_the_end_with_termination_touchdown(touchdown):
    from quadmj.simulate import Termination, run

    doc = {
        "duration": 6.0,
        "plant": {"vehicle": "hummingbird"},
        "initial": {"position": [0.0, 0.0, 0.3]},
        "reference": {
            "type": "min_jerk_step",
            "params": {"end": [0.0, 0.0, -0.4], "duration": 3.0},
        },
        "controller": {"name": "hierarchical_blf"},
        "termination": {"touchdown": touchdown},
    }
    sc = _scenario(doc)
    res = run(sc, keep_episode=False)
    want = Termination.TOUCHED_DOWN if touchdown else Termination.GROUND_CONTACT
    assert res.termination is want
    assert res.passed is touchdown
    assert res.metrics["simulated_time_s"] < 3.0
    assert ("touchdown" in sc.to_dict()["termination"]) is touchdown
    assert _scenario(sc.to_dict()) == sc


def _general_form(p, hubs, w, x, y, z, pz, vx, vy, vz, p_, q, r, wx, wy, wz, *rotors):
    """The per-step wrench in its general form, every product computed (zeros included): the
    arithmetic, order and grouping the generated, zero-skipping wrench must reproduce exactly."""
    k_d, k_z, k_h, k_f = p.rotor_drag, p.induced_inflow, p.translational_lift, p.flapping
    ax, ay, az = vx - wx, vy - wy, vz - wz
    r20, r21, r22 = 2.0 * (x * z - w * y), 2.0 * (y * z + w * x), 1.0 - 2.0 * (x * x + y * y)
    vax = (1.0 - 2.0 * (y * y + z * z)) * ax + 2.0 * (x * y + w * z) * ay + r20 * az
    vay = 2.0 * (x * y - w * z) * ax + (1.0 - 2.0 * (x * x + z * z)) * ay + r21 * az
    vaz = 2.0 * (x * z + w * y) * ax + 2.0 * (y * z - w * x) * ay + r22 * az
    fx = fy = fz = mx = my = mz = 0.0
    for (rx, ry, rz), s, t in zip(hubs, rotors[:4], rotors[4:], strict=True):
        ux, uy, uz = vax + q * rz - r * ry, vay + r * rx - p_ * rz, vaz + p_ * ry - q * rx
        gx, gy = -s * k_d * ux, -s * k_d * uy
        gz = k_h * (ux * ux + uy * uy) - s * k_z * uz
        if p.rotor_radius:
            h = pz + r20 * rx + r21 * ry + r22 * rz
            zm = aero.GROUND_EFFECT_MIN_HEIGHT * p.rotor_radius
            a = p.rotor_radius / 4.0 / (h if h > zm else zm)
            gz += (1.0 / (1.0 - a * a) - 1.0) * t
        fx += gx
        fy += gy
        fz += gz
        mx += ry * gz - rz * gy - k_f * s * uy
        my += rz * gx - rx * gz + k_f * s * ux
        mz += rx * gy - ry * gx
    cdx, cdy, cdz = p.frame_drag
    n = math.sqrt(vax * vax + vay * vay + vaz * vaz)
    fx -= n * cdx * vax
    fy -= n * cdy * vay
    fz -= n * cdz * vaz
    return (fx, fy, fz, mx, my, mz, vax, vay, vaz)


def test_the_generated_wrench_skips_zeros_exactly():
    """Leaving out the products with a zero constant (hub coordinates, coefficients) changes
    no bit: random vehicles with zeros, random states with exact zeros, compared as bytes."""
    import struct

    rng = np.random.default_rng(11)

    def some(lo, hi):
        return float(rng.choice([0.0, rng.uniform(lo, hi)]))

    vehicles = []  # every bundled vehicle with an air model, on its own hubs
    for path in bundled_vehicles().values():
        model = load_model(vehicle=path)
        if aero_params(model) is not None:
            vehicles.append((aero_params(model), vehicle_params(model).rotor_positions))
    for _ in range(60):
        p = aero.AeroParams(
            *(some(1e-6, 1e-3) for _ in range(4)), tuple(some(1e-3, 1e-2) for _ in range(3)),
            float(rng.choice([0.0, 0.1])),
        )  # fmt: skip
        vehicles.append((p, [tuple(some(-0.2, 0.2) for _ in range(3)) for _ in range(4)]))
    assert len(vehicles) > 60
    for p, hubs in vehicles:
        fast = aero.wrench_function(p, hubs)
        for _ in range(30):
            q = rng.normal(size=4)
            state = [*(q / np.linalg.norm(q)).tolist(), float(rng.uniform(-0.1, 0.6))]
            state += [some(-3.0, 3.0) for _ in range(9)]
            state += [*rng.uniform(0, 800, 4).tolist(), *rng.uniform(0, 3, 4).tolist()]
            want, got = _general_form(p, hubs, *state), fast(*state)
            assert struct.pack("9d", *got) == struct.pack("9d", *want)
