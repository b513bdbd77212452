"""The plant: the only module that owns ``MjModel``/``MjData``.

It loads the MJCF scene, applies a scenario's parameter overrides by editing the ``MjSpec`` before
compiling, reads the vehicle parameters back from the compiled model, steps the physics, applies
disturbances and the rotor gyroscopic torque, and exposes the raw sensor block for the sensor layer.

What happens in one :meth:`Plant.step` (state x_i at time t_i, command u_i already set):

1. ``mj_step``: RK4 (or the scenario's integrator) from t_i to t_i + dt with u_i, the disturbance
   wrench and the gyroscopic torque held constant over the step (zero-order hold).
2. ``mj_forward`` at the new state, so that ``data.sensordata`` describes x_{i+1}. (``mj_step``
   leaves the sensors of the state it started from.) The accelerometer then reads the specific
   force with the command still held from step i, which is what a real IMU sees at that instant.

Under RK4, step 1 is done as ``mj_step`` does it minus the work already done by the previous
step's ``mj_forward`` (see :meth:`Plant.step`): bit-identical, about 1 us cheaper per step.
"""

from __future__ import annotations

import math
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Protocol

import mujoco
import numpy as np

from quadmj.controllers.base import VehicleParams
from quadmj.resources import default_scene

DEFAULT_SCENE: Path = default_scene()
"""The shipped MJCF scene (``quadmj/assets/scene.xml``, found through importlib.resources)."""

# Names of the MJCF elements the code touches (resolved to ids once, in Plant.__init__).
BODY = "quadrotor"
IMU_SITE = "imu"
ROTOR_SITES = ("r1", "r2", "r3", "r4")
ACTUATORS = ("thrust1", "thrust2", "thrust3", "thrust4")
SENSORS = ("position", "accelerometer", "gyro")
NUMERIC_K = "thrust_factor"
NUMERIC_C = "drag_factor"
NUMERIC_IR = "rotor_inertia"
NUMERIC_W = "rotor_speed_range"
# Spin direction of each rotor along +zB: 1 and 3 clockwise seen from above (-zB), 2 and 4 ccw.
SPIN = (-1.0, 1.0, -1.0, 1.0)

_STAGE_VEL = mujoco.mjtStage.mjSTAGE_VEL

INTEGRATORS = {
    "RK4": mujoco.mjtIntegrator.mjINT_RK4,
    "Euler": mujoco.mjtIntegrator.mjINT_EULER,
    "implicit": mujoco.mjtIntegrator.mjINT_IMPLICIT,
    "implicitfast": mujoco.mjtIntegrator.mjINT_IMPLICITFAST,
}


class ModelError(ValueError):
    """The MJCF does not describe a quadmj quadrotor (missing element, inconsistent numbers)."""


@contextmanager
def mujoco_warnings() -> Iterator[list[str]]:
    """Collects MuJoCo's warnings (e.g. "Nan, Inf or huge value in QACC") into a list.

    Without a handler MuJoCo appends them to ``MUJOCO_LOG.TXT`` in the working directory and,
    for a diverging state, silently resets the simulation to ``qpos0``: a run would teleport
    instead of stopping. The handler is process-global in MuJoCo, so the previous one is
    restored on exit.
    """
    caught: list[str] = []
    previous = mujoco.get_mju_user_warning()
    mujoco.set_mju_user_warning(caught.append)
    try:
        yield caught
    finally:
        mujoco.set_mju_user_warning(previous)


class PlantOverrides(Protocol):
    """The scenario's ``plant:`` section, as far as the plant reads it (see quadmj.scenario)."""

    # Read-only members (properties), so that the frozen PlantConfig satisfies the protocol.
    @property
    def integrator(self) -> str: ...
    @property
    def mass_scale(self) -> float: ...
    @property
    def inertia_scale(self) -> tuple[float, float, float]: ...
    @property
    def thrust_factor_scale(self) -> float: ...
    @property
    def drag_factor_scale(self) -> float: ...
    @property
    def rotor_speed_min(self) -> float | None: ...
    @property
    def rotor_speed_max(self) -> float | None: ...
    @property
    def motor_time_constant(self) -> float: ...


def _numeric(spec: mujoco.MjSpec, name: str) -> mujoco.MjsNumeric:
    num = spec.numeric(name)
    if num is None:
        raise ModelError(f"the model has no <numeric name='{name}'>")
    return num


