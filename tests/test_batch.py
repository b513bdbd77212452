"""The batched closed loop (quadmj.batch) against the single path (quadmj.simulate.run).

The independent truth is the single run itself: every batched run must reproduce the episode a
run alone records, series by series and bit for bit, its non-timing metrics and its termination,
whatever its batch and its position in it. That holds the array laws (quadmj.batch_laws) equal
to their scalar forms (sensors, estimator, hierarchical_blf) on recorded runs, and the
per-vehicle lockstep (a controller without an array form: the Lee baselines) equal to the loop.
"""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np
import pytest

from quadmj.batch import check_batch, run_batch
from quadmj.errors import ConfigError, InitialStateError
from quadmj.metrics import TIMING_METRICS
from quadmj.scenario import load_scenario
from quadmj.simulate import run

REPO = Path(__file__).resolve().parent.parent
SCENARIOS = REPO / "scenarios"

# A representative subset: sensor noise with rate and latency (noise_mocap), bias and random
# walks (imu_mems), disturbances with their own streams (gusts), motor lag (plant state),
# a rolled start (roll_0p3), a mass change (per-model plant), a heading reference (hover_yaw),
# other airframes (crazyflie, px4_quadx: other layouts and models, with air, in one batch),
# a Lee baseline (no array form: the per-vehicle lockstep), an early stop (fly-away) and a
# barrier crossing.
CASES = [
    ("noise_mocap", ["seed=3"]),
    ("noise_mocap", ["seed=4"]),
    ("imu_mems", []),
    ("gusts", ["seed=1"]),
    ("motor_lag", []),
    ("roll_0p3", []),
    ("mass_plus20", []),
    ("hover_yaw", []),
    ("hover_yaw", ["plant.vehicle=crazyflie"]),  # an x layout with an air model
    ("circle", ["plant.vehicle=px4_quadx", "plant.aerodynamics=off", "seed=2"]),  # x, no air
    ("step_x", ["controller.name=lee_estimated", "controller.gains={}"]),
    ("roll_0p3", ["termination.fly_away_m=0.01"]),
    ("roll_0p2", ["controller.gains.kb_phi=0.21", "controller.gains.k_phi=0.1"]),
    ("noise_mocap", ["initial.angular_velocity=[2e10,0,0]"]),  # MuJoCo warns and resets
    ("noise_mocap", ["initial.velocity=[0,0,-50]", "seed=6"]),  # into the ground
]


def _load(name: str, extra: list[str], duration: float = 0.6):
    return load_scenario(SCENARIOS / f"{name}.yaml", [f"duration={duration}", *extra])


def _assert_same(a, b) -> None:
    """Result b is result a: termination, message, every series bit for bit, the metrics."""
    assert (a.termination, a.message) == (b.termination, b.message)
    assert a.episode.series.keys() == b.episode.series.keys()
    for key, x in a.episode.series.items():
        np.testing.assert_array_equal(x, b.episode[key], err_msg=key, strict=True)
    ma = {k: v for k, v in a.metrics.items() if k not in TIMING_METRICS}
    mb = {k: v for k, v in b.metrics.items() if k not in TIMING_METRICS}
    assert ma.keys() == mb.keys()
    for k, v in ma.items():
        assert v == mb[k] or (v != v and mb[k] != mb[k]), k
    assert a.passed == b.passed


@pytest.fixture(scope="module")
def cases():
    scenarios = []
    for name, extra in CASES:
        try:
            scenarios.append(_load(name, extra))
        except ConfigError as exc:  # pragma: no cover - a broken case is a broken test
            raise AssertionError(f"{name} {extra}: {exc}") from exc
    singles = [run(sc, progress=False) for sc in scenarios]
    return scenarios, singles


def test_the_cases_cover_what_they_claim(cases):
    _, singles = cases
    ends = {r.termination.value for r in singles}
    assert {"completed", "fly_away", "barrier_crossed", "non_finite", "ground_contact"} <= ends, (
        ends
    )


def test_a_batch_reproduces_every_single_run_bit_for_bit(cases):
    scenarios, singles = cases
    batched = run_batch(scenarios, batch=len(scenarios), keep_episode=True, array_min=1)
    for a, b in zip(singles, batched, strict=True):
        _assert_same(a, b)


def test_a_run_does_not_depend_on_its_batch_or_position(cases):
    scenarios, singles = cases
    order = list(reversed(range(len(scenarios))))
    batched = run_batch([scenarios[k] for k in order], batch=4, keep_episode=True, array_min=1)
    for k, b in zip(order, batched, strict=True):
        _assert_same(singles[k], b)


