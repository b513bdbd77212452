"""Vehicles: the library, composition into the scene, geometry from the model, refusals.

Independent truths: MuJoCo's own actuator wrench (qfrc_actuator) for the mixing matrix, m g for
hover, the earlier ``<include>`` scene for the composed paper model, and the gyroscopic torque
written out per rotor from the spin signs.
"""

from __future__ import annotations

import math
import re
import subprocess
import sys
from pathlib import Path

import mujoco
import numpy as np
import pytest

from quadmj import resources
from quadmj.allocation import Allocator, allocate, allocator, is_paper_layout, mixing
from quadmj.controllers.base import VehicleParams
from quadmj.errors import ConfigError
from quadmj.plant import (
    ModelError,
    Plant,
    apply_overrides,
    compile_spec,
    load_model,
    load_spec,
    vehicle_params,
)
from quadmj.scenario import load_scenario

REPO = Path(__file__).resolve().parent.parent
PAPER_FILE = REPO / "assets" / "quadrotor.xml"
HOVER = REPO / "scenarios" / "hover_yaw.yaml"


def _with_sites(tmp_path: Path, name: str, sites: dict[str, str], gears=None) -> Path:
    """A copy of the paper's vehicle with other rotor hubs (and yaw-gear signs)."""
    text = PAPER_FILE.read_text()
    for site, pos in sites.items():
        text, n = re.subn(
            rf'<site name="{site}" pos="[^"]*"/>', f'<site name="{site}" {pos}/>', text
        )
        assert n == 1
    if gears:
        for i, sign in enumerate(gears, start=1):
            text, n = re.subn(
                rf'(<general name="thrust{i}" [^>]*gear="0 0 1 0 0 )-?([0-9.]+)"',
                rf'\g<1>{"-" if sign < 0 else ""}\g<2>"',
                text,
            )
            assert n == 1
    path = tmp_path / f"{name}.xml"
    path.write_text(text.replace('model="quadrotor"', f'model="{name}"'))
    return path


@pytest.fixture(scope="module")
def own_vehicles(tmp_path_factory) -> dict[str, Path]:
    """Vehicle files a user could write: an X layout, and an asymmetric one with tilted rotors."""
    tmp = tmp_path_factory.mktemp("vehicles")
    d = 0.2125 / math.sqrt(2.0)
    x = _with_sites(
        tmp,
        "xquad",
        {
            "r1": f'pos="{d} {-d} 0"',  # front right, clockwise
            "r2": f'pos="{-d} {-d} 0"',  # rear right, counter-clockwise
            "r3": f'pos="{-d} {d} 0"',  # rear left, clockwise
            "r4": f'pos="{d} {d} 0"',  # front left, counter-clockwise
        },
    )
    odd = _with_sites(
        tmp,
        "odd",
        {
            "r1": 'pos="0.02 -0.2 0.01" euler="0.05 0 0"',
            "r2": 'pos="-0.24 -0.03 0" euler="0 -0.04 0"',
            "r3": 'pos="0.01 0.23 0.02"',
            "r4": 'pos="0.19 0.02 0" euler="0.02 0.03 0"',
        },
        gears=(-1, 1, -1, 1),  # r1 and r3 counter-clockwise now, r2 and r4 clockwise
    )
    return {"xquad": x, "odd": odd}


def _all_vehicles(own: dict[str, Path]) -> dict[str, Path]:
    return {**resources.bundled_vehicles(), **own}


def _wrench(model: mujoco.MjModel, ctrl) -> np.ndarray:
    """(T, tau_x, tau_y, tau_z) the actuators apply at identity attitude, from qfrc_actuator."""
    d = mujoco.MjData(model)
    q = model.jnt_qposadr[model.body_jntadr[Plant(model).body_id]]
    d.qpos[q : q + 7] = [0, 0, 3, 1, 0, 0, 0]
    d.ctrl[:4] = ctrl
    mujoco.mj_forward(model, d)
    v = model.jnt_dofadr[model.body_jntadr[Plant(model).body_id]]
    f = d.qfrc_actuator[v : v + 6]
    return np.array([f[2], f[3], f[4], f[5]])


