"""Statistics of a sweep's cells: the Wilson score interval of a success rate, percentiles, and
:func:`summarize` (per cell: success rate, terminations, each metric's median, p5 and p95)."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

from quadmj.experiments._format import is_num
from quadmj.experiments.records import FIXED_COLUMNS

WILSON_Z = 1.959963984540054  # the 97.5 % quantile of the standard normal: a 95 % interval


def wilson(k: int, n: int, z: float = WILSON_Z) -> tuple[float, float] | None:
    """The Wilson score interval of a success rate k/n (95 % by default); None for n = 0."""
    if n <= 0:
        return None
    p = k / n
    denom = 1.0 + z * z / n
    centre = (p + z * z / (2 * n)) / denom
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / denom
    lo = 0.0 if k == 0 else max(0.0, centre - half)  # exact ends: rounding leaves 3e-18
    hi = 1.0 if k == n else min(1.0, centre + half)
    return (lo, hi)


def percentiles(values: Sequence[float]) -> dict[str, float | int | None]:
    """The count, median, p5 and p95 of the finite values (None each when there is none)."""
    import numpy as np

    v = np.asarray([x for x in values if x is not None and math.isfinite(x)], dtype=float)
    if v.size == 0:
        return {"n": 0, "median": None, "p5": None, "p95": None}
    p5, med, p95 = np.percentile(v, [5, 50, 95])
    return {"n": int(v.size), "median": float(med), "p5": float(p5), "p95": float(p95)}


def summarize(rows: Sequence[Mapping[str, Any]], axis_keys: Sequence[str]) -> list[dict]:
    """Per cell (scenario x axis point, over its seeds): success rate with its Wilson 95 %
    interval, the terminations, and every numeric metric's median, p5 and p95."""
    groups: dict[tuple, list[Mapping[str, Any]]] = {}
    for row in rows:
        groups.setdefault((row["scenario"], *(row.get(k) for k in axis_keys)), []).append(row)
    skip = set(FIXED_COLUMNS) | set(axis_keys)
    cells = []
    for gk, grp in groups.items():
        n = len(grp)
        k = sum(1 for r in grp if r["passed"])
        lo_hi = wilson(k, n)
        terms: dict[str, int] = {}
        for r in grp:
            t = r["termination"] or "refused"
            terms[t] = terms.get(t, 0) + 1
        metrics: dict[str, Any] = {}
        names: dict[str, None] = {}
        for r in grp:
            for c, v in r.items():
                if c not in skip and (v is None or (is_num(v))):
                    names.setdefault(c, None)
        for c in names:
            metrics[c] = percentiles([float(r[c]) for r in grp if is_num(r.get(c))])
        cells.append(
            {
                "scenario": gk[0],
                "axes": dict(zip(axis_keys, gk[1:], strict=True)),
                "runs": n,
                "passed": k,
                "success_rate": k / n,
                "wilson95": list(lo_hi) if lo_hi else None,
                "terminations": terms,
                "metrics": metrics,
            }
        )
    return cells