def _sync_derived(spec: mujoco.MjSpec, actuator_gain: float = 1.0) -> None:
    """Rewrites the derived actuator attributes (yaw gear, ctrlrange) from the primary numbers.

    Args:
      spec: the spec to edit.
      actuator_gain: plant thrust per unit command. A thrust-factor error s = k_true/k_nominal
        makes a command meant as f = k_nominal w^2 produce k_true w^2 = s f, so the gain is s and
        the command range stays the nominal one (see :func:`apply_overrides`).
    """
    k = float(_numeric(spec, NUMERIC_K).data[0])
    c = float(_numeric(spec, NUMERIC_C).data[0])
    w_min, w_max = (float(x) for x in _numeric(spec, NUMERIC_W).data)
    kappa = c / k
    for name, spin in zip(ACTUATORS, SPIN, strict=True):
        act = spec.actuator(name)
        # Reaction to the rotor's drag opposes its spin: +c w^2 for a rotor spinning about -zB.
        act.gear = [0.0, 0.0, 1.0, 0.0, 0.0, -spin * kappa]
        f_min = k * w_min**2 / actuator_gain
        f_max = k * w_max**2 / actuator_gain
        act.ctrlrange = [f_min, f_max]
        act.gainprm[0] = actuator_gain


def load_spec(path: str | Path = DEFAULT_SCENE) -> mujoco.MjSpec:
    """Parses an MJCF file into a spec (nothing compiled yet).

    MuJoCo's warnings while parsing (e.g. for a file without an extension) are caught, so that
    no ``MUJOCO_LOG.TXT`` appears in the working directory.

    Raises:
      ModelError: the file cannot be parsed as MJCF; the message is MuJoCo's, on one line.
    """
    with mujoco_warnings() as warnings:
        try:
            return mujoco.MjSpec.from_file(str(path))
        except ValueError as exc:
            detail = " ".join([str(exc), *warnings]).split()
            raise ModelError(f"not a valid MJCF model: {' '.join(detail)}") from exc


def apply_overrides(spec: mujoco.MjSpec, cfg: PlantOverrides, timestep: float) -> None:
    """Edits the spec for a model-mismatch study, before compiling.

    * ``mass_scale``, ``inertia_scale``: scale the vehicle body's explicit inertial.
    * ``thrust_factor_scale`` s_k: the plant's k becomes s_k k. Commands keep their meaning
      ("nominal thrust", i.e. a rotor-speed command w = sqrt(f/k_nominal)), so the actuator gain
      becomes s_k and ctrlrange stays [k_nom w_min^2, k_nom w_max^2].
    * ``drag_factor_scale``: the plant's c; the yaw gear is c_true/k_true.
    * ``rotor_speed_min``/``max``: the rotor speed limits, hence ctrlrange.
    * ``motor_time_constant`` tau > 0: first-order motor lag as MuJoCo actuator dynamics
      (``filter`` under RK4, ``filterexact`` otherwise: see the comment below).
    """
    spec.option.timestep = timestep
    spec.option.integrator = INTEGRATORS[cfg.integrator]
    body = spec.body(BODY)
    if body is None:
        raise ModelError(f"the model has no body '{BODY}'")
    body.mass = body.mass * cfg.mass_scale
    body.inertia = [i * s for i, s in zip(body.inertia, cfg.inertia_scale, strict=True)]
    k_num = _numeric(spec, NUMERIC_K)
    k_nominal = float(k_num.data[0])
    k_num.data = [k_nominal * cfg.thrust_factor_scale]
    c_num = _numeric(spec, NUMERIC_C)
    c_num.data = [float(c_num.data[0]) * cfg.drag_factor_scale]
    w_num = _numeric(spec, NUMERIC_W)
    w_min, w_max = (float(x) for x in w_num.data)
    w_min = w_min if cfg.rotor_speed_min is None else cfg.rotor_speed_min
    w_max = w_max if cfg.rotor_speed_max is None else cfg.rotor_speed_max
    if not 0.0 <= w_min < w_max:
        raise ModelError(f"rotor speed limits must satisfy 0 <= min < max, got {w_min}, {w_max}")
    w_num.data = [w_min, w_max]
    _sync_derived(spec, actuator_gain=cfg.thrust_factor_scale)
    tau = cfg.motor_time_constant
    # MuJoCo quirk (4.0.1, measured): with RK4, `filterexact` applies its exact one-step update
    # inside every Runge-Kutta stage and lands 2.5 % low after one step of a 20 ms lag; plain
    # `filter` (act_dot = (u - act)/tau) is integrated by RK4 itself and matches 1 - e^(-t/tau) to
    # 1e-8. With the first-order integrators `filterexact` is the exact one.
    rk4 = cfg.integrator == "RK4"
    dyn = mujoco.mjtDyn.mjDYN_FILTER if rk4 else mujoco.mjtDyn.mjDYN_FILTEREXACT
    for name in ACTUATORS:
        act = spec.actuator(name)
        if tau > 0.0:
            act.dyntype = dyn
            act.dynprm[0] = tau
        else:
            act.dyntype = mujoco.mjtDyn.mjDYN_NONE