def test_bundled_vehicles_name_the_paper_and_every_other_asset():
    bundled = resources.bundled_vehicles()
    assert bundled["paper"] == resources.asset_path("quadrotor.xml") == resources.default_vehicle()
    others = {p.stem for p in (REPO / "assets").glob("*.xml")} - {"scene", "quadrotor"}
    assert set(bundled) == {"paper"} | others
    assert list(bundled) == sorted(bundled)
    assert all(p.is_file() for p in bundled.values())


def test_the_composed_paper_scene_is_the_included_one_array_for_array(tmp_path):
    """The shipped scene + attached paper vehicle == the former scene that <include>-d it."""
    text = (REPO / "assets" / "scene.xml").read_text()
    old = text.replace(
        '<mujoco model="quadrotor scene">',
        f'<mujoco model="quadrotor scene">\n  <include file="{PAPER_FILE}"/>',
    )
    (tmp_path / "old.xml").write_text(old)
    want = mujoco.MjModel.from_xml_path(str(tmp_path / "old.xml"))
    got = load_model()
    compared = 0
    for name in dir(want):
        a = getattr(want, name)
        if name.startswith("_") or not isinstance(a, np.ndarray):
            continue
        b = getattr(got, name)
        assert a.shape == b.shape and np.array_equal(a, b, equal_nan=True), name
        compared += 1
    assert compared > 100
    assert got.opt.timestep == want.opt.timestep and got.opt.integrator == want.opt.integrator
    for field in ("gravity", "wind", "magnetic", "density", "viscosity"):
        assert np.array_equal(getattr(got.opt, field), getattr(want.opt, field)), field


@pytest.mark.parametrize("name", ["bundled", "own"])
def test_each_vehicle_mixing_matrix_is_mujocos_actuator_wrench(name, own_vehicles):
    vehicles = resources.bundled_vehicles() if name == "bundled" else own_vehicles
    for vname, path in vehicles.items():
        model = load_model(vehicle=path)
        vh = vehicle_params(model)
        m = mixing(vh)
        gain = float(model.actuator_gainprm[0, 0])
        half = 0.5 * float(model.actuator_ctrlrange[0, 1])  # inside the limits: not clipped
        for i in range(4):
            ctrl = np.zeros(4)
            ctrl[i] = half
            got = _wrench(model, ctrl) / (half * gain)  # per newton of thrust on rotor i
            np.testing.assert_allclose(m[:, i], got, rtol=1e-12, atol=1e-12, err_msg=vname)


def test_hover_thrust_is_m_g_on_every_vehicle_and_holds_it(own_vehicles):
    for name, path in _all_vehicles(own_vehicles).items():
        model = load_model(vehicle=path)
        plant = Plant(model)
        vh = plant.vehicle
        wrench = _wrench(model, plant.hover_controls)
        mg = vh.mass * vh.gravity
        np.testing.assert_allclose(wrench, [mg, 0, 0, 0], rtol=0, atol=1e-12 * mg, err_msg=name)
        if any(a != (0.0, 0.0, 1.0) for a in vh.rotor_axes):
            continue  # tilted rotors push sideways too: the 4x4 allocation leaves that alone
        # in vacuum (the air model's ground effect is 3.5e-6 of the thrust at 3 m on the
        # Crazyflie: tests/test_aero.py checks it)
        plant.air = None
        plant.reset((0.0, 0.0, 3.0), (1.0, 0.0, 0.0, 0.0))
        for _ in range(500):
            plant.set_controls(plant.hover_controls)
            plant.step()
        assert np.abs(plant.data.qpos[:3] - [0, 0, 3]).max() < 1e-6, name


def test_allocation_inverts_each_mixing_matrix_exactly_inside_the_limits(own_vehicles):
    rng = np.random.default_rng(7)
    for name, path in _all_vehicles(own_vehicles).items():
        vh = vehicle_params(load_model(vehicle=path))
        alloc = allocator(vh)
        m = mixing(vh)
        lo, hi = vh.force_min, vh.force_max
        inside = 0
        for _ in range(200):
            f = rng.uniform(lo + 0.05 * (hi - lo), lo + 0.6 * (hi - lo), 4)
            want = m @ f
            forces, raw, sat = alloc(*want)
            assert not sat, name
            np.testing.assert_allclose(forces, f, rtol=1e-12, atol=1e-12 * hi, err_msg=name)
            np.testing.assert_allclose(m @ np.array(forces), want, rtol=1e-12, atol=1e-12 * hi)
            assert forces == raw
            inside += 1
        assert inside == 200


