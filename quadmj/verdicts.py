"""Verdicts over seeds: a scenario judged on its seeds 0..N-1 as one verdict.

A scenario with a ``statistics`` section (docs/scenarios.md)::

    statistics:
      seeds: 20               # judged on seeds 0..19, one run each (deterministic)
      success_rate: 0.9       # at least 90 % of the seeds meet every threshold and complete
      thresholds:             # limits on a statistic of a metric across the seeds
        position_error_max_m: {p95: 0.0008, median: 0.0006}

is run once per seed ``0..N-1`` (the scenario with ``seed: i``, everything else unchanged). Each
seed *passes* as a single run would: it completes and meets every entry of ``thresholds``. The
verdict passes when the share of passing seeds is at least ``success_rate`` **and** every
statistic threshold holds. The success rate is reported with its Wilson 95 % interval; the
verdict compares the observed share (not a bound of the interval) with ``success_rate``, so it
is exactly "k of N seeds passed", reproducible run after run.

Statistics: ``median``, ``mean``, ``min``, ``max`` and ``pNN`` (the NN-th percentile, ``0 < NN <
100``, e.g. ``p95`` or ``p99.5``; numpy's default linear interpolation). A limit is an upper
bound, except for the metrics of :data:`quadmj.metrics.LOWER_BOUND_METRICS`, as for ordinary
thresholds; a vector metric takes a list (one limit per component) or one number for all. A
statistic over a seed whose value is missing (null, e.g. a run that never settled) is undefined,
and an undefined statistic fails its threshold.

The scenario's own ``seed`` is the *primary* seed: its run is the one recorded (``.rrd``) and
its metrics are the top-level ``metrics`` of ``metrics.json`` (so stored baselines of the
primary seed stay comparable); if it is not among 0..N-1 it runs once more, uncounted. The
document gains a ``statistics`` object with the per-seed values and the statistics
(:meth:`SeedsResult.to_json`).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from quadmj.seed_statistics import (
    STATISTICS,
    SeedRun,
    Statistics,
    judge,
    parse_statistics,
    statistic,
)

__all__ = [
    "STATISTICS",
    "SeedRun",
    "SeedsResult",
    "Statistics",
    "judge",
    "parse_statistics",
    "run_seeds",
    "statistic",
]


def _wilson(k: int, n: int) -> tuple[float, float]:
    from quadmj.experiments.statistics import wilson

    interval = wilson(k, n)
    assert interval is not None  # n >= 1 always
    return interval


@dataclass
class SeedsResult:
    """The verdict of a ``statistics`` scenario over its seeds 0..N-1.

    Attributes:
      scenario: the scenario (its ``seed`` is the primary seed).
      primary: the full :class:`quadmj.simulate.Result` of the primary seed (recorded).
      runs: one :class:`SeedRun` per seed 0..N-1.
      checks: the statistic checks (metric, statistic, value, limit, bound, passed).
      passes: how many seeds passed.
    """

    scenario: Any
    primary: Any
    runs: list[SeedRun]
    checks: list[dict[str, Any]]
    passes: int

    @property
    def statistics(self) -> Statistics:
        stats = self.scenario.statistics
        assert stats is not None
        return stats

    @property
    def n(self) -> int:
        return len(self.runs)

    @property
    def success_rate(self) -> float:
        return self.passes / self.n

    @property
    def interval(self) -> tuple[float, float]:
        return _wilson(self.passes, self.n)

    @property
    def rate_passed(self) -> bool:
        # k / N >= p, compared as integers where possible (0.7 * 10 is 7.000000000000001)
        return self.passes >= self.statistics.success_rate * self.n - 1e-9

    @property
    def violations(self) -> list[dict[str, Any]]:
        return [c for c in self.checks if not c["passed"]]

    @property
    def passed(self) -> bool:
        return self.rate_passed and not self.violations

    @property
    def exit_code(self) -> int:
        return 0 if self.passed else 1

    # What a single run's Result offers, for the table and the reports.
    @property
    def metrics(self) -> dict[str, Any]:
        return self.primary.metrics

    @property
    def termination(self) -> Any:
        return self.primary.termination

    @property
    def wall_s(self) -> float:
        """Wall time of every seed's run loop [s]."""
        return sum(r.wall_s for r in self.runs)

    def rate_text(self) -> str:
        lo, hi = self.interval
        return (
            f"{self.passes} of {self.n} seeds passed: {self.success_rate:.2f} "
            f"[95 % CI {lo:.2f}, {hi:.2f}], required >= {self.statistics.success_rate:g}"
        )

    @property
    def message(self) -> str:
        failed = [r for r in self.runs if not r.passed]
        text = self.rate_text()
        if failed:
            shown = ", ".join(f"{r.seed} ({_seed_reason(r)})" for r in failed[:8])
            text += f"; failing seeds: {shown}" + (" ..." if len(failed) > 8 else "")
        return text

    def to_json(self) -> dict[str, Any]:
        """The primary seed's document, with ``passed`` the verdict over the seeds and a
        ``statistics`` object: seeds, success rate (Wilson interval), the statistic checks and
        every seed's outcome and judged metric values."""
        doc = self.primary.to_json()
        stats = self.statistics
        judged = list(dict.fromkeys([*self.scenario.thresholds, *stats.thresholds]))
        lo, hi = self.interval
        doc["passed"] = self.passed
        doc["statistics"] = {
            "seeds": self.n,
            "primary_seed": self.scenario.seed,
            "passed": self.passed,
            "success_rate": {
                "passed_seeds": self.passes,
                "value": self.success_rate,
                "wilson_95": [lo, hi],
                "required": stats.success_rate,
                "passed": self.rate_passed,
            },
            "checks": self.checks,
            "violations": self.violations,
            "per_seed": [
                {
                    "seed": r.seed,
                    "passed": r.passed,
                    "termination": r.termination,
                    "violations": [v["metric"] for v in r.violations],
                    "metrics": {k: r.metrics.get(k) for k in judged},
                }
                for r in self.runs
            ],
        }
        return doc


