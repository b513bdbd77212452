"""Peak memory and file size of long runs: does memory stay flat as the duration grows?

Runs ``python -m quadmj.run scenarios/hover_yaw.yaml --set duration=D --out TMP`` in a fresh
subprocess per measurement (recording on, at full rate and decimated with ``--record-rate``)
and reports the subprocess's peak resident set size (``resource.getrusage(RUSAGE_SELF)``,
measured inside it after the run) and the size of the ``.rrd`` it wrote. The CLI streams the
recording and keeps no episode, so the peak should not depend on the duration (issue 11: a
1-hour hover_yaw below 400 MB; the array-based loop peaked at 5.5 GB).

    python benchmarks/memory.py                 # 1 hour, full rate and 100 Hz (~15 min)
    python benchmarks/memory.py --quick         # 20 s and 80 s (CI smoke run, ~1 min)
    python benchmarks/memory.py --durations 600 3600 --rates full 100 --out mem.json

Prints one row per run and, for each rate, the ratio of the peak RSS of the longest run to the
shortest. No assertion: the numbers are for reading (and for the CI log).
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent


def _child(args: argparse.Namespace) -> int:
    """In the measured subprocess: one CLI run, then the peak RSS and the file size as JSON."""
    from quadmj.run import main

    argv = [
        str(REPO / "scenarios" / "hover_yaw.yaml"),
        "--set",
        f"duration={args.child_duration}",
        "--out",
        args.child_out,
        "--no-progress",
    ]
    if args.child_rate != "full":
        argv += ["--record-rate", args.child_rate]
    t0 = time.perf_counter()
    code = main(argv)
    wall = time.perf_counter() - t0
    peak_kib = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss  # KiB on Linux
    rrd = Path(args.child_out) / "hover_yaw.rrd"
    print(
        "RESULT "
        + json.dumps(
            {
                "exit_code": code,
                "peak_rss_mb": peak_kib / 1024.0,
                "rrd_mb": rrd.stat().st_size / 1e6 if rrd.exists() else None,
                "wall_s": wall,
            }
        )
    )
    return 0


def measure(duration: float, rate: str) -> dict:
    """One measured run in a fresh interpreter."""
    with tempfile.TemporaryDirectory(prefix="quadmj-mem-") as tmp:
        cmd = [
            sys.executable,
            str(Path(__file__).resolve()),
            "--child-duration",
            repr(duration),
            "--child-rate",
            rate,
            "--child-out",
            tmp,
        ]
        proc = subprocess.run(
            cmd,
            capture_output=True,
            text=True,
            check=False,
            env={**os.environ, "PYTHONHASHSEED": "0"},
        )
        lines = [ln for ln in proc.stdout.splitlines() if ln.startswith("RESULT ")]
        if proc.returncode or not lines:
            raise SystemExit(f"measured run failed ({proc.returncode}):\n{proc.stderr[-2000:]}")
        out = json.loads(lines[-1].removeprefix("RESULT "))
    return {"duration_s": duration, "record_rate": rate, **out}


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--durations", type=float, nargs="+", default=None, help="seconds (3600)")
    p.add_argument("--rates", nargs="+", default=["full", "100"], help="full or Hz (full 100)")
    p.add_argument("--quick", action="store_true", help="20 s and 80 s: a smoke run for CI")
    p.add_argument("--out", type=Path, default=None, help="write the rows as JSON here")
    p.add_argument("--child-duration", type=float, help=argparse.SUPPRESS)
    p.add_argument("--child-rate", help=argparse.SUPPRESS)
    p.add_argument("--child-out", help=argparse.SUPPRESS)
    args = p.parse_args(argv)
    if args.child_out:
        return _child(args)
    durations = args.durations or ([20.0, 80.0] if args.quick else [3600.0])
    rows = []
    print(f"{'duration':>10} {'record':>8} {'peak RSS':>10} {'.rrd':>10} {'wall':>8}  exit")
    for rate in args.rates:
        for d in durations:
            r = measure(d, rate)
            rows.append(r)
            rrd = "-" if r["rrd_mb"] is None else f"{r['rrd_mb']:.1f} MB"
            print(
                f"{d:>9.0f}s {rate:>8} {r['peak_rss_mb']:>7.0f} MB {rrd:>10} {r['wall_s']:>7.1f}s"
                f"  {r['exit_code']}",
                flush=True,
            )
    if len(durations) > 1:
        for rate in args.rates:
            by = [r for r in rows if r["record_rate"] == rate]
            lo, hi = by[0], by[-1]
            print(
                f"record {rate}: peak RSS x{hi['peak_rss_mb'] / lo['peak_rss_mb']:.2f} for "
                f"x{hi['duration_s'] / lo['duration_s']:.0f} the duration"
            )
    if args.out:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(json.dumps(rows, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
