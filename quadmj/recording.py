"""Episode <-> Rerun ``.rrd`` recording.

:func:`write_recording` turns an :class:`~quadmj.episode.Episode` into a file that opens with
``rerun runs/<name>.rrd`` into a ready-made layout (3D view beside the paper's figures);
:func:`read_recording` loads it back into float64 arrays. See ``docs/recording.md`` for the full
list of entities, the blueprint and the recording properties.

What is stored, and how exactly:

* Every ``episode.series[key]`` becomes the entity ``key`` holding ``rr.Scalars`` (float64, one
  row per physics step, one instance per column), written in one columnar ``send_columns`` call.
  The values round-trip bit-exactly.
* Time is the duration timeline ``sim_time``. Rerun stores durations as int64 **nanoseconds**;
  ``t`` is rounded to the nearest nanosecond on write and divided by 1e9 on read, so the
  round-trip error is at most 0.5 ns plus one float64 rounding (< 1e-9 s for any run shorter
  than ~3 months). The float64 seconds themselves are not stored.
* ``episode.meta`` is stored as recording properties (``/__properties/<key>``): plain scalars as
  a ``value`` field, flat dicts of scalars as one field per item, everything else as a JSON string
  in a ``json`` field. A ``layout`` property (JSON) records how each was encoded and the trailing
  shape of every series, so :func:`read_recording` restores ``meta`` and shapes exactly.
* The 3D scene (``world/...``) and the helper plots (``derived/...``) are for viewing only and
  are decimated or reconstructed; :func:`read_recording` skips them. ``world/`` and ``derived/``
  are therefore reserved and may not be used as series keys.

Quaternions: MuJoCo and :mod:`quadmj` use **w, x, y, z**; Rerun wants **x, y, z, w**. The only
conversions happen in this module (``_wxyz_to_xyzw``).
"""

from __future__ import annotations

import json
import math
import os
import re
import uuid
import warnings
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

import mujoco
import numpy as np
import pyarrow as pa
import rerun as rr
import rerun.blueprint as rrb
from rerun.chunk import RrdReader

from quadmj import __version__
from quadmj.episode import Episode

__all__ = [
    "APPLICATION_ID",
    "TIMELINE",
    "read_recording",
    "read_recording_meta",
    "recording_id_for",
    "write_recording",
]

APPLICATION_ID = "quadmj"
"""Rerun application id of every quadmj recording (the viewer groups recordings by it)."""

TIMELINE = "sim_time"
"""Name of the duration timeline that carries ``Episode.t`` (int64 nanoseconds in the file)."""

POSE_RATE_HZ = 100.0
"""Rate of the 3D pose, thrust arrows and path polylines. Scalar series stay at full rate."""

_LAYOUT_PROPERTY = "layout"
_THRUST_PROPERTY = "thrust_arrows"
_LAYOUT_FORMAT = "quadmj.recording/1"
_RESERVED_PREFIXES = ("world/", "derived/", "__")
_SCALARS_COLUMN = "Scalars:scalars"
_NAMESPACE = uuid.UUID("6c1f3b0e-2a51-4c5e-9d43-7b0d6f1a9e21")

# Component colours: x/roll/r1, y/pitch/r2, z/yaw/r3, w/r4, further components.
_PALETTE = np.array(
    [
        (228, 26, 28),
        (55, 160, 60),
        (40, 100, 220),
        (230, 150, 0),
        (150, 80, 190),
        (0, 170, 170),
        (160, 100, 40),
        (230, 90, 170),
    ],
    dtype=np.float64,
)
_BOUND_COLOR = (120, 120, 120)
_ACTUAL_PATH_COLOR = (40, 100, 220)  # paper figure 9: trajectory blue ...
_DESIRED_PATH_COLOR = (228, 26, 28)  # ... desired trajectory red
_THRUST_COLOR = (255, 170, 0)
_THRUST_SATURATED_COLOR = (230, 20, 20)


# ------------------------------------------------------------------------------------------------
# Writing
# ------------------------------------------------------------------------------------------------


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
    if not rec.is_enabled():
        raise RuntimeError(
            f"cannot write {path}: Rerun logging is disabled (RERUN={os.environ.get('RERUN')!r})"
        )

    path.parent.mkdir(parents=True, exist_ok=True)
    partial = path.with_name(path.name + ".partial")
    vehicle = _Vehicle.from_model(model) if model is not None else None
    blueprint = _blueprint(episode.name, series, meta, n)
    try:
        rec.save(partial, default_blueprint=blueprint)
        rec.send_recording_name(episode.name)
        _send_properties(rec, meta, series)
        if n:
            times = rr.TimeColumn(TIMELINE, duration=_nanoseconds(t))
            _send_scalar_series(rec, times, series)
            _send_derived(rec, t, times, series, meta)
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