def _seed_reason(run: SeedRun) -> str:
    if run.termination != "completed":
        return run.termination
    return ", ".join(v["metric"] for v in run.violations) or "failed"


def _worker_init() -> None:
    """Pool initializer: Ctrl-C is the parent's (it stops the pool); import the run once."""
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    import quadmj.simulate  # noqa: F401


def _seed_outcome(task: tuple[dict[str, Any], str, str, int]) -> SeedRun:
    """One seed in a worker process: the scenario rebuilt from its resolved document."""
    from pathlib import Path

    from quadmj.scenario import load_scenario_dict
    from quadmj.simulate import run

    doc, source, base_dir, seed = task
    scenario = load_scenario_dict({**doc, "seed": seed}, source, Path(base_dir))
    return SeedRun.of(run(scenario, progress=False, keep_episode=False))


def _seeds_outcomes(task: tuple[dict[str, Any], str, str, tuple[int, ...]]) -> list[SeedRun]:
    """A group of seeds in a worker process, advanced together (quadmj.batch)."""
    from pathlib import Path

    from quadmj.scenario import load_scenario_dict

    doc, source, base_dir, seeds = task
    scenarios = [load_scenario_dict({**doc, "seed": s}, source, Path(base_dir)) for s in seeds]
    return _batched(scenarios, None)


def _batched(scenarios: list[Any], interrupt: Callable[[], int | None] | None) -> list[SeedRun]:
    from quadmj.batch import run_batch

    results = run_batch(scenarios, batch=len(scenarios), interrupt=interrupt, lockstep=False)
    return [SeedRun.of(r) for r in results]


