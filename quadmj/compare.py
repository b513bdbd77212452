"""Compare the metrics of two runs: ``python -m quadmj.compare BASELINE NEW``.

BASELINE and NEW are each a ``<name>.metrics.json`` file, a ``<name>.rrd`` recording (its
``metrics`` property is used), or a directory of such files (paired by ``<name>``; a
``.metrics.json`` is preferred over an ``.rrd`` of the same name). Prints one table per
scenario: metric, baseline, new, delta, relative delta and a status:

* ``OK``: ``|new - base| <= atol + rtol * |base|`` (both directions count: a metric that got
  "better" by more than the tolerance also changed behaviour and is flagged);
* ``REGRESSED``: outside the tolerance, a changed boolean, a value that became null or NaN,
  or a list whose length changed;
* ``MISSING``: in BASELINE but not in NEW (fails, except for the timing metrics below);
* ``ADDED``: only in NEW (informational);
* ``INFO``: timing metrics (``controller_step_us_*``, ``realtime_factor``, anything with
  ``wall`` in its name). Machines are noisy, so these never fail.

A changed termination reason also fails. Exit status: 0 when everything is within tolerance,
1 on any regression, missing metric or termination change, 2 on bad input (a missing file,
unreadable JSON or recording, a wrong schema), reported as one line on stderr.

With two directories the per-scenario tables are followed by one table of every metric that
moved, across the scenarios (scenario, metric, baseline, new, delta, relative delta, status).

``--update`` (directories only) rewrites the baseline directory on purpose: every
``<name>.metrics.json`` of NEW whose comparison fails (a regressed, missing or added metric, a
changed termination or verdict) or that has no baseline yet is copied into BASELINE, and what
moved is listed; files within tolerance are left as they are (their timing and commit fields
would only churn), baselines without a NEW run are kept. Exit status 0 once written.
"""

from __future__ import annotations

import argparse
import fnmatch
import json
import math
import shutil
import sys
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from quadmj import __version__, _cli

__all__ = ["CompareError", "RunMetrics", "compare_runs", "is_informational", "load", "main"]

METRICS_SUFFIX = ".metrics.json"
RRD_SUFFIX = ".rrd"
INFORMATIONAL_PATTERNS = ("controller_step_us_*", "realtime_factor", "*wall*")
"""Metric names (fnmatch patterns) reported but never failing: timings depend on the machine."""


class CompareError(Exception):
    """Bad input: the message names the file and is printed as one line (exit status 2)."""


@dataclass(frozen=True)
class RunMetrics:
    """The comparable part of one run.

    Attributes:
      name: the scenario name (from the file's ``scenario`` field, else from its file name).
      source: the file it came from.
      metrics: metric name -> float | list[float] | bool | None.
      termination: the termination record (``{"reason": ...}``), or None if unknown.
      passed: whether the run met its thresholds, or None if unknown.
    """

    name: str
    source: Path
    metrics: dict[str, Any]
    termination: Any = None
    passed: bool | None = None


@dataclass(frozen=True)
class Row:
    metric: str
    base: Any
    new: Any
    status: str  # OK, REGRESSED, MISSING, ADDED, INFO

    @property
    def fails(self) -> bool:
        return self.status in ("REGRESSED", "MISSING")


# ------------------------------------------------------------------------------------------------
# Loading
# ------------------------------------------------------------------------------------------------


def _stem(path: Path) -> str:
    name = path.name
    for suffix in (METRICS_SUFFIX, RRD_SUFFIX, ".json"):
        if name.endswith(suffix):
            return name[: -len(suffix)]
    return path.stem


