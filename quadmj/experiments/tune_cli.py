"""The command line of the tuner: ``python -m quadmj.tune FILE --out DIR ...`` (flags, one-line
errors, exit codes) over :mod:`quadmj.experiments.tune` and
:mod:`quadmj.experiments.tune_report`."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

from quadmj.errors import ConfigError
from quadmj.experiments.tune import load_tune, run_tune


def build_parser() -> Any:
    """The parser of ``python -m quadmj.tune``."""
    import argparse
    import os

    from quadmj import __version__, _cli
    from quadmj.experiments.cli import _add_worker_flags, add_progress_flags

    p = argparse.ArgumentParser(
        prog="python -m quadmj.tune",
        description=(
            "Tune a controller's gains with Optuna on a training set of scenarios x seeds, then "
            "judge the best against the defaults on held-out test seeds. Writes trials.parquet/"
            ".csv, best.yaml, report.md and plots; a killed tune resumes when rerun."
        ),
    )
    p.add_argument(
        "file",
        type=Path,
        help="the tune YAML file (see docs/tuning.md), or the name of a tune bundled with "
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
        help=f"worker processes (default: the number of CPUs, {os.cpu_count()}); 1 runs in this "
        "process; with --ray, the CPUs given to a local Ray instance. The trials do not depend "
        "on it",
    )
    p.add_argument(
        "--ray",
        nargs="?",
        const="",
        default=None,
        metavar="ADDRESS",
        help="run the runs as Ray tasks: on a local Ray instance (no ADDRESS) or on the cluster "
        "at ADDRESS; needs pip install 'quadmj[ray]'",
    )
    p.add_argument(
        "--trials",
        type=int,
        default=None,
        help="the budget, overriding the file's trials (a larger budget on the same --out "
        "extends the tune: the first trials are the same)",
    )
    _add_worker_flags(p)
    p.add_argument("--no-test", action="store_true", help="skip the test seeds")
    p.add_argument("--no-plots", action="store_true", help="write no PNG plots")
    add_progress_flags(p)
    p.add_argument(
        "--dry-run",
        action="store_true",
        help="validate the tune file and print its budget in runs, run nothing",
    )
    p.add_argument("--version", action="version", version=f"quadmj {__version__}")
    _cli.add_debug_flag(p)
    return p


def _needs_optuna() -> None:
    try:
        import optuna  # noqa: F401
    except ImportError:
        raise ConfigError("", "optuna is not installed: pip install 'quadmj[tune]'") from None


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m quadmj.tune FILE --out DIR ...``; returns the exit code."""
    from quadmj import _cli

    return _cli.command("quadmj.tune")(_main)(argv)


def _main(argv: Sequence[str] | None) -> int:
    import shlex
    import signal
    import sys

    from quadmj import _cli
    from quadmj.experiments.cli import _on_sigterm, _Terminated, executor_flags, stopped_exit
    from quadmj.experiments.executors import make_executor
    from quadmj.experiments.worker import run_group, run_group_batched

    parser = build_parser()
    raw = list(sys.argv[1:] if argv is None else argv)
    args = _cli.parse_args(parser, raw)
    if isinstance(args, int):  # --help/--version (0) or a usage error (2, already printed)
        return args
    previous = signal.getsignal(signal.SIGTERM)
    signal.signal(signal.SIGTERM, _on_sigterm)
    try:
        retries, run_timeout, batch = executor_flags(args)
        from quadmj.resources import resolve_tune_target

        spec = load_tune(resolve_tune_target(args.file))  # a path, else a bundled tune
        if args.trials is not None:
            spec = spec.with_trials(args.trials)
        n_train = spec.trials * len(spec.scenarios) * len(spec.seeds)
        n_test = 0 if args.no_test else 2 * len(spec.scenarios) * len(spec.test_seeds)
        if args.dry_run:
            print(
                f"{spec.name}: {spec.controller}, {len(spec.params)} gain(s), {spec.trials} "
                f"trials x {len(spec.scenarios)} scenario(s) x {len(spec.seeds)} seed(s) = "
                f"{n_train} training runs, + {n_test} test runs"
            )
            return 0
        _needs_optuna()
        from quadmj.preflight import check_output_dir

        check_output_dir(args.out)
        from quadmj.experiments.tune_report import write_outputs

        command = shlex.join(["python", "-m", "quadmj.tune", *raw])
        runner = run_group_batched if batch > 1 else run_group
        with make_executor(
            args.jobs, args.ray, retries=retries, run_timeout=run_timeout, group_runner=runner
        ) as ex:
            result = run_tune(
                spec, args.out, ex, progress=args.progress, test=not args.no_test, batch=batch
            )
        written = write_outputs(result, args.out, command, plots=not args.no_plots)
    except ConfigError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return stopped_exit("interrupted", args.out)
    except _Terminated:
        return stopped_exit("terminated", args.out)
    finally:
        signal.signal(signal.SIGTERM, previous)
    best = result.trials[result.chosen]
    base = result.trials[0]
    label = spec.objectives[0].label
    line = (
        f"{spec.name}: {len(result.trials)} trials ({result.executed} runs now); "
        f"{label}: defaults {base.evaluation.values[0]:.4g}, tuned (trial {best.number}) "
        f"{best.evaluation.values[0]:.4g}"
    )
    if result.test:
        line += (
            f"; test seeds: defaults {result.test['defaults'].values[0]:.4g}, "
            f"tuned {result.test['tuned'].values[0]:.4g}"
        )
    print(f"{line}; {result.wall_s:.1f} s; wrote {', '.join(str(p) for p in written)}")
    return 0
