"""Verdicts over seeds (quadmj.verdicts): the statistics section, the verdict against the seeds'
single runs, determinism, the runner's table, metrics.json and reports, and bad input."""

from __future__ import annotations

import dataclasses
import json
import math
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

from quadmj.errors import ConfigError
from quadmj.scenario import load_scenario
from quadmj.simulate import run
from quadmj.verdicts import statistic

RUN = (sys.executable, "-m", "quadmj.run")
TIMING = ("controller_step_us_mean", "controller_step_us_p99", "realtime_factor")

# A 0.3 s hover on a noisy gyro: the per-seed position error differs from seed to seed.
NOISY = """\
name: {name}
duration: 0.3
seed: {seed}
initial: {{position: [0.0, 0.0, 2.0]}}
reference: {{type: hover}}
sensors:
  gyro: {{noise_std: 0.02, bias_initial_std: 0.01}}
thresholds:
  position_error_max_m: {limit}
"""


def write(path: Path, text: str) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text, encoding="utf-8")
    return path


def noisy(tmp_path: Path, statistics: str = "", *, name="noisy", seed=0, limit=1.0) -> Path:
    text = NOISY.format(name=name, seed=seed, limit=limit) + statistics
    return write(tmp_path / f"{name}.yaml", text)


@pytest.fixture(scope="module")
def single_runs(tmp_path_factory):
    """The runner's single-seed results of seeds 0..5 (no statistics section)."""
    path = noisy(tmp_path_factory.mktemp("single"))
    sc = load_scenario(path)
    return [run(dataclasses.replace(sc, seed=s), keep_episode=False) for s in range(6)]


def median_limit(single_runs) -> float:
    """A per-seed limit that half of seeds 0..5 meet (between the 3rd and 4th smallest)."""
    v = sorted(r.metrics["position_error_max_m"] for r in single_runs)
    return 0.5 * (v[2] + v[3])


# --------------------------------------------------------------------------------------------
# The statistics themselves (independent truths)
# --------------------------------------------------------------------------------------------


def test_statistics_of_known_values():
    v = [4.0, 1.0, 3.0, 2.0]
    assert statistic("median", v) == 2.5
    assert statistic("mean", v) == 2.5
    assert statistic("min", v) == 1.0 and statistic("max", v) == 4.0
    # linear interpolation between order statistics: rank (n - 1) q
    assert statistic("p50", v) == 2.5
    assert math.isclose(statistic("p95", v), 3.0 + 0.85)
    assert math.isclose(statistic("p99.5", list(range(201))), 199.0)


# --------------------------------------------------------------------------------------------
# Bad input
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("section", "key", "problem"),
    [
        ("{seeds: 0}", "statistics.seeds", "expected an integer >= 1, got 0"),
        ("{seeds: -3}", "statistics.seeds", "expected an integer >= 1"),
        ("{seeds: 2.5}", "statistics.seeds", "expected an integer >= 1"),
        ("{success_rate: 0.5}", "statistics.seeds", "missing required key"),
        ("{seeds: 4, success_rate: 1.5}", "statistics.success_rate", "expected a number in [0, 1]"),
        ("{seeds: 4, success_rate: -0.1}", "statistics.success_rate", "in [0, 1]"),
        ("{seeds: 4, success_rate: true}", "statistics.success_rate", "in [0, 1]"),
        (
            "{seeds: 4, thresholds: {position_error_max_m: {p150: 1}}}",
            "statistics.thresholds.position_error_max_m.p150",
            "unknown statistic; expected median, mean, min, max or pNN",
        ),
        (
            "{seeds: 4, thresholds: {position_error_max_m: {mode: 1}}}",
            "statistics.thresholds.position_error_max_m.mode",
            "unknown statistic",
        ),
        (
            "{seeds: 4, thresholds: {position_error_max_m: {p0: 1}}}",
            "statistics.thresholds.position_error_max_m.p0",
            "0 < NN < 100",
        ),
        (
            "{seeds: 4, thresholds: {no_such_metric: {max: 1}}}",
            "statistics.thresholds.no_such_metric",
            "unknown metric",
        ),
        (
            "{seeds: 4, thresholds: {position_error_max_m: {max: fast}}}",
            "statistics.thresholds.position_error_max_m.max",
            "expected a number or a list of numbers",
        ),
        ("{seeds: 4, sedes: 3}", "statistics.sedes", "unknown key"),
        ("[4]", "statistics", "expected a mapping"),
    ],
)
def test_bad_statistics_is_one_line_naming_the_key(tmp_path, section, key, problem):
    path = noisy(tmp_path, f"statistics: {section}\n")
    with pytest.raises(ConfigError) as err:
        load_scenario(path)
    text = str(err.value)
    assert text.startswith(f"noisy.yaml: {key}: "), text
    assert problem in text and "\n" not in text


