"""Every vehicle MJCF in assets/ against independent truths (docs/vehicles.md).

The truths typed here come from the sources each file cites, not from the files: the spin
direction of every rotor (the sign s_i of its reaction torque about +z; Menagerie's X2 shipped
with a wrong yaw sign, so the signs are checked against the airframe, not against the gear),
the layout, the mass. The rest is checked for consistency inside each file (derived attributes
against primary numbers) and against MuJoCo's own physics (actuator wrench, hover, stepping).
"""

from __future__ import annotations

import functools
import importlib.util
import math
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import mujoco
import numpy as np
import pytest

ASSETS = Path(__file__).resolve().parent.parent / "assets"
NOT_VEHICLES = {"scene.xml"}
VEHICLE_FILES = sorted(p for p in ASSETS.glob("*.xml") if p.name not in NOT_VEHICLES)
IDS = [p.stem for p in VEHICLE_FILES]

# s_i = sign of rotor i's reaction torque about +z (+1: the rotor spins clockwise seen from above).
TRUTH = {
    # the paper's airframe (CONTROL_SPEC 2.2): rotors 1, 3 clockwise, 2, 4 counter-clockwise
    "quadrotor": dict(mass=1.169, layout="+", spins=(+1, -1, +1, -1)),
    # RotorPy crazyflie_params.py rotor_directions (1, -1, 1, -1) for front-left, front-right,
    # rear-right, rear-left; the Crazyflie firmware: M1 (front right) counter-clockwise
    "crazyflie": dict(mass=0.027, layout="X", spins=(+1, -1, +1, -1)),
    # RotorS hummingbird.xacro: front cw, left ccw, back cw, right ccw
    "hummingbird": dict(mass=0.5, layout="+", spins=(+1, -1, +1, -1)),
    # PX4 quad-x: motors 1, 2 (front right, rear left) ccw, 3, 4 (front left, rear right) cw
    "px4_quadx": dict(mass=1.0, layout="X", spins=(-1, -1, +1, +1)),
}
ROTOR_SITES = ("r1", "r2", "r3", "r4")
ACTUATORS = ("thrust1", "thrust2", "thrust3", "thrust4")
ELEMENT_ORDER = [
    "compiler",
    "option",
    "custom",
    "default",
    "asset",
    "worldbody",
    "actuator",
    "sensor",
    "keyframe",
]
BASE_NUMERICS = {"thrust_factor": 1, "drag_factor": 1, "rotor_inertia": 1, "rotor_speed_range": 2}
AIR_NUMERICS = {
    "motor_time_constant": 1,
    "rotor_radius": 1,
    "rotor_drag": 1,
    "induced_inflow": 1,
    "translational_lift": 1,
    "flapping": 1,
    "frame_drag": 3,
}


class Caught:
    """MuJoCo's warning callback, collecting instead of writing MUJOCO_LOG.TXT."""

    def __enter__(self) -> list[str]:
        self.messages: list[str] = []
        self.previous = mujoco.get_mju_user_warning()
        mujoco.set_mju_user_warning(self.messages.append)
        return self.messages

    def __exit__(self, *exc: object) -> None:
        mujoco.set_mju_user_warning(self.previous)


def load(path: Path) -> mujoco.MjModel:
    return mujoco.MjModel.from_xml_path(str(path))


def numeric(model: mujoco.MjModel, name: str) -> np.ndarray:
    return np.asarray(model.numeric(name).data, dtype=float)


def airframe(model: mujoco.MjModel) -> int:
    """The one body with a free joint, a child of the world."""
    free = [
        int(model.jnt_bodyid[j])
        for j in range(model.njnt)
        if model.jnt_type[j] == mujoco.mjtJoint.mjJNT_FREE
    ]
    assert len(free) == 1, f"expected one free-floating body, got {len(free)}"
    assert model.body_parentid[free[0]] == 0
    return free[0]


def warnings_raised(data: mujoco.MjData) -> dict[str, int]:
    return {
        mujoco.mjtWarning(i).name: int(w.number) for i, w in enumerate(data.warning) if w.number
    }


def test_every_vehicle_file_has_its_truth():
    assert set(IDS) == set(TRUTH), "a vehicle file without an entry in TRUTH (or the reverse)"
    assert {"quadrotor", "crazyflie", "hummingbird", "px4_quadx"} <= set(IDS)