def test_the_array_groups_run_to_the_end_without_falling_back(cases, monkeypatch):
    """An array group that meets what it cannot do reruns its vehicles alone (the single path,
    below): here none may, or the bit-identity above would prove nothing about the arrays."""
    import quadmj.simulate

    def refused(*args, **kwargs):
        raise AssertionError("an array group fell back to single runs")

    scenarios, singles = cases
    monkeypatch.setattr(quadmj.simulate, "run", refused)
    batched = run_batch(scenarios, batch=len(scenarios), keep_episode=True, array_min=1)
    for a, b in zip(singles, batched, strict=True):
        _assert_same(a, b)


def _tilted_vehicle(tmp_path: Path) -> Path:
    """The paper's vehicle with rotor 1 and 4 tilted (the general gyroscopic branch)."""
    import re

    text = (REPO / "assets" / "quadrotor.xml").read_text()
    for site, euler in (("r1", "0.05 0 0"), ("r4", "0.02 0.03 0")):
        text, n = re.subn(rf'(<site name="{site}" pos="[^"]*")/>', rf'\1 euler="{euler}"/>', text)
        assert n == 1
    path = tmp_path / "tilted.xml"
    path.write_text(text)
    return path


def test_the_array_rotor_law_is_plant_set_controls_bit_for_bit(tmp_path):
    """quadmj.plant_batch.RotorArrays against Plant.set_controls on recorded runs: the
    commands a saturating run recorded, plus commands beyond the limits, replayed through
    plants of every branch (ideal motors and motor lag, flat and tilted rotors, another mass
    and thrust factor); the forces and gyroscopic torques must be the scalar ones."""
    from quadmj.plant_batch import RotorArrays
    from quadmj.simulate import build

    recorded = run(_load("roll_0p3", [], duration=0.4), progress=False, keep_episode=True)
    cmds = recorded.episode["rotor/command"]
    rng = np.random.default_rng(3)
    wild = cmds[:200] * rng.choice([-1.0, 0.0, 1.0, 5.0], cmds[:200].shape)
    cmds = np.concatenate([cmds, wild])
    tilted = _tilted_vehicle(tmp_path)
    variants = [
        [],
        ["plant.motor_time_constant=0.02"],
        ["plant.mass_scale=1.2", "plant.thrust_factor_scale=0.9"],
        [f"plant.vehicle={tilted}"],
        [f"plant.vehicle={tilted}", "plant.motor_time_constant=0.03"],
    ]
    setups = [build(_load("roll_0p3", extra)) for extra in variants]
    plants = [s.plant for s in setups]
    for s in setups:
        s.plant.reset(
            s.scenario.initial.position, s.initial_quaternion, angular_velocity=(1, -2, 3)
        )
    groups: dict = {}
    for p in plants:
        groups.setdefault(RotorArrays.signature(p), []).append(p)
    assert len(groups) == 4  # every branch
    laws = [(RotorArrays(ps), ps) for ps in groups.values()]
    for cmd in cmds:
        for law, ps in laws:
            va = ps[0].dof_adr
            omega = np.array([p.data.qvel[va + 3 : va + 6] for p in ps])
            act = np.array([p.data.act[:4] for p in ps]) if law.has_act else None
            forces, tau = law.apply(np.tile(cmd, (len(ps), 1)), act, omega)
            for k, p in enumerate(ps):
                p.set_controls(cmd.tolist())
                assert forces[k].tolist() == list(p.forces)
                assert tau[k].tolist() == list(p.gyro_torque)
                p.step()