def test_bad_statistics_from_the_command_line_exits_2(tmp_path):
    path = noisy(tmp_path)
    cmd = [sys.executable, "-m", "quadmj.run", str(path), "--no-record"]
    proc = subprocess.run(
        [*cmd, "--set", "statistics.seeds=0"], capture_output=True, text=True, check=False
    )
    assert proc.returncode == 2
    assert proc.stderr.strip() == (
        "error: --set: statistics.seeds: expected an integer >= 1, got 0"
    ), proc.stderr
    bad = noisy(tmp_path, "statistics: {seeds: 3, success_rate: 2}\n", name="bad")
    proc = subprocess.run(
        [sys.executable, "-m", "quadmj.run", str(bad), "--no-record"],
        capture_output=True,
        text=True,
        check=False,
    )
    assert proc.returncode == 2 and "Traceback" not in proc.stderr
    assert proc.stderr.strip().splitlines() == [
        "error: bad.yaml: statistics.success_rate: expected a number in [0, 1], got 2"
    ]


def test_a_scenario_without_statistics_is_unchanged(tmp_path):
    sc = load_scenario(noisy(tmp_path))
    assert sc.statistics is None and "statistics" not in sc.to_dict()
    again = load_scenario(noisy(tmp_path, "statistics:\n", name="null_section"))
    assert again.statistics is None  # a null section: no statistics


def test_statistics_round_trip_through_to_dict(tmp_path):
    from quadmj.scenario import load_scenario_dict

    sc = load_scenario(
        noisy(tmp_path, "statistics: {seeds: 3, thresholds: {position_error_max_m: {p95: 1}}}\n")
    )
    d = sc.to_dict()
    assert d["statistics"] == {
        "seeds": 3,
        "success_rate": 1.0,
        "thresholds": {"position_error_max_m": {"p95": 1.0}},
    }
    assert load_scenario_dict(d, "noisy.yaml", tmp_path) == sc


# --------------------------------------------------------------------------------------------
# The verdict against the single runs of the seeds
# --------------------------------------------------------------------------------------------


def _run_file(path: Path, out: Path | None = None):
    from quadmj.run import run_one

    return run_one(path, [], out, progress=False)


def test_verdict_is_the_share_of_the_single_runs_that_pass(tmp_path, single_runs):
    limit = median_limit(single_runs)
    expected = [r.metrics["position_error_max_m"] <= limit for r in single_runs]
    assert sum(expected) == 3
    for rate, verdict in ((0.9, False), (0.2, True), (0.5, True)):
        path = noisy(
            tmp_path, f"statistics: {{seeds: 6, success_rate: {rate}}}\n", limit=repr(limit)
        )
        result = _run_file(path)
        assert [r.passed for r in result.runs] == expected
        assert result.passes == 3 and result.n == 6
        assert result.passed is verdict, rate
        # every seed's metrics are the single run's, bit for bit
        for seed_run, single in zip(result.runs, single_runs, strict=True):
            assert seed_run.metrics == single.metrics | {k: seed_run.metrics[k] for k in TIMING}


def test_statistic_thresholds_are_judged_on_the_seeds(tmp_path, single_runs):
    values = [r.metrics["position_error_max_m"] for r in single_runs]
    p95 = float(np.percentile(values, 95))
    for limit, verdict in ((p95 * 1.001, True), (p95 * 0.999, False)):
        path = noisy(
            tmp_path,
            "statistics:\n  seeds: 6\n  thresholds:\n"
            f"    position_error_max_m: {{p95: {limit!r}}}\n",
        )
        result = _run_file(path)
        (check,) = result.checks
        assert check["value"] == p95 and check["statistic"] == "p95"
        assert result.passed is verdict


