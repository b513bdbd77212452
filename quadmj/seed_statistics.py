"""The ``statistics`` section of a scenario and its pure judgement over seeds (no run here).

:class:`Statistics` (seeds, success rate, statistic thresholds) and :func:`parse_statistics`,
which the scenario loader calls; :func:`statistic` (median, mean, min, max, pNN);
:class:`SeedRun`, the outcome of one seed; :func:`judge`, the statistic checks over the seeds.
Running the seeds and the verdict document are :mod:`quadmj.verdicts` (docs/scenarios.md).
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any

from quadmj import _checks
from quadmj.errors import ConfigError

__all__ = ["STATISTICS", "SeedRun", "Statistics", "judge", "parse_statistics", "statistic"]

STATISTICS = ("median", "mean", "min", "max", "pNN")
"""The statistics a ``statistics.thresholds`` entry may name (``pNN``: a percentile)."""

_PERCENTILE = re.compile(r"^p(\d+(?:\.\d+)?)$")
_SEEDS_MAX = 10_000


def _empty() -> Mapping[str, Any]:
    return MappingProxyType({})


@dataclass(frozen=True, slots=True)
class Statistics:
    """The ``statistics`` section of a scenario.

    Attributes:
      seeds: N, the number of seeds judged (0..N-1), >= 1.
      success_rate: the share of seeds that must pass, in [0, 1] (default 1: every seed).
      thresholds: metric -> statistic -> limit (a float, or a tuple for a vector metric).
    """

    seeds: int
    success_rate: float = 1.0
    thresholds: Mapping[str, Mapping[str, float | tuple[float, ...]]] = field(
        default_factory=_empty
    )


def _statistic_name(name: Any, key: str) -> str:
    if isinstance(name, str):
        if name in ("median", "mean", "min", "max"):
            return name
        m = _PERCENTILE.match(name)
        if m and 0.0 < float(m.group(1)) < 100.0:
            return name
    raise ConfigError(
        key,
        "unknown statistic; expected median, mean, min, max or pNN (a percentile, 0 < NN < 100)",
    )


def parse_statistics(section: Any, known_metrics: Sequence[str] | frozenset[str]) -> Statistics:
    """Validates a ``statistics`` mapping (keys are reported under ``statistics.``).

    Raises:
      ConfigError: seeds not an integer >= 1, success_rate outside [0, 1], an unknown key,
        metric or statistic, or a limit that is not a number or a list of numbers.
    """
    prefix = "statistics"
    sec = _checks.mapping(section, prefix)
    _checks.check_keys(sec, prefix, ("seeds", "success_rate", "thresholds"))
    if "seeds" not in sec:
        raise _checks.missing(f"{prefix}.seeds", "an integer >= 1 (seeds 0..N-1 are judged)")
    seeds = _checks.integer(sec["seeds"], f"{prefix}.seeds", lo=1)
    if seeds > _SEEDS_MAX:
        raise _checks.expected(f"{prefix}.seeds", f"an integer in [1, {_SEEDS_MAX}]", seeds)
    rate = sec.get("success_rate", 1.0)
    rate = _checks.number(rate, f"{prefix}.success_rate", lo=0.0, hi=1.0)
    thresholds: dict[str, Mapping[str, float | tuple[float, ...]]] = {}
    for metric, stats in _checks.mapping(sec.get("thresholds"), f"{prefix}.thresholds").items():
        mkey = _checks.join(f"{prefix}.thresholds", metric)
        if metric not in known_metrics:
            raise ConfigError(
                mkey, f"unknown metric; valid metrics: {', '.join(sorted(known_metrics))}"
            )
        stats = _checks.mapping(stats, mkey)
        if not stats:
            raise _checks.expected(mkey, "a mapping of statistic -> limit, e.g. {p95: 0.01}", stats)
        limits: dict[str, float | tuple[float, ...]] = {}
        for name, limit in stats.items():
            skey = _checks.join(mkey, name)
            name = _statistic_name(name, skey)
            if _checks.is_number(limit):
                limits[name] = float(limit)
            elif (
                isinstance(limit, list | tuple)
                and limit
                and all(_checks.is_number(v) for v in limit)
            ):
                limits[name] = tuple(float(v) for v in limit)
            else:
                raise _checks.expected(skey, "a number or a list of numbers", limit)
        thresholds[str(metric)] = MappingProxyType(limits)
    return Statistics(seeds=seeds, success_rate=rate, thresholds=MappingProxyType(thresholds))


# --------------------------------------------------------------------------------------------
# The statistics themselves
# --------------------------------------------------------------------------------------------


def statistic(name: str, values: Sequence[float]) -> float:
    """``median``, ``mean``, ``min``, ``max`` or ``pNN`` of a non-empty sequence of numbers."""
    import numpy as np

    v = np.asarray(values, dtype=float)
    if v.size == 0:
        raise ValueError("a statistic of no values")
    if name == "median":
        return float(np.median(v))
    if name == "mean":
        return float(np.mean(v))
    if name == "min":
        return float(np.min(v))
    if name == "max":
        return float(np.max(v))
    m = _PERCENTILE.match(name)
    if m is None:
        raise ValueError(f"unknown statistic {name!r}")
    return float(np.percentile(v, float(m.group(1))))


def _is_value(x: Any) -> bool:
    return isinstance(x, int | float) and not isinstance(x, bool) and math.isfinite(x)


def _statistic_of(name: str, values: Sequence[Any], width: int | None) -> Any:
    """The statistic of per-seed values (numbers, or lists of ``width`` numbers); None when a
    seed's value is missing or of the wrong kind."""
    if width is None:
        if not values or not all(_is_value(v) for v in values):
            return None
        return statistic(name, values)
    if not all(isinstance(v, list | tuple) and len(v) == width for v in values):
        return None
    out = []
    for i in range(width):
        column = [v[i] for v in values]
        out.append(statistic(name, column) if all(_is_value(x) for x in column) else None)
    return out