def _model_numeric(model: mujoco.MjModel, name: str) -> np.ndarray:
    try:
        return np.asarray(model.numeric(name).data, dtype=float)
    except KeyError as exc:
        raise ModelError(f"the model has no <numeric name='{name}'>") from exc


def vehicle_params(model: mujoco.MjModel, check: bool = True) -> VehicleParams:
    """Reads the vehicle parameters back from a compiled model (the single source of truth).

    Args:
      model: compiled quadmj quadrotor (the vehicle body, rotor sites, thrust actuators).
      check: also verify that the derived attributes (yaw gear, ctrlrange, arm symmetry, CoM at the
        body origin, rotor axes along zB) agree with the primary numbers.

    Raises:
      ModelError: when an element is missing or the numbers are inconsistent.
    """
    try:
        bid = model.body(BODY).id
        site_ids = [model.site(s).id for s in ROTOR_SITES]
        act_ids = [model.actuator(a).id for a in ACTUATORS]
    except KeyError as exc:
        raise ModelError(f"the model lacks a quadmj element: {exc}") from exc
    k = float(_model_numeric(model, NUMERIC_K)[0])
    c = float(_model_numeric(model, NUMERIC_C)[0])
    ir = float(_model_numeric(model, NUMERIC_IR)[0])
    w_min, w_max = (float(x) for x in _model_numeric(model, NUMERIC_W))
    arms = [float(np.hypot(*model.site_pos[s][:2])) for s in site_ids]
    arm = arms[0]
    if check:
        if not np.allclose(arms, arm, rtol=1e-12, atol=0):
            raise ModelError(f"rotor sites are not at equal arm lengths: {arms}")
        if np.abs(model.body_ipos[bid]).max() > 1e-12:
            raise ModelError("the vehicle's centre of mass must be at its body origin")
        gain = float(model.actuator_gainprm[act_ids[0], 0])
        for a, spin in zip(act_ids, SPIN, strict=True):
            want = np.array([0, 0, 1, 0, 0, -spin * c / k])
            if not np.allclose(model.actuator_gear[a], want, rtol=1e-12, atol=1e-15):
                raise ModelError(
                    f"actuator {model.actuator(a).name}: gear {model.actuator_gear[a]} does not "
                    f"match the drag/thrust ratio c/k = {c / k!r} and the spin directions"
                )
            want_range = np.array([k * w_min**2, k * w_max**2]) / gain
            if not np.allclose(model.actuator_ctrlrange[a], want_range, rtol=1e-12, atol=1e-15):
                raise ModelError(
                    f"actuator {model.actuator(a).name}: ctrlrange {model.actuator_ctrlrange[a]} "
                    f"does not match [k w_min^2, k w_max^2] = {want_range}"
                )
    return VehicleParams(
        mass=float(model.body_mass[bid]),
        inertia=(
            float(model.body_inertia[bid, 0]),
            float(model.body_inertia[bid, 1]),
            float(model.body_inertia[bid, 2]),
        ),
        arm=arm,
        thrust_factor=k,
        drag_factor=c,
        rotor_inertia=ir,
        rotor_speed_min=w_min,
        rotor_speed_max=w_max,
        gravity=float(-model.opt.gravity[2]),
    )


@dataclass(frozen=True, slots=True)
class SensorLayout:
    """Where each MuJoCo sensor lives in ``data.sensordata`` (start index, size)."""

    position: tuple[int, int]
    accelerometer: tuple[int, int]
    gyro: tuple[int, int]


