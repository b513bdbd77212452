"""The plant of many vehicles at once: one native physics call per step (quadmj.batch).

:class:`PlantBatch` holds vehicles whose compiled models give ``MjData`` one layout and steps
them all with one call of MuJoCo's ``mujoco.batch.Batch`` (mujoco >= 4.0: the simulations are
state rows, stepped on a thread pool with the GIL released; its results are "bit-identical to
a loop over one MjData per simulation at any thread count"). One step is
``Batch.step(stage=mjSTAGE_ACC)``: ``mj_step`` from each row, then ``mj_forward`` at the new
state, so that the sensors describe x_{i+1} with the command still held, which is what
:meth:`quadmj.plant.Plant.step` computes (its RK4 path skips work that this recomputes; the
arithmetic is the same: checked bit for bit on qpos, qvel, act and sensordata after every
step, docs/performance.md). The batch is not ``persistent``: an ``MjData`` per thread serves
every row, so a vehicle costs its state row, not a second ``MjData``.

Rows that no geom can reach within the step skip MuJoCo's collision pass (``mjDSBL_CONTACT``:
per row on the batch's own copy of the model, or per distinct model on the vehicles' own
models when they differ, restored after; :class:`ContactReach` says when, from the model's
geoms and the row's speed and forces). A collision pass that finds no contact adds
nothing to the step, so the results are the same bit for bit. The pass costs about 1 us of the
4.6 us of an ``mj_forward`` of the paper's vehicle, and a step runs five of them (RK4's four
stages and the sensors' ``mj_forward``).

:class:`RotorArrays` is the array twin of :meth:`quadmj.plant.Plant.set_controls` for vehicles
without an air model (the rotor forces after the limits and the motor lag, the rotor
gyroscopic torque), written line by line after the scalar form in its order of operations;
tests/test_batch.py holds the two equal on recorded runs. The scalar form stays the single
runs' path and the reference.

The vehicles' own :class:`~quadmj.plant.Plant` objects keep their model and their ``MjData``:
:meth:`PlantBatch.sync` copies a vehicle's state back into it (the loop does so when the
vehicle stops, so that the plant ends where its single run would).
"""

from __future__ import annotations

from collections.abc import Sequence

import mujoco
import numpy as np
from mujoco.batch import Batch

from quadmj.plant import Plant, mujoco_warnings

PHYSICS_THREADS = 1
"""Threads of a batch's physics call (the caller's included). One: a sweep already runs one
process per core (``--jobs``), and two threads in one process measured no faster on this
project's 2-core machine (docs/performance.md). MuJoCo's warnings are attributed to the
vehicles in row order, which holds for one thread."""

_STATE = mujoco.mjtState.mjSTATE_INTEGRATION
_ACC = int(mujoco.mjtStage.mjSTAGE_ACC)
_NO_CONTACT = int(mujoco.mjtDisableBit.mjDSBL_CONTACT)
_PLANE = int(mujoco.mjtGeom.mjGEOM_PLANE)

CULL_CONTACTS = True
"""Skip the collision detection of rows that no geom can touch within the step
(:class:`ContactReach`; the results are the same bit for bit). False: every row runs MuJoCo's
collision pass every step (for measurements)."""

CULL_SLACK_M = 0.05
"""Fixed clearance [m] a row keeps, beyond its motion bound, before its collision detection is
skipped (:class:`ContactReach`)."""


