"""The pytest plugin (quadmj.pytest_plugin): scenario files as test items, through pytest's own
``pytester`` (in-process runs, and subprocesses for pytest-xdist)."""

from __future__ import annotations

import json
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

# pytester's in-process runs restore sys.modules afterwards; the modules a scenario run imports
# (numpy and mujoco cannot be imported twice in one process) are imported here, once, first.
import quadmj.compare
import quadmj.reports
import quadmj.run
import quadmj.simulate
import quadmj.sweep
import quadmj.verdicts  # noqa: F401

pytest_plugins = ["pytester"]

REPO = Path(__file__).resolve().parent.parent

HOVER = """\
name: {name}
duration: 0.2
initial: {{position: [0.0, 0.0, 2.0]}}
reference: {reference}
thresholds:
  position_error_max_m: {limit}
"""
STEP = "{type: min_jerk_step, params: {end: [0.5, 0.0, 0.0], duration: 0.2}}"


def scenario(name: str, limit: str = "0.01", reference: str = "{type: hover}", extra="") -> str:
    return HOVER.format(name=name, limit=limit, reference=reference) + extra


@pytest.fixture
def three(pytester):
    """Three scenario files: two that pass, one whose step misses its threshold."""
    pytester.makefile(".yaml", alpha=scenario("alpha"))
    pytester.makefile(".yaml", beta=scenario("beta_hover"))
    pytester.makefile(".yaml", gamma=scenario("gamma_step", "1.0e-6", STEP))
    return pytester


def test_three_files_three_items_one_failure_named_in_junit(three):
    result = three.runpytest("--quadmj", "--junitxml=report.xml", "-p", "no:cacheprovider")
    result.assert_outcomes(passed=2, failed=1)
    result.stdout.fnmatch_lines(["*gamma.yaml::gamma_step - position_error_max_m = *"])
    root = ET.parse(three.path / "report.xml").getroot()
    cases = {c.get("name"): c for c in root.iter("testcase")}
    assert set(cases) == {"alpha", "beta_hover", "gamma_step"}
    failure = cases["gamma_step"].find("failure")
    assert failure is not None
    message = failure.get("message", "")
    assert message.startswith("position_error_max_m = ") and "limit <= 1e-06" in message
    assert "termination: completed" in message
    assert cases["alpha"].find("failure") is None


def test_k_selects_by_scenario_name(three):
    result = three.runpytest("--quadmj", "-k", "beta or gamma", "-p", "no:cacheprovider")
    result.assert_outcomes(passed=1, failed=1, deselected=1)


def test_x_stops_at_the_first_failure(three):
    three.makefile(".yaml", zeta=scenario("zeta"))
    result = three.runpytest("--quadmj", "-x", "-p", "no:cacheprovider")
    result.assert_outcomes(passed=2, failed=1)  # zeta, after gamma, never runs


def test_last_failed_reruns_only_the_failure(three):
    three.runpytest("--quadmj").assert_outcomes(passed=2, failed=1)
    result = three.runpytest("--quadmj", "--lf")
    result.assert_outcomes(failed=1)
    result.stdout.fnmatch_lines(["*rerun previous 1 failure*", "gamma.yaml F*"])


def test_without_the_flag_nothing_is_collected(three):
    three.makepyfile(test_plain="def test_plain():\n    assert True\n")
    result = three.runpytest("-p", "no:cacheprovider")
    result.assert_outcomes(passed=1)  # only the Python test; the YAML files are not items


def test_sweep_files_are_not_collected(three):
    three.makefile(".yaml", sweep="scenarios: [alpha.yaml]\naxes: {seed: [0, 1]}\n")
    result = three.runpytest("--quadmj", "-p", "no:cacheprovider", "--collect-only", "-q")
    result.stdout.fnmatch_lines(["alpha.yaml::alpha", "beta.yaml::beta_hover", "*gamma_step"])
    assert "sweep" not in result.stdout.str()


