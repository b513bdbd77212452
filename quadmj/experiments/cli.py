"""The command lines of the engine: ``python -m quadmj.sweep`` (:func:`sweep_main`) and
``python -m quadmj.bench`` (:func:`bench_main`): argparse, bad input as one line (exit 2), and
the exit codes (0 ran, 3 a run raised or was lost, 130/143 interrupted: the journal keeps what
finished)."""

from __future__ import annotations

import argparse
import datetime as _dt
import os
import shlex
import signal
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from quadmj import __version__, _cli
from quadmj.errors import ConfigError
from quadmj.experiments.bench import (
    CONTROLLERS,
    VEHICLE_AXIS,
    as_sweep,
    machine,
    run_matrix,
    vehicle_columns,
)
from quadmj.experiments.engine import resolve_batch
from quadmj.experiments.executors import DEFAULT_RETRIES, check_retries, check_run_timeout
from quadmj.experiments.pipeline import run_sweep, write_results, write_vehicle_results
from quadmj.experiments.plan import plan
from quadmj.experiments.records import RECORD_MODES
from quadmj.experiments.spec import load_sweep


def _add_worker_flags(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--retries",
        default=DEFAULT_RETRIES,
        metavar="N",
        help="run a run lost with its worker (killed, out of memory, a node gone) again up to N "
        f"times, then record it as an error row (default {DEFAULT_RETRIES})",
    )
    p.add_argument(
        "--run-timeout",
        default=None,
        metavar="S",
        help="stop a run that takes more than S seconds and record it as an error row "
        "(default: no limit; with --jobs 1 the runs then run in a worker process)",
    )
    add_batch_flag(p, "runs")


def add_batch_flag(p: argparse.ArgumentParser, what: str) -> None:
    """``--batch N`` of the sweep, the bench, the tuner and the directory runner (default
    :data:`quadmj.batch.DEFAULT_BATCH`; :func:`resolve_batch` reads it)."""
    from quadmj.batch import ARRAY_MIN_GROUP, DEFAULT_BATCH

    timeout = (
        "" if DEFAULT_BATCH == 1 else ", or 1 with --run-timeout (a run past its time stops alone)"
    )
    p.add_argument(
        "--batch",
        type=int,
        default=None,
        metavar="N",
        help=f"{what} a worker advances together in one process (quadmj.batch): up to N runs of "
        "one scenario (over seeds, gains, initial states), grouped from the plan, so the results "
        "are the same for any --jobs and for Ray, and equal --batch 1 (off: each run alone) bit "
        f"for bit. Groups under {ARRAY_MIN_GROUP} runs, and runs without array laws, take the "
        f"single path. Default quadmj.batch.DEFAULT_BATCH = {DEFAULT_BATCH}{timeout}",
    )


def add_progress_flags(p: argparse.ArgumentParser) -> None:
    """--progress / --no-progress (default: the tqdm bar only when stderr is a terminal)."""
    bar = p.add_mutually_exclusive_group()
    bar.add_argument(
        "--progress",
        dest="progress",
        action="store_true",
        default=None,
        help="show the progress bar even when stderr is not a terminal",
    )
    bar.add_argument("--no-progress", dest="progress", action="store_false", help="no progress bar")


def sweep_parser() -> argparse.ArgumentParser:
    """The parser of ``python -m quadmj.sweep``."""
    p = argparse.ArgumentParser(
        prog="python -m quadmj.sweep",
        description=(
            "Run a sweep file (scenarios x axes x seeds) and write results.parquet/.csv, a "
            "summary (Markdown, JSON) and plots. A killed sweep resumes when rerun."
        ),
    )
    p.add_argument(
        "file",
        type=Path,
        help="the sweep YAML file (see docs/sweeps.md), or the name of a sweep bundled with "
        "quadmj (e.g. smoke; an unknown name lists them)",
    )
    p.add_argument(
        "--out",
        type=Path,
        required=True,
        help="output directory; rerunning with the same directory resumes (finished runs are "
        "kept in DIR/journal.jsonl)",
    )
    p.add_argument(
        "--jobs",
        type=int,
        default=os.cpu_count() or 1,
        help="worker processes, each importing once and reusing compiled models "
        f"(default: the number of CPUs, {os.cpu_count()}); 1 runs in this process; with --ray, "
        "the CPUs given to a local Ray instance",
    )
    p.add_argument(
        "--ray",
        nargs="?",
        const="",
        default=None,
        metavar="ADDRESS",
        help="run the runs as Ray tasks: on a local Ray instance (no ADDRESS) or on the cluster "
        "at ADDRESS (e.g. ray://head:10001 or auto); needs pip install 'quadmj[ray]'",
    )
    p.add_argument(
        "--record",
        choices=RECORD_MODES,
        default="none",
        help="write a Rerun recording (.rrd) into DIR/runs/ for no run (default), the failed "
        "runs, or all runs",
    )
    _add_worker_flags(p)
    p.add_argument("--no-plots", action="store_true", help="write no PNG plots")
    add_progress_flags(p)
    p.add_argument(
        "--dry-run",
        action="store_true",
        help="validate the sweep and print how many runs it has, run nothing",
    )
    p.add_argument("--version", action="version", version=f"quadmj {__version__}")
    _cli.add_debug_flag(p)
    return p