def load(path: Path) -> RunMetrics:
    """Read one ``.metrics.json`` (or any ``.json`` of that schema) or ``.rrd`` file.

    Raises:
      CompareError: the file is missing, unreadable or not of the expected schema.
    """
    path = Path(path)
    if not path.exists():
        raise CompareError(f"{path}: no such file")
    if not path.is_file():
        raise CompareError(f"{path}: not a file")
    if path.name.endswith(RRD_SUFFIX):
        doc = _load_rrd(path)
    else:
        try:
            text = path.read_text(encoding="utf-8")
        except (OSError, UnicodeDecodeError) as exc:
            raise CompareError(f"{path}: cannot read: {exc}") from exc
        try:
            doc = json.loads(text)
        except json.JSONDecodeError as exc:
            raise CompareError(f"{path}: not valid JSON: {exc}") from exc
        except RecursionError:
            raise CompareError(f"{path}: not valid JSON for quadmj: nested too deeply") from None
    if not isinstance(doc, dict):
        raise CompareError(f"{path}: expected a JSON object, got {type(doc).__name__}")
    metrics = doc.get("metrics")
    if not isinstance(metrics, dict):
        raise CompareError(f"{path}: no 'metrics' object")
    for key, value in metrics.items():
        if not _is_metric_value(value):
            raise CompareError(
                f"{path}: metric {key!r} is not a number, list of numbers, bool or null"
            )
    name = doc.get("scenario")
    if isinstance(name, dict):  # a recording stores the resolved scenario itself
        name = name.get("name")
    passed = doc.get("passed")
    return RunMetrics(
        name=str(name) if name else _stem(path),
        source=path,
        metrics=dict(metrics),
        termination=doc.get("termination"),
        passed=passed if isinstance(passed, bool) else None,
    )


def _load_rrd(path: Path) -> dict[str, Any]:
    from quadmj.recording import read_recording_meta  # rerun is only needed for .rrd inputs

    try:
        meta = read_recording_meta(path)
    except (OSError, ValueError) as exc:
        raise CompareError(str(exc) if str(path) in str(exc) else f"{path}: {exc}") from exc
    if "metrics" not in meta:
        raise CompareError(f"{path}: the recording has no 'metrics' property")
    return meta


def _is_metric_value(value: Any) -> bool:
    if value is None or isinstance(value, bool | int | float):
        return True
    if isinstance(value, list):
        return all(
            v is None or (isinstance(v, int | float) and not isinstance(v, bool)) for v in value
        )
    return False


def _collect(path: Path) -> dict[str, Path]:
    """Files of a directory, keyed by run name (``.metrics.json`` preferred over ``.rrd``)."""
    found: dict[str, Path] = {}
    for f in sorted(path.glob(f"*{RRD_SUFFIX}")):
        if f.is_file():
            found[_stem(f)] = f
    for f in sorted(path.glob(f"*{METRICS_SUFFIX}")):
        if f.is_file():
            found[_stem(f)] = f
    return found


# ------------------------------------------------------------------------------------------------
# Comparing
# ------------------------------------------------------------------------------------------------


def is_informational(metric: str) -> bool:
    """Whether a metric is a timing that is reported but never fails."""
    base = metric.split("[", 1)[0]
    return any(fnmatch.fnmatchcase(base, p) for p in INFORMATIONAL_PATTERNS)


def _close(base: float | None, new: float | None, rtol: float, atol: float) -> bool:
    if base is None or new is None:
        return base is None and new is None
    base, new = float(base), float(new)
    if math.isnan(base) or math.isnan(new):
        return math.isnan(base) and math.isnan(new)
    if math.isinf(base) or math.isinf(new):
        return base == new
    return abs(new - base) <= atol + rtol * abs(base)


def _compare_metric(name: str, base: Any, new: Any, rtol: float, atol: float) -> list[Row]:
    info = is_informational(name)

    def status(ok: bool) -> str:
        return "INFO" if info else ("OK" if ok else "REGRESSED")

    if isinstance(base, list) and isinstance(new, list) and len(base) == len(new):
        return [
            Row(f"{name}[{i}]", b, n, status(_close(b, n, rtol, atol)))
            for i, (b, n) in enumerate(zip(base, new, strict=True))
        ]
    if isinstance(base, bool) or isinstance(new, bool):
        return [Row(name, base, new, status(base is new))]
    if isinstance(base, list) or isinstance(new, list):  # length or kind changed
        return [Row(name, base, new, status(False))]
    return [Row(name, base, new, status(_close(base, new, rtol, atol)))]


