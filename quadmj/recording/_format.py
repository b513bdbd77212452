"""Facts of the quadmj ``.rrd`` format shared by the writer, the reader, the blueprint and the
vehicle drawing: entity and property names, the timeline, and small encoding helpers."""

from __future__ import annotations

import functools
import re
import uuid
from collections.abc import Iterable
from typing import Any, Protocol, TypeGuard

import numpy as np
import pyarrow as pa
import rerun as rr
from rerun.chunk import Chunk

APPLICATION_ID = "quadmj"
"""Rerun application id of every quadmj recording (the viewer groups recordings by it)."""

TIMELINE = "sim_time"
"""Name of the duration timeline that carries ``Episode.t`` (int64 nanoseconds in the file)."""

POSE_RATE_HZ = 100.0
"""Rate of the 3D pose, thrust arrows and path polylines. Scalar series stay at full rate."""

MARKERS_ENTITY = "markers"
"""Entity of the review markers (one ``rr.TextLog`` row per instant, see ``review``)."""

_LAYOUT_PROPERTY = "layout"
_THRUST_PROPERTY = "thrust_arrows"
_LAYOUT_FORMAT = "quadmj.recording/1"
_RESERVED_PREFIXES = ("world/", "derived/", "__")
_SCALARS_COLUMN = "Scalars:scalars"
_NAMESPACE = uuid.UUID("6c1f3b0e-2a51-4c5e-9d43-7b0d6f1a9e21")


def _nanoseconds(t: np.ndarray) -> np.ndarray:
    # rr.TimeColumn truncates float seconds (t * 1e9 -> int); round to the nearest ns instead.
    return np.rint(t * 1e9).astype(np.int64).astype("timedelta64[ns]")


@functools.cache
def _scalars_descriptor() -> rr.ComponentDescriptor:
    """The descriptor of ``rr.Scalars``' one component, as ``rr.Scalars.columns`` gives it."""
    (column,) = rr.Scalars.columns(scalars=np.zeros(1))
    return column.component_descriptor()


@functools.lru_cache(maxsize=64)
def _list_offsets(rows: int, width: int) -> np.ndarray:
    offsets = np.arange(0, (rows + 1) * width, width, dtype=np.int32)
    offsets.flags.writeable = False
    return offsets


def scalar_column(values: np.ndarray) -> rr.ComponentColumn:
    """The ``Scalars:scalars`` column of ``values`` (rows, width): one row of ``width`` scalars
    per row, the same Arrow array as ``rr.Scalars.columns(scalars=values.reshape(-1))
    .partition([width] * rows)``.

    Built directly (a zero-copy float64 array of the values, cached int32 offsets and the cached
    descriptor): rerun's generic path converts and validates the values in Python on every call,
    which cost more than sending them (2-3 us per physics step over a run's ~50 entities).
    ``values`` is copied only when it is not C-contiguous float64 (a column slice of the run's
    row buffer is not).
    """
    rows, width = values.shape
    flat = pa.array(np.ascontiguousarray(values, dtype=np.float64).reshape(-1), type=pa.float64())
    return rr.ComponentColumn(
        _scalars_descriptor(),
        rr.components.ScalarBatch(flat),
        offsets=_list_offsets(rows, width),
    )


class ColumnSender(Protocol):
    """What the writers send columns to: a ``rr.RecordingStream`` or a :class:`ChunkBatch`."""

    def send_columns(
        self, entity_path: str, indexes: Iterable[Any], columns: Iterable[Any]
    ) -> None: ...


class ChunkBatch:
    """``send_columns`` calls collected as chunks and sent to ``rec`` in one ``send_chunks``.

    Each ``send_columns`` wakes Rerun's batcher thread: a chunk of rows of a run's ~55 entities
    sent one call at a time cost the run's thread about 0.4 us per physics step in system calls
    (futex wake-ups). The chunks are the ones ``send_columns`` would make
    (``rr.chunk.Chunk.from_columns`` mirrors it), in the same order.
    """

    def __init__(self, rec: rr.RecordingStream) -> None:
        self.rec = rec
        self.chunks: list[Chunk] = []

    def send_columns(
        self, entity_path: str, indexes: Iterable[Any], columns: Iterable[Any]
    ) -> None:
        self.chunks.append(Chunk.from_columns(entity_path, indexes=indexes, columns=columns))

    def send(self) -> None:
        """Sends the collected chunks (raises RuntimeError when the stream cannot take them)."""
        if self.chunks:
            chunks, self.chunks = self.chunks, []
            self.rec.send_chunks(chunks)


def _is_number(value: Any) -> TypeGuard[float]:
    return isinstance(value, int | float | np.integer | np.floating) and not isinstance(value, bool)


def _arrow_scalar(value: bool | int | float | str) -> pa.Array:
    """A one-element Arrow array of the value's own type.

    Passing Arrow arrays to ``rr.AnyValues`` bypasses its process-wide type registry, which
    otherwise fixes the type of a field name at its first use and silently drops later values of
    another type (e.g. ``value=0.001`` after ``value=7``).
    """
    if isinstance(value, bool):
        return pa.array([value], type=pa.bool_())
    if isinstance(value, int):
        return pa.array([value], type=pa.int64())
    if isinstance(value, float):
        return pa.array([value], type=pa.float64())
    return pa.array([value], type=pa.string())


def _safe_name(name: str) -> str:
    cleaned = re.sub(r"[^A-Za-z0-9_.\-]", "_", name)
    return cleaned or "_"


def _unique(name: str, used: set[str]) -> str:
    candidate, i = name, 1
    while candidate in used:
        i += 1
        candidate = f"{name}_{i}"
    used.add(candidate)
    return candidate
