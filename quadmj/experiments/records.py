"""What one run leaves: its record (a plain JSON-able dict), the fields a record must have, and
the fixed columns of a results table.

A record is what a worker returns for one run and what the journal stores::

    {"key": <run key>, "status": "pass" | "fail" | "refused" | "error", "passed": bool,
     "termination": str | None, "message": str, "metrics": {...}, "violations": [...],
     "wall_s": float, "startup_s": float | None, "recording": str | None,
     "series": {...}}  # series only when asked for (the bench's error-vs-time plot)

``error`` records are results of a run that did not finish (an exception, a worker lost more
often than the retries allow, a run past its time limit): the sweep exits 3 and a rerun retries
them.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

TIMING_COLUMNS: tuple[str, ...] = (
    "wall_s",
    "startup_s",
    "realtime_factor",
    "controller_step_us_mean",
    "controller_step_us_p99",
)
"""Columns that measure the machine, not the run: they differ between executors and repeats."""

FIXED_COLUMNS: tuple[str, ...] = (
    "run_id",
    "scenario",
    "seed",
    "status",
    "passed",
    "termination",
    "message",
    "wall_s",
    "startup_s",
    "recording",
)
"""Columns of every results table besides the axes and the metrics."""

RECORD_MODES = ("none", "failures", "all")
"""Which runs write a Rerun recording: none, the failed ones, all."""

_RECORD_FIELDS: Mapping[str, tuple[type, ...]] = {
    "key": (str,),
    "status": (str,),
    "passed": (bool,),
    "termination": (str, type(None)),
    "message": (str,),
    "metrics": (dict,),
    "violations": (list,),
    "wall_s": (int, float),
    "startup_s": (int, float, type(None)),
}
_MISSING = object()


def valid_record(rec: Any) -> bool:
    """A record has every field a row needs, of the right type (a journal line without them is
    dropped and its run done again)."""
    return isinstance(rec, dict) and all(
        isinstance(rec.get(k, _MISSING), types) for k, types in _RECORD_FIELDS.items()
    )


def unfinished_record(key: str, status: str, message: str, wall_s: float = 0.0) -> dict[str, Any]:
    """The record of a run that has no result: ``refused`` (its scenario does not validate) or
    ``error`` (it raised, its worker was lost too often, it ran past its time limit)."""
    return {
        "key": key,
        "status": status,
        "passed": False,
        "termination": None,
        "message": message,
        "metrics": {},
        "violations": [],
        "wall_s": wall_s,
        "startup_s": None,
        "recording": None,
    }
