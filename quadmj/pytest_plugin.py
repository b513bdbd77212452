"""pytest plugin: scenario files as tests (``python -m pytest --quadmj PATHS``).

Registered through the ``pytest11`` entry point, so installing quadmj makes it available in any
pytest session; it does nothing unless ``--quadmj`` is given (as nbval's ``--nbval``). With it,
every ``*.yaml`` / ``*.yml`` file under PATHS is a scenario and one test item named after the
scenario (``scenarios/gusts.yaml::gusts``), except sweep files (a top-level ``scenarios`` key),
which are not collected: a sweep is a grid of runs summarised by rates, not one verdict.

* The thresholds are the assertions: an item passes when its run completes and meets every
  threshold; a scenario with ``statistics`` is judged over its seeds 0..N-1 (quadmj.verdicts).
  A failing item's message lists every violation (metric, value, limit) and the termination, on
  its first line, which is what pytest's ``--junitxml`` puts into ``<failure message=...>``.
* A scenario file that does not load (bad YAML, a bad key, a bad ``statistics`` section, a
  ``--quadmj-set`` that does not parse) is a collection error naming the file (pytest exits 2).
* Options: ``--quadmj-out DIR`` (write each run's ``.rrd`` and ``metrics.json`` there; default:
  nothing is written), ``--quadmj-set KEY=VALUE`` (repeatable, as the runner's ``--set``),
  ``--quadmj-baseline DIR`` (also compare each run's metrics with ``DIR/<name>.metrics.json`` as
  ``quadmj.compare`` does, tolerance ``--quadmj-rtol``, default 0.05), ``--summary-md FILE``
  (a Markdown job summary, appended to FILE: ``$GITHUB_STEP_SUMMARY``).

It works with ``-k`` (the scenario name), ``-x``, ``--lf`` (node ids are stable), ``--junitxml``
and pytest-xdist's ``-n`` (each item is one deterministic scenario: the same verdicts). See
docs/ci.md. This module imports nothing heavy at import time: pytest loads it in every session.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest

VERDICT_ATTRIBUTE = "quadmj_verdict"
"""The test report's attribute that carries an item's verdict (JSON) to the summary; pytest-xdist
sends a report's attributes from the worker to the controller."""


def pytest_addoption(parser: pytest.Parser) -> None:
    group = parser.getgroup("quadmj", "quadmj scenarios as tests")
    group.addoption(
        "--quadmj",
        action="store_true",
        default=False,
        help="collect scenario files (*.yaml, *.yml) as test items, one per scenario",
    )
    group.addoption(
        "--quadmj-out",
        metavar="DIR",
        default=None,
        help="write each scenario's .rrd and metrics.json into DIR (default: none written)",
    )
    group.addoption(
        "--quadmj-set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override a scenario field in every collected scenario (repeatable)",
    )
    group.addoption(
        "--quadmj-baseline",
        metavar="DIR",
        default=None,
        help="also compare each run's metrics with DIR/<name>.metrics.json (as quadmj.compare)",
    )
    group.addoption(
        "--quadmj-rtol",
        type=float,
        default=0.05,
        metavar="RTOL",
        help="relative tolerance of --quadmj-baseline (default 0.05, quadmj.compare's)",
    )
    group.addoption(
        "--quadmj-batch",
        type=int,
        default=None,
        metavar="N",
        help="seeds of a scenario judged over seeds (statistics:) advanced together in one "
        "process (quadmj.batch; default quadmj.batch.DEFAULT_BATCH; 1: each alone); the same "
        "verdicts for any N",
    )
    group.addoption(
        "--summary-md",
        "--quadmj-summary-md",
        dest="quadmj_summary_md",
        metavar="FILE",
        default=None,
        help="append a Markdown summary of the scenario verdicts to FILE ($GITHUB_STEP_SUMMARY)",
    )