def test_vector_metric_statistic_per_component(tmp_path, single_runs):
    values = np.array([r.metrics["position_error_max_m_xyz"] for r in single_runs])
    path = noisy(
        tmp_path,
        "statistics:\n  seeds: 6\n  thresholds:\n    position_error_max_m_xyz: {median: 1.0}\n",
    )
    (check,) = _run_file(path).checks
    assert check["value"] == [float(np.median(values[:, i])) for i in range(3)]
    assert check["passed"]


def test_the_same_verdict_and_document_on_every_run(tmp_path, single_runs):
    limit = median_limit(single_runs)
    path = noisy(
        tmp_path,
        "statistics: {seeds: 6, success_rate: 0.8, thresholds: "
        "{position_error_max_m: {median: 1.0}}}\n",
        seed=2,
        limit=repr(limit),
    )
    docs = []
    for i in range(2):
        result = _run_file(path, tmp_path / f"out{i}")
        doc = json.loads((tmp_path / f"out{i}" / "noisy.metrics.json").read_text())
        for d in (doc,):
            d.pop("run_id"), d.pop("versions")
            for k in TIMING:
                d["metrics"].pop(k)
        docs.append(doc)
        assert not result.passed
        assert result.message.startswith("3 of 6 seeds passed: 0.50 [95 % CI 0.19, 0.81]")
    assert docs[0] == docs[1]
    doc = docs[0]
    stats = doc["statistics"]
    assert doc["passed"] is False and stats["passed"] is False
    assert [s["seed"] for s in stats["per_seed"]] == list(range(6))
    from quadmj.sweep import wilson

    assert stats["success_rate"]["wilson_95"] == list(wilson(3, 6))
    assert stats["success_rate"]["value"] == 0.5 and stats["success_rate"]["required"] == 0.8
    # the top level is the primary seed (2): its metrics are those of its single run
    assert doc["seed"] == 2
    assert doc["metrics"]["position_error_max_m"] == single_runs[2].metrics["position_error_max_m"]
    assert (
        stats["per_seed"][2]["metrics"]["position_error_max_m"]
        == (single_runs[2].metrics["position_error_max_m"])
    )


def test_primary_seed_outside_the_judged_seeds_is_recorded_not_counted(tmp_path):
    path = noisy(tmp_path, "statistics: {seeds: 2}\n", seed=5)
    result = _run_file(path, tmp_path / "out")
    assert [r.seed for r in result.runs] == [0, 1]
    assert result.primary.scenario.seed == 5
    doc = json.loads((tmp_path / "out" / "noisy.metrics.json").read_text())
    assert doc["seed"] == 5 and doc["statistics"]["primary_seed"] == 5
    assert (tmp_path / "out" / "noisy.rrd").stat().st_size > 0


def test_runner_table_junit_and_summary(tmp_path, single_runs):
    limit = median_limit(single_runs)
    batch = tmp_path / "batch"
    noisy(batch, "statistics: {seeds: 6, success_rate: 0.9}\n", name="seeds", limit=repr(limit))
    noisy(batch, name="tight", limit="1.0e-9")
    noisy(batch, name="loose", limit="1.0")
    write(batch / "broken.yaml", "duration: 1\nreference: {type: hover}\nstatistics: {seeds: 0}\n")
    junit, md = tmp_path / "r.xml", tmp_path / "s.md"
    proc = subprocess.run(
        [*RUN, str(batch), "--no-record", "--junit", str(junit), "--summary-md", str(md)],
        capture_output=True,
        text=True,
        check=False,
    )
    assert proc.returncode == 2, proc.stderr  # the broken file is bad input; the others ran
    assert "success rate (seeds 0..5)" in proc.stdout and "3/6 = 0.50" in proc.stdout
    assert proc.stdout.count("seeds                    seed ") == 6
    root = ET.parse(junit).getroot()
    assert root.tag == "testsuites"
    (suite,) = root
    assert suite.tag == "testsuite" and suite.get("tests") == "4"
    assert suite.get("failures") == "2" and suite.get("errors") == "1"
    cases = {c.get("name"): c for c in suite.iter("testcase")}
    assert set(cases) == {"broken", "loose", "seeds", "tight"}
    assert cases["loose"].find("failure") is None and cases["loose"].find("error") is None
    tight = cases["tight"].find("failure")
    assert tight is not None and tight.get("message", "").startswith("position_error_max_m = ")
    assert "limit <= 1e-09" in tight.get("message", "")
    seeds = cases["seeds"].find("failure")
    assert seeds is not None and "success_rate (seeds 0..5) = 0.5, limit >= 0.9" in seeds.get(
        "message", ""
    )
    error = cases["broken"].find("error")
    assert error is not None and "statistics.seeds" in error.get("message", "")
    text = md.read_text()
    assert text.startswith("## quadmj scenarios: 1 of 4 passed")
    assert "| ❌ | `tight` | FAIL |" in text and "### Worst margins" in text


