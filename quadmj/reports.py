"""CI reports of scenario verdicts: a Markdown job summary and JUnit XML.

* :func:`markdown_summary`: for GitHub's ``$GITHUB_STEP_SUMMARY`` (or a GitLab job artifact): a
  pass/fail table, the worst margins (the checks closest to, or furthest past, their limits) and
  the paths of the recordings. Written by ``python -m quadmj.run ... --summary-md FILE`` and by
  the pytest plugin's ``--summary-md FILE``.
* :func:`junit_xml`: one ``<testsuite>`` of one ``<testcase>`` per scenario (the common schema,
  Jenkins' junit-10.xsd: testsuites/testsuite/testcase/failure|error, system-out); a failed
  verdict is a ``<failure>`` whose ``message`` names every violated metric (value and limit) and the
  termination, an input or internal error an ``<error>``. Written by ``--junit FILE``; the pytest
  plugin leaves JUnit to pytest's own ``--junitxml``.

Both take :class:`Verdict` rows, built from a run's result with :func:`verdict_of`.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

__all__ = [
    "Verdict",
    "error_verdict",
    "failure_message",
    "junit_xml",
    "margin",
    "markdown_summary",
    "verdict_of",
    "write_text",
]


@dataclass(frozen=True)
class Verdict:
    """One scenario's outcome, as the reports show it.

    Attributes:
      name: the scenario name.
      file: the scenario file (as given).
      passed: the verdict.
      message: the run's one-line message (termination, or the success rate over seeds).
      termination: the termination reason (``completed``, ``fly_away`` ...), None on an error.
      checks: every check: metric, statistic (None for a single run), value, limit, bound, passed.
      seeds: "k of N seeds passed ..." for a verdict over seeds, else None.
      recording: the ``.rrd`` written (None: none).
      metrics_file: the ``metrics.json`` written (None: none).
      time_s: wall time of the run(s) [s].
      error: a bad-input or internal error instead of a verdict (the one-line message).
    """

    name: str
    file: str
    passed: bool
    message: str = ""
    termination: str | None = None
    checks: Sequence[Mapping[str, Any]] = field(default_factory=list)
    seeds: str | None = None
    recording: str | None = None
    metrics_file: str | None = None
    time_s: float = 0.0
    error: str | None = None

    def to_json(self) -> dict[str, Any]:
        return {
            "name": self.name,
            "file": self.file,
            "passed": self.passed,
            "message": self.message,
            "termination": self.termination,
            "checks": [dict(c) for c in self.checks],
            "seeds": self.seeds,
            "recording": self.recording,
            "metrics_file": self.metrics_file,
            "time_s": self.time_s,
            "error": self.error,
        }

    @classmethod
    def from_json(cls, doc: Mapping[str, Any]) -> Verdict:
        kwargs: dict[str, Any] = {k: doc[k] for k in cls.__dataclass_fields__ if k in doc}
        return cls(**kwargs)


def verdict_of(result: Any, file: str, out: Path | None = None) -> Verdict:
    """The :class:`Verdict` of a :class:`quadmj.simulate.Result` or a
    :class:`quadmj.verdicts.SeedsResult` (``out``: where its outputs were written)."""
    name = result.scenario.name
    seeds = None
    if getattr(result, "runs", None) is not None:  # a verdict over seeds
        rate = {
            "metric": "success_rate",
            "statistic": f"seeds 0..{result.n - 1}",
            "value": result.success_rate,
            "limit": result.statistics.success_rate,
            "bound": "min",
            "passed": result.rate_passed,
        }
        checks = [rate, *(dict(c) for c in result.checks)]
        seeds = result.rate_text()
    else:
        checks = [{**c, "statistic": None} for c in result.checks]
    wall = float(getattr(result, "wall_s", 0.0))
    rec = out / f"{name}.rrd" if out is not None else None
    met = out / f"{name}.metrics.json" if out is not None else None
    return Verdict(
        name=name,
        file=file,
        passed=bool(result.passed),
        message=result.message,
        termination=result.termination.value,
        checks=checks,
        seeds=seeds,
        recording=str(rec) if rec is not None and rec.exists() else None,
        metrics_file=str(met) if met is not None and met.exists() else None,
        time_s=wall,
    )


def error_verdict(name: str, file: str, error: str) -> Verdict:
    """A scenario that could not be judged (bad input, a controller that raised ...)."""
    return Verdict(name=name, file=file, passed=False, message=error, error=error)


def margin(check: Mapping[str, Any]) -> float | None:
    """How far a check is inside its limit, relative to the limit: (limit - value) / |limit| for
    an upper bound, (value - limit) / |limit| for a lower one; negative past the limit. The
    smallest component for a vector metric; None when the value is missing."""
    value, limit = check.get("value"), check.get("limit")
    lower = check.get("bound") == "min"
    if isinstance(limit, list | tuple):
        if not isinstance(value, list | tuple) or len(value) != len(limit):
            return None
        parts = [
            margin({"value": v, "limit": lim, "bound": check.get("bound")})
            for v, lim in zip(value, limit, strict=True)
        ]
        if any(p is None for p in parts):
            return None
        return min(p for p in parts if p is not None) if parts else None
    if not isinstance(value, int | float) or isinstance(value, bool) or not math.isfinite(value):
        return None
    if not isinstance(limit, int | float) or isinstance(limit, bool):
        return None
    diff = (value - limit) if lower else (limit - value)
    if limit == 0:  # at a zero limit: 0 exactly there, else infinitely inside or past it
        return 0.0 if diff == 0 else math.copysign(math.inf, diff)
    return diff / abs(limit)


def _fmt(value: Any) -> str:
    if value is None:
        return "–"
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return f"{value:.4g}"
    if isinstance(value, list | tuple):
        return "[" + ", ".join(_fmt(v) for v in value) + "]"
    return str(value)


def _label(check: Mapping[str, Any]) -> str:
    stat = check.get("statistic")
    return f"{check['metric']} ({stat})" if stat else str(check["metric"])


def failure_message(v: Verdict) -> str:
    """One line: every violated check (metric, value, limit) and the termination."""
    if v.error:
        return v.error
    parts = []
    for c in v.checks:
        if not c.get("passed"):
            op = ">=" if c.get("bound") == "min" else "<="
            parts.append(f"{_label(c)} = {_fmt(c.get('value'))}, limit {op} {_fmt(c.get('limit'))}")
    head = "; ".join(parts) if parts else "no threshold violated"
    if v.seeds:  # the message names the success rate and the failing seeds
        return f"{head}; {v.message}"
    return f"{head}; termination: {v.termination} ({v.message})"


def _md(text: str) -> str:
    return text.replace("|", "\\|").replace("\n", " ")


def markdown_summary(verdicts: Sequence[Verdict], title: str = "quadmj scenarios") -> str:
    """A Markdown job summary: pass/fail table, worst margins, recordings."""
    n_pass = sum(v.passed for v in verdicts)
    lines = [f"## {title}: {n_pass} of {len(verdicts)} passed", ""]
    lines += [
        "| | scenario | result | termination | worst margin | detail |",
        "|---|---|---|---|--:|---|",
    ]
    for v in verdicts:
        margins = [(m, c) for c in v.checks if (m := margin(c)) is not None]
        worst = min(margins, key=lambda mc: mc[0]) if margins else None
        worst_text = f"{worst[0]:+.0%} {_label(worst[1])}" if worst else "–"
        mark = "✅" if v.passed else ("⚠️" if v.error else "❌")
        result = "pass" if v.passed else ("error" if v.error else "FAIL")
        detail = v.seeds or ("" if v.passed else failure_message(v))
        if v.error:
            detail = v.error
        lines.append(
            f"| {mark} | `{_md(v.name)}` | {result} | {v.termination or '–'} | "
            f"{_md(worst_text)} | {_md(detail)} |"
        )
    rows = [(m, v, c) for v in verdicts for c in v.checks if (m := margin(c)) is not None]
    rows.sort(key=lambda r: r[0])
    if rows:
        lines += ["", "### Worst margins", ""]
        lines += [
            "| scenario | metric | value | limit | margin |",
            "|---|---|--:|--:|--:|",
        ]
        for m, v, c in rows[:10]:
            op = ">=" if c.get("bound") == "min" else "<="
            lines.append(
                f"| `{_md(v.name)}` | {_md(_label(c))} | {_fmt(c.get('value'))} | "
                f"{op} {_fmt(c.get('limit'))} | {m:+.1%} |"
            )
        lines += [
            "",
            "Margin: how far inside its limit a check is, relative to the limit "
            "(negative: past it).",
        ]
    recordings = [v for v in verdicts if v.recording or v.metrics_file]
    if recordings:
        lines += ["", "### Recordings", ""]
        for v in recordings:
            files = ", ".join(f"`{p}`" for p in (v.recording, v.metrics_file) if p)
            lines.append(f"- `{_md(v.name)}`: {files}")
    return "\n".join(lines) + "\n"


def junit_xml(verdicts: Sequence[Verdict], suite: str = "quadmj") -> str:
    """JUnit XML (the common schema: testsuites/testsuite/testcase/failure|error)."""
    failures = sum(not v.passed and not v.error for v in verdicts)
    errors = sum(bool(v.error) for v in verdicts)
    total_time = sum(v.time_s for v in verdicts)
    root = ET.Element(
        "testsuites",
        name=suite,
        tests=str(len(verdicts)),
        failures=str(failures),
        errors=str(errors),
        time=f"{total_time:.3f}",
    )
    ts = ET.SubElement(
        root,
        "testsuite",
        name=suite,
        tests=str(len(verdicts)),
        failures=str(failures),
        errors=str(errors),
        skipped="0",
        time=f"{total_time:.3f}",
    )
    for v in verdicts:
        tc = ET.SubElement(
            ts,
            "testcase",
            classname=Path(v.file).name,  # as pytest names a file's items; no `file` attribute
            name=v.name,  # (not in the common JUnit schema, junit-10.xsd)
            time=f"{v.time_s:.3f}",
        )
        if v.error:
            el = ET.SubElement(tc, "error", message=v.error, type="error")
            el.text = v.error
        elif not v.passed:
            msg = failure_message(v)
            el = ET.SubElement(tc, "failure", message=msg, type="threshold")
            el.text = "\n".join(
                [
                    msg,
                    *(
                        f"{_label(c)}: value {_fmt(c.get('value'))}, limit {_fmt(c.get('limit'))}, "
                        f"{'ok' if c.get('passed') else 'FAIL'}"
                        for c in v.checks
                    ),
                ]
            )
        out = [f"{v.file}: {v.message}"] + ([f"recording: {v.recording}"] if v.recording else [])
        ET.SubElement(tc, "system-out").text = "\n".join(out)
    ET.indent(root)
    return '<?xml version="1.0" encoding="utf-8"?>\n' + ET.tostring(root, encoding="unicode") + "\n"


def write_text(path: Path, text: str, append: bool = False) -> None:
    """Writes a report (creating its directory); ``append`` adds to it, as GitHub's
    ``$GITHUB_STEP_SUMMARY`` expects of each step."""
    path = Path(path)
    if path.parent and not path.parent.exists():
        path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "a" if append else "w", encoding="utf-8") as f:
        f.write(text)