@pytest.mark.parametrize(
    ("content", "args", "line"),
    [
        (
            scenario("bad", extra="statistics: {seeds: 0}\n"),
            [],
            "*bad.yaml: statistics.seeds: expected an integer >= 1, got 0",
        ),
        (
            scenario("bad", extra="statistics: {seeds: 3, success_rate: 1.5}\n"),
            [],
            "*bad.yaml: statistics.success_rate: expected a number in [[]0, 1], got 1.5",
        ),
        (
            scenario(
                "bad", extra="statistics: {seeds: 3, thresholds: {tilt_max_rad: {p101: 1}}}\n"
            ),
            [],
            "*bad.yaml: statistics.thresholds.tilt_max_rad.p101: unknown statistic*",
        ),
        (
            scenario("bad"),
            ["--quadmj-set", "duration5"],
            "*bad.yaml: --quadmj-set: malformed override 'duration5': expected key.path=value",
        ),
        (
            scenario("bad"),
            ["--quadmj-set", "duraton=5"],
            "*bad.yaml: --quadmj-set: duraton: unknown key*",
        ),
        ("duration: [1\n", [], "*bad.yaml: line *: could not parse YAML*"),
    ],
    ids=["seeds", "success-rate", "statistic", "set-malformed", "set-unknown", "yaml"],
)
def test_bad_input_is_a_collection_error_naming_the_file(pytester, content, args, line):
    pytester.makefile(".yaml", bad=content)
    pytester.makefile(".yaml", good=scenario("good"))
    result = pytester.runpytest("--quadmj", *args, "-p", "no:cacheprovider")
    assert result.ret == 2
    result.stdout.fnmatch_lines(["*ERROR collecting bad.yaml*", line])
    assert "Traceback" not in result.stdout.str()


def test_statistics_scenario_is_judged_over_its_seeds(pytester):
    noisy = (
        "sensors:\n  gyro: {{noise_std: 0.02, bias_initial_std: 0.01}}\n"
        "statistics:\n  seeds: 4\n  success_rate: {rate}\n"
        "  thresholds: {{position_error_max_m: {{max: 1.0}}}}\n"
    )
    pytester.makefile(".yaml", lax=scenario("lax", "1.0e-9", extra=noisy.format(rate=0.0)))
    pytester.makefile(".yaml", strict=scenario("strict", "1.0e-9", extra=noisy.format(rate=0.5)))
    first = pytester.runpytest("--quadmj", "-p", "no:cacheprovider")
    first.assert_outcomes(passed=1, failed=1)
    first.stdout.fnmatch_lines(
        [
            "success_rate (seeds 0..3) = 0, limit >= 0.5; 0 of 4 seeds passed: "
            "0.00 [[]95 % CI 0.00, 0.49], required >= 0.5*"
        ]
    )
    again = pytester.runpytest("--quadmj", "-p", "no:cacheprovider")
    again.assert_outcomes(passed=1, failed=1)

    def failures(result) -> list[str]:  # the failure section: the message and the seeds' table
        lines = result.stdout.lines
        return lines[lines.index(next(x for x in lines if "FAILURES" in x)) : -1]

    assert failures(again) == failures(first)


def test_out_writes_recordings_set_overrides_and_summary(three):
    summary = three.path / "summary.md"
    result = three.runpytest(
        "--quadmj",
        "--quadmj-out",
        "runs",
        "--quadmj-set",
        "thresholds.position_error_max_m=1.0",
        "--summary-md",
        str(summary),
        "-p",
        "no:cacheprovider",
    )
    result.assert_outcomes(passed=3)  # the override loosened gamma's threshold
    names = sorted(p.name for p in (three.path / "runs").iterdir() if not p.name.startswith("."))
    assert names == [
        f"{n}.{ext}"
        for n in ("alpha", "beta_hover", "gamma_step")
        for ext in ("metrics.json", "rrd")
    ]
    text = summary.read_text()
    assert text.startswith("## quadmj scenarios (pytest): 3 of 3 passed")
    assert "### Recordings" in text and "runs/gamma_step.rrd" in text


def test_nothing_written_without_out(three):
    three.runpytest("--quadmj", "-p", "no:cacheprovider")
    assert not list(three.path.rglob("*.rrd")) and not list(three.path.rglob("*.metrics.json"))