def test_the_batched_physics_is_plant_step_bit_for_bit():
    """One mujoco.batch call per step (quadmj.plant_batch.PlantBatch) against Plant.step per
    vehicle: qpos, qvel, act and sensordata after every step, the paper's vehicle (two
    models, one of them with motor lag) and a hummingbird in air (its wrench applied by the
    scalar plant, written into the batch's rows), under changing commands and disturbances."""
    from quadmj.plant import mujoco_warnings
    from quadmj.plant_batch import PlantBatch
    from quadmj.simulate import build

    def pair(name, extra):
        a, b = (build(_load(name, extra)) for _ in range(2))
        for s in (a, b):
            s.plant.reset(s.scenario.initial.position, s.initial_quaternion, (0.1, 0, 0))
        return a.plant, b.plant

    rng = np.random.default_rng(11)
    for name, extra in (
        ("noise_mocap", []),
        ("motor_lag", []),
        ("hummingbird_circle_air", ["plant.integrator=Euler"]),
        ("hummingbird_circle_air", []),
    ):
        ref, twin = pair(name, extra)
        pb = PlantBatch([twin])
        lo, hi = ref.model.actuator_ctrlrange[0]
        with mujoco_warnings() as warned:
            for i in range(800):
                ref.wind = (0.5, -0.2, 0.1)
                ref.set_controls(rng.uniform(lo, hi, 4).tolist())
                if i % 50 == 0:
                    ref.set_disturbance(rng.normal(size=3).tolist(), rng.normal(size=3).tolist())
                d = ref.data
                pb.ctrl[0] = d.ctrl[:4]
                pb.batch.bind("qfrc_applied")[0] = d.qfrc_applied
                pb.batch.bind("xfrc_applied")[0] = d.xfrc_applied
                ref.step()
                assert pb.step(None, warned) == {}
                for field in ("qpos", "qvel", "act", "sensordata"):
                    got = pb.batch.bind(field)[0]
                    assert got.tolist() == getattr(d, field).tolist(), (name, i, field)
        assert warned == []


def test_the_array_laws_are_used_where_they_can(cases, monkeypatch):
    import quadmj.batch as qb

    seen: list[list[str]] = []
    real = qb._array_lockstep

    def spy(vehicles, dt, interrupt):
        seen.append([v.setup.scenario.name for v in vehicles])
        return real(vehicles, dt, interrupt)

    monkeypatch.setattr(qb, "_array_lockstep", spy)
    # the routing minimum down to the array minimum: small, fast groups still batch
    monkeypatch.setattr(qb, "ROUTE_MIN_GROUP", qb.ARRAY_MIN_GROUP)
    scenarios, _ = cases
    run_batch(scenarios, batch=len(scenarios), array_min=1)
    names = [n for group in seen for n in group]
    # the paper's controller runs in arrays (three sensor structures here); the Lee one and the
    # vehicle with an air model (crazyflie) in the per-vehicle lockstep
    from quadmj.simulate import build

    assert {"noise_mocap", "imu_mems", "gusts", "hover_yaw"} <= set(names)
    with_air = sum(build(sc).plant.air is not None for sc in scenarios)
    assert with_air == 1
    assert len(names) == len(scenarios) - 1 - with_air
    seen.clear()
    run_batch(scenarios[:2], batch=2)  # two vehicles: below ARRAY_MIN_GROUP, per vehicle
    assert seen == []


def test_the_scalar_lockstep_is_the_loop_too(cases):
    scenarios, singles = cases
    batched = run_batch(scenarios[:4], batch=4, keep_episode=True, arrays=False)
    for a, b in zip(singles[:4], batched, strict=True):
        _assert_same(a, b)


def test_chunks_of_rows_reach_the_sinks_as_in_a_single_run():
    sc = _load("noise_mocap", [], duration=0.25)
    a = run(sc, progress=False, chunk_rows=64)
    (b,) = run_batch([sc], batch=2, keep_episode=True, chunk_rows=64, array_min=1)
    _assert_same(a, b)


def test_a_run_that_fails_to_start_fails_alone():
    good = _load("hover_yaw", [], duration=0.2)
    bad = _load("roll_0p2", ["controller.gains.kb_phi=0.1"], duration=0.2)  # outside the barrier
    out = run_batch([good, bad, good], batch=3, keep_episode=True, errors="return", array_min=1)
    assert isinstance(out[1], InitialStateError)
    single = run(good, progress=False)
    _assert_same(single, out[0])
    _assert_same(single, out[2])
    with pytest.raises(InitialStateError):
        run_batch([good, bad], batch=2)


@pytest.mark.parametrize("value", [0, -3, 1.5, True, "4"])
def test_a_bad_batch_size_is_refused(value):
    with pytest.raises(ConfigError, match="expected an integer >= 1"):
        check_batch(value)
    with pytest.raises(ValueError, match="batch"):
        run_batch([], batch=value)


