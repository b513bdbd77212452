"""The tuner (quadmj.tune): tune-file validation, the objective and its penalties, trial 0 = the
defaults, a synthetic objective whose optimum is known, determinism across executors, resume
after SIGKILL, and best.yaml accepted by the scenario loader."""

from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

pytest.importorskip("optuna")

import tune_synthetic  # tests/tune_synthetic.py: the synthetic group runner

from quadmj.errors import ConfigError
from quadmj.experiments.executors import LocalPool, Serial
from quadmj.experiments.tune import (
    TEST_SEED_OFFSET,
    Objective,
    aggregate,
    gain_overrides,
    load_tune,
    run_tune,
    run_value,
    trial_gains,
    tune_from_dict,
)
from quadmj.experiments.tune_report import best_yaml, trial_rows, write_outputs
from quadmj.tune import main

REPO = Path(__file__).resolve().parent.parent
SMOKE = REPO / "tunes" / "smoke.yaml"


def _doc(**over):
    doc = {
        "name": "t",
        "controller": "hierarchical_blf",
        "scenarios": [str(REPO / "scenarios" / "noise_mocap.yaml")],
        "set": ["duration=1"],
        "seeds": 2,
        "search": {
            "kp": {"low": 40.0, "high": 640.0, "log": True},
            "kd": {"low": 5.0, "high": 80.0, "log": True},
        },
        "objective": {"metric": "position_error_rms_m", "aggregate": "mean"},
        "trials": 16,
        "batch": 4,
        "sampler": "tpe",
        "seed": 0,
        "test_seeds": 3,
    }
    doc.update(over)
    return doc


def _write(tmp_path: Path, doc) -> Path:
    import yaml

    p = tmp_path / "t.yaml"
    p.write_text(yaml.safe_dump(doc), encoding="utf-8")
    return p


# ----------------------------------------------------------------------------------------------
# Bad input: one line naming the file and the key, exit 2, nothing run
# ----------------------------------------------------------------------------------------------

BAD = [
    ({"search": {"kq": {"low": 1.0, "high": 2.0}}}, "search.kq", "unknown gain"),
    ({"search": {"kp": {"low": 100.0, "high": 100.0}}}, "search.kp", "empty range"),
    ({"search": {"kp": {"low": 300.0, "high": 100.0}}}, "search.kp", "inverted range"),
    ({"search": {"k_phi": {"low": -1.0, "high": 10.0, "log": True}}}, "search.k_phi.low", "log"),
    ({"search": {"kp": {"low": "ten", "high": 640.0}}}, "search.kp.low", "finite number"),
    ({"search": {"kp": {"low": 40.0, "high": [640]}}}, "search.kp.high", "finite number"),
    ({"sampler": "bayes"}, "sampler", "tpe"),
    ({"objective": {"metric": "position_error_rms"}}, "objective.metric", "unknown metric"),
    ({"objective": [{"metric": "position_error_rms_m"}, {"metric": "nope"}]}, "objective[1]", ""),
    ({"objective": {"metric": "realtime_factor"}}, "objective.metric", "machine"),
    ({"objective": {"metric": "position_error_rms_m", "aggregate": "p99"}}, "aggregate", "cvar"),
    ({"search": {"kp[3]": {"low": 40.0, "high": 640.0}}}, "search.kp[3]", "3 components"),
    (
        {"search": {"kp": {"low": 40.0, "high": 640.0}, "kp[1]": {"low": 40.0, "high": 640.0}}},
        "search.kp[1]",
        "both whole",
    ),
    ({"search": {"kb_phi": {"low": 0.5, "high": 2.0}}}, "search.kb_phi.high", "pi/2"),
    ({"search": {"xy_levels": {"low": 0.0, "high": 1.0}}}, "search.xy_levels", "choices"),
    ({"search": {"deriv": ["cf2", "central"]}}, "search.deriv[1]", "central"),
    ({"test_seeds": [0, 5]}, "test_seeds", "disjoint"),
    ({"controller": "pid"}, "controller", "registered"),
    ({"trials": 0}, "trials", "integer"),
]