def executor_flags(args: argparse.Namespace) -> tuple[int, float | None, int]:
    """The executor flags every experiment CLI shares, checked (ConfigError naming the flag):
    ``--jobs`` (>= 1), then ``(retries, run_timeout, batch)`` from ``--retries``,
    ``--run-timeout`` and ``--batch`` (its default resolved, :func:`resolve_batch`)."""
    if args.jobs < 1:
        raise ConfigError("--jobs", f"expected a positive integer, got {args.jobs}")
    retries = check_retries(args.retries)
    run_timeout = check_run_timeout(args.run_timeout)
    return retries, run_timeout, resolve_batch(args.batch, run_timeout)


@_cli.command("quadmj.sweep")
def sweep_main(argv: Sequence[str] | None = None) -> int:
    """``python -m quadmj.sweep FILE --out DIR ...``; returns the exit code."""
    parser = sweep_parser()
    raw = list(sys.argv[1:] if argv is None else argv)
    args = _cli.parse_args(parser, raw)
    if isinstance(args, int):  # --help/--version (0) or a usage error (2, already printed)
        return args
    previous = signal.getsignal(signal.SIGTERM)
    signal.signal(signal.SIGTERM, _on_sigterm)
    try:
        retries, run_timeout, batch = executor_flags(args)
        from quadmj.resources import resolve_sweep_target

        sweep = load_sweep(resolve_sweep_target(args.file))  # a path, else a bundled sweep
        if not args.dry_run:
            from quadmj.preflight import check_output_dir

            check_output_dir(args.out)
        if args.dry_run:
            runs = plan(sweep)
            print(
                f"{sweep.name}: {len(sweep.scenarios)} scenario(s) x "
                f"{sweep.n_cells // len(sweep.scenarios)} point(s) x "
                f"{len(sweep.seeds) if sweep.seeds else 1} seed(s) = {len(runs)} runs "
                f"({len({r.key for r in runs})} distinct)"
            )
            return 0
        doc = run_sweep(
            sweep,
            args.out,
            jobs=args.jobs,
            ray=args.ray,
            record=args.record,
            progress=args.progress,
            plots=not args.no_plots,
            command=shlex.join(["python", "-m", "quadmj.sweep", *raw]),
            retries=retries,
            run_timeout=run_timeout,
            batch=batch,
        )
    except ConfigError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return stopped_exit("interrupted", args.out)
    except _Terminated:
        return stopped_exit("terminated", args.out)
    finally:
        signal.signal(signal.SIGTERM, previous)
    m = doc["meta"]
    n_pass = sum(c["passed"] for c in doc["cells"])
    print(
        f"{m['name']}: {m['runs']} runs ({m['executed']} run now, {m['resumed']} resumed), "
        f"{n_pass} passed, {len(doc['cells'])} cells; {m['wall_s']:.1f} s; wrote "
        f"{', '.join(doc['written'])}"
    )
    if m["errors"]:
        print(
            f"error: {m['errors']} run(s) did not finish: an exception, a worker lost more often "
            f"than --retries allows or --run-timeout (status 'error' in the results, e.g. "
            f"{m['first_error']}); a rerun retries them",
            file=sys.stderr,
        )
        return 3
    return 0


class _Terminated(BaseException):  # not an Exception: a run's `except Exception` must not eat it
    """SIGTERM arrived: unwind (the pool is terminated, the journal closed), then exit 143."""


def _on_sigterm(signum: int, frame: Any) -> None:
    raise _Terminated()


def stopped_exit(how: str, out: Path) -> int:
    """The one line and exit code of a sweep or tune stopped by SIGINT ("interrupted", 130) or
    SIGTERM ("terminated", 143): what it finished is in its journal, and the same command
    resumes."""
    print(
        f"{how}: finished runs are kept in {out}/journal.jsonl; rerun the same command to resume",
        file=sys.stderr,
    )
    return 130 if how == "interrupted" else 143


