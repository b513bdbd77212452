"""Command line: ``python -m quadmj.run SCENARIO.yaml|DIR [--set key=value ...] [--out DIR]``.

Runs a scenario (or every ``*.yaml`` in a directory), writes ``<out>/<name>.rrd`` (a Rerun
recording) and ``<out>/<name>.metrics.json``, prints a summary table, and exits with

* 0: every threshold met and the run completed;
* 1: a threshold failed or the run ended early (diverged, flew away, touched the ground,
  crossed a barrier): its recording and metrics are still written;
* 2: bad input or usage (one line on stderr naming the file, the key and the problem).

With a directory, the exit code is the worst of its scenarios.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence
from pathlib import Path

from quadmj import __version__
from quadmj.errors import ConfigError, InitialStateError


def _fmt(value) -> str:
    if value is None:
        return "-"
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, list | tuple):
        return "[" + ", ".join(_fmt(v) for v in value) + "]"
    if isinstance(value, float):
        return f"{value:.4g}"
    return str(value)


def summary_table(results: Sequence) -> str:
    """One table for one or more results: scenario, metric, value, limit, pass/fail."""
    lines = [f"{'scenario':<24} {'metric':<32} {'value':>28} {'limit':>22}  result"]
    lines.append("-" * len(lines[0]))
    for r in results:
        name = r.scenario.name
        lines.append(
            f"{name:<24} {'termination':<32} {r.termination.value:>28} {'completed':>22}  "
            f"{'FAIL' if r.termination.early else 'ok'}"
        )
        for c in r.checks:
            op = ">=" if c["bound"] == "min" else "<="
            lines.append(
                f"{name:<24} {c['metric']:<32} {_fmt(c['value']):>28} "
                f"{op + ' ' + _fmt(c['limit']):>22}  {'ok' if c['passed'] else 'FAIL'}"
            )
        for key in ("position_error_rms_m", "position_error_max_m", "realtime_factor"):
            if key not in r.scenario.thresholds:
                lines.append(f"{name:<24} {key:<32} {_fmt(r.metrics.get(key)):>28} {'':>22}  info")
        lines.append(f"{name:<24} {'=> ' + ('PASS' if r.passed else 'FAIL'):<32} {r.message:>28}")
    return "\n".join(lines)


def _scenario_files(target: Path) -> list[Path]:
    from quadmj.resources import resolve_scenario_target

    target = resolve_scenario_target(target)  # a path, else a bundled scenario by name
    if target.is_dir():
        files = sorted(p for p in target.iterdir() if p.suffix in (".yaml", ".yml"))
        if not files:
            raise ConfigError("", "no *.yaml scenarios in this directory", str(target))
        return files
    return [target]


def run_one(path: Path, overrides: Sequence[str], out: Path | None, progress: bool | None):
    """Loads, runs, records and writes one scenario; returns its Result (raises on bad input)."""
    from quadmj.scenario import load_scenario
    from quadmj.simulate import run

    scenario = load_scenario(path, overrides)
    try:
        result = run(scenario, progress=progress)
    except InitialStateError as exc:
        raise ConfigError("initial", str(exc), path.name) from exc
    except ConfigError as exc:
        raise exc.with_source(path.name) from exc
    if out is not None:
        write_outputs(result, out)
    return result


def write_outputs(result, out: Path) -> tuple[Path, Path]:
    """Writes ``<name>.metrics.json`` and ``<name>.rrd`` into ``out``."""
    from quadmj.recording import write_recording

    out.mkdir(parents=True, exist_ok=True)
    name = result.scenario.name
    mpath = out / f"{name}.metrics.json"
    mpath.write_text(json.dumps(result.to_json(), indent=2, allow_nan=False) + "\n")
    rpath = out / f"{name}.rrd"
    write_recording(rpath, result.episode, result.model)
    return mpath, rpath


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="python -m quadmj.run",
        description="Run quadmj scenarios: simulate, record (.rrd), score against thresholds.",
    )
    p.add_argument(
        "target",
        type=Path,
        help="a scenario YAML file, a directory of them, or the name of a bundled scenario"
        " (e.g. hover_yaw; used when no such file exists)",
    )
    p.add_argument(
        "--set",
        dest="overrides",
        action="append",
        default=[],
        metavar="KEY.PATH=VALUE",
        help="override a scenario field (YAML value), e.g. --set controller.gains.kp=[1,2,3]",
    )
    p.add_argument("--out", type=Path, default=Path("runs"), help="output directory (runs/)")
    p.add_argument("--no-record", action="store_true", help="write no .rrd or metrics files")
    p.add_argument("--json", action="store_true", help="print the metrics JSON, not the table")
    prog = p.add_mutually_exclusive_group()
    prog.add_argument(
        "--progress",
        dest="progress",
        action="store_true",
        default=None,
        help="always show the progress bar (default: only on a terminal, for runs over ~2 s)",
    )
    prog.add_argument(
        "--no-progress", dest="progress", action="store_false", help="never show the progress bar"
    )
    p.add_argument("--version", action="version", version=f"quadmj {__version__}")
    return p


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # argparse exits 2 on usage errors, 0 on --help
        return int(exc.code or 0)
    from quadmj.plant import ModelError

    try:
        files = _scenario_files(args.target)
    except ConfigError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    results = []
    worst = 0
    out = None if args.no_record else args.out
    for path in files:
        try:
            result = run_one(path, args.overrides, out, args.progress)
        except ConfigError as exc:
            print(f"error: {exc.with_source(path.name)}", file=sys.stderr)
            worst = 2
            continue
        except ModelError as exc:
            print(f"error: {path.name}: plant.model: {exc}", file=sys.stderr)
            worst = 2
            continue
        results.append(result)
        worst = max(worst, result.exit_code)
        if result.termination.early:
            print(f"{path.name}: stopped early: {result.message}", file=sys.stderr)
    if results:
        if args.json:
            docs = [r.to_json() for r in results]
            print(json.dumps(docs[0] if len(docs) == 1 else docs, indent=2))
        else:
            print(summary_table(results))
            if out is not None:
                print(f"\nwrote {len(results)} recording(s) and metrics to {out}/")
    return worst


if __name__ == "__main__":
    raise SystemExit(main())
