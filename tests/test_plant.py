"""The plant against independent truths: statics, the mixing matrix, gyroscopics, sensors."""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np
import pytest

from quadmj.plant import (
    ACTUATORS,
    DEFAULT_SCENE,
    ModelError,
    Plant,
    apply_overrides,
    compile_spec,
    load_model,
    load_spec,
    vehicle_params,
)
from quadmj.rotations import quat_from_euler, rotation_from_euler

# The paper's airframe (section 6), typed here once as the independent truth the model must match.
PAPER = dict(m=1.169, I=(0.024, 0.024, 0.032), l=0.2125, k=1.41e-5, c=1.84e-6, Ir=7.81e-5)


@dataclass(frozen=True)
class Overrides:
    integrator: str = "RK4"
    mass_scale: float = 1.0
    inertia_scale: tuple[float, float, float] = (1.0, 1.0, 1.0)
    thrust_factor_scale: float = 1.0
    drag_factor_scale: float = 1.0
    rotor_speed_min: float | None = None
    rotor_speed_max: float | None = None
    motor_time_constant: float = 0.0


def compiled(**kw) -> mujoco.MjModel:
    spec = load_spec()
    apply_overrides(spec, Overrides(**kw), 0.001)
    return compile_spec(spec)


def test_parameters_read_back_from_the_model():
    v = vehicle_params(load_model())
    assert v.mass == PAPER["m"]
    assert v.inertia == PAPER["I"]
    assert v.arm == pytest.approx(PAPER["l"], abs=1e-15)
    assert (v.thrust_factor, v.drag_factor, v.rotor_inertia) == (
        PAPER["k"],
        PAPER["c"],
        PAPER["Ir"],
    )
    assert (v.rotor_speed_min, v.rotor_speed_max) == (0.0, 1000.0)
    assert v.gravity == 9.81
    assert v.hover_speed == pytest.approx(450.9, abs=0.05)  # CONTROL_SPEC 2.1


def test_hover_keyframe_is_m_g_over_4_and_holds_the_vehicle():
    m = load_model()
    d = mujoco.MjData(m)
    key = m.keyframe("hover").id
    np.testing.assert_allclose(m.key_ctrl[key], PAPER["m"] * 9.81 / 4, rtol=1e-12)
    mujoco.mj_resetDataKeyframe(m, d, key)
    p0 = d.qpos[:3].copy()
    for _ in range(1000):
        mujoco.mj_step(m, d)
    assert np.abs(d.qpos[:3] - p0).max() < 1e-6
    assert d.time == pytest.approx(1.0)


def _body_wrench(model, ctrl) -> np.ndarray:
    """(T, tau_x, tau_y, tau_z) the actuators apply, from MuJoCo's own qfrc_actuator."""
    d = mujoco.MjData(model)
    d.qpos[:7] = [0, 0, 3, 1, 0, 0, 0]
    d.ctrl[:] = ctrl
    mujoco.mj_forward(model, d)
    f = d.qfrc_actuator
    # free joint: linear dofs in the world frame (= body frame at identity attitude), angular in B
    return np.array([f[2], f[3], f[4], f[5]])


def test_mixing_matrix_from_the_models_own_actuator_wrench():
    model = compiled()
    l, kappa = PAPER["l"], PAPER["c"] / PAPER["k"]
    expected = np.array(
        [
            [1, 1, 1, 1],
            [-l, 0, l, 0],
            [0, l, 0, -l],
            [kappa, -kappa, kappa, -kappa],
        ]
    )
    got = np.column_stack([_body_wrench(model, np.eye(4)[i]) for i in range(4)])
    np.testing.assert_allclose(got, expected, rtol=0, atol=1e-9)


def test_mixing_matrix_at_a_tilted_attitude_is_the_same_in_the_body_frame():
    model = compiled()
    d = mujoco.MjData(model)
    R = rotation_from_euler(0.3, -0.2, 1.0)
    d.qpos[:7] = [0, 0, 3, *quat_from_euler(0.3, -0.2, 1.0)]
    d.ctrl[:] = [1.0, 0, 0, 0]
    mujoco.mj_forward(model, d)
    force_body = R.T @ d.qfrc_actuator[:3]
    np.testing.assert_allclose(force_body, [0, 0, 1], atol=1e-12)
    np.testing.assert_allclose(
        d.qfrc_actuator[3:6], [-PAPER["l"], 0, PAPER["c"] / PAPER["k"]], atol=1e-12
    )