@pytest.mark.parametrize("value", ["0", "-2"])
def test_bad_batch_on_the_command_lines_is_one_line_exit_2(value, tmp_path, capsys):
    from quadmj.run import main as run_main
    from quadmj.sweep import main as sweep_main

    sweep = tmp_path / "s.yaml"
    sweep.write_text(f"name: s\nscenarios: [{SCENARIOS / 'hover_yaw.yaml'}]\nset: [duration=0.1]\n")
    assert sweep_main([str(sweep), "--out", str(tmp_path / "o"), "--batch", value]) == 2
    err = capsys.readouterr().err
    assert err == f"error: --batch: expected an integer >= 1 (1 = off), got {value}\n"
    assert not (tmp_path / "o").exists()
    assert run_main([str(SCENARIOS), "--no-record", "--batch", value]) == 2
    err = capsys.readouterr().err
    assert err.strip().endswith(f"got {value}") and err.count("\n") == 1, err
    from quadmj.bench import main as bench_main

    bench = ["--scenarios", str(SCENARIOS / "hover_yaw.yaml"), "--out", str(tmp_path / "b")]
    assert bench_main([*bench, "--batch", value]) == 2
    err = capsys.readouterr().err
    assert err == f"error: --batch: expected an integer >= 1 (1 = off), got {value}\n"


def _table(out: Path) -> list[dict]:
    from quadmj.experiments.records import TIMING_COLUMNS

    with open(out / "results.csv", newline="") as f:
        return [{k: v for k, v in r.items() if k not in TIMING_COLUMNS} for r in csv.DictReader(f)]


def test_sweep_tables_are_the_same_for_any_batch_and_jobs(tmp_path):
    from quadmj.sweep import main as sweep_main

    sweep = tmp_path / "s.yaml"
    sweep.write_text(
        "name: s\n"
        f"scenarios: [{SCENARIOS / 'noise_mocap.yaml'}, {SCENARIOS / 'gusts.yaml'}]\n"
        "set: [duration=0.3]\naxes:\n  plant.mass_scale: [0.9, 1.1]\nseeds: 2\n"
    )
    common = ["--no-progress", "--no-plots"]
    assert sweep_main([str(sweep), "--out", str(tmp_path / "a"), "--jobs", "1", *common]) in (0, 1)
    assert sweep_main(
        [str(sweep), "--out", str(tmp_path / "b"), "--jobs", "2", "--batch", "3", *common]
    ) in (0, 1)
    assert _table(tmp_path / "a") == _table(tmp_path / "b")


def test_the_directory_runner_writes_the_same_metrics_batched(tmp_path):
    import json
    import shutil

    from quadmj.run import main as run_main

    src = tmp_path / "sc"
    src.mkdir()
    for name in ("hover_yaw", "noise_mocap", "gusts"):
        shutil.copy(SCENARIOS / f"{name}.yaml", src)
    args = [str(src), "--set", "duration=0.2"]
    code = run_main([*args, "--out", str(tmp_path / "a")])  # 1: thresholds missed in 0.2 s
    assert code in (0, 1)
    assert run_main([*args, "--out", str(tmp_path / "b"), "--batch", "2"]) == code

    def doc(d: Path, name: str) -> dict:
        x = json.loads((d / f"{name}.metrics.json").read_text())
        x.pop("run_id")
        x["metrics"] = {k: v for k, v in x["metrics"].items() if k not in TIMING_METRICS}
        x["checks"] = [c for c in x["checks"] if c["metric"] not in TIMING_METRICS]
        return x

    for name in ("hover_yaw", "noise_mocap", "gusts"):
        assert doc(tmp_path / "a", name) == doc(tmp_path / "b", name)
        assert (tmp_path / "b" / f"{name}.rrd").stat().st_size > 0


def test_the_array_priority_allocation_is_the_scalar_law_bit_for_bit():
    from quadmj.allocation import allocate
    from quadmj.batch_laws import allocate_saturated_rows

    rng = np.random.default_rng(7)
    n = 4000
    arm, kappa, f_min, f_max = 0.25, 0.016, 0.0, 8.0
    thrust = rng.uniform(-5.0, 40.0, n) * rng.choice([1.0, 1.0, 0.0, -0.0], n)
    tau = rng.normal(0.0, 1.5, (n, 3)) * rng.choice([0.0, -0.0, 0.01, 1.0], (n, 3))
    forces = allocate_saturated_rows(
        thrust,
        tau[:, 0],
        tau[:, 1],
        tau[:, 2],
        *(np.full(n, x) for x in (arm, kappa, f_min, f_max)),
    )
    checked = 0
    for k in range(n):
        want, _, saturated = allocate(float(thrust[k]), *tau[k].tolist(), arm, kappa, f_min, f_max)
        if not saturated:  # the twin is for rows that do not fit (the caller checks)
            continue
        # repr: bit for bit, the sign of a zero included
        assert [repr(x) for x in forces[k].tolist()] == [repr(x) for x in want], k
        checked += 1
    assert checked > n // 4, checked


