"""The 3D scene of a recording: the vehicle drawn from its MJCF geoms in its body frame, its pose,
the thrust arrows at the rotor sites and the actual and desired paths (``world/...``)."""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import mujoco
import numpy as np
import rerun as rr

from quadmj.recording._format import (
    _THRUST_PROPERTY,
    POSE_RATE_HZ,
    TIMELINE,
    ColumnSender,
    _arrow_scalar,
    _nanoseconds,
    _safe_name,
    _unique,
)
from quadmj.recording.style import actual_path, body_axes, desired_beads, desired_path

_THRUST_COLOR = (255, 170, 0)
_THRUST_SATURATED_COLOR = (230, 20, 20)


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


def pose_stride(dt: float, every: int = 1) -> int:
    """Rows between two poses of the 3D scene: about 1 / ``POSE_RATE_HZ`` at a row spacing of
    ``dt`` [s], rounded up to a multiple of ``every`` (the rows a decimated recording keeps)."""
    stride = max(1, round((1.0 / POSE_RATE_HZ) / dt)) if dt > 0 else 1
    return every * -(-stride // every)


class SceneWriter:
    """The 3D scene (``world/...``), written chunk by chunk while a run streams.

    At construction: the view coordinates, the body axes and the vehicle's geoms (static). Each
    :meth:`write` sends the pose and the thrust arrows of the rows whose index is a multiple of
    ``stride`` (finite poses only: a diverged run may end in inf/NaN states). :meth:`close` adds
    the last row (so the scene ends where the run ended) and the actual and desired paths as
    static line strips (the only part kept until the end: one point per pose).

    Args:
      rec: the recording stream.
      vehicle: the drawing read from the model, or None (body axes only).
      shapes: series key -> trailing shape (which series the chunks will carry).
      stride: rows between two poses (:func:`pose_stride`).
      thrust_reference: the thrust [N] that gets an arrow of half an arm (``hover_force_n`` in
        a run); None: the median thrust of the first chunk's poses.
    """

    def __init__(
        self,
        rec: rr.RecordingStream,
        vehicle: _Vehicle | None,
        shapes: Mapping[str, tuple[int, ...]],
        stride: int,
        thrust_reference: float | None = None,
    ):
        self.rec = rec
        self.v = v = vehicle or _Vehicle()
        self.stride = max(1, int(stride))
        rec.log("world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
        rec.log("world/quadrotor/axes", body_axes(v.size), static=True)
        for leaf, arch in v.geoms:
            rec.log(f"world/quadrotor/{leaf}", arch, static=True)
        self.pos_key = "truth/position" if shapes.get("truth/position") == (3,) else None
        self.quat_key = "truth/quaternion" if shapes.get("truth/quaternion") == (4,) else None
        self.ref_key = "reference/position" if shapes.get("reference/position") == (3,) else None
        self.filters = [
            k for k in ("truth/position", "truth/quaternion") if len(shapes.get(k, ())) == 1
        ]
        k = v.rotor_pos.shape[0]
        force = "rotor/force" if "rotor/force" in shapes else "rotor/command"
        self.force_key = force if k and shapes.get(force) == (k,) else None
        self.sat_key = "rotor/saturated" if "rotor/saturated" in shapes else None
        self.scale: float | None = None
        self.thrust_reference = thrust_reference
        self.actual: list[np.ndarray] = []
        self.desired: list[np.ndarray] = []
        self.poses = 0
        self.last: tuple[int, np.ndarray, dict[str, np.ndarray]] | None = None
        if self.force_key is not None:
            rec.log(
                "world/quadrotor/thrust",
                rr.Arrows3D.from_fields(origins=v.rotor_pos, radii=[0.006] * k),
                static=True,
            )
            if self.sat_key is None:
                rec.log(
                    "world/quadrotor/thrust",
                    rr.Arrows3D.from_fields(colors=[_THRUST_COLOR]),
                    static=True,
                )

    def write(
        self,
        rows: np.ndarray,
        t: np.ndarray,
        series: Mapping[str, np.ndarray],
        out: ColumnSender | None = None,
    ) -> None:
        """Rows with global indices ``rows`` (increasing), their times and series; the columns
        go to ``out`` (default: the recording stream)."""
        if rows.size == 0:
            return
        sel = np.nonzero(rows % self.stride == 0)[0]
        self._send(sel, t, series, out)
        self.last = (int(rows[-1]), t[-1:].copy(), {k: v[-1:].copy() for k, v in series.items()})

    def close(self) -> None:
        """Sends the last row (when it was not a pose row) and the paths."""
        rec = self.rec
        if self.last is not None and self.last[0] % self.stride:
            _, t, series = self.last
            self._send(np.zeros(1, dtype=np.int64), t, series)
        if not self.poses:
            return
        if self.pos_key is not None:
            rec.log("world/path/actual", actual_path(np.concatenate(self.actual)), static=True)
        if self.ref_key is not None:
            desired = np.concatenate(self.desired)
            rec.log("world/path/desired", desired_path(desired), static=True)
            rec.log("world/path/desired_beads", desired_beads(desired), static=True)
        if self.scale is not None:
            rec.send_property(
                _THRUST_PROPERTY, rr.AnyValues(metres_per_newton=_arrow_scalar(self.scale))
            )

    def _send(
        self,
        sel: np.ndarray,
        t: np.ndarray,
        series: Mapping[str, np.ndarray],
        out: ColumnSender | None = None,
    ) -> None:
        rec: ColumnSender = self.rec if out is None else out
        v = self.v
        if sel.size == 0:
            return
        if self.ref_key is not None:  # the desired path has its own finite filter
            ref = series[self.ref_key][sel]
            self.desired.append(ref[np.all(np.isfinite(ref), axis=1)])
        idx = sel
        for key in self.filters:
            arr = series[key]
            idx = idx[np.all(np.isfinite(arr[idx]), axis=1)]
        if idx.size == 0:
            return
        self.poses += idx.size
        times = rr.TimeColumn(TIMELINE, duration=_nanoseconds(t[idx]))
        if self.pos_key is not None:
            p = series[self.pos_key][idx]
            if self.quat_key is not None:
                q = series[self.quat_key][idx]
                norm = np.linalg.norm(q, axis=1, keepdims=True)
                q = np.where(norm > 0, q / np.where(norm > 0, norm, 1), [1.0, 0, 0, 0])
                # truth/position and truth/quaternion are the free joint's qpos: the pose of the
                # vehicle body frame, in which the geoms are expressed (CoM = body origin).
                cols = rr.Transform3D.columns(translation=p, quaternion=_wxyz_to_xyzw(q))
            else:
                cols = rr.Transform3D.columns(translation=p)
            rec.send_columns("world/quadrotor", indexes=[times], columns=cols)
            self.actual.append(p)
        if self.force_key is None:
            return
        k = v.rotor_pos.shape[0]
        f = np.nan_to_num(series[self.force_key][idx], nan=0.0, posinf=0.0, neginf=0.0)
        if self.scale is None:
            hover = self.thrust_reference
            if not hover or not math.isfinite(hover):
                hover = float(np.median(np.abs(f))) or float(np.max(np.abs(f))) or 1.0
            self.scale = 0.5 * v.size / hover  # the reference thrust: an arrow of half an arm
        vectors = (f[:, :, None] * self.scale) * v.rotor_axis[None, :, :]
        columns = [
            *rr.Arrows3D.columns(vectors=vectors.reshape(-1, 3)).partition(np.full(len(idx), k))
        ]
        if self.sat_key is not None:
            sat = series[self.sat_key]
            flag = sat.reshape(sat.shape[0], -1)[idx].any(axis=1)
            colors = np.where(
                np.repeat(flag, k)[:, None], _THRUST_SATURATED_COLOR, _THRUST_COLOR
            ).astype(np.uint8)
            columns += [*rr.Arrows3D.columns(colors=colors).partition(np.full(len(idx), k))]
        rec.send_columns("world/quadrotor/thrust", indexes=[times], columns=columns)
