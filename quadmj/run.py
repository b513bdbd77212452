"""Command line: ``python -m quadmj.run SCENARIO.yaml|DIR [--set key=value ...] [--out DIR]``.

Runs a scenario (or every ``*.yaml`` in a directory), writes ``<out>/<name>.rrd`` (a Rerun
recording) and ``<out>/<name>.metrics.json``, prints a summary table, and exits with

* 0: every threshold met and the run completed;
* 1: a threshold failed or the run ended early (diverged, flew away, touched the ground,
  crossed a barrier): its recording and metrics are still written;
* 2: bad input or usage (one line on stderr naming the file, the key and the problem); found
  before any physics runs: the scenario, ``--set``, the model file, ``--out``, names, memory, disk;
* 3: an environment or internal failure: an I/O error while writing, a packaging problem, an
  exception raised inside a controller or trajectory (one line; ``--debug`` for the traceback);
* 130 / 143: interrupted by SIGINT / SIGTERM (one line; the run's outputs are not written and
  the previous ones stay, see quadmj.outputs).

The ``.rrd`` is streamed to a temporary file during the run (the episode is not kept in memory)
and both outputs are renamed into place together at the end (quadmj.outputs).

With a directory every scenario is loaded and checked first: two scenarios with the same
``name:`` refuse the batch (exit 2) before anything runs. Then every scenario runs, even after
another one failed, each failure is reported on its own line, and the exit code is the worst.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
from collections.abc import Sequence
from pathlib import Path

from quadmj import __version__, _cli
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
        if getattr(r, "runs", None) is not None:  # a verdict over seeds (quadmj.verdicts)
            lines.extend(_seeds_rows(r))
            continue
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


def _seeds_rows(r) -> list[str]:
    """The table rows of a verdict over seeds: the success rate, each statistic, each seed."""
    name, stats = r.scenario.name, r.statistics
    lo, hi = r.interval
    rate = f"{r.passes}/{r.n} = {r.success_rate:.2f} [{lo:.2f}, {hi:.2f}]"
    lines = [
        f"{name:<24} {'success rate (seeds 0..' + str(r.n - 1) + ')':<32} {rate:>28} "
        f"{'>= ' + _fmt(stats.success_rate):>22}  {'ok' if r.rate_passed else 'FAIL'}"
    ]
    for c in r.checks:
        op = ">=" if c["bound"] == "min" else "<="
        label = f"{c['metric']} {c['statistic']}"
        lines.append(
            f"{name:<24} {label:<32} {_fmt(c['value']):>28} "
            f"{op + ' ' + _fmt(c['limit']):>22}  {'ok' if c['passed'] else 'FAIL'}"
        )
    judged = list(dict.fromkeys([*r.scenario.thresholds, *stats.thresholds]))
    for run in r.runs:
        values = " ".join(f"{k}={_fmt(run.metrics.get(k))}" for k in judged)
        what = run.termination if run.termination != "completed" else ""
        what = what or ", ".join(v["metric"] for v in run.violations) or "completed"
        lines.append(
            f"{name:<24} {'seed ' + str(run.seed):<32} {what[:28]:>28} {'':>22}  "
            f"{'ok' if run.passed else 'FAIL'}  {values}"
        )
    lines.append(f"{name:<24} {'=> ' + ('PASS' if r.passed else 'FAIL'):<32} {r.message}")
    return lines


def _scenario_files(target: Path) -> list[Path]:
    from quadmj.resources import resolve_scenario_target

    if not target.is_symlink():  # a broken or looping symlink: the loader says which
        target = resolve_scenario_target(target)  # a path, else a bundled scenario by name
    if target.is_dir():
        files = sorted(
            p for p in target.iterdir() if p.suffix in (".yaml", ".yml") and not p.is_dir()
        )
        if not files:
            raise ConfigError("", "no *.yaml scenarios in this directory", str(target))
        return files
    return [target]


def _input_error(exc: BaseException, source: str, overrides: Sequence[str]) -> BaseException:
    """A bad-input error found while building a run, with the right source (file or --set)."""
    from quadmj.plant import ModelError
    from quadmj.scenario import error_source

    if isinstance(exc, InitialStateError):
        # the initial state is judged with the controller's gains against the reference
        causes = ("initial", "controller.gains", "controller.name", "reference")
        return ConfigError("initial", str(exc), error_source(causes, source, overrides))
    if isinstance(exc, ModelError):
        return ConfigError("plant", str(exc), error_source(["plant"], source, overrides))
    if isinstance(exc, ConfigError) and not exc.source:
        keys = [exc.key, *getattr(exc, "related", ())]
        return exc.with_source(error_source(keys, source, overrides))
    return exc


def run_one(
    path: Path,
    overrides: Sequence[str],
    out: Path | None,
    progress: bool | None,
    record_rate: float | None = None,
    live=None,
    jobs: int = 1,
    batch: int | None = None,
):
    """Loads, runs, records and writes one scenario; returns its Result (raises on bad input),
    or for a scenario with ``statistics`` its :class:`quadmj.verdicts.SeedsResult`.

    ``live``: a :class:`quadmj.recording.live.LiveView` to stream the recording to (needs ``out``).
    ``jobs``: worker processes for the seeds of a ``statistics`` scenario (1: in this process).
    ``batch``: seeds of a ``statistics`` scenario advanced together (quadmj.batch; None:
    :data:`quadmj.batch.DEFAULT_BATCH`; 1: each alone). The same verdict for any value.
    """
    from quadmj.scenario import load_scenario

    scenario = with_record_rate(load_scenario(path, overrides), record_rate)
    return _simulate(
        scenario, path.name, overrides, progress, out=out, live=live, jobs=jobs, batch=batch
    )


def with_record_rate(scenario, record_rate: float | None):
    """The scenario with ``--record-rate`` applied (None: unchanged).

    Raises:
      ConfigError: the rate does not divide the physics rate (source ``--record-rate``).
    """
    from quadmj.simulate import record_every

    if record_rate is None:
        return scenario
    try:
        record_every(scenario, record_rate)
    except ConfigError as exc:
        raise ConfigError("record_rate", exc.message, "--record-rate") from None
    return dataclasses.replace(scenario, record_rate=record_rate)


def _simulate(
    scenario,
    source: str,
    overrides: Sequence[str],
    progress: bool | None,
    *,
    out: Path | None = None,
    interrupt=None,
    live=None,
    document=None,
    jobs: int = 1,
    batch: int | None = None,
):
    """Runs a scenario without keeping its episode; with ``out``, streams the ``.rrd`` and moves
    both outputs into place at the end (nothing is written when the run fails or is stopped);
    with ``live`` also to a Rerun viewer as it goes (--spawn / --connect). ``document``: what to
    write as ``metrics.json`` given the result (default ``Result.to_json``).

    A scenario with ``statistics`` runs on its seeds 0..N-1 and returns one
    :class:`quadmj.verdicts.SeedsResult`; only its primary seed is recorded (quadmj.verdicts);
    ``jobs`` > 1 runs the other seeds in that many worker processes; ``batch`` of them advance
    together (None: :data:`quadmj.batch.DEFAULT_BATCH`; 1: each alone).
    """
    if getattr(scenario, "statistics", None) is not None:
        from quadmj.batch import DEFAULT_BATCH, check_batch
        from quadmj.verdicts import run_seeds

        batch = DEFAULT_BATCH if batch is None else check_batch(batch)

        def run_seed(single, document):
            record = document is not None  # the primary seed: recorded, its document the verdict
            return _simulate(
                single,
                source,
                overrides,
                progress if record else False,
                out=out if record else None,
                interrupt=interrupt,
                live=live if record else None,
                document=document,
            )

        return run_seeds(scenario, run_seed, interrupt, jobs=jobs, batch=batch)
    from quadmj.outputs import RunInterrupted, RunOutputs
    from quadmj.plant import ModelError
    from quadmj.simulate import run

    try:
        if out is None:
            return run(scenario, progress=progress, keep_episode=False, interrupt=interrupt)
        with RunOutputs(out, scenario.name) as outputs:
            result = run(
                scenario,
                progress=progress,
                keep_episode=False,
                recording=outputs.rrd_tmp,
                interrupt=interrupt,
                run_id=outputs.run_id,
                live=live,
            )
            if interrupt is not None and (signum := interrupt()):
                raise RunInterrupted(signum, result.metrics.get("simulated_time_s"))
            outputs.commit(result.to_json() if document is None else document(result))
        return result
    except (InitialStateError, ConfigError, ModelError) as exc:
        raise _input_error(exc, source, overrides) from exc


def _run_batched(
    ready, size: int, overrides: Sequence[str], out: Path | None, stop, report, ran: dict
):
    """``--batch N``: the ready scenarios N at a time through :func:`quadmj.batch.run_batch`,
    each run's outputs written as :func:`_simulate` writes them (nothing for a failed run); each
    result also goes into ``ran`` (file name -> result) for the reports."""
    from contextlib import ExitStack

    from quadmj.batch import run_batch
    from quadmj.outputs import RunInterrupted, RunOutputs
    from quadmj.plant import ModelError

    results = []
    for lo in range(0, len(ready), size):
        part = ready[lo : lo + size]
        with ExitStack() as stack:
            pairs = (
                [stack.enter_context(RunOutputs(out, sc.name)) for _, sc in part]
                if out is not None
                else None
            )
            got = run_batch(
                [sc for _, sc in part],
                batch=size,
                recordings=None if pairs is None else [o.rrd_tmp for o in pairs],
                run_ids=None if pairs is None else [o.run_id for o in pairs],
                errors="return",
                interrupt=stop,
                lockstep=False,
            )
            if signum := stop():
                raise RunInterrupted(signum, None)
            for k, ((path, _), result) in enumerate(zip(part, got, strict=True)):
                if isinstance(result, BaseException):
                    exc = result
                    if isinstance(exc, InitialStateError | ConfigError | ModelError):
                        exc = _input_error(exc, path.name, overrides)
                    report.fail(path.name, exc, context=path.name)
                    continue
                if pairs is not None:
                    try:
                        pairs[k].commit(result.to_json())
                    except OSError as exc:
                        report.fail(path.name, exc, context=f"{path.name}: writing to --out {out}")
                        continue
                results.append(result)
                ran[path.name] = result
                report.done(path.name, result.exit_code)
                if result.termination.early:
                    print(f"{path.name}: stopped early: {result.message}", file=sys.stderr)
                for warning in result.episode.meta.get("warnings", ()):
                    print(f"{path.name}: warning: {warning}", file=sys.stderr)
    return results


def write_outputs(result, out: Path) -> tuple[Path, Path]:
    """Writes ``<name>.metrics.json`` and ``<name>.rrd`` of a finished run with its episode
    (``run(..., keep_episode=True)``) into ``out``, as a pair (quadmj.outputs)."""
    from quadmj.outputs import RunOutputs
    from quadmj.recording import write_recording

    with RunOutputs(out, result.scenario.name) as outputs:
        write_recording(outputs.rrd_tmp, result.episode, result.model)
        return outputs.commit(result.to_json())


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="python -m quadmj.run",
        description="Run quadmj scenarios: simulate, record (.rrd), score against thresholds.",
        epilog="exit codes: 0 pass, 1 threshold failed or stopped early, 2 bad input or usage, "
        "3 environment or internal failure, 130/143 interrupted",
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
    from quadmj.batch import ARRAY_MIN_GROUP, DEFAULT_BATCH

    p.add_argument(
        "--batch",
        type=int,
        default=None,
        metavar="N",
        help="advance N runs together in this process (quadmj.batch), bit-identical to 1 (off: "
        "one run after the other): the seeds of a scenario judged over seeds (statistics:) in "
        f"groups of at most N (groups under {ARRAY_MIN_GROUP} seeds run singly), and, given "
        "explicitly, a directory's single-seed scenarios N at a time. Default "
        f"quadmj.batch.DEFAULT_BATCH = {DEFAULT_BATCH}; not above 1 with --spawn/--connect",
    )
    p.add_argument(
        "--record-rate",
        type=float,
        metavar="HZ",
        default=None,
        help="rows per second in the .rrd, dividing 1/timestep (default: every physics step); "
        "metrics always use every step",
    )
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
    view = p.add_mutually_exclusive_group()
    view.add_argument(
        "--spawn",
        action="store_true",
        help="start a Rerun viewer (or use the one on port 9876) and stream the run into it as it"
        " goes; the .rrd is still written",
    )
    view.add_argument(
        "--connect",
        nargs="?",
        const="",
        default=None,
        metavar="ADDR",
        help="stream the run as it goes to a running Rerun viewer or 'rerun --serve-grpc' server:"
        " a gRPC URL, HOST:PORT or a port (default rerun+http://127.0.0.1:9876/proxy); the .rrd"
        " is still written",
    )
    p.add_argument(
        "--jobs",
        type=int,
        default=1,
        metavar="N",
        help="worker processes for the seeds of a scenario judged over seeds (statistics:);"
        " default 1: one after the other. Same results",
    )
    p.add_argument(
        "--summary-md",
        type=Path,
        metavar="FILE",
        default=None,
        help="append a Markdown job summary (pass/fail table, worst margins, recordings) to FILE,"
        " e.g. $GITHUB_STEP_SUMMARY (quadmj.reports)",
    )
    p.add_argument(
        "--junit",
        type=Path,
        metavar="FILE",
        default=None,
        help="write a JUnit XML report to FILE: one testcase per scenario (quadmj.reports)",
    )
    p.add_argument("--version", action="version", version=f"quadmj {__version__}")
    _cli.add_debug_flag(p)
    return p


class _Batch:
    """The outcome of each scenario file: its exit code, worst first when summarised."""

    def __init__(self, debug: bool):
        self.debug = debug
        self.codes: dict[str, int] = {}
        self.errors: dict[str, str] = {}  # the one line of each failure (for --junit, --summary-md)

    def fail(self, name: str, exc: BaseException, context: str = "") -> None:
        if isinstance(exc, KeyboardInterrupt) or isinstance(getattr(exc, "exit_code", None), int):
            raise exc  # an interruption stops the batch (and is reported once, by the main)
        self.codes[name] = _cli.report(exc, debug=self.debug, context=context)
        code, line = _cli.classify(exc)
        self.errors[name] = f"{context}: {line}" if context and code != _cli.EXIT_USAGE else line

    def done(self, name: str, code: int) -> None:
        self.codes[name] = code

    @property
    def worst(self) -> int:
        return max(self.codes.values(), default=0)


def _duplicate_names(loaded: Sequence[tuple[Path, object]]) -> list[str]:
    by_name: dict[str, list[str]] = {}
    for path, sc in loaded:
        by_name.setdefault(sc.name, []).append(path.name)  # type: ignore[attr-defined]
    return [
        f"error: {', '.join(files)}: name: expected unique scenario names in a batch, got "
        f"{name!r} {len(files)} times (each run writes {name}.rrd and {name}.metrics.json)"
        for name, files in by_name.items()
        if len(files) > 1
    ]


def _write_reports(args, files: Sequence[Path], ran: dict, batch: _Batch, out) -> None:
    """--summary-md and --junit: one row per scenario file, in the order given."""
    from quadmj.reports import error_verdict, junit_xml, markdown_summary, verdict_of, write_text

    verdicts = []
    for path in files:
        if path.name in ran:
            verdicts.append(verdict_of(ran[path.name], str(path), out))
        elif path.name in batch.errors:
            verdicts.append(error_verdict(path.stem, str(path), batch.errors[path.name]))
    if args.summary_md is not None:
        write_text(args.summary_md, markdown_summary(verdicts), append=True)
    if args.junit is not None:
        write_text(args.junit, junit_xml(verdicts))


@_cli.command("")
def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = _cli.parse_args(parser, argv)
    if isinstance(args, int):  # --help (0) or a usage error (2, message already printed)
        return args
    from quadmj import preflight
    from quadmj.batch import DEFAULT_BATCH, check_batch
    from quadmj.scenario import error_source, load_scenario

    if args.jobs < 1:
        print(f"error: --jobs: expected an integer >= 1, got {args.jobs}", file=sys.stderr)
        return _cli.EXIT_USAGE
    batch = _Batch(debug=args.debug or _cli.debug_requested([]))
    # the directory's single-seed scenarios advance together only when --batch is given (they
    # are different scenarios: by default no group would fill an array group, quadmj.batch)
    batch_size = 1 if args.batch is None else check_batch(args.batch)
    seeds_batch = batch_size if args.batch is not None else DEFAULT_BATCH
    files = _scenario_files(args.target)
    out = None if args.no_record else args.out
    overrides = args.overrides

    # 1. Load every scenario (a bad one is reported and skipped).
    loaded = []
    for path in files:
        try:
            loaded.append(
                (path, with_record_rate(load_scenario(path, overrides), args.record_rate))
            )
        except Exception as exc:
            batch.fail(path.name, exc)
    duplicates = _duplicate_names(loaded)
    if duplicates:
        print("\n".join(duplicates), file=sys.stderr)
        return _cli.EXIT_USAGE

    # 2. Pre-flight: nothing runs before the outputs, the models and the resources are known good.
    if out is not None and loaded:
        preflight.check_recording_enabled()
        preflight.check_output_dir(out)
    ready = []
    models_ok: set[tuple[Path, Path | None]] = set()
    for path, sc in loaded:
        try:
            if out is not None:
                preflight.check_output_names(
                    out, sc.name, error_source(["name"], path.name, overrides)
                )
            if (sc.plant.model, sc.plant.vehicle) not in models_ok:
                model_source = error_source(["plant.model"], path.name, overrides)
                vehicle_source = error_source(["plant.vehicle"], path.name, overrides)
                preflight.check_model(
                    sc.plant.model, model_source, vehicle=sc.plant.vehicle,
                    vehicle_source=vehicle_source,
                )  # fmt: skip
                models_ok.add((sc.plant.model, sc.plant.vehicle))
            duration_source = error_source(["duration", "timestep"], path.name, overrides)
            preflight.check_resources([sc], [duration_source], out, in_memory=False)
            ready.append((path, sc))
        except Exception as exc:
            batch.fail(path.name, exc)
    if len(ready) > 1 and out is not None:
        preflight.check_resources(
            [sc for _, sc in ready], [p.name for p, _ in ready], out, in_memory=False
        )

    # Live viewing: the viewer is started (--spawn) or found listening (--connect) before any run.
    live = None
    if ready and (args.spawn or args.connect is not None):
        if out is None:
            raise ConfigError(
                "--spawn" if args.spawn else "--connect",
                "live viewing streams the recording; drop --no-record",
            )
        from quadmj.recording.live import live_view

        live = live_view(args.spawn, args.connect or None, args.connect is not None)

    # 3. Run every scenario; one failure (bad input found late, a controller that raises, a
    # failed write) is reported and the batch goes on.
    # The .rrd is streamed during the run, so a failed write (OSError: full disk, permissions)
    # surfaces from _simulate too. SIGINT/SIGTERM stop the run at its next chunk: its
    # temporaries are removed, the previous outputs stay, the batch stops (exit 130/143).
    from quadmj.outputs import stop_signals

    results = []
    ran: dict[str, object] = {}  # file name -> result (for the reports)
    if batch_size > 1 and live is not None:
        raise ConfigError("--batch", "live viewing (--spawn/--connect) shows one run at a time")
    with stop_signals() as stop:
        if batch_size > 1:
            # A scenario judged over its seeds (statistics:) runs them through _simulate, as
            # without --batch; the single-seed scenarios advance together.
            single = [(p, sc) for p, sc in ready if sc.statistics is None]
            ready = [(p, sc) for p, sc in ready if sc.statistics is not None]
            results = _run_batched(single, batch_size, overrides, out, stop, batch, ran)
        for path, sc in ready:
            try:
                result = _simulate(
                    sc,
                    path.name,
                    overrides,
                    args.progress,
                    out=out,
                    interrupt=stop,
                    live=live,
                    jobs=args.jobs,
                    batch=1 if live is not None else seeds_batch,
                )
            except OSError as exc:
                batch.fail(path.name, exc, context=f"{path.name}: writing to --out {out}")
                continue
            except (Exception, SystemExit) as exc:  # SystemExit: from a controller, say
                batch.fail(path.name, exc, context=path.name)
                continue
            results.append(result)
            ran[path.name] = result
            batch.done(path.name, result.exit_code)
            if getattr(result, "runs", None) is None and result.termination.early:
                print(f"{path.name}: stopped early: {result.message}", file=sys.stderr)
            # A verdict over seeds (statistics:) warns with its primary, recorded seed's run.
            primary = getattr(result, "primary", result)
            for warning in primary.episode.meta.get("warnings", ()):
                print(f"{path.name}: warning: {warning}", file=sys.stderr)

    if results:
        if args.json:
            docs = [r.to_json() for r in results]
            print(json.dumps(docs[0] if len(docs) == 1 else docs, indent=2))
        else:
            print(summary_table(results))
            if out is not None:
                print(f"\nwrote {len(results)} recording(s) and metrics to {out}/")
    if args.summary_md is not None or args.junit is not None:
        _write_reports(args, files, ran, batch, out)
    if len(files) > 1:
        failed = [f"{name} ({code})" for name, code in batch.codes.items() if code >= 2]
        skipped = len(files) - len(batch.codes)
        if (failed or skipped) and not args.json:
            print(
                f"{len(results)} of {len(files)} scenarios ran; not run: "
                + ", ".join(failed + ([f"{skipped} more"] if skipped else [])),
            )
    return batch.worst


if __name__ == "__main__":
    raise SystemExit(main())