def test_an_array_group_that_meets_what_it_cannot_do_falls_back_to_single_runs(monkeypatch):
    from quadmj import batch_laws

    scenarios = [_load("noise_mocap", [f"seed={s}"], duration=0.2) for s in range(3)]
    calls = [0]
    real = batch_laws.ArrayHierarchicalBLF.update

    def flaky(self, *args):
        calls[0] += 1
        if calls[0] == 50:  # mid-run: the rows so far are thrown away
            raise FloatingPointError("not handled in arrays")
        return real(self, *args)

    monkeypatch.setattr(batch_laws.ArrayHierarchicalBLF, "update", flaky)
    batched = run_batch(scenarios, batch=3, keep_episode=True, array_min=1)
    assert calls[0] == 50
    for sc, b in zip(scenarios, batched, strict=True):
        _assert_same(run(sc, progress=False), b)


def test_the_garbage_collector_is_as_it_was_after_a_batch():
    """The lockstep pauses the cyclic GC; it is restored, on or off, also when a run raises."""
    import gc

    scenarios = [_load("noise_mocap", [f"seed={s}"], duration=0.05) for s in range(2)]
    assert gc.isenabled()
    run_batch(scenarios, batch=2, array_min=1)
    assert gc.isenabled()
    gc.disable()
    try:
        run_batch(scenarios, batch=2)
        assert not gc.isenabled()
    finally:
        gc.enable()


# ----------------------------------------------------------------------------------------------
# The runners' default (quadmj.batch.DEFAULT_BATCH) and where the batches come from
# ----------------------------------------------------------------------------------------------


def test_batch_groups_come_from_the_plan_by_kind_in_even_groups():
    from quadmj.batch import ROUTE_MIN_GROUP
    from quadmj.experiments.engine import SINGLE_KIND, batch_groups

    n = ROUTE_MIN_GROUP
    # runs that cannot form array groups go one by one, however many there are
    assert batch_groups(list(range(2 * n)), 2 * n, [SINGLE_KIND] * (2 * n)) == [
        [t] for t in range(2 * n)
    ]
    tasks = list(range(3 * n))  # any objects: the groups are a function of the plan only
    kinds = ["a", "b"] * n + ["a"] * n  # a: 2n tasks, interleaved then consecutive; b: n
    groups = batch_groups(tasks, 2 * n, kinds)
    assert groups == [
        [t for t, k in zip(tasks, kinds, strict=True) if k == "a"],
        [t for t, k in zip(tasks, kinds, strict=True) if k == "b"],
    ]
    # as few groups of at most `batch` as it takes, of even sizes
    sizes = [len(g) for g in batch_groups(list(range(5 * n)), 2 * n)]
    assert len(sizes) == 3 and sum(sizes) == 5 * n and max(sizes) - min(sizes) <= 1
    # a group that cannot hold an array group goes out run by run
    assert batch_groups(list(range(n - 1)), 64) == [[t] for t in range(n - 1)]
    singles = batch_groups(tasks, 1, kinds)
    assert all(len(g) == 1 for g in singles) and sorted(t for (t,) in singles) == tasks
    with pytest.raises(ConfigError, match="got 0"):
        batch_groups(tasks, 0)


def test_the_batch_kind_leaves_out_what_runs_of_one_batch_may_differ_in():
    from quadmj.experiments.engine import batch_kind

    base = _load("noise_mocap", [])
    same = [
        _load("noise_mocap", ["seed=7"]),
        _load("noise_mocap", ["controller.gains.kp=[100, 100, 100]"]),
        _load("noise_mocap", ["initial.attitude=[0.1, 0, 0]"]),
    ]
    other = [
        _load("noise_mocap", [], duration=0.7),
        _load("noise_mocap", ["sensors.position.noise_std=0.001"]),
        _load("noise_mocap", ["controller.name=lee_estimated", "controller.gains={}"]),
    ]
    assert all(batch_kind(s) == batch_kind(base) for s in same)
    assert all(batch_kind(s) != batch_kind(base) for s in other)
    # no array form: another controller, or an oracle channel
    from quadmj.experiments.engine import SINGLE_KIND

    assert batch_kind(other[2]) == SINGLE_KIND
    assert batch_kind(_load("noise_mocap", ["controller.oracle=[attitude]"])) == SINGLE_KIND
    assert batch_kind(base) != SINGLE_KIND


