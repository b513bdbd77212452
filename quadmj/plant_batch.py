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
        if any(p.model is not m0 for p in self.plants):
            b.set_models([p.model for p in self.plants])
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
        self.batch.get_data(k, p.data)
        with mujoco_warnings():
            mujoco.mj_forward(p.model, p.data)
        f = forces.tolist()
        t = tau.tolist()
        p.forces = (f[0], f[1], f[2], f[3])
        p.gyro_torque = (t[0], t[1], t[2])


__all__ = ["PHYSICS_THREADS", "PlantBatch", "RotorArrays", "layout_key"]