def test_baseline_comparison_fails_on_moved_metrics(three):
    three.runpytest("--quadmj", "--quadmj-out", "base", "-p", "no:cacheprovider")
    doc_path = three.path / "base" / "alpha.metrics.json"
    doc = json.loads(doc_path.read_text())
    doc["metrics"]["position_error_rms_m"] = 1.0  # as if alpha's stored run had been worse
    doc_path.write_text(json.dumps(doc))
    result = three.runpytest(
        "--quadmj", "--quadmj-baseline", "base", "-k", "alpha or beta", "-p", "no:cacheprovider"
    )
    result.assert_outcomes(passed=1, failed=1)
    result.stdout.fnmatch_lines(
        [
            "against baseline base/alpha.metrics.json (rtol 0.05): "
            "position_error_rms_m 1 -> 0 REGRESSED"
        ]
    )


def test_xdist_gives_the_same_verdicts(three):
    pytest.importorskip("xdist")
    junits = []
    for extra in ([], ["-n", "2"]):
        xml = f"report{len(junits)}.xml"
        result = three.runpytest_subprocess("--quadmj", f"--junitxml={xml}", *extra)
        result.assert_outcomes(passed=2, failed=1)
        root = ET.parse(three.path / xml).getroot()
        junits.append(
            {
                c.get("name"): (c.find("failure") is None, (c.find("failure") or c).get("message"))
                for c in root.iter("testcase")
            }
        )
    assert junits[0] == junits[1]


def test_the_repository_test_command_collects_no_scenarios():
    """`python -m pytest` (testpaths = tests) is unchanged: the plugin is loaded, inactive."""
    import subprocess
    import sys

    proc = subprocess.run(
        [sys.executable, "-m", "pytest", "--collect-only", "-q", "-p", "no:cacheprovider"],
        cwd=REPO,
        capture_output=True,
        text=True,
        check=False,
    )
    assert proc.returncode == 0, proc.stdout[-2000:]
    assert ".yaml" not in proc.stdout
    assert "tests/test_verdicts.py" in proc.stdout


def test_quadmj_batch_gives_the_same_verdict_over_seeds(pytester, monkeypatch, spy_batches):
    import quadmj.batch as qb

    n = qb.ARRAY_MIN_GROUP + 2
    noisy = (
        "sensors: {position: {noise_std: 1.0e-4, rate: 200.0, latency: 0.005}}\n"
        f"statistics: {{seeds: {n}, success_rate: 0.5}}\n"
    )
    pytester.makefile(".yaml", noisy=scenario("noisy", "0.01", extra=noisy))
    arrays = spy_batches()["arrays"]
    from quadmj.metrics import TIMING_METRICS

    docs = []
    for batch in ("1", "64"):
        out = f"out{batch}"
        result = pytester.runpytest("--quadmj", "--quadmj-out", out, "--quadmj-batch", batch)
        result.assert_outcomes(passed=1)
        doc = json.loads((pytester.path / out / "noisy.metrics.json").read_text())
        doc.pop("run_id")
        doc["metrics"] = {k: v for k, v in doc["metrics"].items() if k not in TIMING_METRICS}
        doc["checks"] = [c for c in doc["checks"] if c["metric"] not in TIMING_METRICS]
        docs.append(doc)
    assert arrays == [n - 1]  # --quadmj-batch 64: the seeds but the primary as one array group
    assert docs[0] == docs[1] and len(docs[0]["statistics"]["per_seed"]) == n


@pytest.mark.parametrize("value", ["0", "-1"])
def test_a_bad_quadmj_batch_is_a_usage_error_naming_it(pytester, value):
    pytester.makefile(".yaml", alpha=scenario("alpha"))
    result = pytester.runpytest("--quadmj", "--quadmj-batch", value)
    assert result.ret == pytest.ExitCode.USAGE_ERROR
    result.stderr.fnmatch_lines(
        [f"*--quadmj-batch: expected an integer >= 1 (1 = off), got {value}"]
    )
