"""Exit codes and one-line errors, shared by the ``quadmj``, ``quadmj-compare`` and
``quadmj-bench`` commands.

Every command exits with one of

=====  =========================================================================================
code   meaning
=====  =========================================================================================
0      success: every threshold met (run), no regression (compare), the matrix ran (bench)
1      a threshold failed or a run stopped early (run); a metric regressed (compare)
2      bad input or usage: a scenario, ``--set`` value, model file or flag is wrong; nothing ran
3      an environment or internal failure: an I/O error (full disk, permission denied while
       writing), a packaging problem (a module or asset missing), an exception raised inside a
       controller, a trajectory or quadmj itself, ``MemoryError``, ``RecursionError``
130    interrupted (SIGINT, Ctrl-C); 143: terminated (SIGTERM)
=====  =========================================================================================

and reports a failure as exactly one line on stderr. ``--debug`` (or ``QUADMJ_DEBUG=1`` in the
environment) adds the traceback after that line.

Use :func:`command` as a decorator on a ``main(argv) -> int``, :func:`add_debug_flag` on its
parser, and :func:`classify` where one failure must not stop a batch.
"""

from __future__ import annotations

import argparse
import functools
import os
import signal
import sys
import threading
import traceback
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any, TextIO

from quadmj.errors import ConfigError, InitialStateError

__all__ = [
    "EXIT_FAILED",
    "EXIT_INTERNAL",
    "EXIT_INTERRUPTED",
    "EXIT_OK",
    "EXIT_TERMINATED",
    "EXIT_USAGE",
    "add_debug_flag",
    "classify",
    "command",
    "debug_requested",
    "parse_args",
    "report",
]

EXIT_OK = 0
EXIT_FAILED = 1
EXIT_USAGE = 2
EXIT_INTERNAL = 3
EXIT_INTERRUPTED = 130
EXIT_TERMINATED = 143

DEBUG_ENV = "QUADMJ_DEBUG"

_PACKAGE_ROOT = Path(__file__).resolve().parent.parent


def add_debug_flag(parser: argparse.ArgumentParser) -> None:
    """Adds ``--debug`` (show tracebacks) to a command's parser."""
    parser.add_argument(
        "--debug",
        action="store_true",
        help=f"show the traceback of a failure (also: {DEBUG_ENV}=1)",
    )


def parse_args(
    parser: argparse.ArgumentParser, argv: Sequence[str] | None
) -> argparse.Namespace | int:
    """``parser.parse_args(argv)``, with argparse's own exit returned as the exit code instead of
    raised: 0 after ``--help``/``--version``, 2 after a usage error (its message already printed).
    A command's ``main`` returns it as is (``if isinstance(args, int): return args``)."""
    try:
        return parser.parse_args(argv)
    except SystemExit as exc:
        return exc.code if isinstance(exc.code, int) else EXIT_USAGE


def debug_requested(argv: Sequence[str] | None = None) -> bool:
    """True when ``--debug`` is among the arguments or ``QUADMJ_DEBUG`` is set to 1."""
    args = sys.argv[1:] if argv is None else argv
    env = os.environ.get(DEBUG_ENV, "").strip().lower()
    return "--debug" in args or env in ("1", "true", "yes", "on")


def _where(exc: BaseException) -> str:
    """``file:line in function`` of the innermost frame of ``exc``'s traceback."""
    frames = traceback.extract_tb(exc.__traceback__)
    if not frames:
        return ""
    last = frames[-1]
    path = Path(last.filename)
    try:
        shown = str(path.resolve().relative_to(_PACKAGE_ROOT))
    except (ValueError, OSError):
        shown = path.name
    return f"{shown}:{last.lineno} in {last.name}"


def _one_line(text: object) -> str:
    return " ".join(str(text).split())


def _bad_input_types() -> tuple[type[BaseException], ...]:
    """Exceptions that mean "the input is wrong" (exit 2), imported only if already loaded."""
    types: list[type[BaseException]] = [ConfigError, InitialStateError]
    plant = sys.modules.get("quadmj.plant")
    if plant is not None:
        types.append(plant.ModelError)
    compare = sys.modules.get("quadmj.compare")
    if compare is not None and hasattr(compare, "CompareError"):
        types.append(compare.CompareError)
    return tuple(types)


