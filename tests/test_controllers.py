"""Controllers against closed forms (CONTROL_SPEC 4-7) and in closed loop (CONTROL_SPEC 10-11)."""

from __future__ import annotations

import ast
import math
from pathlib import Path

import mujoco
import numpy as np
import pytest

from quadmj.allocation import allocate, mixing_matrix
from quadmj.controllers import registry
from quadmj.controllers.base import VehicleParams
from quadmj.controllers.hierarchical_blf import HierarchicalBLF
from quadmj.errors import ConfigError, InitialStateError
from quadmj.estimation import AttitudeEstimator, EstimatorSettings
from quadmj.plant import Plant
from quadmj.rotations import (
    euler_from_quat,
    euler_rate_matrix,
    log_cosh,
    quat_from_euler,
    rotation_from_euler,
    rotation_from_quat,
    second_order_zoh,
)
from quadmj.sensors import SensorLayer
from quadmj.types import Measurement, Reference

VEH = VehicleParams.plus(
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
KAPPA = VEH.drag_factor / VEH.thrust_factor
F_MAX = VEH.force_max


def blf(**gains) -> HierarchicalBLF:
    return HierarchicalBLF(VEH, HierarchicalBLF.validate_gains(gains), 0.001)


# --- allocation (CONTROL_SPEC 6) -------------------------------------------------------------


def test_allocation_is_the_exact_inverse_of_the_mixing_matrix():
    rng = np.random.default_rng(0)
    M = mixing_matrix(VEH.arm, KAPPA)
    for _ in range(100):
        w = np.array([11.5, *rng.normal(0, 0.2, 2), rng.normal(0, 0.1)])
        f, raw, sat = allocate(*w, VEH.arm, KAPPA, 0.0, F_MAX)
        assert not sat and f == raw
        np.testing.assert_allclose(M @ np.array(f), w, atol=1e-12)


def test_saturation_keeps_thrust_then_tilt_and_drops_yaw_first():
    T = 11.468
    # feasible roll/pitch, excessive yaw: thrust and tilt torques kept exactly, yaw reduced
    f, raw, sat = allocate(T, 0.5, -0.3, 5.0, VEH.arm, KAPPA, 0.0, F_MAX)
    M = mixing_matrix(VEH.arm, KAPPA)
    w = M @ np.array(f)
    assert sat and min(raw) < 0
    np.testing.assert_allclose(w[:3], [T, 0.5, -0.3], atol=1e-12)
    assert 0 < w[3] < 5.0
    assert min(f) >= 0.0 and max(f) <= F_MAX
    # infeasible tilt: yaw dropped, tilt direction kept, thrust kept
    f, _, sat = allocate(T, 3.0, 1.0, 1.0, VEH.arm, KAPPA, 0.0, F_MAX)
    w = M @ np.array(f)
    assert sat
    assert w[0] == pytest.approx(T, abs=1e-12)
    assert w[3] == pytest.approx(0.0, abs=1e-12)
    assert w[1] / w[2] == pytest.approx(3.0, rel=1e-12)
    # thrust beyond 4 f_max is clipped to it
    f, _, _ = allocate(100.0, 0, 0, 0, VEH.arm, KAPPA, 0.0, F_MAX)
    assert f == (F_MAX,) * 4


# --- rotations and kinematics ------------------------------------------------------------------


def test_desired_attitude_round_trip_R_d_e3_equals_U_over_norm():
    rng = np.random.default_rng(1)
    for _ in range(200):
        U = np.array([*rng.normal(0, 3, 2), rng.uniform(2, 15)])
        psi = rng.uniform(-math.pi, math.pi)
        phi, theta = HierarchicalBLF._desired_attitude(*U, psi)
        Rd = rotation_from_euler(phi, theta, psi)
        np.testing.assert_allclose(Rd[:, 2], U / np.linalg.norm(U), atol=1e-12)


def test_quaternion_and_euler_conversions_agree_with_the_matrix():
    rng = np.random.default_rng(2)
    for _ in range(100):
        e = (rng.uniform(-1.4, 1.4), rng.uniform(-1.4, 1.4), rng.uniform(-3.1, 3.1))
        q = quat_from_euler(*e)
        R = np.empty(9)
        mujoco.mju_quat2Mat(R, np.array(q))
        np.testing.assert_allclose(R.reshape(3, 3), rotation_from_euler(*e), atol=1e-12)
        np.testing.assert_allclose(euler_from_quat(q), e, atol=1e-10)


def test_euler_kinematics_matrix_against_a_numerical_derivative():
    rng = np.random.default_rng(3)
    for _ in range(20):
        e = np.array([rng.uniform(-1, 1), rng.uniform(-1, 1), rng.uniform(-3, 3)])
        om = rng.normal(0, 1, 3)
        h = 1e-6
        q = np.array(quat_from_euler(*e))
        qs = []
        for sgn in (1, -1):
            dq = q.copy()
            mujoco.mju_quatIntegrate(dq, sgn * om, h)  # body-frame rate
            qs.append(np.array(euler_from_quat(dq)))
        fd = (qs[0] - qs[1]) / (2 * h)
        np.testing.assert_allclose(fd, euler_rate_matrix(e[0], e[1]) @ om, rtol=1e-6, atol=1e-8)


def test_command_filter_discretisation_matches_the_continuous_step_response():
    (p11, p12, p21, p22), (g1, g2) = second_order_zoh(80.0, 0.5, 0.001)
    # plain floats (as annotated): the controllers' per-tick products on numpy scalars cost ~10x
    assert all(type(c) is float for c in (p11, p12, p21, p22, g1, g2))
    x = np.zeros(2)
    for _ in range(20):
        x = np.array([p11 * x[0] + p12 * x[1] + g1, p21 * x[0] + p22 * x[1] + g2])
    w, z, t = 80.0, 0.5, 0.02
    wd = w * math.sqrt(1 - z * z)
    exact = 1 - math.exp(-z * w * t) * (
        math.cos(wd * t) + z / math.sqrt(1 - z * z) * math.sin(wd * t)
    )
    assert x[0] == pytest.approx(exact, abs=1e-12)


# --- virtual rates and Lyapunov functions (CONTROL_SPEC 4.4, 5.5, 5.7, 5.8) --------------------


def test_virtual_rates_give_exact_first_order_error_dynamics():
    c = blf()
    g = c.gains
    rng = np.random.default_rng(4)
    for _ in range(100):
        ang = (rng.uniform(-0.8, 0.8), rng.uniform(-0.8, 0.8), rng.uniform(-3, 3))
        om = tuple(rng.normal(0, 1, 3))
        e = tuple(rng.normal(0, 0.2, 3))
        rates_c = tuple(rng.normal(0, 0.5, 3))
        alpha = np.array(c._alpha(ang, om, e, rates_c))
        oe = np.array(om) - alpha
        # CONTROL_SPEC 5.5: e_dot = W(Theta) Omega - Theta_c_dot equals, exactly,
        # (e_p - k_phi e_phi, cf e_q - k_theta cf^2 e_theta, (cf/ct) e_r - k_psi e_psi)
        edot = euler_rate_matrix(ang[0], ang[1]) @ np.array(om) - np.array(rates_c)
        cf, ct = math.cos(ang[0]), math.cos(ang[1])
        want = [
            oe[0] - g["k_phi"] * e[0],
            cf * oe[1] - g["k_theta"] * cf * cf * e[1],
            cf / ct * oe[2] - g["k_psi"] * e[2],
        ]
        np.testing.assert_allclose(edot, want, atol=1e-12)


def test_V_p_is_non_increasing_along_the_ideal_error_system():
    # CONTROL_SPEC 4.4: e_ddot = -kp tanh e - kd tanh v, v_dot = -A tanh v + B e_dot, per axis.
    kp, kd, A, B = 160.0, 20.0, 40.0, 30.0

    def f(x):
        e, ed, v = x
        return np.array([ed, -kp * math.tanh(e) - kd * math.tanh(v), -A * math.tanh(v) + B * ed])

    def V(x):
        e, ed, v = x
        return 0.5 * ed * ed + kp * log_cosh(e) + kd / B * log_cosh(v)

    rng = np.random.default_rng(5)
    for _ in range(5):
        x = np.array([rng.uniform(-0.5, 0.5), rng.uniform(-1, 1), rng.uniform(-0.5, 0.5)])
        h = 1e-4
        vals = [V(x)]
        for _ in range(20000):
            k1 = f(x)
            k2 = f(x + 0.5 * h * k1)
            k3 = f(x + 0.5 * h * k2)
            k4 = f(x + h * k3)
            x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
            vals.append(V(x))
        d = np.diff(vals)
        assert d.max() <= 1e-12 * max(vals[0], 1.0)
        assert vals[-1] < 1e-2 * vals[0]


def test_V_att_non_increasing_in_the_pure_attitude_loop_with_exact_alpha_dot():
    """CONTROL_SPEC 5.7/5.8: rotational dynamics + the BLF law with alpha_dot solved exactly."""
    c = blf()
    g = c.gains
    inertia = np.array(VEH.inertia)
    Ke = np.array(g["K_e"])
    kbp, kbt = g["kb_phi"], g["kb_theta"]

    def ref(t):  # smooth commanded attitude and its derivative
        return (
            np.array([0.3 * math.sin(t), 0.2 * math.cos(0.7 * t), 0.5 * math.sin(0.4 * t)]),
            np.array([0.3 * math.cos(t), -0.14 * math.sin(0.7 * t), 0.2 * math.cos(0.4 * t)]),
        )

    def alpha_of(ang, om, t):
        ac, acd = ref(t)
        e = ang - ac
        e[2] = (e[2] + math.pi) % (2 * math.pi) - math.pi
        return np.array(c._alpha(tuple(ang), tuple(om), tuple(e), tuple(acd))), e

    def beta_of(ang, e):
        cf, ct = math.cos(ang[0]), math.cos(ang[1])
        return np.array(
            [e[0] / (kbp**2 - e[0] ** 2), cf * e[1] / (kbt**2 - e[1] ** 2), cf / ct * e[2]]
        )

    def closed_loop(t, x):
        ang, om = x[:3], x[3:]
        al, e = alpha_of(ang, om, t)
        oe = om - al
        beta = beta_of(ang, e)
        # exact alpha_dot: (I - da/dOm) alpha_dot = da/dAng W Om + da/dt - da/dOm I^-1 (Ke oe+beta)
        h = 1e-6
        Ja = np.column_stack(
            [
                (alpha_of(ang + h * ei, om, t)[0] - alpha_of(ang - h * ei, om, t)[0]) / (2 * h)
                for ei in np.eye(3)
            ]
        )
        Jw = np.column_stack(
            [
                (alpha_of(ang, om + h * ei, t)[0] - alpha_of(ang, om - h * ei, t)[0]) / (2 * h)
                for ei in np.eye(3)
            ]
        )
        at = (alpha_of(ang, om, t + h)[0] - alpha_of(ang, om, t - h)[0]) / (2 * h)
        W = euler_rate_matrix(ang[0], ang[1])
        rhs = Ja @ W @ om + at - Jw @ ((Ke * oe + beta) / inertia)
        ad = np.linalg.solve(np.eye(3) - Jw, rhs)
        tau = np.cross(om, inertia * om) + inertia * ad - Ke * oe - beta
        omd = (tau - np.cross(om, inertia * om)) / inertia
        return np.concatenate([W @ om, omd])

    def V(t, x):
        ang, om = x[:3], x[3:]
        al, e = alpha_of(ang, om, t)
        oe = om - al
        return (
            0.5 * e[2] ** 2
            + 0.5 * math.log(kbp**2 / (kbp**2 - e[0] ** 2))
            + 0.5 * math.log(kbt**2 / (kbt**2 - e[1] ** 2))
            + 0.5 * oe @ (inertia * oe)
        )

    x = np.array([0.5, -0.4, 0.3, 0.5, -0.3, 0.2])  # large initial errors inside the barriers
    h, t = 2e-4, 0.0
    vals = [V(t, x)]
    for _ in range(3000):
        k1 = closed_loop(t, x)
        k2 = closed_loop(t + h / 2, x + h / 2 * k1)
        k3 = closed_loop(t + h / 2, x + h / 2 * k2)
        k4 = closed_loop(t + h, x + h * k3)
        x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        t += h
        vals.append(V(t, x))
    d = np.diff(vals)
    assert d.max() <= 1e-9
    assert vals[-1] < 0.05 * vals[0]


# --- the velocity-free property ----------------------------------------------------------------


def test_measurement_has_no_velocity_field():
    assert not any("vel" in f for f in Measurement._fields)


def _imports(path: Path) -> set[str]:
    tree = ast.parse(path.read_text())
    mods = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            mods |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module:
            mods.add(node.module)
    return mods


def test_the_papers_controller_cannot_reach_the_simulator(repo):
    """Transitively, the controller's modules import neither mujoco nor the plant/run loop."""
    seen, todo = set(), ["quadmj.controllers.hierarchical_blf"]
    while todo:
        mod = todo.pop()
        if mod in seen:
            continue
        seen.add(mod)
        path = repo / (mod.replace(".", "/") + ".py")
        if not path.exists():
            path = repo / mod.replace(".", "/") / "__init__.py"
        for dep in _imports(path):
            assert not dep.startswith(
                ("mujoco", "dm_control", "quadmj.plant", "quadmj.simulate", "quadmj.sensors")
            ), (mod, dep)
            if dep.startswith("quadmj"):
                todo.append(dep)
    assert HierarchicalBLF.oracle_channels == ()


def test_commands_are_bit_identical_when_only_the_true_velocity_differs():
    cmds = []
    for vel in ((0.0, 0.0, 0.0), (0.7, -1.3, 0.4)):
        plant = Plant.from_file()
        plant.reset(
            (0.01, -0.02, 3.0),
            quat_from_euler(0.05, -0.03, 0.2),
            velocity=vel,
            angular_velocity=(0.1, -0.2, 0.05),
        )
        sensors = SensorLayer(plant.layout, None, 0.001, np.random.default_rng(0))
        ctrl = blf()
        ref = Reference((0.0, 0.0, 3.0), (0.1, 0, 0), (0, 0, 0), (0, 0, 0), 0.1, 0.0)
        meas = sensors.measure(0, 0.0, plant.data.sensordata)
        ctrl.start(meas, ref, quat_from_euler(0.05, -0.03, 0.2))
        out = []
        for i in range(5):  # same measurements each time: the state is frozen, not stepped
            out.append(ctrl.step(sensors.measure(i, i * 0.001, plant.data.sensordata), ref))
        cmds.append(out)
    assert cmds[0] == cmds[1]


class _PoisonedVelocity(AttitudeEstimator):
    def update(self, meas):
        super().update(meas)
        self.velocity = (math.nan, math.nan, math.nan)


def _blf_ticks(poison_velocity=False, accelerometer_bias=0.0, n=50):
    """Ticks of the paper controller on a fixed, slightly tilted hover measurement stream."""
    ctrl = blf()
    if poison_velocity:  # the estimator's internal velocity must never reach this controller
        ctrl.estimator = _PoisonedVelocity(EstimatorSettings(), ctrl.period, 9.81)
    ref = Reference((0.0, 0.0, 3.0), (0.1, 0, 0), (0, 0, 0), (0, 0, 0), 0.1, 0.0)
    q0 = quat_from_euler(0.05, -0.03, 0.2)
    f = tuple(np.array(rotation_from_quat(q0)).T @ [0.0, 0.0, 9.81])
    out = []
    for i in range(n):
        fi = (f[0] + accelerometer_bias, f[1], f[2]) if i else f
        meas = Measurement(i * 0.001, (0.01, -0.02, 3.0 - 1e-4 * i), fi, (0.1, -0.2, 0.05))
        if i == 0:
            ctrl.start(meas, ref, q0)
        out.append(ctrl.step(meas, ref))
    return out


def test_the_paper_controller_never_reads_the_estimators_velocity():
    assert HierarchicalBLF.velocity_source == "none"
    assert _blf_ticks() == _blf_ticks(poison_velocity=True)


def test_the_accelerometer_reaches_the_commands():
    # issue 12: it used to be read by nobody (perturbing it left the commands bit-identical)
    base, biased = _blf_ticks(), _blf_ticks(accelerometer_bias=0.05)
    assert base[0] == biased[0]
    assert max(abs(a - b) for a, b in zip(base[-1], biased[-1], strict=True)) > 1e-6


# --- contract: gains, registry, precondition ----------------------------------------------------


def test_unknown_controller_and_unknown_gain_list_what_is_valid():
    with pytest.raises(
        ConfigError, match=r"expected a registered controller \(.*hierarchical_blf.*lee_estimated"
    ):
        registry.get("pid")
    with pytest.raises(ConfigError, match="unknown gain .*valid gains: A, B"):
        HierarchicalBLF.validate_gains({"kq": 1})
    with pytest.raises(
        ConfigError, match=r"kp: expected 3 numbers > 0 \(or one number for all\), got \[-1, 2\]$"
    ):
        HierarchicalBLF.validate_gains({"kp": [-1, 2]})
    assert HierarchicalBLF.validate_gains({"kp": 100})["kp"] == (100.0,) * 3


def test_refuses_to_start_outside_the_barrier():
    c = blf()
    ref = Reference((0, 0, 3.0), (0, 0, 0), (0, 0, 0), (0, 0, 0), 0.0, 0.0)
    meas = Measurement(0.0, (0, 0, 3.0), (0, 0, 9.81), (0, 0, 0))
    with pytest.raises(InitialStateError, match="roll error .* outside the barrier"):
        c.start(meas, ref, quat_from_euler(1.0, 0, 0))
    c.start(meas, ref, quat_from_euler(0.5, 0, 0))  # inside: fine


def test_entry_point_group_lists_the_builtin_controllers():
    assert {"hierarchical_blf", "lee_oracle", "lee_estimated"} <= set(registry.available())


def test_a_third_party_package_adds_a_controller_through_the_entry_point_group(
    tmp_path, monkeypatch
):
    """A package on sys.path that declares a quadmj.controllers entry point is found by name."""
    pkg = tmp_path / "thirdparty_ctrl.py"
    pkg.write_text(
        "from quadmj.controllers.hierarchical_blf import HierarchicalBLF\n"
        "class Mine(HierarchicalBLF):\n"
        "    name = 'thirdparty_blf'\n"
    )
    dist = tmp_path / "thirdparty_ctrl-0.1.dist-info"
    dist.mkdir()
    (dist / "METADATA").write_text("Metadata-Version: 2.1\nName: thirdparty-ctrl\nVersion: 0.1\n")
    (dist / "entry_points.txt").write_text(
        "[quadmj.controllers]\nthirdparty_blf = thirdparty_ctrl:Mine\n"
    )
    monkeypatch.syspath_prepend(str(tmp_path))
    assert "thirdparty_blf" in registry.available()
    cls = registry.get("thirdparty_blf")
    assert cls.__name__ == "Mine" and cls.validate_gains({})["kp"] == (160.0,) * 3


def _short_run(name="hierarchical_blf", sets=(), **kw):
    from quadmj.scenario import load_scenario
    from quadmj.simulate import run

    sc = load_scenario(
        "scenarios/roll_0p3.yaml", [f"controller.name={name}", "duration=0.6", *sets]
    )
    return run(sc, False, **kw).episode


@pytest.mark.parametrize("levels", [False, True])
def test_derived_lyapunov_signals_equal_the_scalar_formulas(levels):
    """derive_signals (per chunk, vectorised) gives V_p_potential (4.4 / 4.5), V_att (5.7) and
    the barrier margins bit for bit as the scalar formulas of the tick would."""
    ep = _short_run(sets=[f"controller.gains.xy_levels={str(levels).lower()}"], chunk_rows=250)
    c = blf(xy_levels=levels)
    g = c.gains
    s = ep.series
    # the tick's position error (control every step: each row is a tick)
    e = (s["measurement/position"] - s["reference/position"]).tolist()
    v = s["controller/v"].tolist()
    ea = s["controller/attitude_error"].tolist()
    oe = s["controller/rate_error"].tolist()
    kp, kd, B, lp, ld = g["kp"], g["kd"], g["B"], g["Lp"], g["Ld"]
    ix, iy, iz = VEH.inertia
    for i in range(len(e)):
        pot = 0.0
        for k in range(3):
            if levels and k < 2:
                term = lp * lp / kp[k] * log_cosh(kp[k] * e[i][k] / lp) + ld * ld / (
                    kd[k] * B[k]
                ) * log_cosh(kd[k] * v[i][k] / ld)
            else:
                term = kp[k] * log_cosh(e[i][k]) + kd[k] / B[k] * log_cosh(v[i][k])
            pot = term if k == 0 else pot + term
        assert s["controller/V_p_potential"][i] == pot
        dp = g["kb_phi"] ** 2 - ea[i][0] * ea[i][0]
        dt = g["kb_theta"] ** 2 - ea[i][1] * ea[i][1]
        v_att = (
            0.5 * ea[i][2] * ea[i][2]
            + 0.5 * math.log(g["kb_phi"] ** 2 / dp)
            + (0.5 * math.log(g["kb_theta"] ** 2 / dt))
            + 0.5 * (ix * oe[i][0] * oe[i][0] + iy * oe[i][1] * oe[i][1] + iz * oe[i][2] * oe[i][2])
        )
        assert s["controller/V_att"][i] == v_att
        assert s["controller/barrier_margin"][i].tolist() == [
            1.0 - abs(ea[i][0]) / g["kb_phi"],
            1.0 - abs(ea[i][1]) / g["kb_theta"],
        ]
    assert "controller/position_error" not in s  # the auxiliary signal is not recorded


def test_derived_signals_of_a_subclass_across_chunks_and_held_between_ticks(monkeypatch):
    """A plugin that extends the paper's controller with one appended signal and one derived
    signal: both recorded in their columns, the derived one per tick and held in between, with
    chunks that cut the ticks anywhere; the inherited signals are unchanged."""

    class Extended(HierarchicalBLF):
        name = "test_extended_blf"
        signal_names = (*HierarchicalBLF.signal_names, "tick_count", "thrust_squared")
        signal_sizes = (*HierarchicalBLF.signal_sizes, 1, 1)
        derived_signals = (*HierarchicalBLF.derived_signals, "thrust_squared")

        def reset(self, meas, ref):
            self._n = 0.0
            super().reset(meas, ref)

        def update(self, meas, ref):
            self._n += 1.0
            return super().update(meas, ref)

        def signals(self):
            return (*super().signals(), self._n)

        def derive_signals(self, signals):
            out = dict(super().derive_signals(signals))
            out["thrust_squared"] = signals["thrust"] ** 2
            return out

    monkeypatch.setitem(registry._runtime, Extended.name, Extended)
    sets = ["control_period=0.003"]
    ep = _short_run(Extended.name, sets, chunk_rows=100)
    base = _short_run(sets=sets, chunk_rows=4096)
    s = ep.series
    n = len(ep)
    np.testing.assert_array_equal(s["controller/tick_count"], np.arange(n) // 3 + 1.0)
    np.testing.assert_array_equal(s["controller/thrust_squared"], s["controller/thrust"] ** 2)
    for key, value in base.series.items():
        np.testing.assert_array_equal(s[key], value, err_msg=key)


def test_derive_signals_of_the_wrong_shape_is_an_error(monkeypatch):
    class Wrong(HierarchicalBLF):
        name = "test_wrong_derived"

        def derive_signals(self, signals):
            out = dict(super().derive_signals(signals))
            out["V_att"] = out["V_att"][:-1]
            return out

    monkeypatch.setitem(registry._runtime, Wrong.name, Wrong)
    with pytest.raises(ValueError, match="derive_signals.*'V_att'"):
        _short_run(Wrong.name)


def test_tick_signals_lists_what_signals_returns():
    c = blf()
    assert [n for n, _ in c.tick_signals()][:2] == ["position_error", "v"]
    assert not {"V_p_potential", "V_att", "barrier_margin"} & {n for n, _ in c.tick_signals()}
    assert sum(size for _, size in c.tick_signals()) == 35 - 4 + 3


def test_wrap_angle_of_arrays_equals_the_remainder_formula_bit_for_bit():
    """The array fast path (no remainder when everything is already in [-pi, pi)) changes no
    bit: in range, around the ends, far out of range, non-finite, float32."""
    from quadmj.rotations import TWO_PI, wrap_angle

    rng = np.random.default_rng(0)
    ends = [math.pi, -math.pi, np.nextafter(math.pi, 0.0), np.nextafter(-math.pi, -4.0), -0.0]
    cases = [
        rng.uniform(-1e-3, 1e-3, (50, 3)),
        rng.uniform(-math.pi, math.pi, 200),
        np.array(ends),
        rng.standard_normal(100) * 20.0,
        np.array([0.1, np.nan, np.inf]),
        rng.uniform(-3.0, 3.0, 30).astype(np.float32),
    ]
    for a in cases:
        with np.errstate(invalid="ignore"):  # inf % 2 pi
            want = (a + math.pi) % TWO_PI - math.pi
            got = wrap_angle(a)
        assert got.dtype == want.dtype
        np.testing.assert_array_equal(got.view(np.uint8), want.view(np.uint8))
