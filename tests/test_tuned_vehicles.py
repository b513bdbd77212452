"""Tuned sets per vehicle (issue 22 point 4): relative search ranges (a factor on each vehicle's
derived defaults), the per-vehicle bench tunes (the paper's protocol, the vehicle the only
difference), the stored sets under tunes/tuned/<vehicle>/ and the bench's *_tuned columns of
each vehicle, and a stored set's command reproducing its trial-0 row."""

from __future__ import annotations

import csv
import math
import shlex
from pathlib import Path

import pytest

pytest.importorskip("optuna")

from quadmj.errors import ConfigError
from quadmj.experiments.tune import (
    gains_mapping,
    load_tune,
    trial_gains,
    tune_from_dict,
)

REPO = Path(__file__).resolve().parent.parent
TUNES = REPO / "tunes"
VEHICLES = ("crazyflie", "hummingbird", "px4_quadx")
CONTROLLERS = {
    "paper": "hierarchical_blf",
    "lee_oracle": "lee_oracle",
    "lee_estimated": "lee_estimated",
    "lee_ins": "lee_ins",
}


def _derived(vehicle: str, controller: str) -> dict:
    """The controller's defaults on the vehicle, as the scenario loader derives them."""
    from quadmj.controllers import registry
    from quadmj.scenario import load_scenario

    oracle = ", ".join(getattr(registry.get(controller), "oracle_channels", ()))
    sc = load_scenario(
        REPO / "scenarios" / "hover_yaw.yaml",
        (
            f"plant.vehicle={vehicle}",
            f"controller.name={controller}",
            "controller.gains={}",
            f"controller.oracle=[{oracle}]",
        ),
    )
    return dict(sc.controller.gains)


def _doc(**over):
    doc = {
        "name": "t",
        "controller": "hierarchical_blf",
        "vehicle": "crazyflie",
        "scenarios": [str(REPO / "scenarios" / "noise_mocap.yaml")],
        "set": ["duration=1"],
        "seeds": 2,
        "search": {
            "kp": {"low": 0.0125, "high": 4.0, "log": True, "relative": True},
            "kd[2]": {"low": 0.1, "high": 4.0, "relative": True},
            "xy_levels": [False, True],
        },
        "objective": {"metric": "position_error_rms_m"},
        "trials": 8,
        "batch": 4,
        "test_seeds": 2,
    }
    doc.update(over)
    return doc


# ----------------------------------------------------------------------------------------------
# Relative ranges
# ----------------------------------------------------------------------------------------------


def test_relative_range_is_a_factor_on_the_vehicles_defaults():
    spec = tune_from_dict(_doc(), TUNES / "x.yaml")
    derived = _derived("crazyflie", "hierarchical_blf")
    kp, kd = derived["kp"], derived["kd"]
    assert kp[0] != kp[2]  # an uneven default: a plain whole-vector range is refused for it
    assert spec.defaults == {"kp": 1.0, "kd[2]": 1.0, "xy_levels": False}
    # trial 0 (factor 1) is the derived defaults exactly, and best.yaml of it is empty
    g0 = trial_gains(spec, spec.defaults)
    assert g0["kp"] == list(kp) and g0["kd"] == list(kd)
    assert gains_mapping(spec, spec.defaults) == {}
    # a factor scales every component of a whole gain, one component of an indexed one
    g = trial_gains(spec, {"kp": 2.0, "kd[2]": 0.5, "xy_levels": True})
    assert g["kp"] == [2.0 * c for c in kp]
    assert g["kd"] == [kd[0], kd[1], 0.5 * kd[2]]
    mapping = gains_mapping(spec, {"kp": 2.0, "kd[2]": 0.5, "xy_levels": True})
    assert mapping == {"kp": g["kp"], "kd": g["kd"], "xy_levels": True}


def test_relative_range_on_the_paper_vehicle_is_the_absolute_one_scaled():
    # the paper's defaults are one number per gain: a factor f there is the gain f * 160
    rel = tune_from_dict(_doc(vehicle="paper"), TUNES / "x.yaml")
    assert trial_gains(rel, {"kp": 0.5, "kd[2]": 1.0, "xy_levels": False})["kp"] == [80.0] * 3