def _nanoseconds(t: np.ndarray) -> np.ndarray:
    # rr.TimeColumn truncates float seconds (t * 1e9 -> int); round to the nearest ns instead.
    return np.rint(t * 1e9).astype(np.int64).astype("timedelta64[ns]")


def _send_scalar_series(
    rec: rr.RecordingStream, times: rr.TimeColumn, series: Mapping[str, np.ndarray]
) -> None:
    for key, arr in series.items():
        flat = arr.reshape(arr.shape[0], -1)
        names = _component_names(key, flat.shape[1])
        rec.log(
            key,
            rr.SeriesLines(names=names, colors=_component_colors(key, flat.shape[1])),
            static=True,
        )
        rec.send_columns(key, indexes=[times], columns=_scalar_columns(flat))


def _scalar_columns(flat: np.ndarray) -> Any:
    n, k = flat.shape
    return rr.Scalars.columns(scalars=np.ascontiguousarray(flat).reshape(-1)).partition(
        np.full(n, k, dtype=np.int64)
    )


def _send_derived(
    rec: rr.RecordingStream,
    t: np.ndarray,
    times: rr.TimeColumn,
    series: Mapping[str, np.ndarray],
    meta: Mapping[str, Any],
) -> None:
    """Helper plots that are not episode series: velocity error and constant bounds."""
    if "truth/velocity" in series and "reference/velocity" in series:
        err = series["truth/velocity"] - series["reference/velocity"]
        if err.ndim == 2 and err.shape[1] == 3:
            rec.log(
                "derived/velocity_error",
                rr.SeriesLines(
                    names=["x (velocity error)", "y (velocity error)", "z (velocity error)"],
                    colors=_component_colors("truth/velocity", 3),
                ),
                static=True,
            )
            rec.send_columns(
                "derived/velocity_error", indexes=[times], columns=_scalar_columns(err)
            )

    ends = np.unique([t[0], t[-1]])
    end_times = rr.TimeColumn(TIMELINE, duration=_nanoseconds(ends))
    bounds = _barrier_bounds(meta)
    if bounds:
        names = list(bounds)
        values = np.tile(np.array([bounds[k] for k in names], dtype=np.float64), (ends.size, 1))
        rec.log(
            "derived/barrier_bounds",
            rr.SeriesLines(names=names, colors=[_BOUND_COLOR] * len(names), widths=1.5),
            static=True,
        )
        rec.send_columns(
            "derived/barrier_bounds", indexes=[end_times], columns=_scalar_columns(values)
        )
    limits = _rotor_speed_limits(meta)
    if limits is not None:
        values = np.tile(np.array(limits, dtype=np.float64), (ends.size, 1))
        rec.log(
            "derived/rotor_speed_limits",
            rr.SeriesLines(names=["w_min", "w_max"], colors=[_BOUND_COLOR] * 2, widths=1.5),
            static=True,
        )
        rec.send_columns(
            "derived/rotor_speed_limits", indexes=[end_times], columns=_scalar_columns(values)
        )


def _barrier_bounds(meta: Mapping[str, Any]) -> dict[str, float]:
    widths = meta.get("barrier_widths")
    if not isinstance(widths, Mapping):
        return {}
    out: dict[str, float] = {}
    for axis in ("roll", "pitch", "yaw"):
        kb = widths.get(axis)
        if _is_number(kb) and math.isfinite(float(kb)):
            out[f"+kb {axis}"] = float(kb)
            out[f"-kb {axis}"] = -float(kb)
    return out


def _rotor_speed_limits(meta: Mapping[str, Any]) -> tuple[float, float] | None:
    limits = meta.get("rotor_speed_limits")
    if (
        isinstance(limits, list | tuple)
        and len(limits) == 2
        and all(_is_number(v) and math.isfinite(float(v)) for v in limits)
    ):
        return float(limits[0]), float(limits[1])
    return None


def _is_number(value: Any) -> bool:
    return isinstance(value, int | float | np.integer | np.floating) and not isinstance(value, bool)


# --- component names and colours ------------------------------------------------------------------

_QUALIFIED_ROOTS = ("truth", "reference", "measurement", "error")