def test_saturation_keeps_thrust_then_tilt_then_yaw_on_a_general_layout(own_vehicles):
    for name, path in own_vehicles.items():
        vh = vehicle_params(load_model(vehicle=path))
        alloc = Allocator(mixing(vh), vh.force_min, vh.force_max)
        m = alloc.matrix
        t = vh.mass * vh.gravity
        # a yaw demand far beyond the limits: thrust and tilt kept, yaw reduced
        forces, raw, sat = alloc(t, 0.3, -0.2, 50.0)
        assert sat and (min(raw) < vh.force_min or max(raw) > vh.force_max)
        got = m @ np.array(forces)
        assert min(forces) >= vh.force_min and max(forces) <= vh.force_max
        np.testing.assert_allclose(got[:3], [t, 0.3, -0.2], rtol=1e-9, atol=1e-9, err_msg=name)
        assert 0.0 < got[3] < 50.0
        # a tilt demand beyond the limits: thrust kept, yaw dropped, the tilt direction kept
        forces, _, sat = alloc(t, 40.0, 20.0, 1.0)
        got = m @ np.array(forces)
        assert sat and min(forces) >= vh.force_min - 1e-12 and max(forces) <= vh.force_max + 1e-12
        assert got[0] == pytest.approx(t, rel=1e-9)
        assert got[3] == pytest.approx(0.0, abs=1e-9)
        assert got[2] / got[1] == pytest.approx(0.5, rel=1e-9)


def test_paper_path_and_general_inverse_agree_on_the_paper_vehicle():
    vh = vehicle_params(load_model())
    assert is_paper_layout(vh) and vh.arm == 0.2125
    general = Allocator(mixing(vh), vh.force_min, vh.force_max)
    rng = np.random.default_rng(3)
    for _ in range(2000):
        t = rng.uniform(-5.0, 70.0)
        tau = rng.normal(0.0, [0.8, 0.8, 0.8]) * rng.choice([0.1, 1.0, 5.0])
        a = allocate(t, *tau, vh.arm, vh.kappa, vh.force_min, vh.force_max)
        b = general(t, *tau)
        np.testing.assert_allclose(a[0], b[0], rtol=0, atol=1e-12)
        np.testing.assert_allclose(a[1], b[1], rtol=0, atol=1e-12)
        assert a[2] == b[2]
    # and allocator() hands the paper's vehicle the paper's own expression path
    f = allocator(vh)
    assert f(20.0, 0.1, -0.2, 0.05) == allocate(20.0, 0.1, -0.2, 0.05, vh.arm, vh.kappa, 0.0, 14.1)


def test_geometry_comes_from_the_model(own_vehicles):
    vh = vehicle_params(load_model(vehicle=own_vehicles["xquad"]))
    d = 0.2125 / math.sqrt(2.0)
    np.testing.assert_allclose(
        vh.rotor_positions, [(d, -d, 0), (-d, -d, 0), (-d, d, 0), (d, d, 0)], atol=1e-15
    )
    assert vh.rotor_axes == ((0.0, 0.0, 1.0),) * 4
    assert vh.rotor_spins == (1.0, -1.0, 1.0, -1.0)
    assert vh.arm == pytest.approx(0.2125, rel=1e-15) and not is_paper_layout(vh)
    odd = vehicle_params(load_model(vehicle=own_vehicles["odd"]))
    assert odd.rotor_spins == (-1.0, 1.0, -1.0, 1.0)
    s = math.sin(0.05)
    np.testing.assert_allclose(odd.rotor_axes[0], (0.0, -s, math.cos(0.05)), atol=1e-12)