def test_yaw_from_rotor_speeds_matches_drag_factor_formula():
    model = compiled()
    w = np.array([430.0, 470.0, 455.0, 440.0])
    ctrl = PAPER["k"] * w**2
    tau_z = _body_wrench(model, ctrl)[3]
    assert tau_z == pytest.approx(
        PAPER["c"] * (w[0] ** 2 - w[1] ** 2 + w[2] ** 2 - w[3] ** 2), rel=1e-12
    )


def test_pure_yaw_command_gives_no_roll_or_pitch_acceleration(plant):
    h = PAPER["m"] * 9.81 / 4
    plant.reset((0, 0, 3), (1, 0, 0, 0))
    plant.set_controls((h + 0.5, h - 0.5, h + 0.5, h - 0.5))
    mujoco.mj_forward(plant.model, plant.data)
    acc = plant.data.qacc
    assert abs(acc[3]) < 1e-12 and abs(acc[4]) < 1e-12
    assert acc[5] == pytest.approx(4 * 0.5 * PAPER["c"] / PAPER["k"] / PAPER["I"][2], rel=1e-9)


@pytest.mark.parametrize(
    "omega, speeds",
    [
        ((0.5, 0.0, 0.0), (400, 500, 400, 500)),
        ((0.0, -0.8, 0.3), (480, 420, 470, 430)),
        ((1.2, 0.7, -0.4), (300, 600, 350, 550)),
        ((-0.3, 0.9, 2.0), (600, 300, 620, 310)),
    ],
)
def test_gyroscopic_torque_matches_its_formula(plant, omega, speeds):
    w = np.array(speeds, dtype=float)
    plant.reset((0, 0, 3), (1, 0, 0, 0), angular_velocity=omega)
    plant.set_controls(tuple(PAPER["k"] * w**2))
    d, m = plant.data, plant.model
    mujoco.mj_forward(m, d)
    Om = np.array(omega)
    inertia = np.array(PAPER["I"])
    # Euler's equation solved for the unexplained torque: I w_dot + Om x I Om - tau_actuator
    residual = inertia * d.qacc[3:6] + np.cross(Om, inertia * Om) - d.qfrc_actuator[3:6]
    h_r = PAPER["Ir"] * (-w[0] + w[1] - w[2] + w[3])
    formula = -np.cross(Om, h_r * np.array([0, 0, 1.0]))
    assert np.linalg.norm(formula) > 1e-4
    np.testing.assert_allclose(residual, formula, rtol=0.01, atol=1e-4 * np.linalg.norm(formula))
    assert np.dot(residual, formula) > 0


def test_accelerometer_reads_plus_g_at_hover_and_zero_in_free_fall(plant):
    plant.reset((0, 0, 3), quat_from_euler(0.2, -0.1, 0.5))
    R = rotation_from_euler(0.2, -0.1, 0.5)
    sd = plant.data.sensordata
    a0, _ = plant.layout.accelerometer
    # at hover thrust the proper acceleration is the thrust over the mass, along the body z axis
    np.testing.assert_allclose(sd[a0 : a0 + 3], [0, 0, 9.81], atol=1e-9)
    plant.set_controls((0.0, 0.0, 0.0, 0.0))
    mujoco.mj_forward(plant.model, plant.data)
    np.testing.assert_allclose(plant.data.sensordata[a0 : a0 + 3], 0.0, atol=1e-9)
    assert R.shape == (3, 3)


def test_gyro_reads_body_rate_and_position_sensor_and_there_is_no_attitude_sensor(plant):
    eul = (0.3, 0.2, -0.7)
    R = rotation_from_euler(*eul)
    w_world = np.array([0.1, -0.4, 0.9])
    w_body = R.T @ w_world
    plant.reset((1.0, -2.0, 3.0), quat_from_euler(*eul), angular_velocity=w_body)
    sd = plant.data.sensordata
    lay = plant.layout
    np.testing.assert_allclose(sd[lay.gyro[0] : lay.gyro[0] + 3], w_body, atol=1e-12)
    np.testing.assert_allclose(sd[lay.position[0] : lay.position[0] + 3], [1, -2, 3], atol=1e-12)
    # exactly the three sensors a controller may read (CONTROL_SPEC 3)
    assert [plant.model.sensor(i).name for i in range(plant.model.nsensor)] == [
        "position",
        "accelerometer",
        "gyro",
    ]
    assert not hasattr(lay, "attitude")