def _component_names(key: str, k: int) -> list[str]:
    """Legend names: the component plus where it comes from, e.g. ``x (reference)``."""
    parts = key.split("/")
    leaf = parts[-1]
    if k == 1:
        return [leaf if len(parts) == 1 or parts[0] not in _QUALIFIED_ROOTS else key]
    qualifier = parts[0] if parts[0] in _QUALIFIED_ROOTS and len(parts) > 1 else leaf
    return [f"{c} ({qualifier})" for c in _components(key, k)]


def _components(key: str, k: int) -> list[str]:
    """Component names of a k-column series, guessed from its key (generic ``leaf[i]``)."""
    leaf = key.split("/")[-1].lower()
    root = key.split("/")[0].lower()
    if k == 4 and "quat" in leaf:
        return ["w", "x", "y", "z"]
    if k == 3 and ("euler" in leaf or "attitude" in leaf):
        return ["roll", "pitch", "yaw"]
    if k == 3 and ("angular" in leaf or "rate" in leaf or leaf == "omega"):
        return ["p", "q", "r"]
    if k == 2 and ("barrier" in leaf or "tilt" in leaf):
        return ["roll", "pitch"]
    if root == "rotor" or "rotor" in leaf or k == 4:  # 4 columns that are not a quaternion
        return [f"r{i + 1}" for i in range(k)]
    if k == 3:
        return ["x", "y", "z"]
    return [f"{leaf}[{i}]" for i in range(k)]


def _component_colors(key: str, k: int) -> list[tuple[int, int, int]]:
    leaf = key.split("/")[-1]
    root = key.split("/")[0]
    base = _PALETTE[np.arange(k) % len(_PALETTE)]
    if k == 4 and "quat" in leaf:  # w gets the 4th colour so x, y, z match positions
        base = _PALETTE[[3, 0, 1, 2]]
    if root == "reference" or "desired" in leaf:
        base = base + (255.0 - base) * 0.5  # lighter
    elif "command" in leaf:
        base = base * 0.55  # darker
    return [tuple(round(c) for c in row) for row in base]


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


# --- 3D scene -------------------------------------------------------------------------------------


def _quat_mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    w1, x1, y1, z1 = a
    w2, x2, y2, z2 = b
    return np.array(
        [
            w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
            w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
            w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
            w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2,
        ]
    )


def _quat_to_mat(q: np.ndarray) -> np.ndarray:
    """Rotation matrices of wxyz quaternions; q has shape (..., 4)."""
    q = np.asarray(q, dtype=np.float64)
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    w, x, y, z = np.moveaxis(q, -1, 0)
    return np.stack(
        [
            np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),
            np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], -1),
            np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1),
        ],
        -2,
    )


def _wxyz_to_xyzw(q: np.ndarray) -> np.ndarray:
    return np.asarray(q)[..., [1, 2, 3, 0]]


