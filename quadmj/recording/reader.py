"""Reading a quadmj ``.rrd`` back into an :class:`~quadmj.episode.Episode` (or just its meta)."""

from __future__ import annotations

import json
import warnings
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
from rerun.chunk import RrdReader

from quadmj.episode import Episode
from quadmj.recording._format import _LAYOUT_PROPERTY, _SCALARS_COLUMN, TIMELINE


def read_recording(path: Path) -> Episode:
    """Load a recording written by :func:`write_recording` back into an :class:`Episode`.

    ``t`` comes from the ``sim_time`` timeline (int64 ns / 1e9, within 1e-9 s of the original);
    every scalar entity except ``derived/...`` becomes a float64 series, bit-exact, with its
    original shape; ``meta`` is rebuilt from the recording properties (tuples come back as
    lists, numpy scalars as Python numbers) and ``name`` from the recording name.

    Raises:
      FileNotFoundError: ``path`` does not exist.
      ValueError: the file is not a readable Rerun recording or its series are inconsistent.
    """
    path = Path(path)
    chunks = _recording_chunks(path, properties_only=False)
    name, meta, layout = _decode_properties(path, chunks)

    pieces: dict[str, list[tuple[np.ndarray, np.ndarray]]] = {}
    for chunk in chunks:
        entity = chunk.entity_path.lstrip("/")
        if chunk.is_static or entity.startswith(("__properties", "derived/", "world/")):
            continue
        batch = chunk.to_record_batch()
        if _SCALARS_COLUMN not in batch.schema.names or TIMELINE not in batch.schema.names:
            continue
        ns = batch.column(TIMELINE).cast(pa.int64()).to_numpy(zero_copy_only=False)
        try:
            values = _list_values(batch.column(_SCALARS_COLUMN), len(batch))
        except ValueError as exc:
            raise ValueError(f"{path}: entity {entity}: {exc}") from exc
        pieces.setdefault(entity, []).append((ns, values))

    shapes: Mapping[str, list[int]] = layout.get("series", {})
    t_ns: np.ndarray | None = None
    series: dict[str, np.ndarray] = {}
    for entity, parts in pieces.items():
        if len({p[1].shape[1] for p in parts}) != 1:
            raise ValueError(f"{path}: entity {entity} changes width between chunks")
        ns = np.concatenate([p[0] for p in parts])
        values = np.concatenate([p[1] for p in parts])
        order = np.argsort(ns, kind="stable")
        ns, values = ns[order], values[order]
        if t_ns is None:
            t_ns = ns
        elif not np.array_equal(ns, t_ns):
            raise ValueError(f"{path}: entity {entity} is not sampled on the common time grid")
        shape = shapes.get(entity)
        if shape is None:
            shape = [] if values.shape[1] == 1 else [values.shape[1]]
        series[entity] = values.reshape((values.shape[0], *shape))

    if t_ns is None:  # an empty episode: restore its (empty) series from the layout
        t_ns = np.zeros(0, dtype=np.int64)
        series = {k: np.zeros((0, *shape)) for k, shape in shapes.items()}
    t = t_ns.astype(np.float64) / 1e9
    order_ = [k for k in shapes if k in series]
    series = {k: series[k] for k in order_ + [k for k in series if k not in order_]}
    return Episode(name=name, t=t, series=series, meta=meta)


def read_recording_meta(path: Path) -> dict[str, Any]:
    """Only ``meta`` of a recording (the properties), without decoding the series.

    Much faster than :func:`read_recording` for large files (milliseconds): it reads the file's
    chunk manifest and loads just the property chunks.

    Raises:
      FileNotFoundError, ValueError: as :func:`read_recording`.
    """
    path = Path(path)
    _, meta, _ = _decode_properties(path, _recording_chunks(path, properties_only=True))
    return meta


