"""Writing an :class:`~quadmj.episode.Episode` to a Rerun ``.rrd`` file (see the package doc)."""

from __future__ import annotations

import errno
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
    ChunkBatch,
    _arrow_scalar,
    _nanoseconds,
    _safe_name,
    _unique,
    scalar_column,
)
from quadmj.recording.blueprint import build_blueprint
from quadmj.recording.context import RecordingContext
from quadmj.recording.live import LiveView, flush, open_sinks
from quadmj.recording.review import ReviewWriter
from quadmj.recording.style import series_lines
from quadmj.recording.vehicle import SceneWriter, _Vehicle, pose_stride


def recording_id_for(name: str, seed: Any) -> str:
    """The deterministic Rerun recording id of a run: a UUID5 of scenario name and seed.

    Two runs of the same scenario and seed get the same id, so the viewer treats their files as
    the same recording (it merges them when both are opened at once).
    """
    return str(uuid.uuid5(_NAMESPACE, f"{name}\x00{seed!r}"))


CHUNK_ROWS = 4096
"""Rows per :meth:`RecordingWriter.write` when :func:`write_recording` writes an episode."""


BATCH_ROWS = 4 * CHUNK_ROWS
"""Rows of each series the streaming writer gathers before sending them as one Rerun chunk
(~16 MB for the paper scenario's 119 columns). Rerun's cost per chunk (the main thread's call,
its encoding thread's per-chunk work) is paid 4x less often than with the run loop's 4096-row
chunks; with a live viewer every chunk of rows is sent as it comes."""


def temporary_path(path: Path) -> Path:
    """A unique temporary name beside ``path`` (``.<name>.<pid>.<uuid>.tmp``): concurrent
    writers of the same destination never share a file, and a reader globbing ``*.rrd`` or
    ``*.metrics.json`` never sees it."""
    return path.with_name(f".{path.name}.{os.getpid()}.{uuid.uuid4().hex[:12]}.tmp")