class _Vehicle:
    """The vehicle's geometry in its own body frame, read once from an MjModel."""

    def __init__(self) -> None:
        self.body_name = "quadrotor"
        self.geoms: list[tuple[str, Any]] = []  # (entity leaf, archetype)
        self.rotor_pos = np.zeros((0, 3))
        self.rotor_axis = np.zeros((0, 3))
        self.size = 0.2

    @classmethod
    def from_model(cls, model: mujoco.MjModel) -> _Vehicle:
        self = cls()
        free = np.flatnonzero(model.jnt_type == int(mujoco.mjtJoint.mjJNT_FREE))
        if free.size == 0:
            return self
        root = int(model.jnt_bodyid[free[0]])
        self.body_name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, root) or "quadrotor"

        # Pose of every body of the vehicle's subtree relative to the vehicle's body frame.
        poses: dict[int, tuple[np.ndarray, np.ndarray]] = {
            root: (np.zeros(3), np.array([1.0, 0, 0, 0]))
        }
        for b in range(root + 1, model.nbody):  # parents always precede children in MuJoCo
            parent = int(model.body_parentid[b])
            if parent in poses:
                ppos, pquat = poses[parent]
                pos = ppos + _quat_to_mat(pquat) @ model.body_pos[b]
                poses[b] = (pos, _quat_mul(pquat, model.body_quat[b]))

        self._add_geoms(model, poses)
        self._add_rotors(model, poses)
        extent = [np.linalg.norm(p) for p in self.rotor_pos]
        if extent:
            self.size = float(max(extent)) or self.size
        return self

    def _add_geoms(
        self, model: mujoco.MjModel, poses: Mapping[int, tuple[np.ndarray, np.ndarray]]
    ) -> None:
        gt = mujoco.mjtGeom
        candidates = [g for g in range(model.ngeom) if int(model.geom_bodyid[g]) in poses]
        candidates = [
            g
            for g in candidates
            if int(model.geom_type[g]) not in (int(gt.mjGEOM_PLANE), int(gt.mjGEOM_HFIELD))
            and model.geom_rgba[g, 3] > 0
        ]
        # Like MuJoCo's viewer: groups 0-2 are visible by default, 3-5 (collision) hidden.
        visible = [g for g in candidates if model.geom_group[g] < 3]
        used: set[str] = {"thrust", "axes"}
        for g in visible or candidates:
            bpos, bquat = poses[int(model.geom_bodyid[g])]
            pos = bpos + _quat_to_mat(bquat) @ model.geom_pos[g]
            quat = _quat_mul(bquat, model.geom_quat[g])
            rgba = np.array(model.geom_rgba[g], dtype=np.float64)
            matid = int(model.geom_matid[g])
            if matid >= 0 and np.allclose(rgba, [0.5, 0.5, 0.5, 1.0]):
                rgba = np.array(model.mat_rgba[matid], dtype=np.float64)
            color = tuple(round(255 * c) for c in np.clip(rgba, 0, 1))
            arch = self._geom_archetype(model, g, pos, quat, color)
            if arch is None:
                continue
            name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, g) or f"geom_{g}"
            self.geoms.append((_unique(_safe_name(name), used), arch))

    @staticmethod
    def _geom_archetype(
        model: mujoco.MjModel, g: int, pos: np.ndarray, quat: np.ndarray, color: tuple[int, ...]
    ) -> Any:
        gt = mujoco.mjtGeom
        # Compare plain ints: numpy ints are not `in`-comparable with pybind11 enums.
        kind = int(model.geom_type[g])
        size = np.array(model.geom_size[g], dtype=np.float64)
        q = rr.Quaternion(xyzw=_wxyz_to_xyzw(quat))
        if kind == int(gt.mjGEOM_BOX):
            return rr.Boxes3D(
                half_sizes=[size], centers=[pos], quaternions=[q], colors=[color], fill_mode="solid"
            )
        if kind == int(gt.mjGEOM_CYLINDER):
            return rr.Cylinders3D(
                lengths=[2 * size[1]], radii=[size[0]], centers=[pos], quaternions=[q],
                colors=[color], fill_mode="solid",
            )  # fmt: skip
        if kind == int(gt.mjGEOM_CAPSULE):
            # Rerun capsules run from their translation along +z; MuJoCo's are centred.
            start = pos - _quat_to_mat(quat) @ np.array([0.0, 0.0, size[1]])
            return rr.Capsules3D(
                lengths=[2 * size[1]], radii=[size[0]], translations=[start], quaternions=[q],
                colors=[color], fill_mode="solid",
            )  # fmt: skip
        if kind in (int(gt.mjGEOM_SPHERE), int(gt.mjGEOM_ELLIPSOID)):
            half = np.full(3, size[0]) if kind == int(gt.mjGEOM_SPHERE) else size
            return rr.Ellipsoids3D(
                half_sizes=[half], centers=[pos], quaternions=[q], colors=[color], fill_mode="solid"
            )
        if kind == int(gt.mjGEOM_MESH) and model.geom_dataid[g] >= 0:
            mesh = int(model.geom_dataid[g])
            va, vn = int(model.mesh_vertadr[mesh]), int(model.mesh_vertnum[mesh])
            fa, fn = int(model.mesh_faceadr[mesh]), int(model.mesh_facenum[mesh])
            verts = np.asarray(model.mesh_vert[va : va + vn], dtype=np.float64)
            verts = verts @ _quat_to_mat(quat).T + pos
            return rr.Mesh3D(
                vertex_positions=verts,
                triangle_indices=np.asarray(model.mesh_face[fa : fa + fn], dtype=np.uint32),
                albedo_factor=color,
            )
        return None

    def _add_rotors(
        self, model: mujoco.MjModel, poses: Mapping[int, tuple[np.ndarray, np.ndarray]]
    ) -> None:
        ids = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, f"r{i}") for i in range(1, 5)]
        if any(s < 0 for s in ids):  # fall back to the site actuators, in actuator order
            ids = [
                int(model.actuator_trnid[a, 0])
                for a in range(model.nu)
                if int(model.actuator_trntype[a]) == int(mujoco.mjtTrn.mjTRN_SITE)
            ]
        ids = [s for s in ids if int(model.site_bodyid[s]) in poses]
        pos, axis = [], []
        for s in ids:
            bpos, bquat = poses[int(model.site_bodyid[s])]
            pos.append(bpos + _quat_to_mat(bquat) @ model.site_pos[s])
            axis.append(_quat_to_mat(_quat_mul(bquat, model.site_quat[s]))[:, 2])
        self.rotor_pos = np.array(pos, dtype=np.float64).reshape(-1, 3)
        self.rotor_axis = np.array(axis, dtype=np.float64).reshape(-1, 3)