def test_the_default_batch_is_quadmj_batch_default_batch(monkeypatch):
    import quadmj.batch as qb
    from quadmj.experiments.engine import resolve_batch

    assert resolve_batch(None) == qb.DEFAULT_BATCH
    assert resolve_batch(None, run_timeout=3.0) == 1  # a run past its time stops alone
    assert resolve_batch(5, run_timeout=3.0) == 5
    monkeypatch.setattr(qb, "DEFAULT_BATCH", 7)
    assert resolve_batch(None) == 7
    with pytest.raises(ConfigError, match=r"--batch: expected an integer >= 1 \(1 = off\), got -1"):
        resolve_batch(-1)


def test_a_sweep_batches_by_default_and_equals_batch_1_bit_for_bit(
    tmp_path, monkeypatch, spy_batches
):
    import quadmj.batch as qb
    from quadmj.sweep import main as sweep_main

    n = qb.ARRAY_MIN_GROUP + 2  # the seeds of one cell: one array group
    sweep = tmp_path / "s.yaml"
    sweep.write_text(
        "name: s\n"
        f"scenarios: [{SCENARIOS / 'noise_mocap.yaml'}, {SCENARIOS / 'step_x.yaml'}]\n"
        f"set: [duration=0.15]\nseeds: {n}\n"
    )
    common = ["--jobs", "1", "--no-progress", "--no-plots"]
    one = ["--out", str(tmp_path / "one"), "--batch", "1"]
    assert sweep_main([str(sweep), *one, *common]) in (0, 1)
    monkeypatch.setattr(qb, "DEFAULT_BATCH", n)  # whatever its value: the default is the constant
    seen = spy_batches()
    assert sweep_main([str(sweep), "--out", str(tmp_path / "dflt"), *common]) in (0, 1)
    assert seen == {"batches": [n, n], "arrays": [n, n]}
    assert _table(tmp_path / "dflt") == _table(tmp_path / "one")
    assert len(_table(tmp_path / "one")) == 2 * n
    # the groups come from the plan: the same table on 2 workers and on Ray at the same --batch
    two = ["--out", str(tmp_path / "two"), "--jobs", "2", "--batch", str(n)]
    assert sweep_main([str(sweep), *two, "--no-progress", "--no-plots"]) in (0, 1)
    assert _table(tmp_path / "two") == _table(tmp_path / "one")
    pytest.importorskip("ray", reason="ray is not installed (pip install 'quadmj[ray]')")
    ray = ["--out", str(tmp_path / "ray"), "--jobs", "2", "--ray", "--batch", str(n)]
    assert sweep_main([str(sweep), *ray, "--no-progress", "--no-plots"]) in (0, 1)
    assert _table(tmp_path / "ray") == _table(tmp_path / "one")


def test_verdicts_over_seeds_batch_and_equal_batch_1_for_any_jobs(
    tmp_path, monkeypatch, spy_batches
):
    import json

    import quadmj.batch as qb
    from quadmj.run import main as run_main

    n = qb.ARRAY_MIN_GROUP + 3  # the primary seed runs alone (recorded), the others together
    args = [
        str(SCENARIOS / "noise_mocap.yaml"),
        "--set",
        "duration=0.15",
        "--set",
        f"statistics={{seeds: {n}, success_rate: 0.5}}",
    ]

    def doc(out: Path) -> dict:
        x = json.loads((out / "noise_mocap.metrics.json").read_text())
        x.pop("run_id")
        x["metrics"] = {k: v for k, v in x["metrics"].items() if k not in TIMING_METRICS}
        x["checks"] = [c for c in x["checks"] if c["metric"] not in TIMING_METRICS]
        assert len(x["statistics"]["per_seed"]) == n
        return x

    code = run_main([*args, "--out", str(tmp_path / "one"), "--batch", "1"])
    monkeypatch.setattr(qb, "DEFAULT_BATCH", 64)
    seen = spy_batches()
    assert run_main([*args, "--out", str(tmp_path / "dflt")]) == code
    assert seen == {"batches": [n - 1], "arrays": [n - 1]}
    jobs2 = ["--out", str(tmp_path / "jobs2"), "--jobs", "2", "--batch", "20"]
    assert run_main([*args, *jobs2]) == code
    assert doc(tmp_path / "dflt") == doc(tmp_path / "one") == doc(tmp_path / "jobs2")


