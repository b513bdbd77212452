"""Default gains per vehicle (quadmj.controllers.gains): the paper's exactly, the others
time-scaled, explicit gains winning, and every vehicle flying every controller (shortened)."""

from __future__ import annotations

import math
import runpy
import struct

import numpy as np
import pytest

from quadmj.controllers import registry
from quadmj.controllers.gains import authority, blf_scales, lee_scales
from quadmj.controllers.hierarchical_blf import HierarchicalBLF
from quadmj.controllers.lee import LeeEstimated
from quadmj.resources import bundled_scenarios, bundled_vehicles
from quadmj.scenario import load_scenario
from quadmj.vehicle_models import nominal_vehicle, reference_vehicle

BUILTINS = ("hierarchical_blf", "lee_oracle", "lee_estimated", "lee_ins")
OTHERS = tuple(sorted(v for v in bundled_vehicles() if v != "paper"))


def _bits(value):
    if isinstance(value, tuple):
        return tuple(_bits(v) for v in value)
    if isinstance(value, float):
        return struct.pack("<d", value)
    return value


def _nominal(name: str):
    sc = load_scenario(bundled_scenarios()["circle"], [f"plant.vehicle={name}"])
    return nominal_vehicle(sc.plant.model, sc.plant.vehicle)


@pytest.mark.parametrize("name", BUILTINS)
def test_the_papers_vehicle_gets_the_printed_gains_bit_for_bit(name):
    cls = registry.get(name)
    ref = reference_vehicle()
    derived = cls.default_gains(ref, ref)
    assert {k: _bits(v) for k, v in derived.items()} == {k: _bits(v) for k, v in cls.GAINS.items()}
    for vehicle in ((), ("plant.vehicle=paper",)):
        oracle = "controller.oracle=" + ("[velocity]" if name == "lee_oracle" else "[]")
        sc = load_scenario(
            bundled_scenarios()["step_x"], [f"controller.name={name}", oracle, *vehicle]
        )
        got = {k: _bits(v) for k, v in sc.controller.gains.items()}
        assert got == {k: _bits(v) for k, v in cls.GAINS.items()}


def test_the_papers_authority_is_the_specs():
    """CONTROL_SPEC 2.1: |tau_x|, |tau_y| <= l T / 2 and |tau_z| <= (c/k) T at the hover
    collective; T/W = 4 k w_max^2 / (m g) = 4.92."""
    v = reference_vehicle()
    a = authority(v)
    t = v.mass * v.gravity
    assert a.thrust_to_weight == pytest.approx(4 * 1.41e-5 * 1000**2 / (1.169 * 9.81))
    assert a.angular[0] == pytest.approx(0.2125 * t / 2 / 0.024, rel=1e-12)
    assert a.angular[1] == pytest.approx(0.2125 * t / 2 / 0.024, rel=1e-12)
    assert a.angular[2] == pytest.approx((1.84e-6 / 1.41e-5) * t / 0.032, rel=1e-12)
    assert a.climb == pytest.approx(56.4 / 1.169 - 9.81)


@pytest.mark.parametrize("name", OTHERS)
def test_derived_loops_are_the_printed_ones_slowed_in_time(name):
    """Time scaling by s multiplies every closed-loop pole by s: the x/y position loop's cubic
    s^3 + A s^2 + (kp + kd B) s + kp A (CONTROL_SPEC 4.4) and the rate loop's pole K_e / I."""
    v, ref = _nominal(name), reference_vehicle()
    g, p = HierarchicalBLF.default_gains(v, ref), HierarchicalBLF.GAINS
    s = blf_scales(v, p, ref)

    def poles(gains, axis):
        a, b, kp, kd = (gains[k][axis] for k in ("A", "B", "kp", "kd"))
        return np.sort_complex(np.roots([1.0, a, kp + kd * b, kp * a]))

    np.testing.assert_allclose(poles(g, 0), s.roll_pitch * poles(p, 0), rtol=1e-9)
    np.testing.assert_allclose(poles(g, 2), s.vertical * poles(p, 2), rtol=1e-9)
    assert g["K_e"][0] / v.inertia[0] == pytest.approx(
        s.roll_pitch * p["K_e"][0] / ref.inertia[0], rel=1e-12
    )
    assert g["K_e"][2] / v.inertia[2] == pytest.approx(s.yaw * p["K_e"][2] / ref.inertia[2])
    # the barrier weight scales with the rotational energy I w^2; the barriers are angles
    assert g["kb_phi"] == p["kb_phi"] and g["kb_theta"] == p["kb_theta"]
    assert 0.0 < g["blf_weight"] < p["blf_weight"]


