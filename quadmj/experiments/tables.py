"""The results table: one flat row per run (the axes, the record, every metric; a vector metric
one column per component), as a pyarrow Table written to ``results.parquet`` and ``results.csv``."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

from quadmj.experiments._format import atomic_write

if TYPE_CHECKING:
    from quadmj.experiments.plan import RunSpec

_COMPONENTS = {"_xyz": ("_x", "_y", "_z"), "_rpy": ("_roll", "_pitch", "_yaw")}


def metric_columns(name: str, value: Any) -> list[tuple[str, Any]]:
    """A metric as (column, value) pairs: a vector metric gives one column per component.

    ``position_error_max_m_xyz`` -> ``position_error_max_m_x``, ``_y``, ``_z``;
    ``attitude_error_max_rad_rpy`` -> ``..._rad_roll``, ``_pitch``, ``_yaw``; other vectors
    get ``_0``, ``_1``, ...
    """
    if not isinstance(value, list | tuple):
        return [(name, value)]
    for suffix, parts in _COMPONENTS.items():
        if name.endswith(suffix) and len(value) == len(parts):
            stem = name[: -len(suffix)]
            return [(stem + p, v) for p, v in zip(parts, value, strict=True)]
    return [(f"{name}_{i}", v) for i, v in enumerate(value)]


def table_rows(runs: Sequence[RunSpec], records: Sequence[Mapping[str, Any]]) -> list[dict]:
    """One flat row per run: run_id, scenario, the axes, seed, status, ..., every metric."""
    rows = []
    for r, rec in zip(runs, records, strict=True):
        row: dict[str, Any] = {
            "run_id": r.run_id,
            "scenario": r.scenario.name if r.scenario is not None else r.file.stem,
        }
        row.update(r.axes)
        row.update(
            {
                "seed": r.scenario.seed if r.scenario is not None else None,
                "status": rec["status"],
                "passed": bool(rec["passed"]),
                "termination": rec["termination"],
                "message": rec["message"],
                "wall_s": rec["wall_s"],
                "startup_s": rec["startup_s"],
                "recording": rec.get("recording"),
            }
        )
        for name, value in rec["metrics"].items():
            row.update(metric_columns(name, value))
        rows.append(row)
    return rows


def _column(values: list[Any]):
    import pyarrow as pa

    present = [v for v in values if v is not None]
    if present and all(isinstance(v, bool) for v in present):
        return pa.array(values, type=pa.bool_())
    if present and all(isinstance(v, int) and not isinstance(v, bool) for v in present):
        return pa.array(values, type=pa.int64())
    if present and all(isinstance(v, int | float) and not isinstance(v, bool) for v in present):
        return pa.array([None if v is None else float(v) for v in values], type=pa.float64())
    if not present:
        return pa.array(values, type=pa.null())
    return pa.array([None if v is None else str(v) for v in values], type=pa.string())


def to_table(rows: Sequence[Mapping[str, Any]]):
    """The rows as a pyarrow Table (columns in first-seen order, missing values null)."""
    import pyarrow as pa

    names: dict[str, None] = {}
    for row in rows:
        for k in row:
            names.setdefault(k, None)
    return pa.table({n: _column([row.get(n) for row in rows]) for n in names})


def write_table(table, out: Path) -> list[Path]:
    """``results.parquet`` and ``results.csv``, each written to a temporary name and renamed."""
    import pyarrow.csv as pacsv
    import pyarrow.parquet as pq

    out.mkdir(parents=True, exist_ok=True)
    pq_path, csv_path = out / "results.parquet", out / "results.csv"
    atomic_write(pq_path, lambda p: pq.write_table(table, p))
    # null columns have no CSV form: write them as empty strings
    import pyarrow as pa

    csv_table = table
    for i, f in enumerate(table.schema):
        if pa.types.is_null(f.type):
            csv_table = csv_table.set_column(i, f.name, pa.array([None] * len(table), pa.string()))
    atomic_write(csv_path, lambda p: pacsv.write_csv(csv_table, p))
    return [pq_path, csv_path]