def _reach_of(extra_world=None):
    """A ContactReach of the shipped scene with the paper's vehicle (``plant.load_spec``), with
    world geoms or bodies added by ``extra_world(spec)``."""
    from types import SimpleNamespace

    import mujoco

    from quadmj.plant import compile_spec, load_spec, vehicle_body
    from quadmj.plant_batch import ContactReach

    spec = load_spec()
    if extra_world is not None:
        extra_world(spec)
    m = compile_spec(spec)
    d = mujoco.MjData(m)
    bid = vehicle_body(m)
    qa = int(m.jnt_qposadr[m.body_jntadr[bid]])
    d.qpos[qa : qa + 3] = (0.0, 0.0, 3.0)
    mujoco.mj_forward(m, d)
    plant = SimpleNamespace(model=m, data=d, body_id=bid, qpos_adr=qa)
    return ContactReach.of(plant), m


def test_the_contact_reach_is_read_from_the_model():
    """The vehicle's colliding geoms (the frame's collision box) bound its sphere; the floor
    plane and any fixed obstacle are what it can touch; another moving body, or a body on a
    joint inside the vehicle, means no culling at all."""
    import mujoco

    reach, m = _reach_of()
    box = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "frame_collision")
    assert reach.radius == pytest.approx(float(np.linalg.norm(m.geom_size[box])), rel=1e-12)
    assert reach.planes.tolist() == [[0.0, 0.0, 1.0, 0.0]]
    assert reach.spheres.shape == (0, 4)
    assert reach.mass == pytest.approx(float(m.body_subtreemass[1]))

    def obstacle(spec):
        spec.worldbody.add_geom(
            type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[0.3, 0, 0], pos=[2.0, 0.0, 3.0], margin=0.01
        )

    reach, _ = _reach_of(obstacle)
    assert reach.spheres.tolist() == [[2.0, 0.0, 3.0, pytest.approx(0.31)]]
    # a visual-only geom (no contype, no conaffinity) is nothing to touch
    reach, _ = _reach_of(
        lambda s: s.worldbody.add_geom(
            type=mujoco.mjtGeom.mjGEOM_BOX, size=[1, 1, 1], contype=0, conaffinity=0
        ),
    )
    assert reach.spheres.shape == (0, 4)

    def payload(spec):
        b = spec.worldbody.add_body(pos=[3.0, 0.0, 1.0])
        b.add_freejoint()
        b.add_geom(type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[0.1, 0, 0])

    assert _reach_of(payload)[0] is None


def test_a_row_is_out_of_reach_only_with_room_for_its_step():
    """Out of reach needs the clearance to exceed the sphere, the slack and the step's motion
    bound (speed, forces, spin), and an ordinary state (MuJoCo resets a diverging one to
    qpos0, on the floor); anything non-finite keeps the collision pass."""
    from quadmj.plant_batch import CULL_SLACK_M

    reach, _ = _reach_of()
    r = reach.radius + CULL_SLACK_M
    n = 12
    z = np.array([3.0, r + 1e-3, r - 1e-3, 0.5, 3.0, 3.0, np.nan, 3.0, -1.0, 3.0, 3.0, 3.0])
    v = np.zeros((n, 3))
    v[3, 2] = -100.0  # 0.2 m of motion bound in one millisecond at 0.5 m: too close
    v[4, 2] = -2000.0  # far from ordinary
    w = np.zeros((n, 3))
    w[7] = (np.inf, 0.0, 0.0)
    w[10] = (0.0, 2000.0, 0.0)  # a spin MuJoCo may soon reset
    x = np.column_stack([np.zeros(n), np.zeros(n), z])
    ctrl = np.full((n, 4), 3.0)
    xfrc = np.zeros((n, 6))
    xfrc[5, 2] = -6e6  # a force that moves the vehicle metres within the step
    xfrc[9, 2] = -3e3  # one that does not
    xfrc[11, 5] = 1e9  # a torque: no motion of the origin here (CoM at it), but not ordinary
    far = reach.out_of_reach(x, v, w, ctrl, None, xfrc, np.zeros((n, 3)))
    assert far.tolist() == [True, True, False, False, False, False, False, False, False, True,
                            False, False]  # fmt: skip


