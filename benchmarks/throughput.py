# ruff: noqa: E402  (quadmj is imported after the sys.path fallback below)
"""How many runs a sweep gets through: overheads, start-up and scaling (issue 13, item 7).

Four measurements, each repeated and interleaved (A, B, A, B, ...) so that a change in the load of
the machine hits both sides of a ratio alike; medians and the min-max spread are reported:

1. **Sweep overhead per run**: K runs of the sweep scenario (default ``noise_mocap`` cut to 10 s,
   seeds 0..K-1) as a sweep with one job (``quadmj.sweep.run_sweep``: planning, hashing, the
   journal, the Parquet/CSV table and the summary, plots off) against the same K runs as a bare
   loop ``for seed: simulate.run(load_scenario(...))`` in the same process. Overhead =
   sweep / bare - 1 (target <= 5 % for 10 s runs).
2. **CLI start-up**: ``python -m quadmj.run SCENARIO --set duration=0.001 --no-record`` (a 1 ms
   run, recording off) against a bare ``python -c "import mujoco"``, fresh interpreters
   (target <= 2.5x).
3. **Scaling**: a sweep of ``--scaling-runs`` runs (default 48 of 10 s, a small sweep: the
   shipped ones have 169 to 800) with ``--jobs 2`` (the local pool: worker start-up included)
   against ``--jobs 1`` (target >= 1.8x on 2 free cores). Worker start-up (~0.5 s, the imports) is
   paid once per sweep, so fewer runs understate what a real sweep gets: with 16 runs of 10 s it
   costs about 0.05x of the speed-up.
4. **Throughput**: from the one-job sweep: runs per core-hour and controlled physics steps per
   second per core (each step: sensors, reference, controller at its rate, physics, bookkeeping).
5. **Batched** (``quadmj.batch``, issue 24): B runs of ``--batch-scenario`` (default
   ``noise_mocap`` cut to 3 s: noisy position at 200 Hz with latency, the estimator on), seeds
   0..B-1, in one process on one core, for B in ``--batch-sizes`` (default 1 16 64 256 1024;
   B = 1 is the single path, ``simulate.run``), each interleaved with the bare single-thread
   ``mj_step`` of the same model for as many steps: controlled vehicle-steps per second (the run
   loops alone, and end to end with building and scoring) and their ratio to the bare step; and
   the memory per vehicle (peak RSS of a fresh process holding B runs of at most 1.2 s, minus
   that of one run, over B - 1; the child's own VmHWM, see ``_peak_rss_kb``). The batch skips
   MuJoCo's collision pass where no contact is in reach (``quadmj.plant_batch.ContactReach``),
   the bare step does not: ``--no-cull`` measures the batch with the pass on every step.

Nothing asserts on timings. ``--quick`` is a smoke run (1 s runs, few repeats).

Usage::

    python benchmarks/throughput.py [--quick] [--runs K] [--repeats R] [--out PATH]
    python benchmarks/throughput.py --batch-only [--batch-sizes 1 16 64] [--batch-duration 3]
                                    [--no-cull]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

REPO = Path(__file__).resolve().parent.parent
try:
    import quadmj  # noqa: F401
except ImportError:  # running from a checkout without an install
    sys.path.insert(0, str(REPO))

from quadmj import sweep as sw
from quadmj.scenario import load_scenario
from quadmj.simulate import run, versions


def _sweep_file(d: Path, scenario: Path, duration: float, runs: int, name: str) -> Path:
    p = d / f"{name}.yaml"
    p.write_text(
        f"name: throughput\nscenarios: [{scenario}]\nset: [duration={duration!r}]\nseeds: {runs}\n"
    )
    return p


def _bare(scenario: Path, duration: float, runs: int) -> tuple[float, float]:
    """K runs in a plain loop: (wall time, summed run-loop time)."""
    t0 = time.perf_counter()
    loop = 0.0
    for seed in range(runs):
        r = run(load_scenario(scenario, [f"duration={duration!r}", f"seed={seed}"]), progress=False)
        loop += r.wall_s
    return time.perf_counter() - t0, loop


def _swept(sweep_path: Path, out: Path, jobs: int) -> float:
    t0 = time.perf_counter()
    sw.run_sweep(sw.load_sweep(sweep_path), out, jobs=jobs, progress=False, plots=False)
    return time.perf_counter() - t0


def _fresh(cmd: list[str]) -> float:
    t0 = time.perf_counter()
    subprocess.run(cmd, check=True, capture_output=True, cwd=REPO)
    return time.perf_counter() - t0


def _interleave(a: Callable[[], float], b: Callable[[], float], repeats: int) -> dict[str, Any]:
    """Times a and b alternately; the ratio a/b per pair, median and spread."""
    ta, tb, ratios = [], [], []
    for _ in range(repeats):
        x, y = a(), b()
        ta.append(x)
        tb.append(y)
        ratios.append(x / y)
    return {
        "a_s": ta,
        "b_s": tb,
        "a_median_s": statistics.median(ta),
        "b_median_s": statistics.median(tb),
        "ratio_median": statistics.median(ratios),
        "ratio_min": min(ratios),
        "ratio_max": max(ratios),
    }


def _bare_steps(scenario: Path, duration: float, steps: int) -> float:
    """Seconds of ``steps`` bare ``mj_step`` of the scenario's model from its initial state."""
    import mujoco

    from quadmj.simulate import build

    sc = load_scenario(scenario, [f"duration={duration!r}"])
    setup = build(sc)
    p = setup.plant
    p.reset(sc.initial.position, setup.initial_quaternion)
    m, d = p.model, p.data
    t0 = time.perf_counter()
    for _ in range(steps):
        mujoco.mj_step(m, d)
    return time.perf_counter() - t0