class ContactReach:
    """Where a vehicle's collision detection cannot find a contact, so that skipping it changes
    nothing (MuJoCo's collision pass that finds no contact leaves the step's arithmetic as with
    ``mjDSBL_CONTACT``: no contact, no constraint, ``qacc = qacc_smooth``).

    A contact between two geoms needs their distance below the larger of their margins. The
    vehicle's colliding geoms lie in a sphere of radius ``radius`` (offset, bounding radius and
    margin of each) about its body origin, whatever its attitude; every geom it can collide
    with is fixed to the world: a plane (the floor) or a bounding sphere. A row is out of reach
    when, for each of them, the clearance exceeds :data:`CULL_SLACK_M` plus a bound on how far
    the origin moves in the step (twice ``|v| dt``, plus ``dt**2`` times a bound on its
    acceleration from gravity, every actuator at its limit or its command, the applied force,
    and the spin about the centre of mass). Only an ordinary state is culled (speed below 1 km/s,
    spin below 1000 rad/s, the acceleration bounds below 1e4 m/s^2 and 1e5 rad/s^2, the
    position within 1e8 m): MuJoCo resets a diverging state to ``qpos0``, where contacts may
    matter. NaN or inf anywhere: not out of reach.

    :meth:`of` returns None where this cannot be shown from the model: another moving body,
    joints inside the vehicle, flexes or mocap bodies, or a model whose free-joint position is
    not the body origin. An actuator without a control range is bounded by its command.
    :meth:`rows` gives one reach over rows of different models (their own masses, inertias
    and limits; the same obstacles).
    """

    def __init__(self, radius, planes, spheres, com, mass, inertia, gear, limit, g, dt) -> None:
        self.radius = radius  # [m]
        self.planes = planes  # (P, 4): unit normal, offset (n . x = d on the plane)
        self.spheres = spheres  # (S, 4): centre, radius (bounding radius + margin)
        self.com = com  # distance from the body origin to the centre of mass [m]
        self.mass = mass
        self.inertia = inertia  # smallest principal inertia [kg m^2]
        self.gear = gear  # (2, 4) |force| and |torque| per unit actuator input [N, N m]
        self.limit = limit  # (4,) largest |input| the actuator accepts, inf: its command
        self.g = g
        self.dt = dt
        self.reach0 = radius + CULL_SLACK_M
        # every actuator at its limit, when all have one (force [N], torque [N m]); with
        # per-row values (rows), gear is (n, 2, 4) and limit (n, 4)
        g0, g1 = gear[..., 0, :], gear[..., 1, :]
        self.gear0, self.gear1 = g0, g1
        self.rotor_max = (
            ((limit * g0).sum(axis=-1), (limit * g1).sum(axis=-1))
            if np.isfinite(limit).all()
            else None
        )

    @classmethod
    def rows(cls, reaches: Sequence[ContactReach | None], index: np.ndarray) -> ContactReach | None:
        """One reach over rows of different models: row k's is ``reaches[index[k]]``. None if
        any is None, or their obstacles or time steps differ."""
        if not reaches or any(r is None for r in reaches):
            return None
        rs = [r for r in reaches if r is not None]
        r0 = rs[0]
        for r in rs[1:]:
            same = np.array_equal(r.planes, r0.planes) and np.array_equal(r.spheres, r0.spheres)
            if not (same and r.dt == r0.dt):
                return None

        def col(name: str) -> np.ndarray:
            return np.array([getattr(r, name) for r in rs], dtype=float)[index]

        return cls(
            col("radius"),
            r0.planes,
            r0.spheres,
            col("com"),
            col("mass"),
            col("inertia"),
            col("gear"),
            col("limit"),
            col("g"),
            r0.dt,
        )

    @classmethod
    def of(cls, plant: Plant) -> ContactReach | None:
        m, d = plant.model, plant.data
        bid = plant.body_id
        if m.nflex or m.nmocap or m.nu != 4:
            return None
        root = m.body_rootid
        mine = np.flatnonzero(root == root[bid])
        moving = np.flatnonzero(m.body_weldid != 0)
        if set(moving.tolist()) - set(mine.tolist()) or int(m.body_jntnum[mine].sum()) != 1:
            return None  # another moving body, or joints inside the vehicle
        if not np.array_equal(d.xpos[bid], d.qpos[plant.qpos_adr : plant.qpos_adr + 3]):
            return None
        geom_body = m.geom_bodyid
        own = np.isin(geom_body, mine)
        collides = (m.geom_contype != 0) | (m.geom_conaffinity != 0)
        paired = np.zeros(m.ngeom, dtype=bool)
        partner = np.zeros(m.ngeom, dtype=bool)
        for g1, g2 in zip(m.pair_geom1.tolist(), m.pair_geom2.tolist(), strict=True):
            if own[g1] or own[g2]:
                paired[g1] = paired[g2] = True
                partner[g2 if own[g1] else g1] = True
        vg = np.flatnonzero(own & (collides | paired))
        if vg.size == 0:
            radius = 0.0
            others = np.zeros(0, dtype=int)
        else:
            off = np.linalg.norm(d.geom_xpos[vg] - d.xpos[bid], axis=1)
            radius = float(np.max(off + m.geom_rbound[vg] + m.geom_margin[vg]))
            ct, ca = m.geom_contype, m.geom_conaffinity
            meet = np.zeros(m.ngeom, dtype=bool)
            for g in vg.tolist():
                meet |= ((ct[g] & ca) != 0) | ((ct & ca[g]) != 0)
            others = np.flatnonzero(~own & (meet | partner))
        planes, spheres = [], []
        for g in others.tolist():
            margin = float(m.geom_margin[g])
            if int(m.geom_type[g]) == _PLANE:
                n = d.geom_xmat[g].reshape(3, 3)[:, 2]
                planes.append([*n.tolist(), float(n @ d.geom_xpos[g]) + margin])
            else:
                spheres.append([*d.geom_xpos[g].tolist(), float(m.geom_rbound[g]) + margin])
        gear = np.stack(
            [np.linalg.norm(m.actuator_gear[:, :3], axis=1),
             np.linalg.norm(m.actuator_gear[:, 3:6], axis=1)]
        )  # fmt: skip
        hi = np.abs(m.actuator_ctrlrange).max(axis=1)
        limit = np.where(m.actuator_ctrllimited.astype(bool), hi, np.inf)
        mass = float(m.body_subtreemass[bid])
        if not (np.all(np.isfinite(gear)) and mass > 0.0):
            return None
        com = float(np.linalg.norm(d.subtree_com[bid] - d.xpos[bid]))
        # the vehicle body's own smallest principal inertia bounds the whole vehicle's from below
        # (adding the rest adds positive semidefinite terms)
        inertia = float(m.body_inertia[bid].min())
        if not inertia > 0.0:
            return None
        return cls(
            radius,
            np.array(planes, dtype=float).reshape(-1, 4),
            np.array(spheres, dtype=float).reshape(-1, 4),
            com,
            mass,
            inertia,
            gear,
            limit,
            float(np.linalg.norm(m.opt.gravity)),
            float(m.opt.timestep),
        )

    def out_of_reach(self, x, v, w, ctrl, act, xfrc, qfrc_rot) -> np.ndarray:
        """Rows (n,) that no geom can touch within the step: positions ``x``, linear and
        angular velocities ``v``, ``w`` (n, 3), the actuator inputs ``ctrl`` and states ``act``
        (n, 4; None: no motor state) and the applied forces ``xfrc`` (n, 6) and rotor torques
        ``qfrc_rot`` (n, 3) of the step."""
        with np.errstate(all="ignore"):  # inf and NaN compare False: not out of reach
            return self._clear(x, v, w, ctrl, act, xfrc, qfrc_rot)

    def _clear(self, x, v, w, ctrl, act, xfrc, qfrc_rot) -> np.ndarray:
        def sq(a):  # squared row norms
            return np.einsum("ij,ij->i", a, a)

        if self.rotor_max is not None and act is None:
            rotor_f, rotor_t = self.rotor_max
        else:
            u = np.minimum(np.abs(ctrl), self.limit)
            if act is not None:
                u = np.maximum(u, np.abs(act))
            rotor_f, rotor_t = (u * self.gear0).sum(axis=1), (u * self.gear1).sum(axis=1)
        f = xfrc[:, :3]
        t = xfrc[:, 3:]
        force = np.sqrt(sq(f)) + rotor_f
        alpha = (np.sqrt(sq(t)) + np.sqrt(sq(qfrc_rot)) + rotor_t) * (1.0 / self.inertia)
        w2 = sq(w)
        v2 = sq(v)
        acc = self.g + force * (1.0 / self.mass) + (w2 + alpha) * self.com
        reach = self.reach0 + self.dt * (2.0 * np.sqrt(v2) + self.dt * acc)
        if self.planes.shape[0] == 1:
            clear = x @ self.planes[0, :3] - self.planes[0, 3]
        elif self.planes.shape[0]:
            clear = (x @ self.planes[:, :3].T - self.planes[:, 3]).min(axis=1)
        else:
            clear = np.full(x.shape[0], np.inf)
        if self.spheres.shape[0]:
            dist = np.sqrt(((x[:, None, :] - self.spheres[None, :, :3]) ** 2).sum(axis=2))
            clear = np.minimum(clear, (dist - self.spheres[:, 3]).min(axis=1))
        # an ordinary state only: nothing MuJoCo's checks could reset (to qpos0, maybe on
        # the floor) within the step, whose contacts the reset state would need
        calm = (v2 < 1e6) & (w2 < 1e6) & (acc < 1e4) & (alpha < 1e5) & (sq(x) < 1e16)
        return (clear > reach) & calm


