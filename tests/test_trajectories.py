"""Tests for quadmj.trajectories: analytic derivatives, paper values, waypoints, validation."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from quadmj.errors import ConfigError
from quadmj.trajectories import TRAJECTORY_TYPES, YAW_MODES, Waypoints, build_trajectory
from quadmj.types import Reference

ORIGIN = (0.3, -0.2, 1.5)
H = 1e-5  # finite-difference step [s]

# type name -> (cfg, time range to probe, times to stay H-clear of: jerk is not continuous there)
CASES = {
    "paper": ({"type": "paper"}, (0.0, 40.0), ()),
    "paper_custom": (
        {"type": "paper", "params": {"depth": -2.0, "time_constant": 3.0}},
        (0.0, 10.0),
        (),
    ),
    "hover": ({"type": "hover", "params": {"position": [1, 2, 3]}}, (0.0, 5.0), ()),
    "min_jerk_step": (
        {"type": "min_jerk_step", "params": {"end": [1, -2, 0.5], "t0": 1.0, "duration": 2.0}},
        (0.0, 4.0),
        (1.0, 3.0),
    ),
    "circle": ({"type": "circle", "params": {"radius": 1.5, "period": 4.0}}, (0.0, 10.0), ()),
    "circle_ramp": (
        {"type": "circle", "params": {"radius": 1.5, "period": 4.0, "ramp": 3.0}},
        (0.0, 6.0),
        (),
    ),
    "figure8": ({"type": "figure8", "params": {"size": 2.0, "period": 6.0}}, (0.0, 10.0), ()),
    "figure8_ramp": (
        {"type": "figure8", "params": {"size": 2.0, "period": 6.0, "ramp": 4.0}},
        (0.0, 8.0),
        (),
    ),
    "helix_ramp": (
        {
            "type": "helix",
            "params": {"radius": 1.0, "period": 5.0, "ramp": 2.0, "climb_rate": 0.3},
        },
        (0.0, 6.0),
        (),
    ),
    "waypoints_min_jerk": (
        {
            "type": "waypoints",
            "params": {
                "points": [[0, 0, 0], [1, 0, 0.5], [1, 2, 0.5], [-1, 1, 0]],
                "times": [0.5, 2.0, 3.0, 6.0],
            },
        },
        (0.0, 7.0),
        (0.5, 6.0),
    ),
    "waypoints_min_snap": (
        {
            "type": "waypoints",
            "params": {
                "points": [[0, 0, 0], [1, 0, 0.5], [1, 2, 0.5], [-1, 1, 0]],
                "speed": 1.0,
                "method": "min_snap",
            },
        },
        (0.0, 8.0),
        (),
    ),
    "waypoints_rest": (
        {
            "type": "waypoints",
            "params": {
                "points": [[0, 0, 0], [1, 0, 0.5], [1, 2, 0.5]],
                "times": [0.0, 1.0, 3.0],
                "method": "rest_to_rest",
            },
        },
        (0.0, 4.0),
        (0.0, 1.0, 3.0),
    ),
}


PAIRS = (("position", "velocity"), ("velocity", "acceleration"), ("acceleration", "jerk"))


def _probe_times(span, avoid, n=60, seed=0):
    rng = np.random.default_rng(seed)
    ts = rng.uniform(span[0] + 2 * H, span[1], n).tolist()
    return [t for t in ts if all(abs(t - a) > 10 * H for a in avoid)]


def _fd(f, t):
    a = np.asarray(f(t + H))
    b = np.asarray(f(t - H))
    return (a - b) / (2 * H)


@pytest.mark.parametrize("name", sorted(CASES))
def test_derivatives_match_finite_differences(name):
    cfg, span, avoid = CASES[name]
    traj = build_trajectory(cfg, ORIGIN)
    moved = 0.0
    for t in _probe_times(span, avoid):
        ref = traj.sample(t)
        assert isinstance(ref, Reference)
        for lower, upper in PAIRS:
            fd = _fd(lambda s, lower=lower: getattr(traj.sample(s), lower), t)
            exact = np.asarray(getattr(ref, upper))
            scale = 1.0 + np.abs(exact).max()
            assert np.allclose(fd, exact, atol=2e-5 * scale, rtol=0), (name, t, upper, fd, exact)
        moved = max(moved, float(np.abs(np.asarray(ref.velocity)).max()))
        assert all(type(x) is float for v in ref[:4] for x in v)
        assert type(ref.yaw) is float and type(ref.yaw_rate) is float
    if name != "hover":
        assert moved > 0.05  # the probe actually saw motion (not a vacuous test)


@pytest.mark.parametrize(
    "name", ["circle_ramp", "figure8_ramp", "helix_ramp", "waypoints_min_snap"]
)
def test_heading_yaw_rate_matches_finite_difference(name):
    cfg, span, avoid = CASES[name]
    traj = build_trajectory({**cfg, "yaw": {"mode": "heading", "offset": 0.4}}, ORIGIN)
    checked = 0
    for t in _probe_times(span, avoid, seed=1):
        ref = traj.sample(t)
        vx, vy = ref.velocity[:2]
        if math.hypot(vx, vy) < 0.05:
            continue
        assert math.isclose(
            math.remainder(ref.yaw - math.atan2(vy, vx) - 0.4, 2 * math.pi), 0.0, abs_tol=1e-12
        )
        assert -math.pi <= ref.yaw <= math.pi
        fd = math.remainder(traj.sample(t + H).yaw - traj.sample(t - H).yaw, 2 * math.pi) / (2 * H)
        assert math.isclose(fd, ref.yaw_rate, abs_tol=1e-4 * (1 + abs(fd))), (t, fd, ref.yaw_rate)
        checked += 1
    assert checked > 20


def test_heading_yaw_holds_when_reference_is_at_rest():
    cfg = {
        "type": "min_jerk_step",
        "params": {"end": [0, 1, 0], "t0": 1.0, "duration": 2.0},
        "yaw": {"mode": "heading", "value": 0.25},
    }
    traj = build_trajectory(cfg, ORIGIN)
    assert traj.sample(0.5).yaw == 0.25  # before any motion: the initial value
    assert math.isclose(traj.sample(2.0).yaw, math.pi / 2)  # moving along +y
    rest = traj.sample(5.0)
    assert math.isclose(rest.yaw, math.pi / 2) and rest.yaw_rate == 0.0  # held after stopping


def test_paper_reference_values():
    traj = build_trajectory({"type": "paper"}, (0.0, 0.0, 2.0))
    r0 = traj.sample(0.0)
    assert r0.position == (0.0, 0.0, 2.0)
    assert math.isclose(r0.velocity[2], -0.1, rel_tol=1e-15)
    assert math.isclose(r0.acceleration[2], 0.01, rel_tol=1e-15)
    assert math.isclose(r0.jerk[2], -0.001, rel_tol=1e-15)
    r10 = traj.sample(10.0)
    assert math.isclose(r10.position[2], 2.0 - (1.0 - math.exp(-1.0)), rel_tol=1e-15)
    assert r10.position[:2] == (0.0, 0.0) and r10.velocity[:2] == (0.0, 0.0)
    assert math.isclose(traj.sample(200.0).position[2], 1.0, abs_tol=1e-8)
    assert traj.sample(19.999).yaw == 0.0
    assert traj.sample(20.0).yaw == math.pi / 4
    assert traj.sample(29.999).yaw == math.pi / 4
    assert traj.sample(30.0).yaw == 0.0
    assert all(traj.sample(t).yaw_rate == 0.0 for t in (0.0, 20.0, 25.0, 30.0))
    assert traj.step_times == (0.0, 20.0, 30.0)


def test_paper_yaw_can_be_overridden():
    traj = build_trajectory({"type": "paper", "yaw": {"mode": "constant", "value": 0.3}}, ORIGIN)
    assert traj.sample(25.0).yaw == 0.3
    assert traj.step_times == (0.0,)


def test_min_jerk_step_ends_and_peak_velocity():
    start, end = np.array([0.0, 1.0, 0.0]), np.array([2.0, -1.0, 1.0])
    cfg = {
        "type": "min_jerk_step",
        "params": {"start": start.tolist(), "end": end.tolist(), "t0": 2.0, "duration": 4.0},
    }
    traj = build_trajectory(cfg, ORIGIN)
    org = np.asarray(ORIGIN)
    for t, point in ((0.0, start), (2.0, start), (6.0, end), (9.0, end)):
        ref = traj.sample(t)
        assert np.allclose(ref.position, org + point, atol=1e-14)
        assert np.allclose(ref.velocity, 0.0, atol=1e-14)
        assert np.allclose(ref.acceleration, 0.0, atol=1e-14)
    for t, point in ((2.0 + 1e-9, start), (6.0 - 1e-9, end)):  # continuous at both ends
        ref = traj.sample(t)
        assert np.allclose(ref.position, org + point, atol=1e-12)
        assert np.allclose(ref.velocity, 0.0, atol=1e-12)
        assert np.allclose(ref.acceleration, 0.0, atol=1e-7)
    mid = traj.sample(4.0)
    dist = np.linalg.norm(end - start)
    assert math.isclose(np.linalg.norm(mid.velocity), 1.875 * dist / 4.0, rel_tol=1e-12)
    assert np.allclose(mid.position, org + (start + end) / 2, atol=1e-14)
    speeds = [np.linalg.norm(traj.sample(t).velocity) for t in np.linspace(2, 6, 401)]
    assert max(speeds) <= 1.875 * dist / 4.0 + 1e-12
    assert traj.step_times == (2.0,)


@pytest.mark.parametrize("ramp", [0.0, 2.5])
def test_circle_radius_speed_and_start(ramp):
    radius, period = 1.2, 5.0
    traj = build_trajectory(
        {"type": "circle", "params": {"radius": radius, "period": period, "ramp": ramp}}, ORIGIN
    )
    start = traj.sample(0.0)
    assert np.allclose(start.position, ORIGIN, atol=1e-14)  # passes through the origin at t = 0
    if ramp:
        assert start.velocity == (0.0, 0.0, 0.0) and start.acceleration == (0.0, 0.0, 0.0)
    centre = np.asarray(ORIGIN) + np.array([-radius, 0.0, 0.0])
    for t in np.linspace(ramp, ramp + 2 * period, 37):
        ref = traj.sample(float(t))
        rel = np.asarray(ref.position) - centre
        assert math.isclose(np.linalg.norm(rel), radius, rel_tol=1e-13)
        assert rel[2] == pytest.approx(0.0, abs=1e-15)
        assert math.isclose(
            np.linalg.norm(ref.velocity), 2 * math.pi * radius / period, rel_tol=1e-12
        )
        # Centripetal acceleration only: |a| = v^2 / R, pointing at the centre.
        acc = np.asarray(ref.acceleration)
        assert np.allclose(acc, -rel * (2 * math.pi / period) ** 2, atol=1e-12)
    # During the ramp the speed rises monotonically from 0 to full speed.
    if ramp:
        speeds = [np.linalg.norm(traj.sample(t).velocity) for t in np.linspace(0, ramp, 50)]
        assert all(b >= a for a, b in itertools.pairwise(speeds))
    assert traj.step_times == ()


def test_circle_explicit_center_and_helix_climb():
    traj = build_trajectory(
        {"type": "helix", "params": {"radius": 1.0, "period": 4.0, "climb_rate": 0.5}}, ORIGIN
    )
    for t in (0.0, 1.0, 7.3):
        ref = traj.sample(t)
        assert math.isclose(ref.position[2], ORIGIN[2] + 0.5 * t, abs_tol=1e-12)
        assert ref.velocity[2] == pytest.approx(0.5)
    circ = build_trajectory(
        {"type": "circle", "params": {"radius": 2.0, "period": 4.0, "center": [1, 1, 1]}}, ORIGIN
    )
    assert np.allclose(circ.sample(0.0).position, np.asarray(ORIGIN) + np.array([3.0, 1.0, 1.0]))
    assert np.allclose(circ.sample(1.0).position, np.asarray(ORIGIN) + np.array([1.0, 3.0, 1.0]))


def test_figure8_shape():
    traj = build_trajectory({"type": "figure8", "params": {"size": 2.0, "period": 8.0}}, ORIGIN)
    pts = np.array([traj.sample(t).position for t in np.linspace(0, 8, 801)]) - ORIGIN
    assert np.allclose(pts[0], 0.0) and np.allclose(pts[-1], 0.0, atol=1e-12)
    assert pts[:, 0].max() == pytest.approx(2.0) and pts[:, 1].max() == pytest.approx(1.0)
    assert np.allclose(pts[:, 2], 0.0)
    # Lemniscate of Gerono: x^4 = a^2 (x^2 - y^2).
    x, y = pts[:, 0], pts[:, 1]
    assert np.allclose(x**4, 4.0 * (x**2 - y**2), atol=1e-12)
    assert np.allclose(pts[200], [2.0, 0.0, 0.0], atol=1e-12)  # quarter period: x extreme


WAYPOINTS = [[0, 0, 0], [1, 0, 1], [1.5, 2, 1], [0, 1, 0.2], [-1, -1, 0]]
TIMES = [1.0, 2.0, 4.5, 5.0, 8.0]


@pytest.mark.parametrize(
    ("method", "smooth"), [("min_jerk", 4), ("min_snap", 6), ("rest_to_rest", 2)]
)
def test_waypoints_interpolate_and_are_continuous(method, smooth):
    cfg = {
        "type": "waypoints",
        "params": {"points": WAYPOINTS, "times": TIMES, "method": method},
    }
    traj = build_trajectory(cfg, ORIGIN)
    path = traj.path
    assert isinstance(path, Waypoints)
    org = np.asarray(ORIGIN)
    for p, t in zip(WAYPOINTS, TIMES, strict=True):
        assert np.allclose(traj.sample(t).position, org + p, atol=1e-12)
        assert np.allclose(traj.sample(t - 1e-9).position, org + p, atol=1e-8)
    assert traj.step_times == tuple(TIMES)
    n_seg = len(TIMES) - 1
    # Interior waypoints: left and right limits agree up to derivative `smooth`, and the next
    # derivative is discontinuous (so the pieces have exactly the claimed smoothness).
    for i in range(1, n_seg):
        dur = TIMES[i] - TIMES[i - 1]
        for order in range(smooth + 2):
            left = np.asarray(path.derivative(i - 1, dur, order))
            right = np.asarray(path.derivative(i, 0.0, order))
            scale = 1.0 + np.abs(left).max()
            if order <= smooth:
                assert np.allclose(left, right, atol=1e-8 * scale, rtol=0), (i, order)
            elif i == 1:
                assert not np.allclose(left, right, atol=1e-3 * scale, rtol=0), (i, order)
    # End conditions: at rest (v, a = 0; min_snap also jerk = 0) at the first and last waypoint.
    rest_orders = (1, 2, 3) if method == "min_snap" else (1, 2)
    for order in rest_orders:
        assert np.allclose(path.derivative(0, 0.0, order), 0.0, atol=1e-10)
        assert np.allclose(path.derivative(n_seg - 1, TIMES[-1] - TIMES[-2], order), 0.0, atol=1e-9)
    # Hold outside [t_first, t_last].
    assert np.allclose(traj.sample(0.0).position, org + WAYPOINTS[0])
    assert np.allclose(traj.sample(20.0).position, org + WAYPOINTS[-1])
    assert traj.sample(20.0).velocity == (0.0, 0.0, 0.0)
    # sample() (Horner) agrees with the slow per-piece evaluation.
    for t in (1.3, 3.3, 4.9, 7.7):
        i = max(k for k in range(n_seg) if TIMES[k] <= t)
        ref = traj.sample(t)
        for order, got in enumerate(ref[:4]):
            assert np.allclose(got, path.derivative(i, t - TIMES[i], order), atol=1e-10)


def _jerk_cost(traj, t0, t1, n=20001):
    ts = np.linspace(t0, t1, n)
    j = np.array([traj.sample(t).jerk for t in ts])
    return float(np.sum(j**2) * (ts[1] - ts[0]))


def test_min_jerk_waypoints_have_lower_jerk_cost_than_alternatives():
    def build(method):
        cfg = {"type": "waypoints", "params": {"points": WAYPOINTS, "times": TIMES}}
        cfg["params"]["method"] = method
        return build_trajectory(cfg, ORIGIN)

    costs = {m: _jerk_cost(build(m), TIMES[0], TIMES[-1]) for m in ("min_jerk", "min_snap")}
    costs["rest_to_rest"] = _jerk_cost(build("rest_to_rest"), TIMES[0], TIMES[-1])
    assert costs["min_jerk"] < costs["min_snap"] < costs["rest_to_rest"]


def test_single_segment_min_jerk_equals_min_jerk_step():
    wp = build_trajectory(
        {"type": "waypoints", "params": {"points": [[0, 0, 0], [1, 2, 3]], "times": [1.0, 3.0]}},
        ORIGIN,
    )
    step = build_trajectory(
        {"type": "min_jerk_step", "params": {"end": [1, 2, 3], "t0": 1.0, "duration": 2.0}},
        ORIGIN,
    )
    for t in np.linspace(0.5, 3.5, 31):
        a, b = wp.sample(float(t)), step.sample(float(t))
        for x, y in zip(a[:4], b[:4], strict=True):
            assert np.allclose(x, y, atol=1e-11)


def test_waypoints_speed_gives_times_from_segment_lengths():
    cfg = {
        "type": "waypoints",
        "params": {"points": [[0, 0, 0], [3, 4, 0], [3, 4, 2]], "speed": 2.0, "t0": 1.0},
    }
    traj = build_trajectory(cfg, ORIGIN)
    assert traj.step_times == (1.0, 3.5, 4.5)


def test_steps_yaw_and_step_times_merge():
    cfg = {
        "type": "min_jerk_step",
        "params": {"end": [1, 0, 0], "t0": 2.0, "duration": 1.0},
        "yaw": {"mode": "steps", "value": -0.5, "steps": [[1.0, 0.5], [2.0, 1.0], [4.0, 0.0]]},
    }
    traj = build_trajectory(cfg, ORIGIN)
    assert traj.step_times == (1.0, 2.0, 4.0)
    expect = {0.0: -0.5, 0.999: -0.5, 1.0: 0.5, 1.5: 0.5, 2.0: 1.0, 3.9: 1.0, 4.0: 0.0, 9.0: 0.0}
    for t, yaw in expect.items():
        ref = traj.sample(t)
        assert ref.yaw == yaw and ref.yaw_rate == 0.0


def test_default_yaw_is_constant_zero_and_registries():
    traj = build_trajectory({"type": "hover"}, ORIGIN)
    ref = traj.sample(3.0)
    assert ref.position == ORIGIN and ref.yaw == 0.0 and ref.yaw_rate == 0.0
    assert set(TRAJECTORY_TYPES) == {
        "paper", "hover", "min_jerk_step", "circle", "figure8", "helix", "waypoints"
    }  # fmt: skip
    assert set(YAW_MODES) == {"constant", "steps", "heading"}
    for cls in (*TRAJECTORY_TYPES.values(), *YAW_MODES.values()):
        assert cls.__doc__ and len(cls.__doc__) > 40


BAD = [
    ({"type": "spiral"}, "type", r"expected one of paper, hover, .*, got 'spiral'$"),
    ({}, "type", "missing required key; expected one of paper, hover"),
    ({"type": "hover", "param": {}}, "param", "unknown key; valid keys: type, params, yaw"),
    ({"type": "hover", "params": {"pos": [0, 0, 0]}}, "params.pos", "valid keys: position"),
    (
        {"type": "hover", "params": {"position": [0, 0]}},
        "params.position",
        r"expected 3 numbers, got \[0, 0\]",
    ),
    ({"type": "hover", "params": {"position": "up"}}, "params.position", "got 'up'"),
    ({"type": "hover", "params": [1]}, "params", "expected a mapping"),
    (
        {"type": "circle", "params": {"radius": -1, "period": 2}},
        "params.radius",
        "expected a number > 0, got -1",
    ),
    ({"type": "circle", "params": {"period": 2}}, "params.radius", "missing required key"),
    (
        {"type": "circle", "params": {"radius": 1, "period": 2, "plane_z": 0}},
        "params.plane_z",
        "valid keys: radius, period, center, ramp",
    ),
    (
        {"type": "circle", "params": {"radius": 1, "period": 2, "ramp": -1}},
        "params.ramp",
        "expected a number >= 0, got -1",
    ),
    ({"type": "circle", "params": {"radius": True, "period": 2}}, "params.radius", "got true"),
    (
        {"type": "circle", "params": {"radius": float("nan"), "period": 2}},
        "params.radius",
        "expected a number > 0, got nan",
    ),
    (
        {"type": "figure8", "params": {"size": 1, "period": 0}},
        "params.period",
        "expected a number > 0, got 0",
    ),
    ({"type": "helix", "params": {"radius": 1, "period": 2}}, "params.climb_rate", "missing"),
    (
        {"type": "paper", "params": {"time_constant": 0}},
        "params.time_constant",
        "expected a number > 0, got 0",
    ),
    ({"type": "min_jerk_step", "params": {"duration": 1}}, "params.end", "missing required key"),
    (
        {"type": "min_jerk_step", "params": {"end": [1, 1, 1], "duration": -2}},
        "params.duration",
        "expected a number > 0, got -2",
    ),
    (
        {"type": "min_jerk_step", "params": {"end": [1, 1, 1], "duration": 1, "t0": -1}},
        "params.t0",
        "expected a number >= 0, got -1",
    ),
    (
        {"type": "waypoints", "params": {"points": [[0, 0, 0]], "times": [0]}},
        "params.points",
        "at least 2 points",
    ),
    (
        {"type": "waypoints", "params": {"points": [[0, 0, 0], [1, 0]], "times": [0, 1]}},
        r"params.points\[1\]",
        r"expected 3 numbers, got \[1, 0\]",
    ),
    (
        {"type": "waypoints", "params": {"points": [[0, 0, 0], [1, 0, 0]], "times": [0, 1, 2]}},
        "params.times",
        r"expected 2 times \(one per point\), got 3",
    ),
    (
        {
            "type": "waypoints",
            "params": {"points": [[0, 0, 0], [1, 0, 0], [2, 0, 0]], "times": [0, 1, 1]},
        },
        r"params.times\[2\]",
        r"expected a time after 1 \(strictly increasing\), got 1$",
    ),
    (
        {"type": "waypoints", "params": {"points": [[0, 0, 0], [1, 0, 0]], "times": [-1, 1]}},
        r"params.times\[0\]",
        "expected a number >= 0, got -1",
    ),
    (
        {"type": "waypoints", "params": {"points": [[0, 0, 0], [1, 0, 0]]}},
        "params",
        "exactly one of 'times' and 'speed'",
    ),
    (
        {
            "type": "waypoints",
            "params": {"points": [[0, 0, 0], [1, 0, 0]], "times": [0, 1], "speed": 1},
        },
        "params",
        "not both",
    ),
    (
        {
            "type": "waypoints",
            "params": {"points": [[0, 0, 0], [1, 0, 0]], "times": [0, 1], "t0": 1},
        },
        "params.t0",
        "only valid with 'speed'",
    ),
    (
        {"type": "waypoints", "params": {"points": [[0, 0, 0], [0, 0, 0]], "speed": 1}},
        r"params.points\[1\]",
        "zero-length segment",
    ),
    (
        {
            "type": "waypoints",
            "params": {"points": [[0, 0, 0], [1, 0, 0]], "times": [0, 1], "method": "spline"},
        },
        "params.method",
        "expected one of min_jerk, min_snap, rest_to_rest, got 'spline'",
    ),
    (
        {"type": "hover", "yaw": {"mode": "spin"}},
        "yaw.mode",
        "expected one of constant, steps, heading, got 'spin'",
    ),
    ({"type": "hover", "yaw": {"mode": "steps"}}, "yaw.steps", "missing required key"),
    ({"type": "hover", "yaw": {"steps": [[1, 0]]}}, "yaw.steps", "valid keys: mode, value"),
    ({"type": "hover", "yaw": {"mode": "constant", "value": "x"}}, "yaw.value", "number"),
    (
        {"type": "hover", "yaw": {"mode": "steps", "steps": [[1, 0], [1, 2]]}},
        r"yaw.steps\[1\]",
        "strictly increasing",
    ),
    (
        {"type": "hover", "yaw": {"mode": "steps", "steps": [[1, 0, 3]]}},
        r"yaw.steps\[0\]",
        r"expected a \[time, yaw\] pair",
    ),
    (
        {"type": "hover", "yaw": {"mode": "heading", "offset": [1]}},
        "yaw.offset",
        "expected a number",
    ),
]


@pytest.mark.parametrize(("cfg", "key", "message"), BAD)
def test_validation_errors(cfg, key, message):
    with pytest.raises(ConfigError, match=message) as info:
        build_trajectory(cfg, ORIGIN)
    assert info.value.key == key.replace("\\", "")


def test_error_key_can_be_prefixed_by_the_loader():
    with pytest.raises(ConfigError) as info:
        build_trajectory({"type": "circle", "params": {"radius": -1, "period": 1}}, ORIGIN)
    err = info.value.under("reference")
    assert err.key == "reference.params.radius"
    assert str(err) == "reference.params.radius: expected a number > 0, got -1"