@pytest.mark.parametrize(("over", "key", "words"), BAD, ids=[b[1] for b in BAD])
def test_bad_tune_file_is_one_line_naming_file_and_key(tmp_path, capsys, over, key, words):
    path = _write(tmp_path, _doc(**over))
    out = tmp_path / "out"
    assert main([str(path), "--out", str(out), "--jobs", "1"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0, err
    assert err.startswith("error: t.yaml: ") and key in err and words in err, err
    assert not (out / "journal.jsonl").exists()  # before any run


def test_lee_broadcast_of_an_uneven_default_is_refused():
    # Lee's kv default is (5.6, 5.6, 7.0): searched whole, trial 0 could not be the default
    doc = _doc(controller="lee_oracle", search={"kv": {"low": 1.0, "high": 20.0}})
    with pytest.raises(ConfigError, match=r"search.kv: .*kv\[0\], kv\[1\], kv\[2\]"):
        tune_from_dict(doc, REPO / "tunes" / "x.yaml")


def test_a_default_outside_its_range_is_still_trial_zero(tmp_path):
    spec = _synthetic_spec(trials=8, search={"kp": {"low": 200.0, "high": 640.0, "log": True}})
    result = run_tune(spec, tmp_path, Serial(tune_synthetic.run_group), progress=False)
    assert result.trials[0].params == {"kp": 160.0}
    assert all(200.0 <= t.params["kp"] <= 640.0 for t in result.trials[1:])
    from quadmj.experiments.tune_report import report_markdown

    meta = {
        "command": "c",
        "date": "d",
        "runs": 1,
        "executed": 1,
        "wall_s": 0.0,
        "executor": "e",
        "versions": {},
    }
    assert "only trial 0 flies them: `kp` = 160" in report_markdown(result, meta)


def test_vehicle_key():
    spec = tune_from_dict(_doc(vehicle="paper"), REPO / "tunes" / "x.yaml")
    plain = tune_from_dict(_doc(), REPO / "tunes" / "x.yaml")
    assert spec.base_gains == plain.base_gains
    with pytest.raises(ConfigError, match=r"^vehicle: "):
        tune_from_dict(_doc(vehicle=3), REPO / "tunes" / "x.yaml")


def test_every_bundled_tune_validates():
    for path in sorted((REPO / "tunes").glob("*.yaml")):
        spec = load_tune(path)
        assert spec.trials >= spec.batch >= 1
        assert not set(spec.seeds) & set(spec.test_seeds)


# ----------------------------------------------------------------------------------------------
# The objective
# ----------------------------------------------------------------------------------------------


def _rec(status="pass", termination="completed", **metrics):
    return {
        "status": status,
        "termination": termination,
        "passed": status == "pass",
        "metrics": metrics,
    }


def test_run_value_penalties():
    o = Objective("position_error_rms_m", penalty=10.0)
    assert run_value(_rec(position_error_rms_m=0.25, simulated_time_s=8.0), o, 8.0) == 0.25
    # an early stop after 2 of 8 s: 10 * (2 - 0.25); later stops score better, all above 10
    early = _rec("fail", "fly_away", position_error_rms_m=0.1, simulated_time_s=2.0)
    assert run_value(early, o, 8.0) == pytest.approx(17.5)
    later = _rec("fail", "barrier_crossed", position_error_rms_m=0.1, simulated_time_s=6.0)
    assert 10.0 < run_value(later, o, 8.0) < run_value(early, o, 8.0)
    assert run_value(_rec("refused", None), o, 8.0) == 20.0
    assert run_value(_rec("error", None), o, 8.0) == 20.0
    assert run_value(_rec(simulated_time_s=8.0), o, 8.0) == 20.0  # the metric missing
    nan = _rec(position_error_rms_m=float("nan"), simulated_time_s=8.0)
    assert run_value(nan, o, 8.0) == 20.0
    up = Objective("barrier_margin_min", direction="maximize", penalty=1.0)
    assert run_value(early, up, 8.0) == pytest.approx(-1.75)
    # a vector metric by component
    comp = _rec(position_error_max_m_xyz=[0.1, 0.2, 0.3], simulated_time_s=1.0)
    assert run_value(comp, Objective("position_error_max_m_z"), 1.0) == 0.3


def test_aggregates():
    v = [1.0, 2.0, 3.0, 4.0, 10.0]
    assert aggregate(v, Objective("m", "mean")) == 4.0
    assert aggregate(v, Objective("m", "median")) == 3.0
    assert aggregate(v, Objective("m", "p95")) == pytest.approx(8.8)  # 4 + 0.8 * (10 - 4)
    assert aggregate(v, Objective("m", "cvar", alpha=0.4)) == 7.0  # mean of the worst 2
    assert aggregate(v, Objective("m", "cvar", alpha=0.2)) == 10.0
    up = Objective("m", "cvar", direction="maximize", alpha=0.4)
    assert aggregate(v, up) == 1.5  # the worst are the smallest
    assert aggregate(v, Objective("m", "p95", direction="maximize")) == pytest.approx(1.2)


def test_component_and_broadcast_gains():
    doc = _doc(
        search={
            "kp": {"low": 40.0, "high": 640.0, "log": True},
            "kd[2]": {"low": 5.0, "high": 80.0},
            "xy_levels": [False, True],
        }
    )
    spec = tune_from_dict(doc, REPO / "tunes" / "x.yaml")
    assert spec.defaults == {"kp": 160.0, "kd[2]": 20.0, "xy_levels": False}
    params = {"kp": 100.0, "kd[2]": 33.0, "xy_levels": True}
    assert trial_gains(spec, params) == {"kp": 100.0, "kd": [20.0, 20.0, 33.0], "xy_levels": True}
    assert gain_overrides(spec, params) == [
        "controller.gains.kp=100.0",
        "controller.gains.kd=[20.0, 20.0, 33.0]",
        "controller.gains.xy_levels=true",
    ]


# ----------------------------------------------------------------------------------------------
# The synthetic objective: known optimum, penalties, trial 0, executors, best.yaml
# ----------------------------------------------------------------------------------------------


def _synthetic_spec(**over):
    return tune_from_dict(_doc(**over), REPO / "tunes" / "x.yaml")


def _table(result):
    return [{k: v for k, v in row.items()} for row in trial_rows(result)]


def test_trial_zero_is_the_defaults_and_its_runs_are_the_scenario_as_written(tmp_path):
    from quadmj.experiments.plan import plan_runs

    spec = _synthetic_spec(trials=4)
    result = run_tune(spec, tmp_path, Serial(tune_synthetic.run_group), progress=False)
    assert result.trials[0].params == {"kp": 160.0, "kd": 20.0}
    # the gain overrides of trial 0 resolve the very scenario the base overrides do: same keys
    path = spec.scenarios[0]
    plain = plan_runs([(path, [*spec.base, f"seed={s}"], {}) for s in spec.seeds])
    assert [r.key for r in result.runs[: len(spec.seeds)]] == [r.key for r in plain]
    best = min(t.evaluation.values[0] for t in result.trials)
    assert result.trials[result.chosen].evaluation.values[0] == best
    assert best <= result.trials[0].evaluation.values[0]


def test_sampler_finds_the_known_optimum(tmp_path):
    spec = _synthetic_spec(trials=48, batch=8, test_seeds=2)
    result = run_tune(spec, tmp_path, Serial(tune_synthetic.run_group), progress=False)
    best = result.trials[result.chosen].params
    defaults = result.trials[0].evaluation.values[0]
    assert result.trials[result.chosen].evaluation.values[0] < 0.2 * defaults
    assert abs(math.log(best["kp"] / 200.0)) < 0.2, best
    assert abs(math.log(best["kd"] / 30.0)) < 0.2, best
    # the test seeds (never told to the study) agree: the tuned gains are better there too
    assert result.test["tuned"].values[0] < result.test["defaults"].values[0]
    assert all(s >= TEST_SEED_OFFSET for r in result.runs[-4:] for s in [r.scenario.seed])


def test_cmaes_from_the_defaults_also_improves(tmp_path):
    spec = _synthetic_spec(trials=24, batch=4, sampler="cmaes", test_seeds=1)
    result = run_tune(spec, tmp_path, Serial(tune_synthetic.run_group), progress=False, test=False)
    assert result.trials[result.chosen].evaluation.values[0] < result.trials[0].evaluation.values[0]


def test_penalised_trials_are_finite_and_documented(tmp_path):
    # random sampling over the whole box: some trials fly away (kp > 500), some raise (kd > 60)
    spec = _synthetic_spec(trials=40, batch=8, sampler="random", test_seeds=1)
    result = run_tune(spec, tmp_path, Serial(tune_synthetic.run_group), progress=False, test=False)
    rows = trial_rows(result)
    early = [r for r in rows if r["kp"] > 500 and r["kd"] <= 60]
    failed = [r for r in rows if r["kd"] > 60]
    assert early and failed, "the budget should reach both penalised regions"
    for r in early:  # flew away at 0.25 of the duration: 10 * (2 - 0.25)
        assert r["value"] == pytest.approx(17.5) and r["early"] == 2
    for r in failed:
        assert r["value"] == 20.0 and r["failed"] == 2
    assert all(math.isfinite(r["value"]) for r in rows)
    assert all(r["state"] == "COMPLETE" for r in rows)


def test_local_pool_gives_the_serial_table(tmp_path):
    spec = _synthetic_spec(trials=12, batch=4)
    a = run_tune(spec, tmp_path / "a", Serial(tune_synthetic.run_group), progress=False)
    with LocalPool(2, group_runner=tune_synthetic.run_group) as pool:
        b = run_tune(spec, tmp_path / "b", pool, progress=False)
    assert _table(a) == _table(b)
    # and a rerun on the finished directory runs only the runs that raised (the engine retries
    # errors) and gives the same table
    c = run_tune(spec, tmp_path / "a", Serial(tune_synthetic.run_group), progress=False)
    errors = {r.key for r, rec in zip(a.runs, a.records, strict=True) if rec["status"] == "error"}
    assert c.executed == len(errors) and _table(c) == _table(a)


def test_multi_objective_pareto_front(tmp_path):
    spec = _synthetic_spec(
        trials=24,
        batch=6,
        sampler="nsga2",
        objective=[
            {"metric": "position_error_rms_m", "aggregate": "mean"},
            {"metric": "control_effort_rms_n", "aggregate": "p95"},
        ],
    )
    result = run_tune(spec, tmp_path, Serial(tune_synthetic.run_group), progress=False)
    front = result.best
    vals = {t.number: t.evaluation.values for t in result.trials}
    for n in front:  # nothing dominates a front member
        assert not any(
            all(a <= b for a, b in zip(vals[m], vals[n], strict=True)) and vals[m] != vals[n]
            for m in vals
        )
    assert result.chosen == min(front, key=lambda n: (vals[n][0], n))
    written = write_outputs(result, tmp_path, "test", plots=True)
    assert tmp_path / "pareto.png" in written
    assert (
        "value_0" in trial_rows(result)[0]
        and "## Pareto front" in (tmp_path / "report.md").read_text()
    )


def test_gains_mapping_leaves_out_what_equals_the_defaults():
    from quadmj.experiments.tune import gains_mapping

    spec = _synthetic_spec()
    assert gains_mapping(spec, {"kp": 160.0, "kd": 20.0}) == {}  # 160 broadcast is the default
    assert gains_mapping(spec, {"kp": 100.0, "kd": 20.0}) == {"kp": 100.0}


def test_best_yaml_is_accepted_by_set_and_by_a_scenario_file(tmp_path):
    import yaml

    from quadmj.scenario import load_scenario

    doc = _doc(
        trials=8,
        search={
            "kp": {"low": 40.0, "high": 640.0, "log": True},
            "kd[2]": {"low": 5.0, "high": 80.0},
        },
        set=["duration=1", "controller.gains={xy_levels: true}"],
    )
    spec = tune_from_dict(doc, REPO / "tunes" / "x.yaml")
    result = run_tune(spec, tmp_path, Serial(tune_synthetic.run_group), progress=False)
    text = best_yaml(result, "cmd")
    params = result.trials[result.chosen].params
    want = {"kp": (params["kp"],) * 3, "kd": (20.0, 20.0, params["kd[2]"]), "xy_levels": True}
    scen = REPO / "scenarios" / "noise_mocap.yaml"
    via_set = load_scenario(scen, ["controller.name=hierarchical_blf", f"controller.gains={text}"])
    for k, v in want.items():
        assert via_set.controller.gains[k] == v
    sdoc = yaml.safe_load(scen.read_text())
    sdoc["controller"] = {"name": "hierarchical_blf", "gains": yaml.safe_load(text)}
    f = tmp_path / "tuned.yaml"
    f.write_text(yaml.safe_dump(sdoc))
    from_file = load_scenario(f)
    assert dict(from_file.controller.gains) == dict(via_set.controller.gains)


# ----------------------------------------------------------------------------------------------
# The command on real physics: jobs 1 = jobs 2, SIGKILL and resume, the outputs
# ----------------------------------------------------------------------------------------------


def _cli(out: Path, *extra: str) -> list[str]:
    return [
        sys.executable,
        "-m",
        "quadmj.tune",
        str(SMOKE),
        "--out",
        str(out),
        "--no-progress",
        "--no-plots",
        *extra,
    ]


def _trials_csv(out: Path) -> str:
    return (out / "trials.csv").read_text()


@pytest.fixture(scope="module")
def reference(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("tune") / "jobs1"
    subprocess.run(_cli(out, "--jobs", "1"), check=True, capture_output=True, text=True)
    return out


def test_smoke_tune_outputs(reference):
    import pyarrow.parquet as pq

    rows = pq.read_table(reference / "trials.parquet").to_pylist()
    assert [r["number"] for r in rows] == list(range(8))
    assert (rows[0]["kp"], rows[0]["kd"]) == (160.0, 20.0)
    assert {"value", "state", "noise_mocap.position_error_rms_m"} <= set(rows[0])
    assert min(r["value"] for r in rows) < rows[0]["value"]  # the smoke tune does improve
    report = (reference / "report.md").read_text()
    assert "## Test seeds (never seen by the optimiser)" in report and "[0." in report
    summary = json.loads((reference / "summary.json").read_text())
    assert summary["train"]["tuned"][0] < summary["train"]["defaults"][0]
    import optuna
    from optuna.storages.journal import JournalFileBackend, JournalStorage

    storage = JournalStorage(JournalFileBackend(str(reference / "study.journal")))
    study = optuna.load_study(study_name="smoke", storage=storage)
    assert [t.value for t in study.trials] == [r["value"] for r in rows]


def test_jobs_two_gives_the_same_table(reference, tmp_path):
    out = tmp_path / "jobs2"
    subprocess.run(_cli(out, "--jobs", "2"), check=True, capture_output=True, text=True)
    assert _trials_csv(out) == _trials_csv(reference)
    assert (out / "best.yaml").read_text().splitlines()[3:] == (
        reference / "best.yaml"
    ).read_text().splitlines()[3:]  # the lines after "Made by" (which names --out)


@pytest.mark.parametrize("after", [6, 18], ids=["training", "testing"])
def test_sigkill_then_resume_gives_the_same_table(reference, tmp_path, after):
    # killed after `after` finished runs: in the training batches, or in the test seeds'
    # runs (16 training runs come first)
    out = tmp_path / "killed"
    proc = subprocess.Popen(
        _cli(out, "--jobs", "1"), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL
    )
    journal = out / "journal.jsonl"
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and proc.poll() is None:
        if journal.exists() and journal.read_text().count("\n") >= after:
            break
        time.sleep(0.02)
    assert proc.poll() is None, "the tune finished before it could be killed"
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    assert not (out / "trials.csv").exists()
    done = subprocess.run(_cli(out, "--jobs", "1"), check=True, capture_output=True, text=True)
    assert _trials_csv(out) == _trials_csv(reference)
    import re

    now = re.search(r"\((\d+) runs now\)", done.stdout)
    assert now is not None and 0 < int(now.group(1)) <= 24 - after, done.stdout  # the rest only


def test_dry_run_and_unknown_bundled_name(capsys, tmp_path):
    assert main(["smoke", "--out", str(tmp_path / "x"), "--dry-run"]) == 0
    assert "8 trials x 1 scenario(s) x 2 seed(s) = 16 training runs" in capsys.readouterr().out
    assert main(["no_such_tune", "--out", str(tmp_path / "y")]) == 2
    assert "bundled: " in capsys.readouterr().err


def test_ray_gives_the_same_table(reference, tmp_path):
    pytest.importorskip("ray")
    out = tmp_path / "ray"
    subprocess.run(_cli(out, "--jobs", "2", "--ray"), check=True, capture_output=True, text=True)
    assert _trials_csv(out) == _trials_csv(reference)


def test_stored_tuned_sets_are_bench_columns_made_by_a_bundled_tune():
    from quadmj.bench import CONTROLLERS
    from quadmj.controllers import registry
    from quadmj.experiments.tune import tuned_sets
    from quadmj.scenario import load_scenario

    sets = tuned_sets("paper")
    assert {"hierarchical_blf", "lee_oracle", "lee_estimated", "lee_ins"} <= set(sets)
    base = {"hierarchical_blf": "paper"}
    for controller, ts in sets.items():
        resolved = registry.get(controller).validate_gains(dict(ts.gains))  # valid gains of it
        tune = ts.command.split()[3]  # python -m quadmj.tune tunes/bench_X.yaml ...
        assert tune == f"tunes/bench_{base.get(controller, controller)}.yaml", ts.command
        spec = load_tune(REPO / tune)
        assert spec.controller == controller
        column = f"{base.get(controller, controller)}_tuned"
        sc = load_scenario(REPO / "scenarios" / "hover_yaw.yaml", CONTROLLERS[column])
        assert sc.controller.name == controller
        assert dict(sc.controller.gains) == resolved
        assert set(ts.gains) <= set(resolved) and ts.command.startswith("python -m quadmj.tune")


# ----------------------------------------------------------------------------------------------
# --batch N (runs a worker advances together; not the tune file's `batch`, trials per ask)
# ----------------------------------------------------------------------------------------------


def test_the_trial_table_is_the_same_for_any_batch_and_jobs(tmp_path, monkeypatch, spy_batches):
    import quadmj.batch as qb

    n_seeds = 8  # 4 trials x 8 seeds = 32 runs of one kind per ask-and-tell batch
    assert 4 * n_seeds >= qb.ARRAY_MIN_GROUP
    tune = tmp_path / "t.yaml"
    tune.write_text(
        "name: t\ncontroller: hierarchical_blf\n"
        f"scenarios: [{REPO / 'scenarios/noise_mocap.yaml'}]\n"
        f"set: [duration=0.15]\nseeds: {n_seeds}\n"
        "search:\n  kp: {low: 40.0, high: 640.0, log: true}\n"
        "objective: {metric: position_error_rms_m, aggregate: mean}\n"
        "trials: 8\nbatch: 4\nsampler: tpe\nseed: 0\ntest_seeds: 2\n"
    )
    common = ["--no-progress", "--no-plots"]
    assert (
        main([str(tune), "--out", str(tmp_path / "one"), "--jobs", "1", "--batch", "1", *common])
        == 0
    )
    arrays = spy_batches()["arrays"]
    monkeypatch.setattr(qb, "DEFAULT_BATCH", 64)
    assert main([str(tune), "--out", str(tmp_path / "dflt"), "--jobs", "1", *common]) == 0
    assert arrays == [32, 32]  # each ask-and-tell batch's runs advanced together as arrays
    assert _trials_csv(tmp_path / "dflt") == _trials_csv(tmp_path / "one")
    two = ["--out", str(tmp_path / "two"), "--jobs", "2", "--batch", "32", *common]
    assert main([str(tune), *two]) == 0
    assert _trials_csv(tmp_path / "two") == _trials_csv(tmp_path / "one")
    pytest.importorskip("ray", reason="ray is not installed (pip install 'quadmj[ray]')")
    ray = ["--out", str(tmp_path / "ray"), "--jobs", "2", "--ray", "--batch", "32", *common]
    assert main([str(tune), *ray]) == 0
    assert _trials_csv(tmp_path / "ray") == _trials_csv(tmp_path / "one")


@pytest.mark.parametrize("value", ["0", "-1"])
def test_a_bad_batch_is_one_line_exit_2(value, tmp_path, capsys):
    out = tmp_path / "o"
    assert main([str(SMOKE), "--out", str(out), "--batch", value]) == 2
    err = capsys.readouterr().err
    assert err == f"error: --batch: expected an integer >= 1 (1 = off), got {value}\n"
    assert not out.exists()