def compare_runs(
    base: RunMetrics,
    new: RunMetrics,
    *,
    rtol: float = 0.05,
    atol: float = 1e-9,
    metrics: Sequence[str] | None = None,
) -> list[Row]:
    """Rows of the comparison of two runs, in the baseline's metric order.

    Args:
      base, new: the runs.
      rtol, atol: tolerance, ``|new - base| <= atol + rtol * |base|``.
      metrics: only these metric names (fnmatch patterns allowed); all when None.
    """

    def selected(name: str) -> bool:
        return metrics is None or any(fnmatch.fnmatchcase(name, p) for p in metrics)

    rows: list[Row] = []
    for name, b in base.metrics.items():
        if not selected(name):
            continue
        if name not in new.metrics:
            rows.append(Row(name, b, None, "INFO" if is_informational(name) else "MISSING"))
        else:
            rows.extend(_compare_metric(name, b, new.metrics[name], rtol, atol))
    for name, n in new.metrics.items():
        if name not in base.metrics and selected(name):
            rows.append(Row(name, None, n, "ADDED"))
    return rows


def _reason(termination: Any) -> Any:
    if isinstance(termination, dict):
        return termination.get("reason", termination)
    return termination


# ------------------------------------------------------------------------------------------------
# Printing
# ------------------------------------------------------------------------------------------------


def _fmt(value: Any) -> str:
    if value is None:
        return "-"
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float | int):
        return f"{value:.6g}"
    if isinstance(value, list):
        return "[" + ", ".join(_fmt(v) for v in value) + "]"
    return str(value)


def _deltas(row: Row) -> tuple[str, str]:
    b, n = row.base, row.new
    if (
        not (isinstance(b, int | float) and isinstance(n, int | float))
        or isinstance(b, bool)
        or isinstance(n, bool)
    ):
        return "", ""
    delta = float(n) - float(b)
    if math.isnan(delta):
        return "", ""
    if b == 0:
        return f"{delta:+.3g}", ("" if delta == 0 else "inf")
    return f"{delta:+.3g}", f"{delta / abs(float(b)):+.2%}"


def _print_table(rows: list[Row], out: Any) -> None:
    header = ("metric", "baseline", "new", "delta", "rel", "status")
    body = [(r.metric, _fmt(r.base), _fmt(r.new), *_deltas(r), r.status) for r in rows]
    widths = [max(len(line[i]) for line in [header, *body]) for i in range(len(header))]
    right = {1, 2, 3, 4}

    def line(cells: Sequence[str]) -> str:
        return "  ".join(
            c.rjust(w) if i in right else c.ljust(w)
            for i, (c, w) in enumerate(zip(cells, widths, strict=True))
        ).rstrip()

    print(line(header), file=out)
    print("  ".join("-" * w for w in widths), file=out)
    for cells in body:
        print(line(cells), file=out)


def _print_pair(base: RunMetrics, new: RunMetrics, rows: list[Row], out: Any) -> bool:
    """Print one scenario's comparison; returns whether it fails."""
    title = base.name if base.name == new.name else f"{base.name} vs {new.name}"
    print(f"== {title}: {base.source} -> {new.source}", file=out)
    if rows:
        _print_table(rows, out)
    else:
        print("(no metrics selected)", file=out)
    failed = any(r.fails for r in rows)
    rb, rn = _reason(base.termination), _reason(new.termination)
    if rb != rn:
        print(f"termination: {_fmt(rb)} -> {_fmt(rn)}  CHANGED", file=out)
        failed = True
    else:
        print(f"termination: {_fmt(rb)}", file=out)
    if base.passed is not None or new.passed is not None:
        note = "" if base.passed == new.passed else "  (changed)"
        print(f"passed: {_fmt(base.passed)} -> {_fmt(new.passed)}{note}", file=out)
    n_bad = sum(r.fails for r in rows)
    verdict = "REGRESSED" if failed else "OK"
    print(f"result: {verdict} ({n_bad} of {len(rows)} rows failing)\n", file=out)
    return failed