def test_batched_directory_run_judges_a_statistics_scenario_over_its_seeds(tmp_path, single_runs):
    """--batch N advances the single-seed scenarios together; a statistics scenario is still
    judged over its seeds (the same verdict as without --batch) and both reach the reports."""
    limit = median_limit(single_runs)
    batch = tmp_path / "batch"
    noisy(batch, "statistics: {seeds: 6, success_rate: 0.9}\n", name="seeds", limit=repr(limit))
    noisy(batch, name="loose", limit="1.0")
    noisy(batch, name="loose2", seed=3, limit="1.0")
    codes, outs = [], []
    for extra in ([], ["--batch", "2"]):
        junit = tmp_path / f"r{len(extra)}.xml"
        proc = subprocess.run(
            [*RUN, str(batch), "--no-record", "--junit", str(junit), *extra],
            capture_output=True,
            text=True,
            check=False,
        )
        codes.append(proc.returncode)
        outs.append(proc.stdout)
        assert "3/6 = 0.50" in proc.stdout, proc.stderr
        cases = {c.get("name"): c for c in ET.parse(junit).getroot().iter("testcase")}
        assert set(cases) == {"seeds", "loose", "loose2"}
        assert cases["seeds"].find("failure") is not None
        assert cases["loose"].find("failure") is None and cases["loose2"].find("failure") is None
    assert codes == [1, 1]


def test_seeds_in_worker_processes_give_the_same_verdict(tmp_path, single_runs):
    from quadmj.run import run_one

    limit = median_limit(single_runs)
    path = noisy(tmp_path, "statistics: {seeds: 6, success_rate: 0.5}\n", seed=1, limit=repr(limit))
    docs = []
    for jobs in (1, 2):
        result = run_one(path, [], None, progress=False, jobs=jobs)
        doc = result.to_json()
        doc.pop("versions")
        for d in [doc["metrics"], *(s["metrics"] for s in doc["statistics"]["per_seed"])]:
            for k in TIMING:
                d.pop(k, None)
        docs.append(doc)
    assert docs[0] == docs[1]
    assert docs[0]["passed"] is True and docs[0]["statistics"]["success_rate"]["passed_seeds"] == 3


def test_jobs_below_one_is_a_usage_error(tmp_path):
    proc = subprocess.run(
        [*RUN, str(noisy(tmp_path)), "--no-record", "--jobs", "0"],
        capture_output=True,
        text=True,
        check=False,
    )
    assert proc.returncode == 2 and proc.stderr.strip() == (
        "error: --jobs: expected an integer >= 1, got 0"
    )


def _seed_runs(values, passed):
    from quadmj.verdicts import SeedRun

    return [
        SeedRun(i, p, "completed", "", {"position_error_max_m": v}) for i, (v, p) in enumerate(
            zip(values, passed, strict=True)
        )
    ]  # fmt: skip


def test_success_rate_boundary_and_undefined_statistics():
    from quadmj.metrics import KNOWN_METRICS
    from quadmj.verdicts import SeedsResult, judge, parse_statistics

    class Scenario:  # what SeedsResult reads of a scenario
        def __init__(self, stats):
            self.statistics, self.thresholds, self.seed = stats, {}, 0

    runs = _seed_runs([0.1] * 10, [True] * 7 + [False] * 3)
    for rate, verdict in ((0.7, True), (0.71, False), (0.0, True), (1.0, False)):
        stats = parse_statistics({"seeds": 10, "success_rate": rate}, KNOWN_METRICS)
        checks, passes = judge(stats, runs)
        assert SeedsResult(Scenario(stats), None, runs, checks, passes).passed is verdict, rate
    stats = parse_statistics(
        {"seeds": 3, "success_rate": 0, "thresholds": {"position_error_max_m": {"max": 1.0}}},
        KNOWN_METRICS,
    )
    (check,), _ = judge(stats, _seed_runs([0.1, None, 0.2], [True, False, True]))
    assert check["value"] is None and check["passed"] is False  # a missing value: undefined