def write_recording(
    path: Path,
    episode: Episode,
    model: mujoco.MjModel | None = None,
    *,
    recording_id: str | None = None,
) -> None:
    """Write ``episode`` to a Rerun ``.rrd`` file with a default blueprint.

    The file is written next to ``path`` under a unique temporary name
    (:func:`temporary_path`) and renamed into place when complete, so ``path`` is either the old
    file or a complete new one, also when several processes write it at once (the last rename
    wins). Works for any number of rows, including an early-stopped run with one row and an
    empty episode (metadata only). The rows go through :class:`RecordingWriter` in chunks of
    :data:`CHUNK_ROWS`, as during a run.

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
    shapes = {key: tuple(arr.shape[1:]) for key, arr in series.items()}
    dt = float(np.median(np.diff(t))) if n > 1 else 0.0
    stride = pose_stride(dt)
    path.parent.mkdir(parents=True, exist_ok=True)
    partial = temporary_path(path)
    writer = RecordingWriter(
        partial,
        episode.name,
        meta,
        shapes,
        model,
        recording_id=recording_id,
        empty=n == 0,
        pose_stride=stride,
        thrust_reference=_median_thrust(series, model, n, stride),
    )
    try:
        for start in range(0, n, CHUNK_ROWS):
            stop = start + CHUNK_ROWS
            writer.write(start, t[start:stop], {k: v[start:stop] for k, v in series.items()})
        writer.close(meta)
    except BaseException:
        writer.abort()
        raise
    os.replace(partial, path)


def _median_thrust(
    series: Mapping[str, np.ndarray], model: mujoco.MjModel | None, n: int, stride: int
) -> float | None:
    """The median rotor thrust over the finite poses of the scene (the arrow scale's thrust)."""
    if model is None or n == 0:
        return None
    idx = np.arange(0, n, stride)
    if idx[-1] != n - 1:
        idx = np.append(idx, n - 1)
    for key in ("truth/position", "truth/quaternion"):
        arr = series.get(key)
        if arr is not None and arr.ndim == 2:
            idx = idx[np.all(np.isfinite(arr[idx]), axis=1)]
    force = series.get("rotor/force", series.get("rotor/command"))
    if force is None or force.ndim != 2 or idx.size == 0:
        return None
    f = np.nan_to_num(force[idx], nan=0.0, posinf=0.0, neginf=0.0)
    return float(np.median(np.abs(f))) or float(np.max(np.abs(f))) or None


class RecordingWriter:
    """A ``.rrd`` written while the run goes: open, :meth:`write` chunks of rows, :meth:`close`.

    The file holds what :func:`write_recording` of the whole episode would (see the package
    docstring); only the chunking of the data inside the file differs. Memory stays bounded:
    the series' rows are gathered up to :data:`BATCH_ROWS` and then sent at once with the helper
    plots' and the scene's chunks of those rows (one ``send_chunks``); besides them only the 3D
    paths (one point per pose, :data:`~quadmj.recording.POSE_RATE_HZ`), the review sample and the
    last row are kept.

    Args:
      path: the file to write (the caller renames it into place: see :mod:`quadmj.outputs`).
      name: the recording name (the scenario name).
      meta: the episode's meta as known at the start (seed, barrier widths, rotor limits, used
        for the id and the blueprint); the final meta is given to :meth:`close`.
      shapes: series key -> trailing shape, in the episode's order (``()`` for an (N,) series).
      model: the compiled model, for drawing the vehicle (None: body axes only).
      recording_id: override of :func:`recording_id_for`.
      empty: the episode will have no rows (the blueprint then shows no plots).
      every: keep the rows whose index is a multiple of ``every`` (and the last row): a
        decimated recording (``record_rate``); 1 keeps every row.
      pose_stride: rows between two poses of the 3D scene (a multiple of ``every``).
      thrust_reference: the thrust drawn as an arrow of half an arm [N] (None: median of the
        first chunk).
      live: also stream to this viewer as the rows come (``--spawn`` / ``--connect``); the file
        is written all the same.
      context: the run's description (:class:`~quadmj.recording.context.RecordingContext`),
        built by the run from its scenario; None: read from ``meta``.

    Raises:
      ValueError: a reserved or invalid series key. RuntimeError: Rerun logging is disabled.
    """

    def __init__(
        self,
        path: Path,
        name: str,
        meta: Mapping[str, Any],
        shapes: Mapping[str, tuple[int, ...]],
        model: mujoco.MjModel | None = None,
        *,
        recording_id: str | None = None,
        empty: bool = False,
        every: int = 1,
        pose_stride: int = 10,
        thrust_reference: float | None = None,
        live: LiveView | None = None,
        context: RecordingContext | None = None,
    ):
        for key in shapes:
            if not key or key.startswith("/") or key.startswith(_RESERVED_PREFIXES):
                raise ValueError(f"series key {key!r} is reserved or not a relative entity path")
        self.path = Path(path)
        self.name = name
        self.shapes = dict(shapes)
        self.meta = meta
        self.context = RecordingContext.from_meta(meta) if context is None else context
        self.every = max(1, int(every))
        if recording_id is None:
            recording_id = recording_id_for(name, self.context.seed)
        rec = rr.RecordingStream(APPLICATION_ID, recording_id=recording_id)
        if not rr.is_enabled(rec):
            raise RuntimeError(
                f"cannot write {path}: Rerun logging is disabled "
                f"(RERUN={os.environ.get('RERUN')!r})"
            )
        self.rec = rec
        view_shapes = {} if empty else self.shapes
        # the file, and with ``live`` a viewer too: one stream, one blueprint (recording.live)
        self.live = live
        open_sinks(rec, self.path, build_blueprint(name, view_shapes, self.context), live)
        self.review = ReviewWriter(name, view_shapes, meta, self.context)
        self._open = True
        try:
            rec.send_recording_name(name)
            vehicle = _Vehicle.from_model(model) if model is not None else None
            self.scene = SceneWriter(
                rec, vehicle, self.shapes, max(self.every, pose_stride), thrust_reference
            )
        except BaseException:
            self.abort()
            raise
        self.velocity_error = shapes.get("truth/velocity") == (3,) and shapes.get(
            "reference/velocity"
        ) == (3,)
        self.rows = 0
        self.t_first: float | None = None
        self.last_sent = -1
        # the series' rows gathered since the last send (see BATCH_ROWS), and the helper plots'
        # and the scene's chunks of those rows, sent with them
        self.batch_rows = 1 if live is not None else BATCH_ROWS
        self._pending = ChunkBatch(rec)
        self._buffer: dict[str, np.ndarray] = {}
        self._buffer_t = np.zeros(0)
        self._filled = 0
        self.last: tuple[int, np.ndarray, dict[str, np.ndarray]] | None = None

    def write(self, start: int, t: np.ndarray, series: Mapping[str, np.ndarray]) -> None:
        """Rows ``start .. start + len(t) - 1``: their times [s] and series (keys of ``shapes``)."""
        m = t.shape[0]
        if m == 0:
            return
        rows = np.arange(start, start + m)
        if self.every > 1:
            first = (-start) % self.every
            sel = slice(first, m, self.every)
            self._send(rows[sel], t[sel], {k: v[sel] for k, v in series.items()})
        else:
            self._send(rows, t, series)
        self.last = (start + m - 1, t[-1:].copy(), {k: v[-1:].copy() for k, v in series.items()})
        self.rows = start + m

    def _send(self, rows: np.ndarray, t: np.ndarray, series: Mapping[str, np.ndarray]) -> None:
        if rows.size == 0:
            return
        rec = self.rec
        if self.t_first is None:
            self.t_first = float(t[0])
            for key, shape in self.shapes.items():
                rec.log(key, series_lines(key, int(np.prod(shape)) if shape else 1), static=True)
            self.review.open(rec)
        m = t.shape[0]
        if self._filled and self._filled + m > self._buffer_t.shape[0]:
            self._send_gathered()
        if not self._filled:  # new buffers: rerun still holds the sent ones (zero-copy)
            size = max(self.batch_rows, m)
            self._buffer_t = np.empty(size)
            self._buffer = {k: np.empty((size, *shape)) for k, shape in self.shapes.items()}
        a, b = self._filled, self._filled + m
        self._buffer_t[a:b] = t
        # Each series once as C-contiguous float64 (in a run they are column slices of the row
        # buffer), into the gathered rows: the Arrow values of its column, and what the helper
        # plots, the review sample (extents over every row) and the 3D scene read.
        dense = dict(series)
        for key in self.shapes:
            rows_ab = self._buffer[key][a:b]
            rows_ab.reshape(m, -1)[...] = np.asarray(series[key]).reshape(m, -1)
            dense[key] = rows_ab
        self._filled = b
        self.review.add(self._pending, int(rows[0]), t, dense)
        self.scene.write(rows, t, dense, self._pending)
        if self._filled >= self.batch_rows:
            self._send_gathered()
        self.last_sent = int(rows[-1])

    def _send_gathered(self) -> None:
        """The gathered rows of every series, one chunk each, with the pending helper-plot and
        scene chunks: one ``send_chunks`` call."""
        n = self._filled
        if n:
            times = rr.TimeColumn(TIMELINE, duration=_nanoseconds(self._buffer_t[:n]))
            for key in self.shapes:
                arr = self._buffer[key][:n]
                self._pending.send_columns(
                    key, indexes=[times], columns=[scalar_column(arr.reshape(n, -1))]
                )
            self._filled = 0
            self._buffer = {}
        try:
            self._pending.send()
        except RuntimeError as exc:
            raise _write_error(self.path, exc) from exc

    def close(self, meta: Mapping[str, Any]) -> None:
        """Finishes the file: the last row, the constant bounds, the properties of ``meta``."""
        try:
            if self.last is not None and self.last[0] != self.last_sent:
                row, t, series = self.last
                self._send(np.array([row]), t, series)
            self._send_gathered()
            self.scene.close()
            self.review.close(self.rec, meta)
            _send_properties(self.rec, meta, self.shapes)
            flush(self.rec, self.live, self.path)
        except RuntimeError as exc:
            self.abort()
            raise _write_error(self.path, exc) from exc
        except BaseException:
            self.abort()
            raise
        self.rec.disconnect()  # flushes and closes the file (with its footer)
        self._open = False
        try:
            _verify(self.path)
        except BaseException:
            self.path.unlink(missing_ok=True)
            raise

    def abort(self) -> None:
        """Stops writing and removes the file (idempotent)."""
        if self._open:
            self._open = False
            try:
                self.rec.disconnect()
            finally:
                self.path.unlink(missing_ok=True)


def _write_error(path: Path, exc: RuntimeError) -> OSError:
    """The OSError behind a failed Rerun write (its file-writer thread died: rerun raises a bare
    RuntimeError and logs the cause). A nearly full file system is reported as ENOSPC."""
    import shutil

    try:
        free = shutil.disk_usage(path.parent).free
    except OSError:
        free = None
    if free is not None and free < 1 << 20:
        return OSError(errno.ENOSPC, f"no space left on device ({free} bytes free)", str(path))
    return OSError(errno.EIO, f"writing the recording failed ({exc})", str(path))


def _verify(path: Path) -> None:
    """Checks that the closed file reads back (its footer and frames are complete): Rerun writes
    on a background thread and does not raise on a failed write (e.g. a full disk).

    Raises:
      OSError: the file is incomplete or unreadable.
    """
    import warnings

    from rerun.chunk import RrdReader

    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            if RrdReader(path).recordings():
                return
        problem = "it holds no recording"
    except Exception as exc:  # rerun raises its own error types
        problem = " ".join(str(exc).split())
    raise OSError(errno.EIO, f"the recording did not read back ({problem})", str(path))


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


# --- properties -----------------------------------------------------------------------------------


def _send_properties(
    rec: rr.RecordingStream, meta: Mapping[str, Any], shapes: Mapping[str, tuple[int, ...]]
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
        "series": {key: list(shape) for key, shape in shapes.items()},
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
