"""Writing an :class:`~quadmj.episode.Episode` to a Rerun ``.rrd`` file (see the package doc)."""

from __future__ import annotations

import json
import os
import re
import uuid
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import mujoco
import numpy as np
import rerun as rr

from quadmj import __version__
from quadmj.episode import Episode
from quadmj.recording._format import (
    _LAYOUT_FORMAT,
    _LAYOUT_PROPERTY,
    _NAMESPACE,
    _RESERVED_PREFIXES,
    _THRUST_PROPERTY,
    APPLICATION_ID,
    TIMELINE,
    _arrow_scalar,
    _nanoseconds,
    _safe_name,
    _unique,
)
from quadmj.recording.blueprint import build_blueprint, shapes_of
from quadmj.recording.review import ReviewWriter
from quadmj.recording.style import series_lines
from quadmj.recording.vehicle import _send_scene, _Vehicle


def recording_id_for(name: str, seed: Any) -> str:
    """The deterministic Rerun recording id of a run: a UUID5 of scenario name and seed.

    Two runs of the same scenario and seed get the same id, so the viewer treats their files as
    the same recording (it merges them when both are opened at once).
    """
    return str(uuid.uuid5(_NAMESPACE, f"{name}\x00{seed!r}"))


def write_recording(
    path: Path,
    episode: Episode,
    model: mujoco.MjModel | None = None,
    *,
    recording_id: str | None = None,
) -> None:
    """Write ``episode`` to a Rerun ``.rrd`` file with a default blueprint.

    The file is written next to ``path`` under a temporary name and renamed into place when
    complete, so ``path`` is either the old file or a complete new one. Works for any number of
    rows, including an early-stopped run with one row and an empty episode (metadata only).

    Args:
      path: destination, conventionally ``runs/<scenario>.rrd``. Parent directories are created.
      episode: the run. Every series must be float-convertible with ``len(episode)`` rows.
      model: the compiled model the run used. With it, the vehicle (the body with a free joint)
        is drawn from its own geoms and thrust arrows are placed at its rotor sites; without it
        only the body axes are drawn.
      recording_id: override of the deterministic id from :func:`recording_id_for`.

    Raises:
      ValueError: a series has the wrong number of rows, is not numeric, or uses a reserved key.
      RuntimeError: Rerun logging is disabled (``RERUN=off`` in the environment).
    """
    path = Path(path)
    t = np.asarray(episode.t, dtype=np.float64).reshape(-1)
    n = t.shape[0]
    series = _validated_series(episode, n)
    meta = dict(episode.meta)

    if recording_id is None:
        seed = meta.get("seed")
        if seed is None and isinstance(meta.get("scenario"), Mapping):
            seed = meta["scenario"].get("seed")
        recording_id = recording_id_for(episode.name, seed)

    rec = rr.RecordingStream(APPLICATION_ID, recording_id=recording_id)
    if not rr.is_enabled(rec):
        raise RuntimeError(
            f"cannot write {path}: Rerun logging is disabled (RERUN={os.environ.get('RERUN')!r})"
        )

    path.parent.mkdir(parents=True, exist_ok=True)
    partial = path.with_name(path.name + ".partial")
    vehicle = _Vehicle.from_model(model) if model is not None else None
    shapes = shapes_of(series) if n else {}
    blueprint = build_blueprint(episode.name, shapes, meta)
    review = ReviewWriter(episode.name, shapes, meta)
    try:
        rec.save(partial, default_blueprint=blueprint)
        rec.send_recording_name(episode.name)
        _send_properties(rec, meta, series)
        if n:
            times = rr.TimeColumn(TIMELINE, duration=_nanoseconds(t))
            _send_scalar_series(rec, times, series)
            review.open(rec)
            review.add(rec, 0, t, series)
            review.close(rec, meta)
        _send_scene(rec, t, series, vehicle)
        rec.flush()
    except BaseException:
        rec.disconnect()
        partial.unlink(missing_ok=True)
        raise
    rec.disconnect()  # flushes and closes the file (with its footer)
    os.replace(partial, path)


def _validated_series(episode: Episode, n: int) -> dict[str, np.ndarray]:
    out: dict[str, np.ndarray] = {}
    for key, value in episode.series.items():
        if not key or key.startswith("/") or key.startswith(_RESERVED_PREFIXES):
            raise ValueError(f"series key {key!r} is reserved or not a relative entity path")
        arr = np.asarray(value)
        if arr.dtype.kind not in "biuf":
            raise ValueError(f"series {key!r} has non-numeric dtype {arr.dtype}")
        arr = arr.astype(np.float64, copy=False)
        if arr.ndim == 0 or arr.shape[0] != n:
            raise ValueError(f"series {key!r} has shape {arr.shape}, expected {n} rows")
        out[key] = arr
    return out


def _send_scalar_series(
    rec: rr.RecordingStream, times: rr.TimeColumn, series: Mapping[str, np.ndarray]
) -> None:
    for key, arr in series.items():
        flat = arr.reshape(arr.shape[0], -1)
        rec.log(key, series_lines(key, flat.shape[1]), static=True)
        rec.send_columns(key, indexes=[times], columns=_scalar_columns(flat))


def _scalar_columns(flat: np.ndarray) -> Any:
    n, k = flat.shape
    return rr.Scalars.columns(scalars=np.ascontiguousarray(flat).reshape(-1)).partition(
        np.full(n, k, dtype=np.int64)
    )


# --- properties -----------------------------------------------------------------------------------


def _send_properties(
    rec: rr.RecordingStream, meta: Mapping[str, Any], series: Mapping[str, np.ndarray]
) -> None:
    encodings: dict[str, list[str]] = {}
    used: set[str] = {_LAYOUT_PROPERTY, _THRUST_PROPERTY}
    for key, raw in meta.items():
        key = str(key)
        value = _jsonable(raw)
        name = _unique(_safe_name(key), used)
        if _is_plain_scalar(value):
            rec.send_property(name, rr.AnyValues(value=_arrow_scalar(value)))
            encodings[name] = [key, "value"]
        elif (
            isinstance(value, dict)
            and value
            and all(_is_plain_scalar(v) for v in value.values())
            and all(re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]*", k) for k in value)
            and "drop_untyped_nones" not in value  # a keyword of rr.AnyValues itself
        ):
            rec.send_property(name, rr.AnyValues(**{k: _arrow_scalar(v) for k, v in value.items()}))
            encodings[name] = [key, "fields"]
        else:
            rec.send_property(name, rr.AnyValues(json=_arrow_scalar(json.dumps(value))))
            encodings[name] = [key, "json"]
    layout = {
        "format": _LAYOUT_FORMAT,
        "time": {"timeline": TIMELINE, "unit": "ns", "rounding": "nearest"},
        "meta": encodings,
        "meta_order": [str(k) for k in meta],
        "series": {key: list(arr.shape[1:]) for key, arr in series.items()},
        "writer": {"quadmj": __version__, "rerun": rr.__version__, "mujoco": mujoco.__version__},
    }
    rec.send_property(_LAYOUT_PROPERTY, rr.AnyValues(json=_arrow_scalar(json.dumps(layout))))


def _is_plain_scalar(value: Any) -> bool:
    if isinstance(value, bool | str):
        return True
    if isinstance(value, int):
        return -(2**63) <= value < 2**63
    return isinstance(value, float)


def _jsonable(value: Any) -> Any:
    """Plain Python types only (numpy scalars/arrays, tuples and Paths converted)."""
    if isinstance(value, Mapping):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return _jsonable(value.tolist())
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, Path):
        return str(value)
    return value