def _recording_chunks(path: Path, *, properties_only: bool) -> list[Any]:
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no such file")
    with warnings.catch_warnings():
        # e.g. "RRD file has no footer/manifest": we fall back ourselves, or fail with one line.
        warnings.simplefilter("ignore")
        try:
            reader = RrdReader(path)
            stores = reader.recordings()
            if not stores:
                raise ValueError("the file holds no recording")
            if properties_only:
                try:
                    stream = reader.store(store=stores[0]).stream()
                except ValueError:  # no footer/manifest: read the whole file
                    stream = reader.stream(store=stores[0])
                return list(stream.filter(content="/__properties/**"))
            return list(reader.stream(store=stores[0]))
        except Exception as exc:  # rerun raises its own error types for foreign/corrupt files
            raise ValueError(f"{path}: not a readable Rerun recording ({exc})") from exc


def _decode_properties(
    path: Path, chunks: Iterable[Any]
) -> tuple[str, dict[str, Any], dict[str, Any]]:
    name = path.name.removesuffix(".rrd")
    properties: dict[str, dict[str, Any]] = {}
    for chunk in chunks:
        entity = chunk.entity_path.lstrip("/")
        if entity != "__properties" and not entity.startswith("__properties/"):
            continue
        batch = chunk.to_record_batch()
        if entity == "__properties":
            if "RecordingInfo:name" in batch.schema.names:
                name = str(_first_value(batch.column("RecordingInfo:name")))
            continue
        prop = properties.setdefault(entity.removeprefix("__properties/"), {})
        for field in batch.schema.names:
            if not field.startswith("rerun."):
                prop[field] = _first_value(batch.column(field))
    layout = _parse_layout(properties.pop(_LAYOUT_PROPERTY, None))
    try:
        meta = _decode_meta(properties, layout)
    except (KeyError, TypeError, ValueError) as exc:
        raise ValueError(f"{path}: malformed recording properties ({exc})") from exc
    return name, meta, layout


def _first_value(column: pa.ChunkedArray | pa.Array) -> Any:
    """Property components are one row holding a one-element list."""
    cell = column[0]
    value = cell.as_py() if hasattr(cell, "as_py") else cell
    if isinstance(value, list) and len(value) == 1:
        return value[0]
    return value


def _list_values(column: pa.Array | pa.ChunkedArray, rows: int) -> np.ndarray:
    if isinstance(column, pa.ChunkedArray):
        column = column.combine_chunks()
    offsets = column.offsets.to_numpy()
    if column.null_count:
        raise ValueError("scalar column has missing rows")
    lengths = np.diff(offsets)
    width = int(lengths[0]) if rows else 0
    if rows and np.any(lengths != width):
        raise ValueError("scalar rows of unequal width")
    flat = column.flatten().to_numpy(zero_copy_only=False).astype(np.float64, copy=False)
    return flat.reshape(rows, width)


def _parse_layout(prop: Mapping[str, Any] | None) -> dict[str, Any]:
    if not prop or "json" not in prop:
        return {}
    try:
        layout = json.loads(prop["json"])
    except (TypeError, ValueError):
        return {}
    return layout if isinstance(layout, dict) else {}


def _decode_meta(properties: Mapping[str, Mapping[str, Any]], layout: Mapping[str, Any]) -> dict:
    encodings: Mapping[str, list[str]] = layout.get("meta", {})
    meta: dict[str, Any] = {}
    for prop_name, fields in properties.items():
        if prop_name in encodings:
            key, kind = encodings[prop_name]
        elif layout:
            continue  # written by quadmj but not part of meta (e.g. thrust_arrows)
        else:
            key = prop_name
            kind = (
                "json"
                if set(fields) == {"json"}
                else "value"
                if set(fields) == {"value"}
                else "fields"
            )
        if kind == "json":
            meta[key] = json.loads(fields["json"])
        elif kind == "value":
            meta[key] = fields["value"]
        else:
            meta[key] = dict(fields)
    order = layout.get("meta_order")
    if order:
        meta = {k: meta[k] for k in order if k in meta} | {
            k: v for k, v in meta.items() if k not in order
        }
    return meta