def test_culled_collision_changes_no_bit_and_is_used(monkeypatch):
    """With the collision pass skipped where nothing is in reach, a batch is bit for bit the
    batch that runs it every step (and the single runs, above), a dive into the ground
    included; rows are culled while they fly and not near the ground."""
    import quadmj.plant_batch as pbm

    scs = [
        _load("noise_mocap", ["seed=1"], 0.3),
        _load("noise_mocap", ["initial.velocity=[0,0,-20]", "seed=2"], 0.3),
        _load("noise_mocap", ["seed=3", "initial.position=[1,0,2]"], 0.3),
    ]
    culled = []
    step = pbm.PlantBatch.step

    def counting(self, rows, warned):
        out = step(self, rows, warned)
        if self.reach is not None:
            culled.append((self.flags & pbm._NO_CONTACT != 0).copy())
        return out

    monkeypatch.setattr(pbm.PlantBatch, "step", counting)
    on = run_batch(scs, batch=3, keep_episode=True, array_min=1)
    monkeypatch.setattr(pbm, "CULL_CONTACTS", False)
    n_on = len(culled)
    off = run_batch(scs, batch=3, keep_episode=True, array_min=1)
    assert len(culled) == n_on  # no reach without culling
    for a, b in zip(on, off, strict=True):
        _assert_same(a, b)
    assert on[1].termination.value == "ground_contact"
    flags = np.array(culled)
    assert flags.shape == (300, 3)  # one group
    assert flags[:, 0].all() and flags[:, 2].all()  # flying at 3 m and 2 m
    assert flags[0, 1] and not flags[-1, 1]  # the dive: culled high up, not near the ground


def test_numpy_cos_and_sin_are_used_only_as_math_s_bits():
    from quadmj import batch_laws as bl

    rng = np.random.default_rng(5)
    x = np.concatenate([rng.uniform(-7.0, 7.0, 5000), [0.0, -0.0, np.nan, 1e-320, 1e8]])
    c, s = bl.cos_sin(x)
    assert bl._same_bits(c, bl.mapped(math.cos, x)) and bl._same_bits(s, bl.mapped(math.sin, x))
    assert bl._same_bits(bl.cos(x), c)
    with pytest.raises(ValueError):  # math.cos(inf) raises: so must its array twin
        bl.cos_sin(np.array([0.0, np.inf]))
    with pytest.raises(ValueError):
        bl.cos(np.array([-np.inf]))
    assert not bl._same_bits(np.array([1.0]), np.array([np.nextafter(1.0, 2.0)]))


def test_culling_on_the_vehicles_models_changes_no_bit_and_leaves_them_alone(monkeypatch):
    """Vehicles with their own models (another mass) have the collision pass of a model
    skipped when all its rows are out of reach: bit for bit the unculled batch; a plant synced
    (to read its contacts) sees its model's own flags, and every model gets them back at the
    end, also when the loop raises."""
    import quadmj.plant_batch as pbm

    scs = [
        _load("noise_mocap", ["seed=1", "plant.mass_scale=1.1"], 0.3),
        _load("noise_mocap", ["seed=2", "plant.mass_scale=1.1", "initial.velocity=[0,0,-20]"], 0.3),
        _load("noise_mocap", ["seed=3", "plant.mass_scale=0.9"], 0.3),
        _load("noise_mocap", ["seed=4"], 0.3),
    ]
    seen = []
    step = pbm.PlantBatch.step

    def recording(self, rows, warned):
        out = step(self, rows, warned)
        if self.models is not None:
            seen.append(self.culled_now.copy())
        return out

    sync = pbm.PlantBatch.sync
    synced = []

    def syncing(self, k, forces, tau):
        out = sync(self, k, forces, tau)
        synced.append(self.plants[k].model.opt.disableflags)  # as its mj_forward saw it
        return out

    monkeypatch.setattr(pbm.PlantBatch, "step", recording)
    on = run_batch(scs, batch=4, keep_episode=True, array_min=1)
    culled = np.array(seen)
    assert culled.any(axis=0).all()  # every model was culled at some step
    assert not culled[-1].all()  # not the diving vehicle's model near the ground
    monkeypatch.setattr(pbm.PlantBatch, "sync", syncing)
    monkeypatch.setattr(pbm, "CULL_CONTACTS", False)
    off = run_batch(scs, batch=4, keep_episode=True, array_min=1)
    for a, b in zip(on, off, strict=True):
        _assert_same(a, b)
    assert on[1].termination.value == "ground_contact"
    # the models as they came, after the batch and whenever a plant was synced
    monkeypatch.setattr(pbm, "CULL_CONTACTS", True)
    run_batch(scs, batch=4, keep_episode=True, array_min=1)
    assert synced and set(synced) == {0}

    models = []
    physics_step = pbm.PlantBatch.step

    def failing(self, rows, warned):
        out = physics_step(self, rows, warned)
        models.extend(p.model for p in self.plants)
        if self.models is not None and self.culled_now.any():
            raise RuntimeError("a fault inside the loop")
        return out

    monkeypatch.setattr(pbm.PlantBatch, "step", failing)
    run_batch(scs, batch=4, keep_episode=True, array_min=1)  # falls back to single runs
    assert models and {m.opt.disableflags for m in models} == {0}