def pytest_configure(config: pytest.Config) -> None:
    batch = config.getoption("quadmj_batch")
    if batch is not None and batch < 1:  # pytest's own exit code for bad options: 4
        raise pytest.UsageError(f"--quadmj-batch: expected an integer >= 1 (1 = off), got {batch}")
    target = config.getoption("quadmj_summary_md")
    # xdist workers send their reports to the controller, which writes the one summary
    if config.getoption("quadmj") and target and not hasattr(config, "workerinput"):
        config.pluginmanager.register(_Summary(config, Path(target)), "quadmj-summary")


def _is_sweep(path: Path) -> bool:
    from quadmj._yaml import parse_yaml, read_regular_file

    try:
        doc = parse_yaml(read_regular_file(path))
    except Exception:  # the scenario loader reports it, as a collection error
        return False
    return isinstance(doc, dict) and "scenarios" in doc


def pytest_collect_file(file_path: Path, parent: pytest.Collector) -> pytest.Collector | None:
    if not parent.config.getoption("quadmj"):
        return None
    if file_path.suffix not in (".yaml", ".yml") or _is_sweep(file_path):
        return None
    return ScenarioFile.from_parent(parent, path=file_path)


class ScenarioError(Exception):
    """A scenario file that cannot run: its one-line message names the file."""


class ScenarioFailed(Exception):
    """A scenario whose verdict failed (thresholds, early stop, success rate, baseline)."""

    def __init__(self, message: str, details: str):
        super().__init__(message)
        self.details = details


def _overrides(config: pytest.Config) -> list[str]:
    return list(config.getoption("quadmj_set") or [])


def _one_line(exc: BaseException, path: Path) -> str:
    """``<file>: <key>: <problem>``, naming ``--quadmj-set`` for a bad override; other failures
    as the runner reports them (quadmj._cli.classify), after the file."""
    from quadmj._cli import classify
    from quadmj.errors import ConfigError
    from quadmj.scenario import OVERRIDE_SOURCE

    if isinstance(exc, ConfigError):
        bare = ConfigError(exc.key, exc.message).format()
        if exc.source == OVERRIDE_SOURCE:
            return f"{path}: --quadmj-set: {bare}"
        if exc.source in (None, "", path.name):
            return f"{path}: {bare}"
        return f"{path}: {exc}"
    return f"{path}: {classify(exc)[1]}"


class ScenarioFile(pytest.File):
    """A scenario YAML file: one item, named after the scenario."""

    def collect(self):
        from quadmj.run import _input_error
        from quadmj.scenario import load_scenario

        overrides = _overrides(self.config)
        try:
            scenario = load_scenario(self.path, overrides)
        except Exception as exc:
            raise ScenarioError(
                _one_line(_input_error(exc, self.path.name, overrides), self.path)
            ) from None
        yield ScenarioItem.from_parent(self, name=scenario.name)

    def repr_failure(self, excinfo, style=None):  # a collection error: one line
        if isinstance(excinfo.value, ScenarioError):
            return str(excinfo.value)
        return super().repr_failure(excinfo)


class ScenarioItem(pytest.Item):
    """One scenario run (or its seeds 0..N-1) judged against its thresholds."""

    def runtest(self) -> None:
        from quadmj.reports import failure_message, verdict_of
        from quadmj.run import run_one

        config = self.config
        out_opt = config.getoption("quadmj_out")
        out = Path(out_opt) if out_opt else None
        overrides = _overrides(config)
        try:
            result = run_one(
                self.path, overrides, out, progress=False, batch=config.getoption("quadmj_batch")
            )
        except Exception as exc:
            raise ScenarioError(_one_line(exc, self.path)) from None
        verdict = verdict_of(result, str(self.path), out)
        self.verdict_json = json.dumps(verdict.to_json())
        if verdict.recording:
            self.user_properties.append(("recording", verdict.recording))
        problems = [] if verdict.passed else [failure_message(verdict)]
        details = _details(result)
        baseline = config.getoption("quadmj_baseline")
        if baseline:
            moved, text = _against_baseline(result, Path(baseline), config.getoption("quadmj_rtol"))
            if moved:
                problems.append(moved)
            details += "\n" + text
        if problems:
            raise ScenarioFailed("; ".join(problems), details)

    def repr_failure(self, excinfo, style=None):
        if isinstance(excinfo.value, ScenarioFailed):
            return f"{excinfo.value}\n\n{excinfo.value.details}"
        if isinstance(excinfo.value, ScenarioError):
            return str(excinfo.value)
        return super().repr_failure(excinfo, style)

    def reportinfo(self):
        return self.path, None, f"scenario {self.name}"