def test_gyroscopic_torque_per_rotor_from_its_spin(own_vehicles):
    for name, path in _all_vehicles(own_vehicles).items():
        plant = Plant(load_model(vehicle=path))
        vh = plant.vehicle
        omega = np.array([0.7, -1.1, 0.4])
        plant.reset((0, 0, 3), (1, 0, 0, 0), angular_velocity=omega)
        f = np.array([0.2, 0.35, 0.5, 0.65]) * vh.force_max
        plant.set_controls(f / plant.model.actuator_gainprm[0, 0])
        w = np.sqrt(f / vh.thrust_factor)
        h = -sum(  # s = +1 spins clockwise seen from above: about -a
            vh.rotor_inertia * s * wi * np.array(a)
            for s, wi, a in zip(vh.rotor_spins, w, vh.rotor_axes, strict=True)
        )
        want = -np.cross(omega, h)
        np.testing.assert_allclose(plant.gyro_torque, want, rtol=1e-12, atol=1e-18, err_msg=name)
        v = plant.dof_adr
        # (plus the air's moment, on a vehicle with an air model: quadmj.aero, tests/test_aero.py)
        np.testing.assert_allclose(
            plant.data.qfrc_applied[v + 3 : v + 6], want + plant.aero_torque, rtol=1e-12
        )


def test_overrides_work_on_every_vehicle(own_vehicles):
    from tests.test_plant import Overrides

    for name, path in _all_vehicles(own_vehicles).items():
        nominal = vehicle_params(load_model(vehicle=path))
        spec = load_spec(vehicle=path)
        apply_overrides(
            spec,
            Overrides(
                mass_scale=1.2,
                inertia_scale=(1.0, 1.5, 0.8),
                thrust_factor_scale=0.9,
                drag_factor_scale=1.1,
                rotor_speed_max=0.8 * nominal.rotor_speed_max,
                motor_time_constant=0.02,
            ),
            0.001,
        )
        model = compile_spec(spec)
        v = vehicle_params(model)
        assert v.mass == pytest.approx(1.2 * nominal.mass), name
        assert v.inertia == pytest.approx(np.multiply(nominal.inertia, (1.0, 1.5, 0.8)))
        assert v.thrust_factor == pytest.approx(0.9 * nominal.thrust_factor)
        assert v.drag_factor == pytest.approx(1.1 * nominal.drag_factor)
        assert v.rotor_speed_max == pytest.approx(0.8 * nominal.rotor_speed_max)
        assert v.rotor_spins == nominal.rotor_spins and v.rotor_positions == nominal.rotor_positions
        assert v.motor_time_constant == 0.02
        assert int(model.actuator_dyntype[0]) == int(mujoco.mjtDyn.mjDYN_FILTER)


def test_the_vehicles_motor_lag_applies_unless_the_scenario_sets_one(tmp_path):
    text = PAPER_FILE.read_text().replace(
        '<numeric name="rotor_speed_range" data="0 1000"/>',
        '<numeric name="rotor_speed_range" data="0 1000"/>\n'
        '    <numeric name="motor_time_constant" data="0.03"/>',
    )
    (tmp_path / "lag.xml").write_text(text)
    for override, want in (
        ([], 0.03),
        (["plant.motor_time_constant=0"], 0.0),
        (["plant.motor_time_constant=0.01"], 0.01),
    ):
        sc = load_scenario(HOVER, [f"plant.vehicle={tmp_path / 'lag.xml'}", *override])
        from quadmj.simulate import compile_models

        nominal, model = compile_models(sc)
        assert nominal.motor_time_constant == 0.03
        assert vehicle_params(model).motor_time_constant == want
        assert model.na == (4 if want else 0)
        if want:
            assert model.actuator_dynprm[0, 0] == want
    # the paper's vehicle has no lag numeric: ideal motors, as ever
    _, model = compile_models(load_scenario(HOVER))
    assert model.na == 0 and vehicle_params(model).motor_time_constant == 0.0


def test_plant_vehicle_resolves_names_and_paths(tmp_path, own_vehicles):
    sc = load_scenario(HOVER)
    assert (
        sc.plant.vehicle == resources.default_vehicle()
        and sc.plant.model == resources.default_scene()
    )
    for name, path in resources.bundled_vehicles().items():
        assert load_scenario(HOVER, [f"plant.vehicle={name}"]).plant.vehicle == path
    (tmp_path / "sub").mkdir()
    own = tmp_path / "sub" / "mine.xml"
    own.write_text(own_vehicles["xquad"].read_text())
    doc = HOVER.read_text() + "\n"
    scen = tmp_path / "s.yaml"
    scen.write_text(
        doc.replace("plant:", "plant:\n  vehicle: sub/mine.xml", 1)
        if "plant:" in doc
        else doc + "plant: {vehicle: sub/mine.xml}\n"
    )
    assert load_scenario(scen).plant.vehicle == own.resolve()
    with pytest.raises(ConfigError) as err:
        load_scenario(HOVER, ["plant.vehicle=nosuch"])
    names = ", ".join(resources.bundled_vehicles())
    assert f"no bundled vehicle 'nosuch' (bundled: {names})" in str(err.value)
    with pytest.raises(ConfigError, match="vehicle file not found"):
        load_scenario(HOVER, [f"plant.vehicle={tmp_path / 'none.xml'}"])
    # to_dict round trip keeps the vehicle
    from quadmj.scenario import load_scenario_dict

    s2 = load_scenario(HOVER, ["plant.vehicle=paper"])
    assert load_scenario_dict(s2.to_dict(), "x", HOVER.parent) == s2