def _pairs(base: Path, new: Path, out: Any) -> tuple[list[tuple[RunMetrics, RunMetrics]], bool]:
    """Load the runs to compare; returns the pairs and whether a baseline run is missing in NEW."""
    for p in (base, new):
        if not p.exists():
            raise CompareError(f"{p}: no such file or directory")
    if base.is_dir() != new.is_dir():
        raise CompareError(
            f"{base if base.is_dir() else new}: cannot compare a directory with a file"
        )
    if not base.is_dir():
        return [(load(base), load(new))], False
    bfiles, nfiles = _collect(base), _collect(new)
    if not bfiles:
        raise CompareError(f"{base}: no *{METRICS_SUFFIX} or *{RRD_SUFFIX} files")
    pairs, missing = [], False
    for name, bpath in bfiles.items():
        if name not in nfiles:
            print(f"== {name}: {bpath} -> MISSING from {new}\n", file=out)
            missing = True
            continue
        pairs.append((load(bpath), load(nfiles[name])))
    for name in nfiles:
        if name not in bfiles:
            print(f"== {name}: only in {new} (ADDED, not compared)\n", file=out)
    return pairs, missing


def moved_rows(compared: Sequence[tuple[RunMetrics, RunMetrics, list[Row]]]) -> list:
    """(scenario, row) of every metric that moved: a failing row, or a number that changed at
    all (timings aside)."""
    out = []
    for base, _new, rows in compared:
        for r in rows:
            if r.status == "INFO":
                continue
            if r.fails or r.status == "ADDED" or r.base != r.new:
                out.append((base.name, r))
    return out


def _print_moved(compared: Sequence[tuple[RunMetrics, RunMetrics, list[Row]]], out: Any) -> None:
    moved = moved_rows(compared)
    print(f"== all scenarios: {len(moved)} metric(s) moved", file=out)
    if not moved:
        print("(nothing moved)\n", file=out)
        return
    header = ("scenario", "metric", "baseline", "new", "delta", "rel", "status")
    body = [(name, r.metric, _fmt(r.base), _fmt(r.new), *_deltas(r), r.status) for name, r in moved]
    widths = [max(len(line[i]) for line in [header, *body]) for i in range(len(header))]
    right = {2, 3, 4, 5}
    for cells in [header, None, *body]:
        if cells is None:
            print("  ".join("-" * w for w in widths), file=out)
            continue
        print(
            "  ".join(
                c.rjust(w) if i in right else c.ljust(w)
                for i, (c, w) in enumerate(zip(cells, widths, strict=True))
            ).rstrip(),
            file=out,
        )
    print(file=out)


def _run_failed(base: RunMetrics, new: RunMetrics, rows: list[Row]) -> bool:
    return (
        any(r.fails or r.status == "ADDED" for r in rows)
        or _reason(base.termination) != _reason(new.termination)
        or base.passed != new.passed
    )