def seed_groups(seeds: list[int], batch: int) -> list[list[int]]:
    """The seeds in groups advanced together: as few groups of at most ``batch`` as it takes,
    of even sizes; a group under :data:`quadmj.batch.ROUTE_MIN_GROUP` seeds is split into
    single seeds (it would gain nothing). ``batch`` 1: every seed alone."""
    from quadmj.batch import ROUTE_MIN_GROUP

    n = -(-len(seeds) // batch) if seeds else 0
    out: list[list[int]] = []
    for g in range(n):
        group = seeds[g * len(seeds) // n : (g + 1) * len(seeds) // n]
        out.extend([group] if len(group) >= ROUTE_MIN_GROUP else [[s] for s in group])
    return out


def _group_outcomes(task: tuple[dict[str, Any], str, str, tuple[int, ...]]) -> list[SeedRun]:
    """One group of :func:`seed_groups` in a worker process (one seed: the single path)."""
    doc, source, base_dir, seeds = task
    if len(seeds) == 1:
        return [_seed_outcome((doc, source, base_dir, seeds[0]))]
    return _seeds_outcomes(task)


def run_seeds(
    scenario: Any,
    run_seed: Callable[[Any, Callable[[Any], dict[str, Any]] | None], Any],
    interrupt: Callable[[], int | None] | None = None,
    jobs: int = 1,
    batch: int = 1,
) -> SeedsResult:
    """Runs a ``statistics`` scenario on seeds 0..N-1 and judges it.

    Args:
      scenario: a scenario with ``statistics`` (its ``seed`` is the primary seed).
      run_seed: ``run_seed(single_seed_scenario, document) -> Result`` runs one seed.
        ``document`` is None for every seed but the primary one, which runs last and is the one
        to record: then ``document(result)`` is the ``metrics.json`` document to write (the
        verdict over all the seeds, :meth:`SeedsResult.to_json`).
      interrupt: polled between seeds; a signal number stops with
        :class:`quadmj.outputs.RunInterrupted`.
      jobs: > 1: the other seeds run in that many worker processes (spawned; the scenario is
        rebuilt from ``to_dict()``, so a controller must be importable by name there: a built-in
        or an entry point) while this process runs the primary seed. The outcomes are the same.
      batch: seeds advanced together in one process (:func:`seed_groups`; quadmj.batch), the
        primary seed aside; 1: each alone. The outcomes are the same for any value.
    """
    stats = scenario.statistics
    if stats is None:
        raise ValueError(f"{scenario.name}: the scenario has no statistics section")
    single = dataclasses.replace(scenario, statistics=None)
    others = [seed for seed in range(stats.seeds) if seed != scenario.seed]
    outcomes: dict[int, SeedRun] = {}

    def stop_if_asked() -> None:
        if interrupt is not None and (signum := interrupt()):
            from quadmj.outputs import RunInterrupted

            raise RunInterrupted(signum)

    def verdict(primary: Any) -> SeedsResult:
        if pending is not None:  # the workers' seeds, run while this process ran the primary
            while not pending.ready():
                pending.wait(0.2)
                stop_if_asked()
            flat = [run for got in pending.get() for run in got]
            outcomes.update(zip([s for g in groups for s in g], flat, strict=True))
        runs = dict(outcomes)
        if scenario.seed < stats.seeds:
            runs[scenario.seed] = SeedRun.of(primary)
        ordered = [runs[s] for s in range(stats.seeds)]
        checks, passes = judge(stats, ordered)
        return SeedsResult(scenario, primary, ordered, checks, passes)

    pending = None
    pool = None
    groups = seed_groups(others, batch)
    if jobs > 1 and len(others) > 1:
        import multiprocessing as mp

        path = single.source_path
        tasks = [(single.to_dict(), path.name, str(path.parent), tuple(g)) for g in groups]
        pool = mp.get_context("spawn").Pool(min(jobs, len(tasks)), initializer=_worker_init)
    try:
        if pool is not None:
            pending = pool.map_async(_group_outcomes, tasks, chunksize=1)
        else:
            for group in groups:
                stop_if_asked()
                if len(group) == 1:  # the single path, exactly
                    one = run_seed(dataclasses.replace(single, seed=group[0]), None)
                    outcomes[group[0]] = SeedRun.of(one)
                    continue
                scenarios = [dataclasses.replace(single, seed=seed) for seed in group]
                outcomes.update(zip(group, _batched(scenarios, interrupt), strict=True))
        stop_if_asked()
        primary = run_seed(single, lambda r: verdict(r).to_json())
        return verdict(primary)
    finally:
        if pool is not None:
            pool.terminate()
            pool.join()