def bench_parser() -> argparse.ArgumentParser:
    """The parser of ``python -m quadmj.bench``."""
    p = argparse.ArgumentParser(
        prog="python -m quadmj.bench",
        description="Run controllers x scenarios and write a results table, JSON and plots.",
    )
    p.add_argument(
        "--scenarios",
        nargs="+",
        default=["scenarios"],
        metavar="DIR_OR_FILE",
        help="scenario directories, files and/or bundled scenario names (default: scenarios/, or"
        " the bundled scenarios when there is no such directory)",
    )
    p.add_argument(
        "--controllers",
        default=",".join(CONTROLLERS),
        help=f"comma-separated columns (default: {','.join(CONTROLLERS)}; with --vehicles, "
        "every column and every *_tuned column a vehicle has a stored set for)",
    )
    p.add_argument(
        "--vehicles",
        nargs="+",
        default=None,
        metavar="VEHICLE",
        help="fly the matrix on each of these vehicles (bundled names, e.g. paper crazyflie "
        "hummingbird px4_quadx, or vehicle MJCF files; commas also separate): "
        "--set plant.vehicle=VEHICLE on every cell, each vehicle's default gains, its own "
        "tunes/tuned/<vehicle>/ sets; one folder per vehicle in --out (default: each "
        "scenario's own vehicle, one folder)",
    )
    p.add_argument("--out", type=Path, default=Path("bench_out"), help="output directory")
    p.add_argument(
        "--quick", type=float, default=None, metavar="S", help="cap durations at S seconds"
    )
    p.add_argument("--no-plots", action="store_true", help="write no PNG plots")
    p.add_argument("--jobs", type=int, default=1, help="worker processes (default 1)")
    _add_worker_flags(p)
    p.add_argument("--quiet", action="store_true", help="no progress lines on stderr")
    p.add_argument("--version", action="version", version=f"quadmj {__version__}")
    _cli.add_debug_flag(p)
    return p


@_cli.command("quadmj.bench")
def bench_main(argv: Sequence[str] | None = None) -> int:
    """``python -m quadmj.bench [--scenarios ...] [--out DIR] ...``; returns the exit code."""
    parser = bench_parser()
    raw = list(sys.argv[1:] if argv is None else argv)
    args = _cli.parse_args(parser, raw)
    if isinstance(args, int):  # --help (0) or a usage error (2, message already printed)
        return args
    vehicles = (
        None
        if args.vehicles is None
        else [v.strip() for arg in args.vehicles for v in arg.split(",") if v.strip()]
    )
    columns: list[str] | None = [c.strip() for c in args.controllers.split(",") if c.strip()]
    if vehicles is not None and args.controllers == parser.get_default("controllers"):
        columns = None  # every column, with the *_tuned ones of each vehicle
    t0 = time.perf_counter()
    try:
        retries, run_timeout, batch = executor_flags(args)
        from quadmj.preflight import check_output_dir

        per_vehicle = None if vehicles is None else vehicle_columns(vehicles, columns)
        sweep = as_sweep(args.scenarios, columns, args.quick, vehicles)
        plan(sweep, invalid="refuse")  # bad input first
        check_output_dir(args.out)  # a bad --out is found before the matrix runs, not after
        cells = run_matrix(
            args.scenarios,
            columns,
            quick=args.quick,
            jobs=args.jobs,
            batch=batch,
            log=None if args.quiet else sys.stderr,
            retries=retries,
            run_timeout=run_timeout,
            vehicles=vehicles,
        )
    except ConfigError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    from quadmj.simulate import versions

    assert columns is not None or per_vehicle is not None

    wall = time.perf_counter() - t0
    meta = {
        "command": shlex.join(["python", "-m", "quadmj.bench", *raw]),
        "date": _dt.datetime.now(_dt.UTC).strftime("%Y-%m-%d %H:%M UTC"),
        "machine": machine(),
        "versions": versions(),
        "wall_s": wall,
        "jobs": args.jobs,
        "quick": args.quick,
    }
    if per_vehicle is None:
        assert columns is not None
        meta["controllers"] = {c: list(CONTROLLERS[c]) for c in columns}
        written = write_results(cells, args.out, meta, make_plots=not args.no_plots)
    else:
        meta["vehicles"] = [v.name for v in per_vehicle]
        extra = {
            v.name: {
                "vehicle": v.name,
                "vehicle_override": f"{VEHICLE_AXIS}={v.vehicle}",
                "controllers": {c: list(ov) for c, ov in v.columns.items()},
                "descriptions": dict(v.descriptions),
                "left_out": list(v.left_out),
            }
            for v in per_vehicle
        }
        written = write_vehicle_results(cells, args.out, meta, extra, make_plots=not args.no_plots)
    n_pass = sum(c["status"] == "pass" for c in cells)
    n_ref = sum(c["status"] == "refused" for c in cells)
    errors = [c for c in cells if c["status"] == "error"]
    n_fail = len(cells) - n_pass - n_ref - len(errors)
    print(
        f"{len(cells)} cells: {n_pass} pass, {n_fail} fail, {n_ref} refused"
        + (f", {len(errors)} error" if errors else "")
        + f"; {wall:.1f} s; wrote {', '.join(str(p) for p in written)}"
    )
    if errors:
        print(
            f"error: {len(errors)} cell(s) did not finish (an exception, a worker lost more often "
            f"than --retries allows or --run-timeout), e.g. {errors[0]['scenario']} x "
            f"{errors[0]['controller']}: {errors[0]['message']}",
            file=sys.stderr,
        )
        return 3
    return 0