@pytest.mark.parametrize("path", VEHICLE_FILES, ids=IDS)
def test_compiles_alone_without_warning_in_menagerie_order(path: Path):
    with Caught() as caught:
        model = load(path)
        data = mujoco.MjData(model)
        mujoco.mj_forward(model, data)
    assert caught == []
    assert warnings_raised(data) == {}
    root = ET.parse(path).getroot()
    tags = [child.tag for child in root]
    assert tags == [t for t in ELEMENT_ORDER if t in tags], tags
    assert "include" not in tags
    # one root default class named after the vehicle, with visual and collision subclasses
    (top,) = root.find("default")
    assert top.get("class") == root.get("model") == path.stem
    assert {d.get("class") for d in top.iter("default")} >= {"visual", "collision"}
    for line in path.read_text().splitlines():  # 2-space indent (continuations align freely)
        assert "\t" not in line
        if line.lstrip().startswith("<"):
            assert (len(line) - len(line.lstrip(" "))) % 2 == 0, line


@pytest.mark.parametrize("path", VEHICLE_FILES, ids=IDS)
def test_mass_lives_in_the_explicit_inertial_only(path: Path):
    spec = mujoco.MjSpec.from_file(str(path))
    assert all(g.mass == 0 for g in spec.geoms)
    model = spec.compile()
    bid = airframe(model)
    assert model.body_mass[bid] == TRUTH[path.stem]["mass"]
    assert np.abs(model.body_ipos[bid]).max() == 0  # CoM at the body origin
    assert np.allclose(model.body_iquat[bid], [1, 0, 0, 0])  # principal axes = body axes
    inertia = model.body_inertia[bid]
    assert (inertia > 0).all()
    assert inertia[2] <= inertia[0] + inertia[1]  # triangle inequality: physical
    assert model.nbody == 2  # world and the airframe


@pytest.mark.parametrize("path", VEHICLE_FILES, ids=IDS)
def test_numerics_are_present_and_derived_attributes_agree(path: Path):
    model = load(path)
    wanted = dict(BASE_NUMERICS)
    if path.stem != "quadrotor":  # the paper's vehicle flies in a vacuum, as in the paper
        wanted |= AIR_NUMERICS
    for name, size in wanted.items():
        value = numeric(model, name)
        assert value.shape == (size,), name
        assert (value >= 0).all() and np.isfinite(value).all(), name
    k = numeric(model, "thrust_factor")[0]
    c = numeric(model, "drag_factor")[0]
    w_min, w_max = numeric(model, "rotor_speed_range")
    assert k > 0 and c > 0 and 0 <= w_min < w_max
    spins = TRUTH[path.stem]["spins"]
    for name, s in zip(ACTUATORS, spins, strict=True):
        act = model.actuator(name)
        assert act.trntype[0] == mujoco.mjtTrn.mjTRN_SITE
        np.testing.assert_allclose(act.gear[:5], [0, 0, 1, 0, 0], rtol=0, atol=0)
        assert act.gear[5] == pytest.approx(s * c / k, rel=1e-12, abs=0)
        np.testing.assert_allclose(
            act.ctrlrange, [k * w_min**2, k * w_max**2], rtol=1e-12, atol=1e-300
        )
        assert act.ctrllimited[0] == 1
        assert act.gainprm[0] == 1.0 and act.biastype[0] == mujoco.mjtBias.mjBIAS_NONE
        assert act.dyntype[0] == mujoco.mjtDyn.mjDYN_NONE
    assert model.nu == 4
    assert tuple(model.actuator(i).name for i in range(4)) == ACTUATORS


@pytest.mark.parametrize("path", VEHICLE_FILES, ids=IDS)
def test_rotor_sites_layout_and_drawn_rotors(path: Path):
    model = load(path)
    bid = airframe(model)
    pos = np.array([model.site(s).pos for s in ROTOR_SITES])
    for s in (*ROTOR_SITES, "imu"):
        assert model.site(s).bodyid[0] == bid
        np.testing.assert_allclose(model.site(s).quat, [1, 0, 0, 0])  # site z = body z = axis
    np.testing.assert_allclose(model.site("imu").pos, [0, 0, 0])
    arms = np.hypot(pos[:, 0], pos[:, 1])
    np.testing.assert_allclose(arms, arms[0], rtol=1e-12)
    angles = np.sort(np.degrees(np.arctan2(pos[:, 1], pos[:, 0])) % 360)
    first = {"+": 0.0, "X": 45.0}[TRUTH[path.stem]["layout"]]
    np.testing.assert_allclose(angles, first + np.array([0, 90, 180, 270]), atol=1e-9)
    if path.stem != "quadrotor":  # rotor discs drawn at the rotor radius over each hub
        radius = numeric(model, "rotor_radius")[0]
        for i in range(4):
            geom = model.geom(f"rotor{i + 1}")
            assert geom.type[0] == mujoco.mjtGeom.mjGEOM_CYLINDER
            assert geom.size[0] == radius
            np.testing.assert_allclose(geom.pos[:2], pos[i, :2], atol=1e-15)
        # neighbouring propellers do not overlap
        assert 2 * radius <= arms[0] * math.sqrt(2)