MENAGERIE_CF2 = """<mujoco model="cf2">
  <option timestep="0.004"/>
  <worldbody>
    <body name="cf2" pos="0 0 0.1">
      <freejoint name="root"/>
      <inertial pos="0 0 0" mass="0.027" diaginertia="2.3951e-5 2.3951e-5 3.2347e-5"/>
      <geom type="box" size="0.04 0.04 0.01"/>
      <site name="imu"/>
      <site name="actuation"/>
    </body>
  </worldbody>
  <actuator>
    <motor class="cf2" ctrlrange="0 0.35" gear="0 0 1 0 0 0" site="actuation" name="body_thrust"/>
    <motor ctrlrange="-1 1" gear="0 0 0 -0.00001 0 0" site="actuation" name="x_moment"/>
    <motor ctrlrange="-1 1" gear="0 0 0 0 -0.00001 0" site="actuation" name="y_moment"/>
    <motor ctrlrange="-1 1" gear="0 0 0 0 0 -0.00001" site="actuation" name="z_moment"/>
  </actuator>
  <sensor>
    <gyro name="body_gyro" site="imu"/>
    <accelerometer name="body_linacc" site="imu"/>
    <framequat name="body_quat" objtype="site" objname="imu"/>
  </sensor>
</mujoco>
""".replace('class="cf2" ', "")


def _broken(tmp_path: Path, name: str, edit) -> Path:
    path = tmp_path / f"{name}.xml"
    path.write_text(edit(PAPER_FILE.read_text()))
    return path


def _refusals(tmp_path: Path) -> dict[str, tuple[Path, str]]:
    five = PAPER_FILE.read_text().replace(
        '<site name="r4" pos="0.2125 0 0"/>',
        '<site name="r4" pos="0.2125 0 0"/>\n      <site name="r5" pos="0.1 0.1 0"/>',
    )
    (tmp_path / "five.xml").write_text(five)
    (tmp_path / "cf2.xml").write_text(MENAGERIE_CF2)
    return {
        "menagerie crazyflie": (
            tmp_path / "cf2.xml",
            "it lacks site 'r1', site 'r2', site 'r3', site 'r4', actuator 'thrust1', actuator "
            "'thrust2', actuator 'thrust3', actuator 'thrust4', numeric 'thrust_factor', numeric "
            "'drag_factor', numeric 'rotor_inertia', numeric 'rotor_speed_range', sensor "
            "'position', sensor 'accelerometer', sensor 'gyro' (its actuators: body_thrust, "
            "x_moment, y_moment, z_moment;",
        ),
        "no imu": (
            _broken(
                tmp_path,
                "noimu",
                lambda t: (
                    t.replace('<site name="imu" pos="0 0 0"/>', "")
                    .replace('site="imu"', 'site="r1"')
                    .replace('objname="imu"', 'objname="r1"')
                ),
            ),
            "it lacks site 'imu' (its actuators: thrust1, thrust2, thrust3, thrust4;",
        ),
        "no gyro": (
            _broken(tmp_path, "nogyro", lambda t: t.replace('<gyro name="gyro" site="imu"/>', "")),
            "it lacks sensor 'gyro' (",
        ),
        "no numeric": (
            _broken(
                tmp_path, "nok", lambda t: re.sub(r'<numeric name="rotor_inertia"[^>]*>', "", t)
            ),
            "it lacks numeric 'rotor_inertia' (",
        ),
        "five rotors": (
            tmp_path / "five.xml",
            "exactly four rotors (r1..r4, thrust1..thrust4); this model also has r5",
        ),
    }