def update_baselines(
    base_dir: Path,
    new_dir: Path,
    compared: Sequence[tuple[RunMetrics, RunMetrics, list[Row]]],
    out: Any,
) -> list[Path]:
    """Copies into ``base_dir`` the ``.metrics.json`` of every run of ``new_dir`` that moved or
    is new; lists them. Returns the written paths.

    Raises:
      CompareError: a run to write has no ``.metrics.json`` in NEW (only an ``.rrd``).
    """
    written: list[Path] = []
    paired = {b.name for b, _, _ in compared}
    todo: list[tuple[str, Path, str]] = []
    for base, new, rows in compared:
        if _run_failed(base, new, rows):
            n = sum(r.fails or r.status == "ADDED" for r in rows)
            todo.append((base.name, new.source, f"{n} metric(s) moved"))
    for name, path in _collect(new_dir).items():
        if name not in paired:
            todo.append((name, path, "new baseline"))
    for name, path, why in todo:
        if not path.name.endswith(METRICS_SUFFIX):
            raise CompareError(f"{path}: --update needs {name}{METRICS_SUFFIX}, not a recording")
        target = base_dir / f"{name}{METRICS_SUFFIX}"
        shutil.copyfile(path, target)
        written.append(target)
        print(f"updated {target} ({why})", file=out)
    kept = sorted(set(_collect(base_dir)) - {n for n, _, _ in todo})
    print(f"{len(written)} baseline(s) rewritten, {len(kept)} unchanged, in {base_dir}", file=out)
    return written


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="python -m quadmj.compare",
        description="Compare run metrics (.metrics.json, .rrd, or directories of them) "
        "against a baseline. Exit 0: within tolerance, 1: regression, 2: bad input, "
        "3: environment or internal failure.",
    )
    p.add_argument("baseline", type=Path, help="baseline .metrics.json / .rrd / directory")
    p.add_argument("new", type=Path, help="new .metrics.json / .rrd / directory")
    p.add_argument("--rtol", type=float, default=0.05, help="relative tolerance (default 0.05)")
    p.add_argument("--atol", type=float, default=1e-9, help="absolute tolerance (default 1e-9)")
    p.add_argument(
        "--metric",
        nargs="+",
        action="extend",
        metavar="NAME",
        help="compare only these metrics (fnmatch patterns allowed, e.g. 'position_error_*')",
    )
    p.add_argument(
        "--update",
        action="store_true",
        help="directories only: rewrite BASELINE with NEW's metrics.json files that moved (or are"
        " new), listing what moved; exit 0",
    )
    p.add_argument("--version", action="version", version=f"quadmj {__version__}")
    _cli.add_debug_flag(p)
    return p


@_cli.command("quadmj.compare")
def main(argv: list[str] | None = None) -> int:
    """Command-line entry point; returns the exit status (0 OK, 1 regression, 2 bad input, 3
    environment or internal failure; see :mod:`quadmj._cli`)."""
    parser = _parser()
    args = _cli.parse_args(parser, argv)
    if isinstance(args, int):  # --help (0) or a usage error (2, message already printed)
        return args
    prog = "quadmj.compare"
    for flag in ("rtol", "atol"):
        value = getattr(args, flag)
        if not (math.isfinite(value) and value >= 0):
            print(
                f"{prog}: error: --{flag} must be a finite number >= 0, got {value}",
                file=sys.stderr,
            )
            return 2
    out = sys.stdout
    if args.update and not (args.baseline.is_dir() and args.new.is_dir()):
        print(f"{prog}: error: --update needs two directories (BASELINE NEW)", file=sys.stderr)
        return 2
    try:
        pairs, missing = _pairs(args.baseline, args.new, out)
    except CompareError as exc:
        print(f"{prog}: error: {exc}", file=sys.stderr)
        return 2
    compared = [
        (b, n, compare_runs(b, n, rtol=args.rtol, atol=args.atol, metrics=args.metric))
        for b, n in pairs
    ]
    if args.metric and compared and not any(rows for _, _, rows in compared):
        patterns = " ".join(args.metric)
        print(f"{prog}: error: no metric matches {patterns} in {args.baseline}", file=sys.stderr)
        return 2
    failed = missing
    for base, new, rows in compared:
        failed |= _print_pair(base, new, rows, out)
    if args.baseline.is_dir():
        _print_moved(compared, out)
    if args.update:
        try:
            update_baselines(args.baseline, args.new, compared, out)
        except CompareError as exc:
            print(f"{prog}: error: {exc}", file=sys.stderr)
            return 2
        return 0
    print("REGRESSED" if failed else "OK", file=out)
    return 1 if failed else 0


if __name__ == "__main__":
    raise SystemExit(main())