@pytest.mark.parametrize("path", VEHICLE_FILES, ids=IDS)
def test_two_rotors_spin_each_way_and_opposite_rotors_alike(path: Path):
    model = load(path)
    spins = np.sign([model.actuator(a).gear[5] for a in ACTUATORS])
    np.testing.assert_array_equal(spins, TRUTH[path.stem]["spins"])
    assert sorted(spins) == [-1, -1, 1, 1]
    pos = np.array([model.site(s).pos for s in ROTOR_SITES])
    for i in range(4):
        (j,) = [j for j in range(4) if np.allclose(pos[j], -pos[i], atol=1e-12)]
        assert spins[i] == spins[j], f"r{i + 1} and its opposite r{j + 1} spin differently"


def mixing_from_numbers(model: mujoco.MjModel, spins: tuple[int, ...]) -> np.ndarray:
    """[T, tau_x, tau_y, tau_z] = M f from k, c, the site positions and the spin directions."""
    kappa = numeric(model, "drag_factor")[0] / numeric(model, "thrust_factor")[0]
    cols = []
    for site, s in zip(ROTOR_SITES, spins, strict=True):
        r = model.site(site).pos
        torque = np.cross(r, [0.0, 0.0, 1.0]) + np.array([0.0, 0.0, s * kappa])
        cols.append([1.0, *torque])
    return np.array(cols).T


@pytest.mark.parametrize("path", VEHICLE_FILES, ids=IDS)
@pytest.mark.parametrize("euler", [(0.0, 0.0, 0.0), (0.3, -0.2, 1.0)])
def test_mixing_matrix_equals_mujocos_actuator_wrench(path: Path, euler):
    model = load(path)
    spins = TRUTH[path.stem]["spins"]
    expected = mixing_from_numbers(model, spins)
    data = mujoco.MjData(model)
    quat = np.zeros(4)
    mujoco.mju_euler2Quat(quat, np.array(euler), "xyz")
    got = []
    for i in range(4):
        thrust = 0.5 * model.actuator_ctrlrange[i, 1]  # inside the limits (a unit would clip)
        data.qpos[:7] = [0.1, -0.2, 3.0, *quat]
        data.ctrl[:] = thrust * np.eye(4)[i]
        mujoco.mj_forward(model, data)
        rot = data.xmat[airframe(model)].reshape(3, 3)
        force_body = rot.T @ data.qfrc_actuator[:3]  # free joint: linear dofs in the world frame
        np.testing.assert_allclose(force_body[:2], 0, atol=1e-12 * thrust)
        # angular dofs in the body frame, about the body origin (= the CoM)
        got.append(np.array([force_body[2], *data.qfrc_actuator[3:6]]) / thrust)
    scale = np.abs(expected).max()
    np.testing.assert_allclose(np.array(got).T, expected, rtol=0, atol=1e-12 * scale)
    assert np.linalg.matrix_rank(expected) == 4  # invertible: the vehicle is controllable


@pytest.mark.parametrize("path", VEHICLE_FILES, ids=IDS)
def test_exactly_the_three_sensors(path: Path):
    model = load(path)
    types = mujoco.mjtSensor
    got = [
        (model.sensor(i).name, int(model.sensor(i).type[0]), int(model.sensor(i).objid[0]))
        for i in range(model.nsensor)
    ]
    imu = model.site("imu").id
    assert got == [
        ("position", int(types.mjSENS_FRAMEPOS), imu),
        ("accelerometer", int(types.mjSENS_ACCELEROMETER), imu),
        ("gyro", int(types.mjSENS_GYRO), imu),
    ]
    assert int(model.sensor("position").objtype[0]) == int(mujoco.mjtObj.mjOBJ_SITE)
    assert all(model.sensor(i).noise[0] == 0 for i in range(model.nsensor))