def test_without_a_vehicle_best_yaml_is_against_the_controllers_defaults():
    spec = tune_from_dict(_doc(vehicle=None), TUNES / "x.yaml")
    assert spec.default_gains is None
    assert gains_mapping(spec, spec.defaults) == {}


@pytest.mark.parametrize(
    ("search", "key", "words"),
    [
        ({"kp": {"low": 0.5, "high": 2.0, "relative": "yes"}}, "search.kp.relative", "true or"),
        ({"kd[2]": {"low": 0.5, "high": 2.0, "scale": 1}}, "search.kd[2].scale", "relative"),
        # the factor's ends are checked as the gains they make: kb_phi 0.9 * 2 > pi/2
        ({"kb_phi": {"low": 0.5, "high": 2.0, "relative": True}}, "search.kb_phi.high", "pi/2"),
    ],
)
def test_bad_relative_range_is_one_line(search, key, words):
    with pytest.raises(ConfigError) as err:
        tune_from_dict(_doc(search=search), TUNES / "x.yaml")
    assert err.value.key == key and words in err.value.message, str(err.value)


# ----------------------------------------------------------------------------------------------
# The per-vehicle bench tunes: the paper's protocol with the vehicle as the only difference
# ----------------------------------------------------------------------------------------------

_PROTOCOL = ("seeds", "objective", "trials", "batch", "sampler", "seed", "test_seeds")


@pytest.mark.parametrize("key", CONTROLLERS)
@pytest.mark.parametrize("vehicle", VEHICLES)
def test_vehicle_bench_tune_is_the_paper_protocol_on_the_vehicle(vehicle, key):
    paper = load_tune(TUNES / f"bench_{key}.yaml")
    spec = load_tune(TUNES / f"bench_{vehicle}_{key}.yaml")
    assert spec.controller == paper.controller == CONTROLLERS[key]
    assert f'plant.vehicle="{vehicle}"' in spec.base
    assert [p.name for p in spec.scenarios] == [p.name for p in paper.scenarios]
    assert spec.scenario_names == paper.scenario_names and spec.durations == paper.durations
    for k in _PROTOCOL:
        attr = {"objective": "objectives"}.get(k, k)
        assert getattr(spec, attr) == getattr(paper, attr), k
    # the documented rule: each range is bench_<key>'s range over the paper's default, as a
    # factor on the vehicle's derived default (factor 1, trial 0, is inside)
    assert [p.name for p in spec.params] == [p.name for p in paper.params]
    for p, q in zip(spec.params, paper.params, strict=True):
        if q.choices is not None:
            assert p.choices == q.choices and p.default == q.default
            continue
        assert p.relative and not q.relative and p.log == q.log
        assert math.isclose(p.low, q.low / q.default, rel_tol=1e-15)
        assert math.isclose(p.high, q.high / q.default, rel_tol=1e-15)
        assert p.default == 1.0 and p.low < 1.0 < p.high and not p.default_outside
    # trial 0 is the vehicle's derived defaults, and its best.yaml is empty
    derived = _derived(vehicle, spec.controller)
    for gain, value in trial_gains(spec, spec.defaults).items():
        want = derived[gain]
        assert (list(want) if isinstance(want, tuple) else want) == value, gain
    assert gains_mapping(spec, spec.defaults) == {}


# ----------------------------------------------------------------------------------------------
# The stored tuned sets of every vehicle, and the bench's columns of them
# ----------------------------------------------------------------------------------------------


def _stored():
    return sorted(
        (d.name, p.stem)
        for d in (TUNES / "tuned").iterdir()
        if d.is_dir() and d.name != "paper"
        for p in d.glob("*.yaml")
    )


def test_some_vehicle_has_stored_tuned_sets():
    assert _stored(), "no tunes/tuned/<vehicle>/ besides paper"