def classify(exc: BaseException) -> tuple[int, str]:
    """The exit code for ``exc`` and the one line that reports it (without the program name)."""
    code = getattr(exc, "exit_code", None)
    if isinstance(code, int) and not isinstance(code, bool):  # e.g. quadmj.errors.Interrupted
        return code, _one_line(exc) or "interrupted"
    if isinstance(exc, SystemExit):  # raised inside a run (e.g. by a controller), not by us
        where = _where(exc)
        return EXIT_INTERNAL, f"internal error: SystemExit({exc.code!r}) raised inside the run" + (
            f" (at {where})" if where else ""
        )
    if isinstance(exc, KeyboardInterrupt):
        return EXIT_INTERRUPTED, "interrupted"
    if isinstance(exc, _bad_input_types()):
        return EXIT_USAGE, _one_line(exc)
    if isinstance(exc, MemoryError):
        return EXIT_INTERNAL, "out of memory (MemoryError); shorten the run or free memory"
    if isinstance(exc, RecursionError):
        return EXIT_INTERNAL, f"internal error: RecursionError at {_where(exc)}"
    if isinstance(exc, ImportError):
        missing = getattr(exc, "name", None)
        what = f"module {missing!r} is missing" if missing else _one_line(exc)
        return EXIT_INTERNAL, f"installation problem: {what} ({_one_line(exc)})"
    if isinstance(exc, OSError):
        parts = [exc.strerror or _one_line(exc) or type(exc).__name__]
        if exc.filename is not None:
            parts.insert(0, os.fsdecode(exc.filename))
        return EXIT_INTERNAL, f"I/O error: {': '.join(parts)}"
    where = _where(exc)
    detail = f"{type(exc).__name__}: {_one_line(exc)}" if str(exc) else type(exc).__name__
    return EXIT_INTERNAL, f"internal error: {detail}" + (f" (at {where})" if where else "")


def report(
    exc: BaseException,
    prog: str = "",
    *,
    debug: bool,
    context: str = "",
    stream: TextIO | None = None,
) -> int:
    """Prints the one line for ``exc`` (after its traceback with ``debug``); returns its code.

    The line is ``[<prog>: ]error: [<context>: ]<problem>`` (no ``error:`` for an interruption).

    Args:
      exc: the failure.
      prog: the program name that starts the line ("" for none).
      debug: print the traceback first.
      context: what was being done, e.g. the scenario file, when the problem does not say it.
    """
    stream = sys.stderr if stream is None else stream
    code, line = classify(exc)
    if line.startswith("internal error") and not debug:
        line += f"; rerun with --debug (or {DEBUG_ENV}=1) for the traceback"
    if debug:
        traceback.print_exception(exc, file=stream)
    if code == EXIT_USAGE:
        context = ""  # a bad-input message names its own source (file, --set, --out)
    label = "" if code >= 128 else "error: "
    head = (f"{prog}: " if prog else "") + label + (f"{context}: " if context else "")
    print(head + line, file=stream, flush=True)
    return code


def command(prog: str) -> Callable[[Callable[..., int]], Callable[..., int]]:
    """Decorates ``main(argv=None) -> int`` so that no exception escapes it as a traceback.

    The wrapped main returns the exit code of any exception it raised (see :func:`classify`),
    after printing its one line on stderr. ``SystemExit`` passes through untouched.
    """

    def wrap(main: Callable[..., int]) -> Callable[..., int]:
        @functools.wraps(main)
        def wrapped(argv: Sequence[str] | None = None) -> int:
            # Rerun's Rust logger writes its own coloured ERROR/WARN lines on stderr (a failed
            # file write, a lost viewer) around quadmj's one line; it reads RUST_LOG once, when
            # rerun is first imported, which the CLIs do lazily, after this. A user's RUST_LOG wins.
            os.environ.setdefault("RUST_LOG", "off")
            previous = _terminate_with_a_line()
            try:
                return main(argv)
            except SystemExit:
                raise
            except BrokenPipeError:  # stdout closed by the reader (e.g. `| head`): nothing to say
                _silence_stdout()
                return EXIT_INTERNAL
            except BaseException as exc:
                return report(exc, prog, debug=debug_requested(argv))
            finally:
                if previous is not None:
                    signal.signal(signal.SIGTERM, previous)

        return wrapped

    return wrap


def _raise_terminated(signum: int, frame: object) -> None:
    from quadmj.errors import Interrupted

    raise Interrupted(signum)


def _terminate_with_a_line() -> Any:
    """Makes SIGTERM raise :class:`~quadmj.errors.Interrupted` (one line, exit 143) from the very
    start of a command, where Python's default would end the process without a word: the
    commands' own handlers (the run loop's stop request, the sweep's) are installed only after
    their imports (~0.8 s). Only where the default disposition is still in place and only in the
    main thread; returns the previous handler to restore (None: nothing installed)."""
    if threading.current_thread() is not threading.main_thread():
        return None
    if signal.getsignal(signal.SIGTERM) is not signal.SIG_DFL:  # a caller's own handler wins
        return None
    return signal.signal(signal.SIGTERM, _raise_terminated)


def _silence_stdout() -> None:
    """Points stdout at /dev/null, so that the interpreter's final flush raises nothing."""
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        os.close(devnull)
    except (OSError, ValueError):
        pass