@pytest.mark.parametrize("path", VEHICLE_FILES, ids=IDS)
def test_hover_keyframe_is_m_g_over_4_and_holds_still_for_one_second(path: Path):
    model = load(path)
    data = mujoco.MjData(model)
    key = model.keyframe("hover")
    mass = model.body_mass[airframe(model)]
    g = -model.opt.gravity[2]
    assert g == 9.81 and np.allclose(model.opt.gravity[:2], 0)
    assert key.ctrl.sum() == pytest.approx(mass * g, rel=1e-12)
    np.testing.assert_allclose(key.ctrl, mass * g / 4, rtol=1e-12)
    with Caught() as caught:
        mujoco.mj_resetDataKeyframe(model, data, key.id)
        p0 = data.qpos.copy()
        for _ in range(round(1.0 / model.opt.timestep)):
            mujoco.mj_step(model, data)
        mujoco.mj_forward(model, data)
    assert caught == [] and warnings_raised(data) == {}
    assert data.time == pytest.approx(1.0)
    assert np.abs(data.qpos[:3] - p0[:3]).max() < 1e-6
    np.testing.assert_allclose(data.qpos[3:7], p0[3:7], atol=1e-9)
    np.testing.assert_allclose(data.qacc, 0, atol=1e-9)
    # the accelerometer reads the proper acceleration: +g along body z
    np.testing.assert_allclose(data.sensor("accelerometer").data, [0, 0, g], atol=1e-9)


@pytest.mark.parametrize("path", VEHICLE_FILES, ids=IDS)
def test_steps_stably_under_pseudo_random_controls(path: Path):
    model = load(path)
    data = mujoco.MjData(model)
    rng = np.random.default_rng(20)
    lo, hi = model.actuator_ctrlrange.T
    with Caught() as caught:
        mujoco.mj_resetDataKeyframe(model, data, model.keyframe("hover").id)
        for _ in range(20):
            data.ctrl[:] = rng.uniform(lo, hi)
            for _ in range(25):
                mujoco.mj_step(model, data)
    assert caught == [] and warnings_raised(data) == {}
    assert np.isfinite(data.qpos).all() and np.isfinite(data.qvel).all()
    assert data.time == pytest.approx(0.5)
    assert np.abs(data.qvel).max() > 0  # it did move


@functools.cache
def _table_script():
    """docs/make_vehicle_table.py as a module (registered, as dataclasses need)."""
    path = ASSETS.parent / "docs" / "make_vehicle_table.py"
    spec = importlib.util.spec_from_file_location("make_vehicle_table", path)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module
    spec.loader.exec_module(module)
    return module


def test_docs_vehicle_tables_are_computed_from_the_files():
    script = _table_script()
    assert script.main(["--check"]) == 0, "run python docs/make_vehicle_table.py --write"
    for path in VEHICLE_FILES:
        assert f"`{path.stem}`" in (ASSETS.parent / "docs" / "vehicles.md").read_text()


@pytest.mark.parametrize("path", VEHICLE_FILES, ids=IDS)
def test_documented_angular_acceleration_is_the_closed_form(path: Path):
    """The doc's linear programme against the symmetric layouts' closed form."""
    script = _table_script()
    v = script.read_vehicle(path)
    model = load(path)
    mass = model.body_mass[airframe(model)]
    inertia = model.body_inertia[airframe(model)]
    k = numeric(model, "thrust_factor")[0]
    c = numeric(model, "drag_factor")[0]
    w_min, w_max = numeric(model, "rotor_speed_range")
    f_h = mass * 9.81 / 4
    delta = min(f_h - k * w_min**2, k * w_max**2 - f_h)
    arm = float(np.hypot(*model.site("r1").pos[:2]))
    lever = {"+": 2 * arm, "X": 4 * arm / math.sqrt(2)}[TRUTH[path.stem]["layout"]]
    yaw = 4 * c / k * delta
    expected = [lever * delta / inertia[0], lever * delta / inertia[1], yaw / inertia[2]]
    np.testing.assert_allclose(script.derive(v).max_alpha, expected, rtol=1e-7)
    assert script.derive(v).hover_speed == pytest.approx(math.sqrt(f_h / k), rel=1e-12)