# --------------------------------------------------------------------------------------------
# One verdict over the seeds
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class SeedRun:
    """The outcome of one seed: whether it passed, its termination and its metrics."""

    seed: int
    passed: bool
    termination: str
    message: str
    metrics: Mapping[str, Any]
    violations: Sequence[Mapping[str, Any]] = ()
    wall_s: float = 0.0

    @classmethod
    def of(cls, result: Any) -> SeedRun:
        return cls(
            seed=result.scenario.seed,
            passed=bool(result.passed),
            termination=result.termination.value,
            message=result.message,
            metrics=dict(result.metrics),
            violations=list(result.violations),
            wall_s=float(getattr(result, "wall_s", 0.0)),
        )


def _check(metric: str, stat: str, values: Sequence[Any], limit: Any) -> dict[str, Any]:
    from quadmj.metrics import LOWER_BOUND_METRICS

    lower = metric in LOWER_BOUND_METRICS
    width = None
    if isinstance(limit, tuple):
        width = len(limit)
    elif values and isinstance(values[0], list | tuple):  # one number for every component
        width = len(values[0])
    value = _statistic_of(stat, values, width)
    limits = list(limit) if isinstance(limit, tuple) else limit
    if width is None:
        ok = value is not None and (value >= limit if lower else value <= limit)
    else:
        lims = limits if isinstance(limits, list) else [limits] * width
        ok = (
            isinstance(value, list)
            and len(lims) == width
            and all(
                v is not None and (v >= lim if lower else v <= lim)
                for v, lim in zip(value, lims, strict=True)
            )
        )
    return {
        "metric": metric,
        "statistic": stat,
        "value": value,
        "limit": limits,
        "bound": "min" if lower else "max",
        "passed": bool(ok),
    }


def judge(statistics: Statistics, runs: Sequence[SeedRun]) -> tuple[list[dict[str, Any]], int]:
    """The statistic checks over ``runs`` and the number of passing seeds."""
    checks = []
    for metric, stats in statistics.thresholds.items():
        values = [r.metrics.get(metric) for r in runs]
        for stat, limit in stats.items():
            checks.append(_check(metric, stat, values, limit))
    return checks, sum(r.passed for r in runs)
