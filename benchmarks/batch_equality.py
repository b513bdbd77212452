# ruff: noqa: E402  (quadmj is imported after the sys.path fallback below)
"""Every shipped scenario batched equals its single run (issue 24): metrics within 1e-9 relative
(in fact bit for bit), identical verdicts and terminations, and (``--series``) every recorded
series bit for bit.

All scenarios (with ``--seeds K``: K seeds each) run once alone (``simulate.run``) and once
together in batches of ``--batch`` (``quadmj.batch.run_batch``); the timing metrics
(``TIMING_METRICS``) are left out. Exit 0 when everything is equal, 1 otherwise (each
difference printed). ``--duration S`` cuts every scenario (a quick check).

Usage::

    python benchmarks/batch_equality.py [--batch 64] [--seeds 1] [--duration S] [--series]
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
try:
    import quadmj  # noqa: F401
except ImportError:  # running from a checkout without an install
    sys.path.insert(0, str(REPO))

import numpy as np

from quadmj.batch import run_batch
from quadmj.metrics import TIMING_METRICS
from quadmj.resources import bundled_scenarios
from quadmj.scenario import load_scenario
from quadmj.simulate import run


def _close(a, b, rel: float) -> bool:
    if isinstance(a, float) and isinstance(b, float):
        if math.isnan(a) or math.isnan(b):
            return math.isnan(a) and math.isnan(b)
        return a == b or abs(a - b) <= rel * max(abs(a), abs(b))
    if isinstance(a, list | tuple) and isinstance(b, list | tuple):
        return len(a) == len(b) and all(_close(x, y, rel) for x, y in zip(a, b, strict=True))
    if isinstance(a, dict) and isinstance(b, dict):
        return a.keys() == b.keys() and all(_close(a[k], b[k], rel) for k in a)
    return a == b


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--batch", type=int, default=64, help="runs advanced together (default 64)")
    p.add_argument("--seeds", type=int, default=1, help="seeds per scenario (default 1)")
    p.add_argument("--duration", type=float, default=None, help="cut every scenario to S s")
    p.add_argument("--series", action="store_true", help="also compare every series")
    p.add_argument(
        "--array-min",
        type=int,
        default=1,
        help="fewest vehicles of an array group (default 1: the array laws wherever they apply; "
        "the library's default is quadmj.batch.ARRAY_MIN_GROUP)",
    )
    args = p.parse_args(argv)
    if args.batch < 1 or args.seeds < 1:
        print(f"error: --batch/--seeds: expected >= 1, got {args.batch}/{args.seeds}")
        return 2
    extra = [] if args.duration is None else [f"duration={args.duration!r}"]
    scenarios = [
        load_scenario(path, [*extra, f"seed={seed}"])
        for _, path in sorted(bundled_scenarios().items())
        for seed in range(args.seeds)
    ]
    t0 = time.perf_counter()
    single = [run(sc, progress=False, keep_episode=args.series) for sc in scenarios]
    t1 = time.perf_counter()
    batched = run_batch(
        scenarios, batch=args.batch, keep_episode=args.series, array_min=args.array_min
    )
    t2 = time.perf_counter()
    bad = 0
    for a, b in zip(single, batched, strict=True):
        name = f"{a.scenario.name} (seed {a.scenario.seed})"
        problems = []
        if (a.termination, a.message, a.passed) != (b.termination, b.message, b.passed):
            problems.append(f"termination/verdict {a.termination.value}/{a.passed} vs "
                            f"{b.termination.value}/{b.passed}")  # fmt: skip
        ma = {k: v for k, v in a.metrics.items() if k not in TIMING_METRICS}
        mb = {k: v for k, v in b.metrics.items() if k not in TIMING_METRICS}
        for k in sorted(set(ma) | set(mb)):
            if not _close(ma.get(k), mb.get(k), 1e-9):
                problems.append(f"metric {k}: {ma.get(k)!r} vs {mb.get(k)!r}")
        if args.series:
            for k, x in a.episode.series.items():
                if not np.array_equal(x, b.episode[k], equal_nan=True):
                    problems.append(f"series {k} differs")
        status = "equal" if not problems else "DIFFERENT"
        print(f"{name:32s} {a.termination.value:16s} passed={a.passed!s:5s} {status}")
        for line in problems:
            print(f"    {line}")
        bad += bool(problems)
    print(
        f"{len(scenarios) - bad} of {len(scenarios)} runs equal (single {t1 - t0:.1f} s, "
        f"batched {t2 - t1:.1f} s, batch {args.batch})"
    )
    return 1 if bad else 0


if __name__ == "__main__":
    raise SystemExit(main())