def _decimation(t: np.ndarray) -> np.ndarray:
    n = t.shape[0]
    if n <= 1:
        return np.arange(n)
    dt = float(np.median(np.diff(t)))
    stride = max(1, round((1.0 / POSE_RATE_HZ) / dt)) if dt > 0 else 1
    idx = np.arange(0, n, stride)
    if idx[-1] != n - 1:
        idx = np.append(idx, n - 1)
    return idx


def _send_scene(
    rec: rr.RecordingStream,
    t: np.ndarray,
    series: Mapping[str, np.ndarray],
    vehicle: _Vehicle | None,
) -> None:
    rec.log("world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
    v = vehicle or _Vehicle()
    rec.log("world/quadrotor/axes", rr.TransformAxes3D(0.5 * v.size), static=True)
    for leaf, arch in v.geoms:
        rec.log(f"world/quadrotor/{leaf}", arch, static=True)

    n = t.shape[0]
    if n == 0:
        return
    idx = _decimation(t)
    pos = series.get("truth/position")
    quat = series.get("truth/quaternion")
    # A diverged run may end in inf/NaN states: draw only the finite poses.
    for arr in (pos, quat):
        if arr is not None and arr.ndim == 2:
            idx = idx[np.all(np.isfinite(arr[idx]), axis=1)]
    if idx.size == 0:
        return
    times = rr.TimeColumn(TIMELINE, duration=_nanoseconds(t[idx]))
    if pos is not None and pos.shape[1:] == (3,):
        p = pos[idx]
        if quat is not None and quat.shape[1:] == (4,):
            q = quat[idx]
            norm = np.linalg.norm(q, axis=1, keepdims=True)
            q = np.where(norm > 0, q / np.where(norm > 0, norm, 1), [1.0, 0, 0, 0])
            # truth/position and truth/quaternion are the free joint's qpos: the pose of the
            # vehicle body frame, in which the geoms are expressed (CoM = body origin in quadmj).
            cols = rr.Transform3D.columns(translation=p, quaternion=_wxyz_to_xyzw(q))
        else:
            cols = rr.Transform3D.columns(translation=p)
        rec.send_columns("world/quadrotor", indexes=[times], columns=cols)
        rec.log(
            "world/path/actual",
            rr.LineStrips3D([pos[idx]], colors=[_ACTUAL_PATH_COLOR], radii=[0.004]),
            static=True,
        )
    ref = series.get("reference/position")
    if ref is not None and ref.shape[1:] == (3,):
        ridx = _decimation(t)
        ridx = ridx[np.all(np.isfinite(ref[ridx]), axis=1)]
        rec.log(
            "world/path/desired",
            rr.LineStrips3D([ref[ridx]], colors=[_DESIRED_PATH_COLOR], radii=[0.003]),
            static=True,
        )

    force = series.get("rotor/force", series.get("rotor/command"))
    k = v.rotor_pos.shape[0]
    if force is not None and k and force.ndim == 2 and force.shape[1] == k:
        f = np.nan_to_num(force[idx], nan=0.0, posinf=0.0, neginf=0.0)
        hover = float(np.median(np.abs(f))) or float(np.max(np.abs(f))) or 1.0
        scale = 0.5 * v.size / hover  # a rotor at the median thrust gets an arrow of half an arm
        vectors = (f[:, :, None] * scale) * v.rotor_axis[None, :, :]
        rec.log(
            "world/quadrotor/thrust",
            rr.Arrows3D.from_fields(origins=v.rotor_pos, radii=[0.006] * k),
            static=True,
        )
        columns = [
            *rr.Arrows3D.columns(vectors=vectors.reshape(-1, 3)).partition(np.full(len(idx), k))
        ]
        sat = series.get("rotor/saturated")
        if sat is not None:
            flag = sat.reshape(n, -1)[idx].any(axis=1)
            colors = np.where(
                np.repeat(flag, k)[:, None], _THRUST_SATURATED_COLOR, _THRUST_COLOR
            ).astype(np.uint8)
            columns += [*rr.Arrows3D.columns(colors=colors).partition(np.full(len(idx), k))]
        else:
            rec.log(
                "world/quadrotor/thrust",
                rr.Arrows3D.from_fields(colors=[_THRUST_COLOR]),
                static=True,
            )
        rec.send_columns("world/quadrotor/thrust", indexes=[times], columns=columns)
        rec.send_property(_THRUST_PROPERTY, rr.AnyValues(metres_per_newton=_arrow_scalar(scale)))


# --- blueprint ------------------------------------------------------------------------------------


def _blueprint(
    name: str, series: Mapping[str, np.ndarray], meta: Mapping[str, Any], n: int
) -> rrb.Blueprint:
    def have(*keys: str) -> list[str]:  # only entities that the file will contain
        return [f"/{k}" for k in keys if k in series and n > 0]

    def view(title: str, contents: list[str]) -> rrb.TimeSeriesView:
        return rrb.TimeSeriesView(
            origin="/", contents=contents, name=title, plot_legend=rrb.PlotLegend(visible=True)
        )

    derived_velocity = n > 0 and "truth/velocity" in series and "reference/velocity" in series
    barrier = n > 0 and bool(_barrier_bounds(meta))
    limits = n > 0 and _rotor_speed_limits(meta) is not None

    tabs: list[rrb.Container | rrb.View] = []

    def tab(title: str, *views: rrb.View | None) -> None:
        views_ = [v for v in views if v is not None]
        if len(views_) == 1:
            tabs.append(views_[0])
        elif views_:
            tabs.append(rrb.Vertical(*views_, name=title))

    def maybe(title: str, contents: list[str], needs: Iterable[str]) -> rrb.View | None:
        return view(title, contents) if any(c in contents for c in needs) else None

    pos = have("truth/position", "reference/position")
    tab(
        "Position (fig. 3-4)",
        maybe("Position vs desired (fig. 3)", pos, pos),
        maybe("Position error (fig. 4)", have("error/position"), have("error/position")),
    )
    vel = have("controller/v") + (["/derived/velocity_error"] if derived_velocity else [])
    tab("Filter (fig. 5-6)", maybe("Filter output v vs true velocity error (fig. 5-6)", vel, vel))
    att = have("truth/euler", "controller/attitude_desired", "controller/attitude_commanded")
    att_err = have("controller/attitude_error")
    tab(
        "Attitude (fig. 7-8)",
        maybe("Attitude vs desired and commanded (fig. 7)", att, att),
        maybe(
            "Attitude error and barrier (fig. 8)",
            att_err + (["/derived/barrier_bounds"] if barrier and att_err else []),
            att_err,
        ),
    )
    speeds = have("rotor/speed")
    tab(
        "Rotors",
        maybe(
            "Rotor speeds and limits",
            speeds + (["/derived/rotor_speed_limits"] if limits and speeds else []),
            speeds,
        ),
        maybe(
            "Rotor thrust",
            have("rotor/command", "rotor/force"),
            have("rotor/command", "rotor/force"),
        ),
    )
    sat = have("rotor/saturated", "controller/saturated", "controller/guard")
    tab("Saturation", maybe("Saturation and guard", sat, sat))
    lyap = have("controller/V_p", "controller/V_att")
    tab("Lyapunov", maybe("Lyapunov functions", lyap, lyap))
    tab(
        "Disturbances",
        maybe("Disturbance force", have("disturbance/force"), have("disturbance/force")),
        maybe("Disturbance torque", have("disturbance/torque"), have("disturbance/torque")),
    )
    if not tabs:  # nothing standard: one plot of everything that is not 3D
        tabs.append(view("All series", ["/**", "- /world/**"]))

    spatial = rrb.Spatial3DView(
        origin="/world",
        name=f"{name} (3D)",
        line_grid=rrb.LineGrid3D(visible=True, spacing=0.5),
    )
    return rrb.Blueprint(
        rrb.Horizontal(spatial, rrb.Tabs(*tabs, active_tab=0), column_shares=[1, 1]),
        rrb.TimePanel(timeline=TIMELINE, state="expanded"),
        rrb.SelectionPanel(state="collapsed"),
        collapse_panels=False,
    )


# ------------------------------------------------------------------------------------------------
# Reading
# ------------------------------------------------------------------------------------------------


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
