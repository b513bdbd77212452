"""Closed-loop runs against CONTROL_SPEC 10-11 and the run loop's contracts."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from quadmj.errors import ConfigError, InitialStateError
from quadmj.metrics import TIMING_METRICS
from quadmj.scenario import load_scenario
from quadmj.simulate import Termination, run

REPO = Path(__file__).resolve().parent.parent
SCENARIOS = REPO / "scenarios"


@pytest.fixture(scope="module")
def paper():
    return run(load_scenario(SCENARIOS / "hover_yaw.yaml"))


def test_paper_scenario_lands_on_the_reference_numbers(paper):
    """CONTROL_SPEC 11: max |e_z| 4.66 mm, RMS 0.24 mm, x = y = roll = pitch = 0, yaw error vs
    psi_c <= 0.72 mrad, 2 % yaw settling 1.46 s, rotors within [385, 509] rad/s, no saturation."""
    m = paper.metrics
    assert paper.termination is Termination.COMPLETED
    ex, ey, ez = m["position_error_max_m_xyz"]
    assert ez == pytest.approx(4.66e-3, rel=0.02)
    assert m["position_error_rms_m_xyz"][2] == pytest.approx(0.24e-3, rel=0.03)
    assert ex < 1e-12 and ey < 1e-12
    roll, pitch, yaw = m["attitude_error_max_rad_rpy"]
    assert roll < 1e-12 and pitch < 1e-12
    assert yaw <= 0.72e-3 * 1.02
    assert m["yaw_settling_time_s"] == pytest.approx(1.46, abs=0.02)
    assert m["rotor_saturation_fraction"] == 0.0
    # the reference quotes [385, 509]; quadmj's first tick (rest vs -0.1 m/s) dips to 383.4
    assert 380.0 < m["rotor_speed_min_rad_s"] < 390.0
    assert 505.0 < m["rotor_speed_max_rad_s"] < 512.0
    ez_t = np.abs(paper.episode["error/position"][:, 2])
    t = paper.episode.t
    assert t[np.nonzero(ez_t > 1e-3)[0][-1]] < 0.22  # |e_z| < 1 mm after about 0.21 s


def test_V_z_non_increasing_along_the_paper_run(paper):
    """CONTROL_SPEC 4.4 on the z axis, with the attitude loop exact (roll = pitch = 0 here).

    V_p is non-increasing for the continuous loop. The 1 kHz zero-order-hold controller reacts one
    step late, so V_p may rise by O(h^2) on single steps (measured: 3.8e-6 on a V_p(0) of 5e-3 at
    the first step); those rises must vanish as the step shrinks.
    """
    vp = paper.episode["controller/V_p"]
    assert vp.max() <= vp[0] * (1 + 5e-3)
    assert vp[-1] < 1e-6 * vp[0]
    rises = []
    for h in ("0.001", "0.0005"):
        r = run(load_scenario(SCENARIOS / "hover_yaw.yaml", ["duration=1", f"timestep={h}"]))
        d = np.diff(r.episode["controller/V_p"])
        rises.append(d[d > 0].sum())
    assert rises[1] < 0.5 * rises[0]


def test_barrier_margin_recorded_and_never_crossed_while_unsaturated():
    r = run(load_scenario(SCENARIOS / "roll_0p2.yaml"))
    ep = r.episode
    margin = ep["controller/barrier_margin"]
    assert r.termination is Termination.COMPLETED
    assert margin.min() > 0.0
    assert max(r.metrics["position_error_max_m_xyz"][1], 0) == pytest.approx(0.013, abs=0.0015)
    unsat = ep["controller/saturated"] == 0
    assert margin[unsat].min() > 0.0


def test_paper_form_crosses_the_barrier_from_0p3_rad_and_stops_cleanly():
    """CONTROL_SPEC 10: at 0.3 rad the paper form saturates, winds up and crosses the barrier."""
    sc = load_scenario(SCENARIOS / "roll_0p3.yaml", ["controller.gains={}"])
    r = run(sc)
    assert r.termination is Termination.BARRIER_CROSSED
    assert not r.passed and r.exit_code == 1
    assert len(r.episode) > 0 and r.episode.meta["termination"]["reason"] == "barrier_crossed"
    # crossing happens only after the rotors saturated: the guarantee needs unsaturated rotors
    assert r.episode["controller/saturated"].max() == 1.0


@pytest.mark.parametrize("name", ["circle", "figure8"])
def test_lee_oracle_converges_with_sub_centimetre_error(name):
    sc = load_scenario(
        SCENARIOS / f"{name}.yaml", ["controller.name=lee_oracle", "controller.oracle=[velocity]"]
    )
    r = run(sc)
    assert r.termination is Termination.COMPLETED
    assert r.metrics["position_error_max_m"] < 0.01
    assert r.metrics["uses_velocity"] is True
    assert r.to_json()["uses_velocity"] is True
    e = np.linalg.norm(r.episode["error/position"], axis=1)
    assert e[-2000:].max() < 0.005  # converged: the last 2 s stay within 5 mm


def test_oracle_channel_must_be_enabled_explicitly():
    with pytest.raises(ConfigError, match="oracle"):
        run(load_scenario(SCENARIOS / "circle.yaml", ["controller.name=lee_oracle"]))


def test_refuses_to_start_outside_the_barrier():
    sc = load_scenario(SCENARIOS / "roll_0p2.yaml", ["initial.attitude=[1.0, 0, 0]"])
    with pytest.raises(InitialStateError, match="outside the barrier"):
        run(sc)


def test_same_scenario_and_seed_give_identical_metrics():
    ov = ["duration=3"]
    a = run(load_scenario(SCENARIOS / "gyro_noise_bias.yaml", ov)).metrics
    b = run(load_scenario(SCENARIOS / "gyro_noise_bias.yaml", ov)).metrics
    c = run(load_scenario(SCENARIOS / "gyro_noise_bias.yaml", [*ov, "seed=4"])).metrics
    strip = lambda m: {k: v for k, v in m.items() if k not in TIMING_METRICS}  # noqa: E731
    assert strip(a) == strip(b)
    assert strip(a) != strip(c)


def test_unstable_gains_end_as_non_finite_or_fly_away_with_outputs(tmp_path):
    from quadmj.run import main

    def run_cli(*overrides: str) -> int:
        args = [str(SCENARIOS / "step_x.yaml"), "--out", str(tmp_path), "--no-progress"]
        for ov in ("termination.check_barrier=false", *overrides):
            args += ["--set", ov]
        return main(args)

    assert run_cli("controller.gains.K_e=-7") == 2  # negative gains: bad input, not an experiment
    # A -> 0 turns the filter output into v = B e: no damping left, and the loop oscillates
    # with growing amplitude (A = 40 is the paper's value)
    code = run_cli("controller.gains.A=0.001", "duration=8")
    assert code == 1
    doc = json.loads((tmp_path / "step_x.metrics.json").read_text())
    assert doc["termination"]["reason"] in ("non_finite", "fly_away", "ground_contact")
    assert doc["passed"] is False
    from quadmj.recording import read_recording

    ep = read_recording(tmp_path / "step_x.rrd")
    assert 0 < len(ep) < 8000
    assert ep.meta["termination"]["reason"] == doc["termination"]["reason"]


def test_mujoco_divergence_stops_the_run_and_writes_no_log(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    sc = load_scenario(SCENARIOS / "step_x.yaml", ["initial.angular_velocity=[1.0e+12, 0, 0]"])
    r = run(sc)
    assert r.termination is Termination.NON_FINITE
    assert "MuJoCo" in r.message and "QVEL" in r.message
    assert not (tmp_path / "MUJOCO_LOG.TXT").exists()


def test_ground_contact_terminates():
    sc = load_scenario(
        SCENARIOS / "hover_yaw.yaml",
        ["initial.position=[0, 0, 0.5]", "reference.params.depth=1.0", "duration=10"],
    )
    r = run(sc)
    assert r.termination is Termination.GROUND_CONTACT


def test_mass_error_leaves_the_predicted_steady_offset():
    r = run(load_scenario(SCENARIOS / "mass_plus20.yaml", ["duration=20"]))
    ez = r.episode["error/position"][-1, 2]
    g, kp = 9.81, 160.0
    assert ez == pytest.approx(-math.atanh(0.2 * g / kp), rel=0.01)


def test_cli_end_to_end_hover_yaw(tmp_path):
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "quadmj.run",
            str(SCENARIOS / "hover_yaw.yaml"),
            "--out",
            str(tmp_path),
        ],
        capture_output=True,
        text=True,
        cwd=REPO,
        timeout=300,
        check=False,
    )
    assert proc.returncode == 0, proc.stderr
    assert "hover_yaw" in proc.stdout and "PASS" in proc.stdout
    assert proc.stderr == ""  # no warnings, no progress bar when stderr is not a terminal
    doc = json.loads((tmp_path / "hover_yaw.metrics.json").read_text())
    for key in (
        "scenario",
        "passed",
        "termination",
        "metrics",
        "thresholds",
        "violations",
        "versions",
    ):
        assert key in doc
    assert doc["passed"] is True and doc["violations"] == []
    assert set(doc["versions"]) >= {"quadmj", "mujoco", "git_commit"}
    assert (tmp_path / "hover_yaw.rrd").stat().st_size > 0


@pytest.mark.parametrize(
    "args, needle",
    [
        (["nope.yaml"], "nope.yaml: file not found"),
        (["{s}/hover_yaw.yaml", "--set", "duraton=3"], "--set: duraton: unknown key"),
        (
            ["{s}/hover_yaw.yaml", "--set", "controller.gains.kp=[-1, 2]"],
            "--set: controller.gains.kp: expected 3 numbers > 0 (or one number for all), "
            "got [-1, 2]",
        ),
        (
            ["{s}/roll_0p2.yaml", "--set", "initial.attitude=[1.2, 0, 0]"],
            "--set: initial: initial roll error",
        ),
        (
            ["{s}/hover_yaw.yaml", "--set", "controller.name=pid"],
            "--set: controller.name: expected a registered controller (",
        ),
    ],
)
def test_cli_bad_input_is_one_line_exit_2(args, needle, tmp_path):
    args = [a.format(s=SCENARIOS) for a in args]
    proc = subprocess.run(
        [sys.executable, "-m", "quadmj.run", *args, "--out", str(tmp_path)],
        capture_output=True,
        text=True,
        cwd=tmp_path,
        timeout=120,
        check=False,
    )
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1, proc.stderr
    assert needle in lines[0]
    assert "Traceback" not in proc.stderr


@pytest.mark.parametrize(
    "period, stable", [(0.002, True), (0.006, True), (0.008, False), (0.010, False)]
)
def test_control_period_limit_matches_the_zero_order_hold_analysis(period, stable):
    """CONTROL_SPEC 7: the rate loop K_e/I_x = 292 rad/s needs K_e h/I_x < 2 (h < 6.9 ms); the
    reference is clean at 1-6 ms and falls into a saturating limit cycle at 7, 8 and 10 ms."""
    r = run(
        load_scenario(
            SCENARIOS / "roll_0p2.yaml",
            [f"control_period={period}", "duration=5", "termination.check_barrier=false"],
        )
    )
    sat = r.metrics["rotor_saturation_fraction"]
    last_second = r.episode["rotor/saturated"][-1000:]
    if stable:
        assert sat < 0.15 and last_second.max() == 0.0
        assert r.metrics["position_error_final_m"] < 1e-6
    else:
        assert sat > 0.5 and last_second.mean() > 0.5


def test_perturbing_the_accelerometer_changes_the_flight():
    """Issue 12: the accelerometer is really used (it once changed nothing); the estimator turns
    a bias into a tilt estimate and the vehicle flies differently."""
    base = ["duration=2"]
    clean = run(load_scenario(SCENARIOS / "step_x.yaml", base))
    biased = run(
        load_scenario(
            SCENARIOS / "step_x.yaml",
            [*base, "sensors.accelerometer={bias_initial_std: 0.05}", "seed=3"],
        )
    )
    noisy = run(
        load_scenario(SCENARIOS / "step_x.yaml", [*base, "sensors.accelerometer={noise_std: 0.05}"])
    )
    p = clean.episode["truth/position"]
    for other in (biased, noisy):
        assert np.abs(other.episode["truth/position"] - p).max() > 1e-6
    # a bias b_a is a tilt of b_a/g to the estimator, which the vehicle then flies
    assert biased.metrics["tilt_estimate_error_max_rad"] > 1e-3


def test_the_estimator_keeps_the_paper_result_on_the_paper_scenario():
    """CONTROL_SPEC 11 with the estimator in the loop (ideal sensors): the same run as on the
    true attitude, to the last digits that matter."""
    est = run(load_scenario(SCENARIOS / "hover_yaw.yaml", ["duration=3"]))
    ora = run(
        load_scenario(SCENARIOS / "hover_yaw.yaml", ["duration=3", "controller.oracle=[attitude]"])
    )
    assert est.metrics["uses_attitude_oracle"] is False and ora.metrics["uses_attitude_oracle"]
    ez, ez_o = (
        est.metrics["position_error_max_m_xyz"][2],
        ora.metrics["position_error_max_m_xyz"][2],
    )
    assert ez == pytest.approx(4.66e-3, rel=0.1) and ez == pytest.approx(ez_o, rel=1e-9)
    assert max(est.metrics["position_error_max_m_xyz"][:2]) < 1e-6
    assert max(est.metrics["attitude_error_max_rad_rpy"][:2]) < 1e-6
    assert est.metrics["tilt_estimate_error_max_rad"] < 1e-12