_MEMORY = """
import resource, sys
from quadmj.batch import run_batch
from quadmj.scenario import load_scenario
from quadmj.simulate import run
n, path, duration = int(sys.argv[1]), sys.argv[2], sys.argv[3]
scs = [load_scenario(path, [f"duration={duration}", f"seed={k}"]) for k in range(n)]
if n == 1:
    run(scs[0], progress=False)
else:
    run_batch(scs, batch=n)
try:  # this process's own peak (kB): VmHWM of its address space
    with open("/proc/self/status") as f:
        print(next(int(line.split()[1]) for line in f if line.startswith("VmHWM:")))
except OSError:  # not Linux: ru_maxrss (which may include the parent's peak, see below)
    print(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss)
"""

MEMORY_DURATION_S = 1.2
"""Run length of the memory processes (capped): long enough for every row chunk to reach its
full size (quadmj.batch: at least 1024 rows), short enough for B = 1024 to finish."""


def _peak_rss_kb(scenario: Path, n: int, duration: float) -> int:
    """Peak resident memory [kB] of a fresh process that runs n scenarios (batched if n > 1).

    Read from the child's ``/proc/self/status`` (VmHWM), not from ``ru_maxrss``: Python starts
    the child with vfork + exec, and Linux carries the parent's peak RSS over into the child's
    ``ru_maxrss`` at exec, so after the large batches of measurement 5 every child reported the
    parent's peak and the differences came out near 0 (the 0.00-0.04 MB of an earlier session).
    """
    out = subprocess.run(
        [sys.executable, "-c", _MEMORY, str(n), str(scenario), repr(duration)],
        check=True,
        capture_output=True,
        text=True,
        cwd=REPO,
    )
    return int(out.stdout.split()[-1])