def _details(result: Any) -> str:
    from quadmj.run import summary_table

    return summary_table([result])


def _against_baseline(result: Any, baseline: Path, rtol: float) -> tuple[str, str]:
    """(a one-line failure or "", the comparison table) of a run against its stored metrics."""
    import io

    from quadmj import compare

    name = result.scenario.name
    path = baseline / f"{name}{compare.METRICS_SUFFIX}"
    if not path.is_file():
        return "", f"baseline: no {path}; not compared"
    base = compare.load(path)
    doc = result.to_json()
    new = compare.RunMetrics(
        name=name,
        source=Path(f"<{name} run>"),
        metrics=doc["metrics"],
        termination=doc["termination"],
        passed=doc["passed"],
    )
    rows = compare.compare_runs(base, new, rtol=rtol)
    buf = io.StringIO()
    failed = compare._print_pair(base, new, rows, buf)
    if not failed:
        return "", buf.getvalue()
    bad = [r for r in rows if r.fails]
    parts = [f"{r.metric} {compare._fmt(r.base)} -> {compare._fmt(r.new)} {r.status}" for r in bad]
    reason_b, reason_n = compare._reason(base.termination), compare._reason(new.termination)
    if reason_b != reason_n:
        parts.append(f"termination {reason_b} -> {reason_n}")
    return f"against baseline {path} (rtol {rtol:g}): " + "; ".join(parts), buf.getvalue()


# --------------------------------------------------------------------------------------------
# The Markdown summary (on the controller process under pytest-xdist)
# --------------------------------------------------------------------------------------------


@pytest.hookimpl(wrapper=True)
def pytest_runtest_makereport(item: pytest.Item, call: pytest.CallInfo):
    report = yield
    verdict = getattr(item, "verdict_json", None)
    if call.when == "call" and verdict is not None:
        setattr(report, VERDICT_ATTRIBUTE, verdict)
    return report


class _Summary:
    """Collects the verdicts (from the items' reports, so also those of xdist workers) and
    writes the Markdown summary at the end of the session."""

    def __init__(self, config: pytest.Config, target: Path):
        self.config = config
        self.target = target
        self.verdicts: list[dict[str, Any]] = []

    def pytest_runtest_logreport(self, report: pytest.TestReport) -> None:
        value = getattr(report, VERDICT_ATTRIBUTE, None)
        if report.when == "call" and value:
            self.verdicts.append(json.loads(value))

    def pytest_collectreport(self, report: pytest.CollectReport) -> None:
        if report.failed and str(report.nodeid).endswith((".yaml", ".yml")):
            lines = str(report.longrepr).strip().splitlines()
            error = lines[-1] if lines else "collection error"
            name = Path(report.nodeid).stem
            self.verdicts.append(
                {
                    "name": name,
                    "file": report.nodeid,
                    "passed": False,
                    "message": error,
                    "error": error,
                }
            )

    def pytest_sessionfinish(self, session: pytest.Session) -> None:
        from quadmj.reports import Verdict, markdown_summary, write_text

        verdicts = [Verdict.from_json(d) for d in self.verdicts]
        text = markdown_summary(verdicts, "quadmj scenarios (pytest)")
        write_text(self.target, text, append=True)