class Plant:
    """A compiled quadrotor scene with its data, stepped by the run loop.

    Args:
      model: the compiled (possibly overridden) model.
    """

    def __init__(self, model: mujoco.MjModel):
        self.model = model
        self.data = mujoco.MjData(model)
        self.vehicle = vehicle_params(model)
        self.dt = float(model.opt.timestep)
        self.body_id = model.body(BODY).id
        jnt = model.body_jntadr[self.body_id]
        if jnt < 0 or model.jnt_type[jnt] != mujoco.mjtJoint.mjJNT_FREE:
            raise ModelError(f"body '{BODY}' must have a free joint")
        self.qpos_adr = int(model.jnt_qposadr[jnt])
        self.dof_adr = int(model.jnt_dofadr[jnt])
        self.act_ids = tuple(model.actuator(a).id for a in ACTUATORS)
        if self.act_ids != (0, 1, 2, 3):
            raise ModelError("the four thrust actuators must be the model's first actuators")
        self._has_act = model.na > 0
        self._rk4 = int(model.opt.integrator) == int(mujoco.mjtIntegrator.mjINT_RK4)
        gain = float(model.actuator_gainprm[0, 0])
        # rotor speed from actual thrust: w = sqrt(f / k_true)
        self._inv_k = 1.0 / self.vehicle.thrust_factor
        self._ir = self.vehicle.rotor_inertia
        self._gain = gain
        # Command limits as Python floats (all four actuators share them, see vehicle_params).
        self._lo, self._hi = (float(x) for x in model.actuator_ctrlrange[0])
        self.layout = SensorLayout(*(self._sensor(name) for name in SENSORS))
        # Views into MjData, resolved once (MjData's buffers never move).
        d = self.data
        v = self.dof_adr
        self._ctrl = d.ctrl[:4]
        self._thrust_state = d.act[:4] if self._has_act else self._ctrl
        self._xfrc = d.xfrc_applied[self.body_id]
        self._qfrc_rot = d.qfrc_applied[v + 3 : v + 6]
        self._omega = d.qvel[v + 3 : v + 6]
        # The same buffers as memoryviews, for set_controls: a memoryview item read or write of a
        # float costs a third of numpy's (same float64 memory, same values).
        # (cast through bytes to the same "d" format: typed as float views)
        self._ctrl_mv = memoryview(self._ctrl).cast("B").cast("d")
        self._omega_mv = memoryview(self._omega).cast("B").cast("d")
        self._qfrc_rot_mv = memoryview(self._qfrc_rot).cast("B").cast("d")
        self.gyro_torque: tuple[float, float, float] = (0.0, 0.0, 0.0)
        self.forces: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)

    @classmethod
    def from_file(
        cls,
        path: str | Path = DEFAULT_SCENE,
        overrides: PlantOverrides | None = None,
        timestep: float | None = None,
    ) -> Plant:
        """Loads, overrides and compiles a scene."""
        spec = load_spec(path)
        if overrides is not None:
            apply_overrides(spec, overrides, timestep or spec.option.timestep)
        elif timestep is not None:
            spec.option.timestep = timestep
        return cls(spec.compile())

    def _sensor(self, name: str) -> tuple[int, int]:
        try:
            s = self.model.sensor(name)
        except KeyError as exc:
            raise ModelError(f"the model has no sensor '{name}'") from exc
        return int(s.adr[0]), int(s.dim[0])

    def reset(
        self,
        position: Sequence[float],
        quaternion: Sequence[float],
        velocity: Sequence[float] = (0.0, 0.0, 0.0),
        angular_velocity: Sequence[float] = (0.0, 0.0, 0.0),
        controls: Sequence[float] | None = None,
    ) -> None:
        """Sets the free-body state (quaternion w x y z, angular velocity in B) and runs forward.

        ``controls`` (default: hover thrust m g/4 per rotor) are also the initial motor state when
        the motors have a lag, so the run starts from steady rotors.
        """
        m, d = self.model, self.data
        mujoco.mj_resetData(m, d)
        q, v = self.qpos_adr, self.dof_adr
        d.qpos[q : q + 3] = position
        quat = np.asarray(quaternion, dtype=float)
        d.qpos[q + 3 : q + 7] = quat / np.linalg.norm(quat)
        d.qvel[v : v + 3] = velocity
        d.qvel[v + 3 : v + 6] = angular_velocity
        if controls is None:
            hover = self.vehicle.mass * self.vehicle.gravity / 4.0 / self._gain
            controls = (hover,) * 4
        if self._has_act:
            d.act[:4] = np.clip(controls, m.actuator_ctrlrange[:4, 0], m.actuator_ctrlrange[:4, 1])
        self.set_controls(controls)
        mujoco.mj_forward(m, d)

    def set_controls(self, thrust: Sequence[float]) -> None:
        """Writes the rotor thrust commands [N] and updates the gyroscopic torque to match.

        Sets :attr:`forces`, the thrust the rotors produce during the coming step (after the
        limits and the motor lag), and :attr:`gyro_torque`. The run loop calls this every
        physics step: MjData is read and written through memoryviews, and min/max are written
        out (the builtins cost 10x more here).
        """
        f1, f2, f3, f4 = thrust
        c = self._ctrl_mv
        try:
            c[0] = f1
            c[1] = f2
            c[2] = f3
            c[3] = f4
        except TypeError:  # not floats (e.g. ints): numpy converts them, as it always did
            self._ctrl[0], self._ctrl[1], self._ctrl[2], self._ctrl[3] = f1, f2, f3, f4
            f1, f2, f3, f4 = self._ctrl.tolist()
        if self._has_act:  # the thrust comes from the motor state
            f1, f2, f3, f4 = self._thrust_state.tolist()
        # the rotors' thrust: gain * min(max(x, lo), hi) per rotor, x the command or the motor
        # state
        lo, hi, g = self._lo, self._hi, self._gain
        f1 = lo if lo > f1 else f1
        f2 = lo if lo > f2 else f2
        f3 = lo if lo > f3 else f3
        f4 = lo if lo > f4 else f4
        f1 = g * (hi if hi < f1 else f1)
        f2 = g * (hi if hi < f2 else f2)
        f3 = g * (hi if hi < f3 else f3)
        f4 = g * (hi if hi < f4 else f4)
        self.forces = (f1, f2, f3, f4)
        # Rotor gyroscopics, CONTROL_SPEC 2.2/2.3: tau_g = -Omega x (h_r e3) = h_r (-q, p, 0),
        # h_r = Ir sum_i s_i w_i with s_i the spin sign along +zB, w_i = sqrt(max(f_i, 0) / k).
        # Free-joint angular dofs are in the body frame, so the torque is written straight into
        # their qfrc_applied entries.
        ik = self._inv_k
        sqrt = math.sqrt
        h = self._ir * (
            -sqrt((0.0 if f1 < 0.0 else f1) * ik)
            + sqrt((0.0 if f2 < 0.0 else f2) * ik)
            - sqrt((0.0 if f3 < 0.0 else f3) * ik)
            + sqrt((0.0 if f4 < 0.0 else f4) * ik)
        )
        om = self._omega_mv
        tx, ty = -h * om[1], h * om[0]
        g3 = self._qfrc_rot_mv
        g3[0] = tx
        g3[1] = ty
        g3[2] = 0.0
        self.gyro_torque = (tx, ty, 0.0)

    def set_disturbance(self, force: Sequence[float], torque: Sequence[float]) -> None:
        """External wrench on the vehicle's CoM, world frame [N], [N m], held over the next step."""
        x = self._xfrc
        x[0], x[1], x[2] = force
        x[3], x[4], x[5] = torque

    def step(self) -> None:
        """Advances the physics by one timestep and refreshes the sensors (see module docstring).

        Under RK4 this is ``mj_step`` + ``mj_forward`` without recomputing what is already
        known: ``mj_step`` starts with a full ``mj_forward``, but the position and velocity
        stages of the current state were computed by the ``mj_forward`` that ended the previous
        step (or :meth:`reset`), and only the controls and applied forces changed since, which
        enter at the acceleration stage. So ``mj_forwardSkip(mjSTAGE_VEL, skipsensor=1)``, then
        ``mj_step``'s own divergence checks (``mj_checkPos/Vel/Acc``: a NaN, inf or |x| > 1e10
        in qpos, qvel or qacc warns and resets to ``qpos0``, exactly as in ``mj_step``), then
        ``mj_RungeKutta``: the same arithmetic, bit for bit (checked on whole episodes), ~25 %
        cheaper. After a divergence the reset state is not refreshed before integrating (the
        run stops there anyway). Other integrators use ``mj_step``.
        """
        m, d = self.model, self.data
        if self._rk4:
            mujoco.mj_forwardSkip(m, d, _STAGE_VEL, 1)
            mujoco.mj_checkPos(m, d)
            mujoco.mj_checkVel(m, d)
            mujoco.mj_checkAcc(m, d)
            mujoco.mj_RungeKutta(m, d, 4)
        else:
            mujoco.mj_step(m, d)
        mujoco.mj_forward(m, d)

    def floor_contact(self) -> bool:
        """True when any contact involves the vehicle and a geom of another body."""
        d = self.data
        if d.ncon == 0:
            return False
        body = self.model.geom_bodyid
        bid = self.body_id
        return any((body[c.geom[0]] == bid) != (body[c.geom[1]] == bid) for c in d.contact)
