"""The 3D scene of a recording: the vehicle drawn from its MJCF geoms in its body frame, its pose,
the thrust arrows at the rotor sites and the actual and desired paths (``world/...``)."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import mujoco
import numpy as np
import rerun as rr

from quadmj.recording._format import (
    _THRUST_PROPERTY,
    POSE_RATE_HZ,
    TIMELINE,
    _arrow_scalar,
    _nanoseconds,
    _safe_name,
    _unique,
)

_ACTUAL_PATH_COLOR = (40, 100, 220)  # paper figure 9: trajectory blue ...
_DESIRED_PATH_COLOR = (228, 26, 28)  # ... desired trajectory red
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