def test_no_velocity_sensor_in_the_model(plant):
    types = set(plant.model.sensor_type.tolist())
    velocity_types = {
        mujoco.mjtSensor.mjSENS_VELOCIMETER,
        mujoco.mjtSensor.mjSENS_FRAMELINVEL,
        mujoco.mjtSensor.mjSENS_SUBTREELINVEL,
    }
    assert not types & {int(t) for t in velocity_types}


@pytest.mark.parametrize("integrator, rtol", [("RK4", 1e-7), ("Euler", 1e-12)])
@pytest.mark.parametrize("tau", [0.02, 0.05])
def test_motor_lag_follows_first_order_step_response(tau, integrator, rtol):
    plant = Plant(compiled(motor_time_constant=tau, integrator=integrator))
    plant.reset((0, 0, 3), (1, 0, 0, 0), controls=(0.0, 0.0, 0.0, 0.0))
    target = 5.0
    got, times = [], []
    for i in range(200):
        plant.set_controls((target,) * 4)
        plant.step()
        got.append(plant.data.actuator_force[0])
        times.append((i + 1) * plant.dt)
    expected = target * (1 - np.exp(-np.array(times) / tau))
    np.testing.assert_allclose(got, expected, rtol=rtol, atol=1e-12)


def test_every_scene_compiles_and_runs_without_warnings(repo):
    scenes = sorted((repo / "assets").glob("*.xml"))
    assert DEFAULT_SCENE in scenes
    rng = np.random.default_rng(1)
    for path in scenes:
        m = mujoco.MjModel.from_xml_path(str(path))
        d = mujoco.MjData(m)
        if m.nkey:
            mujoco.mj_resetDataKeyframe(m, d, 0)
        lo, hi = m.actuator_ctrlrange.T
        for _ in range(1000):
            d.ctrl[:] = lo + (hi - lo) * rng.random(m.nu)
            mujoco.mj_step(m, d)
        assert sum(w.number for w in d.warning) == 0, path.name


def test_overrides_edit_the_spec_and_keep_the_nominal_model_intact():
    model = compiled(
        mass_scale=1.2,
        inertia_scale=(1.0, 1.5, 0.8),
        thrust_factor_scale=0.9,
        drag_factor_scale=1.1,
        rotor_speed_max=800.0,
    )
    v = vehicle_params(model)
    assert v.mass == pytest.approx(1.2 * PAPER["m"])
    assert v.inertia == pytest.approx((0.024, 0.036, 0.0256))
    assert v.thrust_factor == pytest.approx(0.9 * PAPER["k"])
    assert v.drag_factor == pytest.approx(1.1 * PAPER["c"])
    assert v.rotor_speed_max == 800.0
    # a command means "nominal thrust k_nom w^2": the plant produces k_true w^2 = 0.9 of it
    d = mujoco.MjData(model)
    d.qpos[:7] = [0, 0, 3, 1, 0, 0, 0]
    d.ctrl[:] = [2.0, 0, 0, 0]
    mujoco.mj_forward(model, d)
    assert d.actuator_force[0] == pytest.approx(1.8)
    assert d.qfrc_actuator[5] == pytest.approx(1.8 * 1.1 * PAPER["c"] / (0.9 * PAPER["k"]))
    np.testing.assert_allclose(model.actuator_ctrlrange[0], [0, PAPER["k"] * 800.0**2])
    nominal = vehicle_params(load_model())
    assert nominal.mass == PAPER["m"]


def test_inconsistent_derived_gear_is_refused():
    spec = load_spec()
    spec.actuator(ACTUATORS[1]).gear = [0, 0, 1, 0, 0, 0.13]  # sign and magnitude wrong
    with pytest.raises(ModelError, match="gear"):
        vehicle_params(compile_spec(spec))


def test_disturbance_force_accelerates_the_body_as_f_over_m(plant):
    plant.reset((0, 0, 3), (1, 0, 0, 0))
    plant.set_disturbance((1.0, -2.0, 0.0), (0.0, 0.0, 0.0))
    mujoco.mj_forward(plant.model, plant.data)
    np.testing.assert_allclose(
        plant.data.qacc[:3], np.array([1.0, -2.0, 0]) / PAPER["m"], atol=1e-12
    )
    assert math.isclose(plant.data.qacc[5], 0.0, abs_tol=1e-12)