def test_a_vehicle_that_is_not_a_quadmj_quadrotor_is_refused_in_one_line(tmp_path):
    for case, (path, expected) in _refusals(tmp_path).items():
        with pytest.raises(ModelError) as err:
            vehicle_params(load_model(vehicle=path))
        msg = str(err.value)
        assert expected in msg and "\n" not in msg, (case, msg)


def test_the_cli_refuses_a_bad_vehicle_before_any_physics_exit_2(tmp_path):
    cases = _refusals(tmp_path)
    path, expected = cases["menagerie crazyflie"]
    for value, want in ((str(path), expected), ("nosuch", "no bundled vehicle 'nosuch'")):
        proc = subprocess.run(
            [
                sys.executable,
                "-m",
                "quadmj.run",
                str(HOVER),
                "--set",
                f"plant.vehicle={value}",
                "--out",
                str(tmp_path / "out"),
            ],
            capture_output=True,
            text=True,
            cwd=tmp_path,
        )
        assert proc.returncode == 2, proc.stderr
        lines = proc.stderr.strip().splitlines()
        assert len(lines) == 1 and "plant.vehicle" in lines[0] and want in lines[0], lines
        assert not (tmp_path / "out" / "hover_yaw.metrics.json").exists()


def test_a_sweep_can_sweep_the_vehicle(tmp_path, own_vehicles):
    from quadmj import sweep as sw

    path = tmp_path / "v.yaml"
    path.write_text(
        f"scenarios: [{HOVER}]\naxes:\n  plant.vehicle: [paper, {own_vehicles['xquad']}]\n"
    )
    runs = sw.plan(sw.load_sweep(path))
    assert [r.scenario.plant.vehicle for r in runs] == [
        resources.default_vehicle(),
        own_vehicles["xquad"],
    ]
    assert runs[0].key != runs[1].key


@pytest.mark.parametrize(
    "controller", ["hierarchical_blf", "lee_oracle", "lee_estimated", "lee_ins"]
)
def test_every_controller_hovers_every_vehicle_for_two_seconds(controller, own_vehicles):
    from quadmj.simulate import Termination, run

    oracle = ["controller.oracle=[velocity]"] if controller == "lee_oracle" else []
    for name, path in _all_vehicles(own_vehicles).items():
        sc = load_scenario(
            HOVER, [f"plant.vehicle={path}", f"controller.name={controller}", "duration=2", *oracle]
        )
        result = run(sc, progress=False)
        assert result.termination is Termination.COMPLETED, (name, result.termination)
        err = np.abs(result.episode["error/position"]).max()
        assert err < 0.05, (name, err)  # stays up, near the hover point


def test_vehicle_params_plus_is_the_paper_layout():
    vh = VehicleParams.plus(
        0.2125,
        mass=1.169,
        inertia=(0.024, 0.024, 0.032),
        thrust_factor=1.41e-5,
        drag_factor=1.84e-6,
        rotor_inertia=7.81e-5,
        rotor_speed_min=0.0,
        rotor_speed_max=1000.0,
        gravity=9.81,
    )
    assert vh == vehicle_params(load_model())


def test_the_recordings_3d_view_draws_each_vehicle_from_its_geoms(own_vehicles):
    from quadmj.recording.vehicle import _Vehicle

    for name, path in _all_vehicles(own_vehicles).items():
        model = load_model(vehicle=path)
        vh = vehicle_params(model)
        drawn = _Vehicle.from_model(model)
        bid = Plant(model).body_id
        visible = {
            mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, g)
            for g in range(model.ngeom)
            if model.geom_bodyid[g] == bid and model.geom_group[g] < 3 and model.geom_rgba[g, 3] > 0
        }
        assert {leaf for leaf, _ in drawn.geoms} == visible, name
        np.testing.assert_allclose(drawn.rotor_pos, vh.rotor_positions, atol=1e-15)
        np.testing.assert_allclose(drawn.rotor_axis, vh.rotor_axes, atol=1e-12)
        assert drawn.size == pytest.approx(max(np.linalg.norm(vh.rotor_positions, axis=1)))