@pytest.mark.parametrize("name", OTHERS)
def test_every_loop_respects_the_motor_lag_and_the_rotor_limits(name):
    """Each rate loop's w tau_m <= 2 sqrt(3) (30 deg phase margin behind the motor lag), and the
    torque at the paper's saturating attitude error stays within the vehicle's authority share."""
    v, ref = _nominal(name), reference_vehicle()
    tau = v.motor_time_constant
    g = HierarchicalBLF.default_gains(v, ref)
    for axis in range(3):
        assert g["K_e"][axis] / v.inertia[axis] * tau <= 2 * math.sqrt(3) * (1 + 1e-12)
    lee = LeeEstimated.default_gains(v, ref)
    for axis in range(3):
        # the Lee attitude loop J s^2 + kW s + kR: its fastest mode
        w = max(abs(np.roots([v.inertia[axis], lee["kW"][axis], lee["kR"][axis]])))
        assert w * tau <= 2 * math.sqrt(3) * (1 + 1e-12)
        # stiffness against authority no larger than the printed design's on the paper vehicle
        ratio = lee["kR"][axis] / (v.inertia[axis] * authority(v).angular[axis])
        ref_ratio = LeeEstimated.GAINS["kR"][axis] / (
            ref.inertia[axis] * authority(ref).angular[axis]
        )
        assert ratio <= ref_ratio * (1 + 1e-12)
    # no vehicle is made faster than the printed design
    s = lee_scales(v, LeeEstimated.GAINS, ref)
    assert max(s.roll_pitch, s.yaw, s.vertical) <= 1.0


def test_explicit_gains_win_and_the_rest_follow_the_vehicle():
    sc = load_scenario(
        bundled_scenarios()["circle"],
        ["plant.vehicle=crazyflie", "controller.gains={kp: [1, 2, 3], k_phi: 0.5}"],
    )
    g = sc.controller.gains
    assert g["kp"] == (1.0, 2.0, 3.0) and g["k_phi"] == 0.5
    derived = HierarchicalBLF.default_gains(_nominal("crazyflie"), reference_vehicle())
    assert g["K_e"] == derived["K_e"] != HierarchicalBLF.GAINS["K_e"]
    # the mismatch overrides do not retune: gains come from the nominal vehicle file
    mass = load_scenario(
        bundled_scenarios()["circle"],
        ["plant.vehicle=crazyflie", "plant.mass_scale=1.3", "plant.controller_model=actual"],
    )
    assert mass.controller.gains["K_e"] == derived["K_e"]


@pytest.mark.parametrize("vehicle", OTHERS)
@pytest.mark.parametrize("controller", BUILTINS)
def test_every_vehicle_flies_every_controller_shortened(repo, vehicle, controller):
    """The acceptance matrix (docs/vehicle_matrix.py runs it in full), each run cut at 3.5 s:
    the hover start, the start of the descent, the step's whole move and the circle's ramp."""
    script = runpy.run_path(str(repo / "docs" / "vehicle_matrix.py"))
    for scenario in script["ACCEPTANCE"]:
        cell = script["cell"]
        out = cell(vehicle, controller, scenario, quick=3.5)
        assert out["termination"] == "completed", out
        assert out["position_error_max_m"] < 0.2, out


def test_the_gains_tables_in_docs_are_current(repo):
    script = runpy.run_path(str(repo / "docs" / "make_gains_table.py"))
    assert script["main"](["--check"]) == 0, "run python docs/make_gains_table.py --write"


def test_a_vehicle_that_cannot_hover_is_refused_in_one_line(tmp_path):
    import re

    from quadmj.errors import ConfigError

    src = bundled_vehicles()["crazyflie"].read_text().replace('data="0 2500"', 'data="0 1100"')
    src = re.sub(r'ctrlrange="0 [0-9.e-]+"', f'ctrlrange="0 {2.3e-8 * 1100**2!r}"', src)
    weak = tmp_path / "weak.xml"
    weak.write_text(src)
    with pytest.raises(ConfigError, match=r"plant\.vehicle: the vehicle cannot hover: .* 0\.42 "):
        load_scenario(bundled_scenarios()["step_x"], [f"plant.vehicle={weak}"])