def layout_key(plant: Plant) -> tuple:
    """What vehicles must share to be rows of one :class:`PlantBatch`: the sizes of everything
    ``MjData`` holds (every integer ``n*`` size of the model), where the vehicle's joint and
    body sit in it, and the branches of the rotor law (motor lag, rotor axes)."""
    m = plant.model
    sizes = tuple(
        (name, v)
        for name in dir(m)
        if name.startswith("n") and isinstance(v := getattr(m, name), int)
    )
    rotors = RotorArrays.signature(plant)
    return (sizes, plant.qpos_adr, plant.dof_adr, plant.body_id, rotors)


class RotorArrays:
    """:meth:`Plant.set_controls` over many vehicles of one :meth:`signature` (no air model).

    Args:
      plants: the vehicles' plants (their limits, gains, thrust factors, rotor inertias, spins
        and axes are read from them, as ``Plant.set_controls`` reads them).
    """

    @staticmethod
    def signature(plant: Plant) -> tuple:
        """The branches of ``set_controls`` a plant takes: (motor lag, flat rotor axes)."""
        return (plant._has_act, plant._flat)

    def __init__(self, plants: Sequence[Plant]) -> None:
        sigs = {self.signature(p) for p in plants}
        if len(sigs) != 1:
            raise ValueError(f"RotorArrays: the plants take different branches: {sorted(sigs)}")
        if any(p.air is not None for p in plants):
            raise ValueError("RotorArrays: a plant has an air model (set_air is scalar only)")
        self.has_act, self.flat = sigs.pop()

        def col(attr: str) -> np.ndarray:
            return np.array([float(getattr(p, attr)) for p in plants])[:, None]

        self.lo, self.hi, self.gain = col("_lo"), col("_hi"), col("_gain")
        self.inv_k, self.ir = col("_inv_k"), col("_ir")
        self.spins = np.array([p._spins for p in plants])  # d_i = -s_i, (n, 4)
        self.axes = np.array([p._axes for p in plants])  # (n, 4, 3)

    def apply(
        self, cmd: np.ndarray, act: np.ndarray | None, omega: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """The rotor forces (n, 4) [N] and the gyroscopic torque (n, 3) [N m] of commands
        ``cmd`` (n, 4), the motor states ``act`` (n, 4; None: ideal motors) and the body rates
        ``omega`` (n, 3), as ``Plant.set_controls`` computes them row by row."""
        f = cmd if act is None else act  # the thrust comes from the motor state, if any
        lo, hi = self.lo, self.hi
        f = np.where(lo > f, lo, f)  # lo if lo > f else f
        f = self.gain * np.where(hi < f, hi, f)  # g * (hi if hi < f else f)
        w = np.sqrt(np.where(f < 0.0, 0.0, f) * self.inv_k)
        s = self.spins
        p, q = omega[:, 0], omega[:, 1]
        n = f.shape[0]
        tau = np.zeros((n, 3))
        if self.flat:
            h = self.ir[:, 0] * (s[:, 0] * w[:, 0] + s[:, 1] * w[:, 1] + s[:, 2] * w[:, 2]
                                 + s[:, 3] * w[:, 3])  # fmt: skip
            tau[:, 0] = -h * q
            tau[:, 1] = h * p
        else:  # tilted rotors: h_r = Ir sum_i d_i w_i a_i, tau_g = -Omega x h_r
            r = omega[:, 2]
            ir = self.ir[:, 0]
            hx = np.zeros(n)
            hy = np.zeros(n)
            hz = np.zeros(n)
            for i in range(4):
                a = self.axes[:, i]
                k = ir * s[:, i] * w[:, i]
                hx = hx + k * a[:, 0]
                hy = hy + k * a[:, 1]
                hz = hz + k * a[:, 2]
            tau[:, 0] = -(q * hz - r * hy)
            tau[:, 1] = -(r * hx - p * hz)
            tau[:, 2] = -(p * hy - q * hx)
        return f, tau


class PlantBatch:
    """Vehicles of one :func:`layout_key` as the rows of one ``mujoco.batch.Batch``.

    Each row starts from its plant's current state (after ``Plant.reset``: the command, the
    motor state and the applied forces included) and runs on its plant's own model.

    Args:
      plants: the vehicles' plants, one layout.
      nthread: threads of the physics call (:data:`PHYSICS_THREADS`).
    """

    def __init__(self, plants: Sequence[Plant], nthread: int = PHYSICS_THREADS) -> None:
        self.plants = list(plants)
        p0 = self.plants[0]
        m0 = p0.model
        n = len(self.plants)
        b = self.batch = Batch(m0, n, nthread, persistent=False)
        # collision detection skipped where it cannot find a contact (ContactReach): per row
        # on the batch's own copy of the model, or, when the vehicles run on their own models
        # (set_models), per distinct model for all its rows at once, on those models (a copy
        # each would double their memory: the scene's textures make one 5 MB); their flags are
        # restored whenever a plant is synced and at the end (restore)
        first: dict[int, int] = {}  # model -> its place among the distinct models
        distinct: list[Plant] = []  # the first plant of each distinct model
        for p in self.plants:
            if first.setdefault(id(p.model), len(first)) == len(distinct):
                distinct.append(p)
        index = np.array([first[id(p.model)] for p in self.plants], dtype=np.int64)
        self.reach = None
        self.models: list[mujoco.MjModel] | None = None
        if CULL_CONTACTS:
            reaches = [ContactReach.of(p) for p in distinct]
            if all(not (p.model.opt.disableflags & _NO_CONTACT) for p in distinct):
                self.reach = reaches[0] if len(distinct) == 1 else ContactReach.rows(reaches, index)
        if len(distinct) > 1:
            b.set_models([p.model for p in self.plants])
            if self.reach is not None:
                self.models = [p.model for p in distinct]
                self.group = index
                self.base = [int(mm.opt.disableflags) for mm in self.models]
                self.culled_now = np.zeros(len(distinct), dtype=bool)
        elif self.reach is not None:
            self.flags = b.expand("opt.disableflags")
            self.base_flags = self.flags.copy()
            self.culled = self.base_flags | _NO_CONTACT
        for k, p in enumerate(self.plants):
            mujoco.mj_getState(p.model, p.data, b.state[k], _STATE)
        # the rotor law as array code (vehicles with an air model write their own wrench)
        self.rotors = None if p0.air is not None else RotorArrays(self.plants)
        qa, va, bid = p0.qpos_adr, p0.dof_adr, p0.body_id
        self.qpos = b.bind("qpos")[:, qa : qa + 7]
        self.qvel = b.bind("qvel")[:, va : va + 6]
        self.omega = b.bind("qvel")[:, va + 3 : va + 6]
        self.act = b.bind("act")[:, :4] if p0._has_act else None
        self.ctrl = b.bind("ctrl")[:, :4]
        self.qfrc_rot = b.bind("qfrc_applied")[:, va + 3 : va + 6]
        self.xfrc = b.bind("xfrc_applied")[:, bid]
        self.sensordata = b.bind("sensordata")
        self.ncon = b.bind("ncon")
        self.counts = b.warning[:, :, 1]
        # (no forward here: the batch's calls check the state, and a diverged initial state
        # would be reset to qpos0 before its first step; the bound outputs are zero until the
        # first step, so the sensors of the current states come from the plants)
        self.sensordata0 = np.array([p.data.sensordata for p in self.plants])

    def set_controls(self, cmd: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Writes the commands (n, 4) [N] and their gyroscopic torques into the rows;
        returns the rotor forces and the torques (``Plant.forces``, ``Plant.gyro_torque``)."""
        if self.rotors is None:
            raise ValueError("PlantBatch.set_controls: the vehicles have an air model")
        forces, tau = self.rotors.apply(cmd, self.act, self.omega)
        self.ctrl[...] = cmd
        self.qfrc_rot[...] = tau
        return forces, tau

    def step(self, rows: np.ndarray | None, warned: list[str]) -> dict[int, list[str]]:
        """One physics step of ``rows`` (a boolean mask; None: all), as ``Plant.step``.

        Args:
          rows: which rows step.
          warned: the list MuJoCo's warnings are collected into (``plant.mujoco_warnings``);
            the messages of this call are taken out of it.

        Returns:
          MuJoCo's warnings of this step by row (empty: none). A row warns at most once per
          kind (MuJoCo's rule for one ``MjData``) and a warned vehicle stops, so the rows
          that warn here had no count before: each gets as many messages, in row order, as
          kinds it counts now.
        """
        n_warned = len(warned)
        if self.reach is not None:
            far = self.reach.out_of_reach(
                self.qpos[:, :3], self.qvel[:, :3], self.omega, self.ctrl, self.act,
                self.xfrc, self.qfrc_rot,
            )  # fmt: skip
            if self.models is None:
                self.flags[...] = np.where(far, self.culled, self.base_flags)
            else:  # a model's rows share its flags: culled when all of them are out of reach
                blocked = np.bincount(self.group, weights=~far, minlength=len(self.models))
                want = blocked == 0.0
                for j in np.flatnonzero(want != self.culled_now).tolist():
                    flags = self.base[j] | _NO_CONTACT if want[j] else self.base[j]
                    self.models[j].opt.disableflags = flags
                self.culled_now = want
        self.batch.step(rows, 1, _ACC)
        if len(warned) == n_warned:
            return {}
        new = warned[n_warned:]
        del warned[n_warned:]
        kinds = self.counts > 0
        if rows is not None:
            kinds &= rows[:, None]
        per = kinds.sum(axis=1)
        hit = np.flatnonzero(per).tolist()
        if int(per.sum()) != len(new):  # not one message per new kind: each gets them all
            return {k: list(new) for k in hit}
        out: dict[int, list[str]] = {}
        j = 0
        for k in hit:
            out[k] = new[j : j + int(per[k])]
            j += int(per[k])
        return out

    def restore(self) -> None:
        """The vehicles' own models with the flags they came with (after culling on them)."""
        if self.models is not None:
            for mm, flags in zip(self.models, self.base, strict=True):
                mm.opt.disableflags = flags
            self.culled_now[:] = False

    def set_disturbance(self, k: int, force: Sequence[float], torque: Sequence[float]) -> None:
        """``Plant.set_disturbance`` of row k."""
        x = self.xfrc[k]
        x[0], x[1], x[2] = force
        x[3], x[4], x[5] = torque

    def sync(self, k: int, forces: np.ndarray, tau: np.ndarray) -> None:
        """Row k's state into its plant's ``MjData``, with ``mj_forward`` (its warnings are
        dropped: the step that led here has reported its own), and its plant's ``forces`` and
        ``gyro_torque`` of the last command."""
        p = self.plants[k]
        if self.models is not None:  # its model as it was (its contacts are read next)
            j = int(self.group[k])
            self.models[j].opt.disableflags = self.base[j]
            self.culled_now[j] = False
        self.batch.get_data(k, p.data)
        with mujoco_warnings():
            mujoco.mj_forward(p.model, p.data)
        f = forces.tolist()
        t = tau.tolist()
        p.forces = (f[0], f[1], f[2], f[3])
        p.gyro_torque = (t[0], t[1], t[2])


__all__ = [
    "CULL_CONTACTS",
    "PHYSICS_THREADS",
    "ContactReach",
    "PlantBatch",
    "RotorArrays",
    "layout_key",
]