def test_plant_model_is_a_full_custom_scene_or_a_scene_to_attach_into(tmp_path, own_vehicles):
    from quadmj.simulate import compile_models

    scene = (REPO / "assets" / "scene.xml").read_text()
    full = tmp_path / "full.xml"  # a scene that holds its vehicle, as before plant.vehicle
    full.write_text(
        scene.replace(
            '<mujoco model="quadrotor scene">',
            f'<mujoco model="quadrotor scene">\n  <include file="{own_vehicles["xquad"]}"/>',
        )
    )
    sc = load_scenario(HOVER, [f"plant.model={full}"])
    assert sc.plant.vehicle is None
    _, model = compile_models(sc)
    want = compile_models(load_scenario(HOVER, [f"plant.vehicle={own_vehicles['xquad']}"]))[1]
    assert np.array_equal(model.site_pos, want.site_pos) and model.nbody == want.nbody == 2
    # a scene of its own (an obstacle, no vehicle) with a vehicle attached into it
    room = tmp_path / "room.xml"
    room.write_text(
        scene.replace(
            "</worldbody>",
            '  <geom name="wall" type="box" pos="3 0 1" size="0.1 2 1"/>\n  </worldbody>',
        )
    )
    sc = load_scenario(HOVER, [f"plant.model={room}", "plant.vehicle=crazyflie"])
    _, model = compile_models(sc)
    assert model.geom("wall").id >= 0 and vehicle_params(model).mass == 0.027
    # the same vehicle twice (a full scene plus plant.vehicle) is refused in one line
    with pytest.raises(ModelError) as err:
        load_model(full, own_vehicles["xquad"])
    assert "\n" not in str(err.value)


def test_torque_limits_at_hover_are_control_spec_2_1s_on_the_paper_vehicle(own_vehicles):
    from quadmj.allocation import torque_limits

    vh = vehicle_params(load_model())
    t = vh.mass * vh.gravity
    tx, ty, tz = torque_limits(vh)
    assert tx == pytest.approx(0.2125 * t / 2, rel=1e-12) == pytest.approx(1.22, abs=0.005)
    assert ty == pytest.approx(tx, rel=1e-12)
    assert tz == pytest.approx(vh.kappa * t, rel=1e-12) == pytest.approx(1.50, abs=0.005)
    # on any vehicle: the limit torque allocates inside the limits, a bit more saturates
    for name, path in _all_vehicles(own_vehicles).items():
        vh = vehicle_params(load_model(vehicle=path))
        alloc = Allocator(mixing(vh), vh.force_min, vh.force_max)
        t = vh.mass * vh.gravity
        for j, limit in enumerate(torque_limits(vh)):
            beyond = []
            for sign in (1.0, -1.0):
                tau = [0.0, 0.0, 0.0]
                tau[j] = sign * limit * (1 - 1e-9)
                assert not alloc(t, *tau)[2], (name, j)
                tau[j] = sign * limit * (1 + 1e-6)
                beyond.append(alloc(t, *tau)[2])
            assert any(beyond), (name, j)  # binding in one direction at least
            if name != "odd":  # symmetric vehicles: in both
                assert all(beyond), (name, j)


def test_tilted_rotors_fly_with_a_recorded_warning_and_flat_ones_without(own_vehicles):
    """No bundled vehicle has tilted rotors; a user's file with them flies (MuJoCo applies the
    sideways force) and its episode says the allocation leaves that force out."""
    from quadmj.allocation import rotor_tilt
    from quadmj.resources import bundled_scenarios
    from quadmj.scenario import load_scenario
    from quadmj.simulate import run

    for name, path in resources.bundled_vehicles().items():
        assert rotor_tilt(Plant(load_model(vehicle=path)).vehicle) == 0.0, name
    odd = Plant(load_model(vehicle=own_vehicles["odd"])).vehicle
    # the odd file's sites: euler 0.05 about x (r1), 0.04 about y, and 0.02/0.03 (r4)
    want = max(0.05, 0.04, math.acos(math.cos(0.02) * math.cos(0.03)))
    assert rotor_tilt(odd) == pytest.approx(want, rel=1e-12)
    hover = bundled_scenarios()["hover_yaw"]
    for vehicle, warned in ((own_vehicles["odd"], True), (own_vehicles["xquad"], False)):
        sc = load_scenario(hover, [f"plant.vehicle={vehicle}", "duration=0.05"])
        warnings = run(sc, keep_episode=True).episode.meta.get("warnings", [])
        assert any("tilted up to 2.86 deg" in w for w in warnings) is warned, warnings