def batched(
    scenario: Path, duration: float, sizes: list[int], repeats: int, cull: bool = True
) -> dict[str, Any]:
    """Measurement 5 (module doc): per B, interleaved with the bare step. ``cull=False``: the
    batch runs MuJoCo's collision pass on every row and step, as the bare ``mj_step`` does
    (``quadmj.plant_batch.CULL_CONTACTS``; the results are the same bit for bit)."""
    import quadmj.plant_batch
    from quadmj.batch import run_batch

    quadmj.plant_batch.CULL_CONTACTS = cull

    steps = round(duration / load_scenario(scenario).timestep)
    rows = []
    for b in sizes:
        scs = [load_scenario(scenario, [f"duration={duration!r}", f"seed={k}"]) for k in range(b)]
        loop: list[float] = []

        def batch_once(scs: list = scs, loop: list = loop) -> float:
            t0 = time.perf_counter()
            if len(scs) == 1:
                res = [run(scs[0], progress=False, keep_episode=False)]
            else:
                res = run_batch(scs, batch=len(scs))
            wall = time.perf_counter() - t0
            loop.append(sum(r.wall_s for r in res))
            return wall

        def bare_once(b: int = b) -> float:
            # 16 runs' worth of bare steps, scaled to B (fewer, for B = 1, were too short a
            # timing to mean anything on a loaded machine)
            return _bare_steps(scenario, duration, steps * 16) * (b / 16)

        r = _interleave(batch_once, bare_once, repeats)
        vs = b * steps
        bare_rate = vs / r["b_median_s"]
        loop_rate = vs / statistics.median(loop)
        rows.append(
            {
                "B": b,
                "vehicle_steps": vs,
                "end_to_end_per_s": vs / r["a_median_s"],
                "loops_per_s": loop_rate,
                "bare_mj_step_per_s": bare_rate,
                "ratio_end_to_end": bare_rate and (vs / r["a_median_s"]) / bare_rate,
                "ratio_loops": loop_rate / bare_rate,
                "ratio_spread": [1 / r["ratio_max"], 1 / r["ratio_min"]],
                "load_average": os.getloadavg(),
            }
        )
        print(
            f"B={b:5d}: {rows[-1]['end_to_end_per_s']:8.0f} vehicle-steps/s end to end "
            f"({rows[-1]['ratio_end_to_end']:.2f}x bare), loops {loop_rate:8.0f}/s "
            f"({rows[-1]['ratio_loops']:.2f}x); bare mj_step {bare_rate:8.0f}/s; "
            f"load average {rows[-1]['load_average'][0]:.1f}",
            flush=True,
        )
    mem_s = min(duration, MEMORY_DURATION_S)
    base = _peak_rss_kb(scenario, 1, mem_s)
    mem = {}
    for b in sizes:
        if b > 1:
            mem[b] = (_peak_rss_kb(scenario, b, mem_s) - base) * 1024 / (b - 1)
            print(f"B={b:5d}: {mem[b] / 1e6:.2f} MB per vehicle (peak RSS)", flush=True)
    return {
        "scenario": str(scenario),
        "duration_s": duration,
        "repeats": repeats,
        "rows": rows,
        "bytes_per_vehicle": mem,
        "memory_duration_s": mem_s,
        "target_ratio": 0.5,
        "collision_culling": cull,
        "load_average": os.getloadavg(),
    }


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--quick", action="store_true", help="smoke run: 1 s runs, 2 repeats")
    p.add_argument("--runs", type=int, default=None, help="runs per measurement (default 8)")
    p.add_argument("--repeats", type=int, default=None, help="interleaved repeats (default 3)")
    p.add_argument(
        "--scaling-runs", type=int, default=None, help="runs of the scaling sweep (default 48)"
    )
    p.add_argument(
        "--scenario",
        type=Path,
        default=REPO / "scenarios" / "noise_mocap.yaml",
        help="scenario of the sweep runs (default scenarios/noise_mocap.yaml)",
    )
    p.add_argument("--duration", type=float, default=None, help="run length [s] (default 10)")
    p.add_argument(
        "--out", type=Path, default=REPO / "benchmarks" / "throughput.json", help="JSON output"
    )
    p.add_argument(
        "--batch-scenario",
        type=Path,
        default=REPO / "scenarios" / "noise_mocap.yaml",
        help="scenario of the batched measurement (default scenarios/noise_mocap.yaml)",
    )
    p.add_argument(
        "--batch-sizes", type=int, nargs="+", default=None, help="B (default 1 16 64 256 1024)"
    )
    p.add_argument(
        "--batch-duration", type=float, default=None, help="batched run length [s] (default 3)"
    )
    p.add_argument("--batch-only", action="store_true", help="only the batched measurement (5)")
    p.add_argument(
        "--no-cull",
        action="store_true",
        help="batched: run MuJoCo's collision pass on every row and step, as the bare mj_step",
    )
    args = p.parse_args(argv)
    sizes = args.batch_sizes or ([1, 4, 16] if args.quick else [1, 16, 64, 256, 1024])
    if any(b < 1 for b in sizes):
        print(f"error: --batch-sizes: expected integers >= 1, got {sizes}", file=sys.stderr)
        return 2
    bdur = args.batch_duration or (0.2 if args.quick else 3.0)
    if args.batch_only:
        doc5 = batched(
            args.batch_scenario.resolve(), bdur, sizes, args.repeats or 2, not args.no_cull
        )
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(json.dumps({"batched": doc5, "versions": versions()}, indent=1) + "\n")
        print(f"wrote {args.out}")
        return 0
    runs = args.runs or (2 if args.quick else 8)
    scaling_runs = args.scaling_runs or (4 if args.quick else 48)
    repeats = args.repeats or (2 if args.quick else 3)
    duration = args.duration or (1.0 if args.quick else 10.0)
    scenario = args.scenario.resolve()
    py = sys.executable
    doc: dict[str, Any] = {
        "machine": f"{platform.platform()}, {os.cpu_count()} CPU(s)",
        "versions": versions(),
        "scenario": str(scenario.relative_to(REPO) if scenario.is_relative_to(REPO) else scenario),
        "duration_s": duration,
        "runs": runs,
        "scaling_runs": scaling_runs,
        "repeats": repeats,
        "quick": args.quick,
    }
    with tempfile.TemporaryDirectory() as tmp:
        d = Path(tmp)
        path = _sweep_file(d, scenario, duration, runs, "overhead")
        count = [0]

        def sweep_once(jobs: int = 1, file: Path = path) -> float:
            count[0] += 1
            return _swept(file, d / f"out{count[0]}", jobs)

        loops: list[float] = []

        def bare_once() -> float:
            wall, loop = _bare(scenario, duration, runs)
            loops.append(loop)
            return wall

        _bare(scenario, duration, 1)  # warm-up: imports, caches
        over = _interleave(sweep_once, bare_once, repeats)
        per_run = over["a_median_s"] / runs
        steps = round(duration / load_scenario(scenario).timestep)
        doc["sweep_overhead"] = {
            **over,
            "overhead_pct_median": 100 * (over["ratio_median"] - 1),
            "run_loop_s_median": statistics.median(loops),
            "target_pct": 5.0,
        }
        doc["throughput"] = {
            "per_run_s": per_run,
            "runs_per_core_hour": 3600.0 / per_run,
            "controlled_steps_per_s_per_core": steps / per_run,
        }

        cli = [py, "-m", "quadmj.run", str(scenario), "--set", "duration=0.001", "--no-record"]
        bare = [py, "-c", "import mujoco"]
        _fresh(bare)
        start = _interleave(lambda: _fresh(cli), lambda: _fresh(bare), max(repeats, 5))
        doc["cli_startup"] = {**start, "target_ratio": 2.5}

        path2 = _sweep_file(d, scenario, duration, scaling_runs, "scaling")
        scale = _interleave(
            lambda: sweep_once(1, path2), lambda: sweep_once(2, path2), max(2, repeats - 1)
        )
        doc["scaling_2_jobs"] = {
            **scale,
            "speedup_median": scale["ratio_median"],
            "target_speedup": 1.8,
            "load_average": os.getloadavg(),
        }
    doc["batched"] = batched(args.batch_scenario.resolve(), bdur, sizes, repeats, not args.no_cull)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(doc, indent=1) + "\n")
    o, s, c, t = doc["sweep_overhead"], doc["scaling_2_jobs"], doc["cli_startup"], doc["throughput"]
    print(f"scenario {doc['scenario']}, {duration:g} s runs, {runs} runs x {repeats} repeats")
    print(
        f"sweep overhead per run: {o['overhead_pct_median']:+.1f} % "
        f"(spread {100 * (o['ratio_min'] - 1):+.1f} .. {100 * (o['ratio_max'] - 1):+.1f} %; "
        f"target <= 5 %)"
    )
    print(
        f"CLI 1 ms run vs import mujoco: {c['ratio_median']:.2f}x "
        f"({c['a_median_s']:.2f} s vs {c['b_median_s']:.2f} s; spread {c['ratio_min']:.2f}"
        f"-{c['ratio_max']:.2f}; target <= 2.5x)"
    )
    print(
        f"2 jobs vs 1 ({scaling_runs} runs): {s['speedup_median']:.2f}x "
        f"(spread {s['ratio_min']:.2f}-{s['ratio_max']:.2f}; target >= 1.8x; "
        f"load average {s['load_average'][0]:.1f})"
    )
    print(
        f"throughput, one core: {t['per_run_s']:.3f} s per run, "
        f"{t['runs_per_core_hour']:.0f} runs per core-hour, "
        f"{t['controlled_steps_per_s_per_core']:.0f} controlled steps/s"
    )
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