@pytest.mark.parametrize(("vehicle", "controller"), _stored())
def test_stored_vehicle_set_is_a_bench_column_made_by_its_tune(vehicle, controller):
    from quadmj.controllers import registry
    from quadmj.experiments.bench import tuned_columns
    from quadmj.experiments.tuned import tuned_sets
    from quadmj.scenario import load_scenario

    ts = tuned_sets(vehicle)[controller]
    registry.get(controller).validate_gains(dict(ts.gains))
    argv = shlex.split(ts.command)
    assert argv[:3] == ["python", "-m", "quadmj.tune"], ts.command
    key = {v: k for k, v in CONTROLLERS.items()}[controller]
    assert argv[3] == f"tunes/bench_{vehicle}_{key}.yaml"
    assert argv[argv.index("--out") + 1] == f"runs/tune_bench/{vehicle}/{key}"
    spec = load_tune(REPO / argv[3])
    assert spec.controller == controller and f'plant.vehicle="{vehicle}"' in spec.base
    # the bench picks it per vehicle: <key>_tuned, flown on the vehicle, resolves the vehicle's
    # derived defaults with the stored gains on top
    column = tuned_columns(vehicle)[f"{key}_tuned"]
    assert column.overrides == ts.overrides
    sc = load_scenario(
        REPO / "scenarios" / "hover_yaw.yaml", (f"plant.vehicle={vehicle}", *column.overrides)
    )
    cls = registry.get(controller)
    want = cls.validate_gains({**_plain(_derived(vehicle, controller)), **dict(ts.gains)})
    assert sc.controller.name == controller and dict(sc.controller.gains) == want
    # its report and trial table are in docs/results/tuning/<vehicle>/<key>/
    out = REPO / "docs" / "results" / "tuning" / vehicle / key
    assert (out / "report.md").is_file() and (out / "trials.csv").is_file()


def _plain(gains):
    return {k: list(v) if isinstance(v, tuple) else v for k, v in gains.items()}


def _trial0(vehicle: str, key: str) -> dict[str, str]:
    with open(REPO / "docs" / "results" / "tuning" / vehicle / key / "trials.csv") as f:
        rows = list(csv.DictReader(f))
    return next(r for r in rows if r["number"] == "0")


def test_stored_command_reproduces_its_trial_zero_row():
    """Trial 0 of a stored set's tune (the derived defaults), rerun from the command in its
    header on one scenario (both training seeds), gives the value in its trials.csv: cheap (two
    20 s runs on one vehicle), not the whole tune."""
    from quadmj.experiments.engine import execute_runs
    from quadmj.experiments.executors import Serial
    from quadmj.experiments.tune import evaluate, plan_trials
    from quadmj.experiments.tuned import tuned_sets

    stored = _stored()
    vehicle, controller = next(
        ((v, c) for v, c in stored if (v, c) == ("hummingbird", "lee_oracle")), stored[0]
    )
    key = {v: k for k, v in CONTROLLERS.items()}[controller]
    ts = tuned_sets(vehicle)[controller]
    spec = load_tune(REPO / shlex.split(ts.command)[3])
    row = _trial0(vehicle, key)
    import yaml

    for p in spec.params:  # trial 0: factor 1 on every range, the default of every choice
        assert yaml.safe_load(row[p.name]) == p.default, p.name
    name = spec.scenario_names[-1]  # noise_gnss
    runs = [
        r
        for r in plan_trials(spec, [(0, spec.defaults)], spec.seeds, "train")
        if r.scenario is not None and r.scenario.name == name
    ]
    assert len(runs) == len(spec.seeds)
    records = execute_runs(runs, None, executor=Serial(), progress=False)
    ev = evaluate(spec, runs, records)
    metric = spec.objectives[0].metric
    assert ev.per_scenario[name][metric] == float(row[f"{name}.{metric}"])


def test_vehicle_tuning_table_is_made_from_the_stored_summaries():
    """docs/results/tuning/vehicles.md is what docs/make_vehicle_tuning.py writes from the
    stored summaries (no number typed by hand), with a row per stored set."""
    import importlib.util

    script = REPO / "docs" / "make_vehicle_tuning.py"
    spec = importlib.util.spec_from_file_location("make_vehicle_tuning", script)
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    text = mod.table()
    assert (REPO / "docs" / "results" / "tuning" / "vehicles.md").read_text() == text
    for vehicle, controller in _stored():
        assert f"| {vehicle} | `{controller}` |" in text
