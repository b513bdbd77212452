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

from quadmj import aero
from quadmj.allocation import Allocator, is_paper_layout, mixing
from quadmj.controllers.base import VehicleParams
from quadmj.resources import default_scene, default_vehicle

DEFAULT_SCENE: Path = default_scene()
"""The shipped MJCF scene (``quadmj/assets/scene.xml``: floor, light and sky, no vehicle; found
through importlib.resources). The vehicle is attached into it (:func:`load_spec`)."""

DEFAULT_VEHICLE: Path = default_vehicle()
"""The paper's vehicle (``quadmj/assets/quadrotor.xml``), attached into a scene by default."""

# Names of the MJCF elements the code touches (resolved to ids once, in Plant.__init__).
BODY = "quadrotor"
"""The paper's vehicle body. Any vehicle's body is the one that carries the ``imu`` site."""
IMU_SITE = "imu"
ROTOR_SITES = ("r1", "r2", "r3", "r4")
ACTUATORS = ("thrust1", "thrust2", "thrust3", "thrust4")
SENSORS = ("position", "accelerometer", "gyro")
NUMERIC_K = "thrust_factor"
NUMERIC_C = "drag_factor"
NUMERIC_IR = "rotor_inertia"
NUMERIC_W = "rotor_speed_range"
NUMERIC_TAU = "motor_time_constant"
"""Optional numeric: the vehicle's first-order motor lag [s] (absent: ideal motors)."""
REQUIRED_NUMERICS = (NUMERIC_K, NUMERIC_C, NUMERIC_IR, NUMERIC_W)
NUMERIC_RADIUS = "rotor_radius"
"""Optional numeric: the rotor radius R_r [m] (the ground effect: quadmj.aero)."""
NUMERIC_GROUND = "ground_effect"
"""Optional numeric, written by ``plant.aerodynamics.ground_effect``: 0 switches it off."""
# The paper's rotors' angular-velocity direction along +zB (-s_i of VehicleParams.rotor_spins):
# 1 and 3 clockwise seen from above (-zB), 2 and 4 ccw. Any vehicle's come from the sign of its
# yaw gears (vehicle_params).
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
    def motor_time_constant(self) -> float | None: ...

    # (``aerodynamics``, an aero.AeroOverrides or None, is read with getattr: optional)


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
    for name in ACTUATORS:
        act = spec.actuator(name)
        if act is None:
            raise ModelError(f"the model has no actuator '{name}'")
        spin = _spin_of_gear(float(act.gear[5]), name)
        # Reaction to the rotor's drag opposes its spin: +c w^2 for a rotor spinning about -zB.
        act.gear = [0.0, 0.0, 1.0, 0.0, 0.0, spin * kappa]
        f_min = k * w_min**2 / actuator_gain
        f_max = k * w_max**2 / actuator_gain
        act.ctrlrange = [f_min, f_max]
        act.gainprm[0] = actuator_gain


def _spin_of_gear(yaw_gear: float, name: str) -> float:
    """A rotor's spin sign s (+1 clockwise from above) from its yaw gear s c/k (VehicleParams)."""
    if not yaw_gear or not math.isfinite(yaw_gear):
        raise ModelError(
            f"actuator {name}: its yaw gear (6th gear entry) must be +-c/k, with the sign of the "
            f"rotor's drag reaction, got {yaw_gear!r}"
        )
    return 1.0 if yaw_gear > 0.0 else -1.0


def _parse(path: str | Path) -> mujoco.MjSpec:
    with mujoco_warnings() as warnings:
        try:
            return mujoco.MjSpec.from_file(str(path))
        except ValueError as exc:
            detail = " ".join([str(exc), *warnings]).split()
            raise ModelError(f"not a valid MJCF model: {' '.join(detail)}") from exc


def load_spec(path: str | Path = DEFAULT_SCENE, vehicle: str | Path | None = None) -> mujoco.MjSpec:
    """Parses an MJCF scene, with a vehicle attached into it, into a spec (nothing compiled yet).

    Args:
      path: the scene: with ``vehicle``, a scene without a vehicle (floor, lights); without it,
        a full scene that contains one (a custom ``plant.model``). The default scene has no
        vehicle, so ``load_spec()`` alone attaches the paper's vehicle.
      vehicle: a vehicle MJCF (docs/plant.md, "Vehicles"), attached at the world origin with
        ``MjSpec.attach``: no name prefix (the plant finds its elements by their names) and
        MuJoCo's ``merge`` conflict policy, so the vehicle's ``<option>`` (gravity, time step,
        integrator) is kept; its ``<compiler>`` settings keep applying to its own elements.
        For the paper's vehicle the compiled model is identical, array for array, to the
        earlier scene that ``<include>``-d it (tested).

    MuJoCo's warnings while parsing and attaching (e.g. for a file without an extension, or the
    merge notices) are caught, so that no ``MUJOCO_LOG.TXT`` appears in the working directory.

    Raises:
      ModelError: a file cannot be parsed as MJCF, or the vehicle cannot be attached; the
        message is MuJoCo's, on one line.
    """
    if vehicle is None and Path(path) == DEFAULT_SCENE:
        vehicle = DEFAULT_VEHICLE
    scene = _parse(path)
    if vehicle is None:
        return scene
    child = _parse(vehicle)
    _adopt_option(scene, child)
    scene.compiler.conflict = mujoco.mjtConflict.mjCONFLICT_MERGE
    with mujoco_warnings() as warnings, _python_warnings_ignored():
        try:
            scene.attach(child, frame=scene.worldbody.add_frame(), prefix="")
        except ValueError as exc:
            detail = " ".join([str(exc), *warnings]).split()
            raise ModelError(f"cannot attach the vehicle: {' '.join(detail)}") from exc
    return scene


def _adopt_option(scene: mujoco.MjSpec, vehicle: mujoco.MjSpec) -> None:
    """Copies every ``<option>`` attribute the vehicle sets (differs from MuJoCo's default) into
    the scene, as MuJoCo's ``merge`` attach policy does, without its conflict notices."""
    default = mujoco.MjSpec().option
    for name in dir(default):
        if name.startswith("_"):
            continue
        value = getattr(vehicle.option, name)
        if callable(value):
            continue
        if not np.array_equal(np.asarray(value), np.asarray(getattr(default, name))):
            setattr(scene.option, name, value)


@contextmanager
def _python_warnings_ignored() -> Iterator[None]:
    # The bindings repeat MuJoCo's attach notices ("policy is 'merge'", "empty prefix") as
    # Python UserWarnings, at attach and again at compile.
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        yield


def load_model(
    path: str | Path = DEFAULT_SCENE, vehicle: str | Path | None = None
) -> mujoco.MjModel:
    """The compiled scene with its vehicle, no overrides: ``compile_spec(load_spec(...))``.

    ``load_model()`` is the shipped model: the paper's vehicle in the shipped scene.
    """
    try:
        return compile_spec(load_spec(path, vehicle))
    except ValueError as exc:
        raise ModelError(f"does not compile: {exc}") from exc


def compile_spec(spec: mujoco.MjSpec) -> mujoco.MjModel:
    """Compiles a spec from :func:`load_spec` with MuJoCo's warnings caught.

    Raises:
      ValueError: MuJoCo's compile error (as ``MjSpec.compile``), its warnings appended.
    """
    with mujoco_warnings() as warnings, _python_warnings_ignored():
        try:
            return spec.compile()
        except ValueError as exc:
            raise ValueError(" ".join(" ".join([str(exc), *warnings]).split())) from exc


def _spec_body(spec: mujoco.MjSpec) -> mujoco.MjsBody:
    site = spec.site(IMU_SITE)
    if site is None:
        raise ModelError(f"the model has no site '{IMU_SITE}' (it marks the vehicle body)")
    return site.parent


def apply_overrides(spec: mujoco.MjSpec, cfg: PlantOverrides, timestep: float) -> None:
    """Edits the spec for a model-mismatch study, before compiling.

    * ``mass_scale``, ``inertia_scale``: scale the vehicle body's explicit inertial.
    * ``thrust_factor_scale`` s_k: the plant's k becomes s_k k. Commands keep their meaning
      ("nominal thrust", i.e. a rotor-speed command w = sqrt(f/k_nominal)), so the actuator gain
      becomes s_k and ctrlrange stays [k_nom w_min^2, k_nom w_max^2].
    * ``drag_factor_scale``: the plant's c; the yaw gear is c_true/k_true.
    * ``rotor_speed_min``/``max``: the rotor speed limits, hence ctrlrange.
    * ``motor_time_constant`` tau: None keeps the vehicle's own (its ``motor_time_constant``
      numeric; ideal motors without one, as the paper's); a number replaces it (0: ideal
      motors). tau > 0 is a first-order motor lag as MuJoCo actuator dynamics (``filter``
      under RK4, ``filterexact`` otherwise: see the comment below); the numeric is set to the
      plant's tau, so that :func:`vehicle_params` reads it back.

    The vehicle body is the one that carries the ``imu`` site (the paper's: ``quadrotor``).
    """
    spec.option.timestep = timestep
    spec.option.integrator = INTEGRATORS[cfg.integrator]
    body = _spec_body(spec)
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
    tau_num = spec.numeric(NUMERIC_TAU)
    own = 0.0 if tau_num is None else float(tau_num.data[0])
    tau = own if cfg.motor_time_constant is None else cfg.motor_time_constant
    if tau_num is not None:
        tau_num.data = [tau]
    elif tau > 0.0:
        spec.add_numeric(name=NUMERIC_TAU, data=[tau])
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
    air = getattr(cfg, "aerodynamics", None)
    if air is not None:
        _apply_aero(spec, air)


def _set_numeric(spec: mujoco.MjSpec, name: str, data: Sequence[float]) -> None:
    num = spec.numeric(name)
    if num is None:
        spec.add_numeric(name=name, data=list(data))
    else:
        num.data = list(data)


def _apply_aero(spec: mujoco.MjSpec, air: aero.AeroOverrides) -> None:
    """Writes ``plant.aerodynamics`` into the vehicle's aerodynamic numerics (quadmj.aero), so
    that the compiled model carries the plant's own coefficients (one source, read back by
    :func:`aero_params`)."""
    if air.off:
        for name in aero.AERO_NUMERICS:
            _set_numeric(spec, name, [0.0] * (3 if name == "frame_drag" else 1))
        _set_numeric(spec, NUMERIC_GROUND, [0.0])
        return
    for name, value in air.coefficients():
        _set_numeric(spec, name, value)
    if air.ground_effect is not None:
        if air.ground_effect and spec.numeric(NUMERIC_RADIUS) is None:
            raise ModelError(
                "plant.aerodynamics.ground_effect: the vehicle has no <numeric name='rotor_radius'>"
            )
        _set_numeric(spec, NUMERIC_GROUND, [1.0 if air.ground_effect else 0.0])


def aero_params(model: mujoco.MjModel) -> aero.AeroParams | None:
    """The vehicle's aerodynamic coefficients from its numerics (absent: 0), or None when every
    term is off (the paper's vehicle: the plant is then the vacuum one, bit for bit).

    The ground effect is on when the model has ``rotor_radius`` and no ``ground_effect``
    numeric of 0 (``plant.aerodynamics.ground_effect: false`` or ``plant.aerodynamics: off``).

    Raises:
      ModelError: a coefficient is negative or not finite, or has the wrong length.
    """

    def get(name: str, size: int) -> tuple[float, ...]:
        if mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_NUMERIC, name) < 0:
            return (0.0,) * size
        data = _model_numeric(model, name, size)
        if np.any(data < 0.0):
            raise ModelError(f"<numeric name='{name}'> must be >= 0, got {data.tolist()}")
        return tuple(float(x) for x in data)

    radius = get(NUMERIC_RADIUS, 1)[0]
    if get(NUMERIC_GROUND, 1)[0] == 0.0 and (
        mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_NUMERIC, NUMERIC_GROUND) >= 0
    ):
        radius = 0.0
    c = get("frame_drag", 3)
    p = aero.AeroParams(
        rotor_drag=get("rotor_drag", 1)[0],
        induced_inflow=get("induced_inflow", 1)[0],
        translational_lift=get("translational_lift", 1)[0],
        flapping=get("flapping", 1)[0],
        frame_drag=(c[0], c[1], c[2]),
        rotor_radius=radius,
    )
    return p if p.active else None


def _model_numeric(model: mujoco.MjModel, name: str, size: int) -> np.ndarray:
    try:
        data = np.asarray(model.numeric(name).data, dtype=float)
    except KeyError as exc:
        raise ModelError(f"the model has no <numeric name='{name}'>") from exc
    if data.shape != (size,) or not np.all(np.isfinite(data)):
        raise ModelError(
            f"<numeric name='{name}'> must hold {size} finite number(s), got {data.tolist()}"
        )
    return data


def _names(model: mujoco.MjModel, obj: mujoco.mjtObj, count: int) -> list[str]:
    return [mujoco.mj_id2name(model, obj, i) or f"#{i}" for i in range(count)]


def _missing_parts(model: mujoco.MjModel) -> list[str]:
    """The named parts of a quadmj vehicle that ``model`` lacks (docs/plant.md, "Vehicles")."""
    obj = mujoco.mjtObj
    has = {
        "site": lambda n: mujoco.mj_name2id(model, obj.mjOBJ_SITE, n) >= 0,
        "actuator": lambda n: mujoco.mj_name2id(model, obj.mjOBJ_ACTUATOR, n) >= 0,
        "numeric": lambda n: mujoco.mj_name2id(model, obj.mjOBJ_NUMERIC, n) >= 0,
        "sensor": lambda n: mujoco.mj_name2id(model, obj.mjOBJ_SENSOR, n) >= 0,
    }
    wanted = (
        [("site", IMU_SITE)]
        + [("site", n) for n in ROTOR_SITES]
        + [("actuator", n) for n in ACTUATORS]
        + [("numeric", n) for n in REQUIRED_NUMERICS]
        + [("sensor", n) for n in SENSORS]
    )
    return [f"{kind} '{name}'" for kind, name in wanted if not has[kind](name)]


def check_parts(model: mujoco.MjModel) -> None:
    """Refuses a model that is not a quadmj vehicle, in one line naming what is missing.

    A quadmj vehicle (docs/plant.md, "Vehicles") has an ``imu`` site on a free-floating body,
    four rotor sites ``r1``..``r4`` on that body with site actuators ``thrust1``..``thrust4``
    on them (and no fifth), the numerics ``thrust_factor``, ``drag_factor``, ``rotor_inertia``,
    ``rotor_speed_range``, and the sensors ``position`` (framepos), ``accelerometer`` and
    ``gyro`` on the ``imu`` site.

    Raises:
      ModelError: e.g. for Menagerie's Crazyflie (one body-thrust and three moment actuators):
        "it lacks site 'r1', ..., actuator 'thrust1', ... (its actuators: body_thrust, x_moment,
        y_moment, z_moment; ...)".
    """
    missing = _missing_parts(model)
    if missing:
        acts = ", ".join(_names(model, mujoco.mjtObj.mjOBJ_ACTUATOR, model.nu)) or "none"
        raise ModelError(
            f"it lacks {', '.join(missing)} (its actuators: {acts}; see docs/plant.md, Vehicles)"
        )
    obj = mujoco.mjtObj
    extra = [
        n
        for n in (f"thrust{i}" for i in range(5, 5 + model.nu))
        if mujoco.mj_name2id(model, obj.mjOBJ_ACTUATOR, n) >= 0
    ]
    extra += [
        n
        for n in (f"r{i}" for i in range(5, 5 + model.nsite))
        if mujoco.mj_name2id(model, obj.mjOBJ_SITE, n) >= 0
    ]
    if extra:
        raise ModelError(
            f"a quadmj vehicle has exactly four rotors (r1..r4, thrust1..thrust4); this model "
            f"also has {', '.join(extra)}"
        )
    imu = model.site(IMU_SITE).id
    bid = int(model.site_bodyid[imu])
    jnt = int(model.body_jntadr[bid])
    if bid == 0 or jnt < 0 or model.jnt_type[jnt] != mujoco.mjtJoint.mjJNT_FREE:
        raise ModelError(f"the body of site '{IMU_SITE}' (the vehicle) must have a free joint")
    for site_name, act_name in zip(ROTOR_SITES, ACTUATORS, strict=True):
        sid = model.site(site_name).id
        a = model.actuator(act_name).id
        if int(model.site_bodyid[sid]) != bid:
            raise ModelError(
                f"rotor site '{site_name}' must be on the vehicle body (of '{IMU_SITE}')"
            )
        if (
            int(model.actuator_trntype[a]) != int(mujoco.mjtTrn.mjTRN_SITE)
            or int(model.actuator_trnid[a, 0]) != sid
        ):
            raise ModelError(f"actuator '{act_name}' must act on site '{site_name}'")
    kinds = {
        "position": mujoco.mjtSensor.mjSENS_FRAMEPOS,
        "accelerometer": mujoco.mjtSensor.mjSENS_ACCELEROMETER,
        "gyro": mujoco.mjtSensor.mjSENS_GYRO,
    }
    for name, kind in kinds.items():
        sen = model.sensor(name)
        on_imu = int(sen.objtype[0]) == int(obj.mjOBJ_SITE) and int(sen.objid[0]) == imu
        if int(sen.type[0]) != int(kind) or not on_imu:
            raise ModelError(
                f"sensor '{name}' must be a {kind.name[7:].lower()} sensor on site '{IMU_SITE}'"
            )


def vehicle_body(model: mujoco.MjModel) -> int:
    """The id of the vehicle body: the body of the ``imu`` site."""
    try:
        return int(model.site_bodyid[model.site(IMU_SITE).id])
    except KeyError as exc:
        raise ModelError(f"the model has no site '{IMU_SITE}' (it marks the vehicle body)") from exc


def vehicle_extent(model: mujoco.MjModel) -> float:
    """The vehicle's size [m]: the largest distance from its body origin (the CoM) reached by a
    geom of the vehicle body or its children (the geom's centre plus its bounding radius,
    ``geom_rbound``), in the model's default pose: the radius of a sphere about the CoM that
    holds the whole drawn vehicle, rotor discs included (0.356 m for the paper's airframe,
    0.075 m for the Crazyflie). 0 for a vehicle without geoms."""
    root = vehicle_body(model)
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    subtree = {root}
    for b in range(root + 1, model.nbody):  # parents always precede children in MuJoCo
        if int(model.body_parentid[b]) in subtree:
            subtree.add(b)
    reach = [
        float(np.linalg.norm(data.geom_xpos[g] - data.xpos[root])) + float(model.geom_rbound[g])
        for g in range(model.ngeom)
        if int(model.geom_bodyid[g]) in subtree
    ]
    return max(reach, default=0.0)


def _site_axis(quat: np.ndarray) -> tuple[float, float, float]:
    """The z axis of a site frame (rotation of e3 by its wxyz quaternion), exact for identity."""
    w, x, y, z = (float(v) for v in quat)
    if (x, y, z) == (0.0, 0.0, 0.0):
        return (0.0, 0.0, 1.0)
    n = w * w + x * x + y * y + z * z
    return (2 * (x * z + w * y) / n, 2 * (y * z - w * x) / n, 1 - 2 * (x * x + y * y) / n)


def vehicle_params(model: mujoco.MjModel, check: bool = True) -> VehicleParams:
    """Reads the vehicle parameters back from a compiled model (the single source of truth).

    The rotor geometry comes from the model: the hub r_i and axis a_i of rotor i are the
    position and z axis of site ``r{i}`` in the vehicle body's frame (whose origin is the CoM),
    its spin sign s_i the sign of the actuator's yaw gear (s_i c/k).

    Args:
      model: compiled quadmj vehicle (:func:`check_parts`).
      check: also verify that the derived attributes (yaw gear magnitude c/k, ctrlrange, CoM at
        the body origin, principal axes along the body axes, every rotor pushing upwards) agree
        with the primary numbers.

    Raises:
      ModelError: when a part is missing or the numbers are inconsistent (one line).
    """
    check_parts(model)
    bid = vehicle_body(model)
    site_ids = [model.site(s).id for s in ROTOR_SITES]
    act_ids = [model.actuator(a).id for a in ACTUATORS]
    k = float(_model_numeric(model, NUMERIC_K, 1)[0])
    c = float(_model_numeric(model, NUMERIC_C, 1)[0])
    ir = float(_model_numeric(model, NUMERIC_IR, 1)[0])
    w_min, w_max = (float(x) for x in _model_numeric(model, NUMERIC_W, 2))
    has_tau = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_NUMERIC, NUMERIC_TAU) >= 0
    tau = float(_model_numeric(model, NUMERIC_TAU, 1)[0]) if has_tau else 0.0
    if not (k > 0.0 and c > 0.0 and ir >= 0.0 and 0.0 <= w_min < w_max and tau >= 0.0):
        raise ModelError(
            f"the rotor numerics must satisfy thrust_factor > 0, drag_factor > 0, "
            f"rotor_inertia >= 0, 0 <= w_min < w_max, motor_time_constant >= 0; got k={k!r}, "
            f"c={c!r}, Ir={ir!r}, rotor_speed_range=({w_min!r}, {w_max!r}), tau={tau!r}"
        )
    positions = tuple(tuple(float(v) for v in model.site_pos[s]) for s in site_ids)
    axes = tuple(_site_axis(model.site_quat[s]) for s in site_ids)
    spins = tuple(
        _spin_of_gear(float(model.actuator_gear[a, 5]), model.actuator(a).name) for a in act_ids
    )
    if check:
        if np.abs(model.body_ipos[bid]).max() > 1e-12:
            raise ModelError("the vehicle's centre of mass must be at its body origin")
        if np.abs(model.body_iquat[bid] - [1.0, 0.0, 0.0, 0.0]).max() > 1e-12:
            raise ModelError(
                "the vehicle's principal axes of inertia must be its body axes (use diaginertia)"
            )
        for name, axis in zip(ROTOR_SITES, axes, strict=True):
            if axis[2] <= 0.5:
                raise ModelError(f"rotor site '{name}': its z axis (the thrust) must point up")
        gain = float(model.actuator_gainprm[act_ids[0], 0])
        for a, spin in zip(act_ids, spins, strict=True):
            want = np.array([0, 0, 1, 0, 0, spin * c / k])
            if not np.allclose(model.actuator_gear[a], want, rtol=1e-12, atol=1e-15):
                raise ModelError(
                    f"actuator {model.actuator(a).name}: gear {model.actuator_gear[a]} does not "
                    f"match the drag/thrust ratio c/k = {c / k!r}: it must be (0 0 1 0 0 +-c/k)"
                )
            if float(model.actuator_gainprm[a, 0]) != gain:
                raise ModelError("the four thrust actuators must have the same gain")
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
        thrust_factor=k,
        drag_factor=c,
        rotor_inertia=ir,
        rotor_speed_min=w_min,
        rotor_speed_max=w_max,
        gravity=float(-model.opt.gravity[2]),
        rotor_positions=positions,  # type: ignore[arg-type]
        rotor_axes=axes,  # type: ignore[arg-type]
        rotor_spins=spins,  # type: ignore[arg-type]
        motor_time_constant=tau,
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
        self.body_id = vehicle_body(model)
        jnt = model.body_jntadr[self.body_id]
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
        vh = self.vehicle
        # Rotor gyroscopics (set_controls): h_r = -Ir sum_i s_i w_i a_i, i.e. Ir sum_i d_i w_i a_i
        # with d_i = -s_i the direction of rotor i's angular velocity along a_i. Flat vehicles
        # (every axis +zB, the paper's included) take the scalar path h_r e3 (multiplying by
        # +-1.0 is exact: the paper's -w1 + w2 - w3 + w4 bit for bit).
        self._spins = tuple(-float(x) for x in vh.rotor_spins)
        self._flat = all(a == (0.0, 0.0, 1.0) for a in vh.rotor_axes)
        self._axes = vh.rotor_axes
        self._positions = vh.rotor_positions
        if is_paper_layout(vh):
            self.hover_controls: tuple[float, ...] = (vh.mass * vh.gravity / 4.0 / gain,) * 4
        else:
            u = Allocator(mixing(vh), vh.force_min, vh.force_max).inverse[:, 0]
            self.hover_controls = tuple(float(vh.mass * vh.gravity * ui / gain) for ui in u)
        # (hover_controls: the commands that hold the vehicle still, M^-1 (m g, 0, 0, 0) / gain)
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
        # The air (quadmj.aero): None for a vehicle without aerodynamic numerics (the paper's),
        # whose plant is then the vacuum one, bit for bit.
        self._air = aero_params(model)
        if self._air is not None and not self._flat:
            raise ModelError(
                "the air model (quadmj.aero) assumes rotor axes along the body z axis; this "
                "vehicle's are tilted: use plant.aerodynamics: off"
            )
        self._qpos_mv = memoryview(d.qpos[self.qpos_adr : self.qpos_adr + 7]).cast("B").cast("d")
        self._vel_mv = memoryview(d.qvel[v : v + 3]).cast("B").cast("d")
        self._qfrc_lin_mv = memoryview(d.qfrc_applied[v : v + 3]).cast("B").cast("d")
        self._zero3 = (0.0, 0.0, 0.0)
        self.air = self._air  # the per-step wrench function (see the setter)
        self.wind: tuple[float, float, float] = self._zero3
        """The air's velocity (W) [m/s] held over the next step (see :meth:`set_air`)."""
        self.air_row: tuple[float, ...] = ()
        """airspeed, wind, aero force, aero torque of the last :meth:`set_air` (the recorded
        columns, see quadmj.simulate); empty without an air model."""

    @classmethod
    def from_file(
        cls,
        path: str | Path = DEFAULT_SCENE,
        overrides: PlantOverrides | None = None,
        timestep: float | None = None,
        vehicle: str | Path | None = None,
    ) -> Plant:
        """Loads (with ``vehicle`` attached, see :func:`load_spec`), overrides and compiles a
        scene."""
        spec = load_spec(path, vehicle)
        if overrides is not None:
            apply_overrides(spec, overrides, timestep or spec.option.timestep)
        elif timestep is not None:
            spec.option.timestep = timestep
        return cls(compile_spec(spec))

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
            controls = self.hover_controls
        if self._has_act:
            d.act[:4] = np.clip(controls, m.actuator_ctrlrange[:4, 0], m.actuator_ctrlrange[:4, 1])
        self.wind = self._zero3  # still air until the run sets its wind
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
        # h_r = Ir sum_i d_i w_i with d_i = -s_i the spin direction along +zB (s1..s4 below),
        # w_i = sqrt(max(f_i, 0) / k).
        # Free-joint angular dofs are in the body frame, so the torque is written straight into
        # their qfrc_applied entries.
        ik = self._inv_k
        sqrt = math.sqrt
        s1, s2, s3, s4 = self._spins
        w1 = sqrt((0.0 if f1 < 0.0 else f1) * ik)
        w2 = sqrt((0.0 if f2 < 0.0 else f2) * ik)
        w3 = sqrt((0.0 if f3 < 0.0 else f3) * ik)
        w4 = sqrt((0.0 if f4 < 0.0 else f4) * ik)
        om = self._omega_mv
        g3 = self._qfrc_rot_mv
        if self._flat:
            h = self._ir * (s1 * w1 + s2 * w2 + s3 * w3 + s4 * w4)
            tx, ty, tz = -h * om[1], h * om[0], 0.0
        else:  # tilted rotors: h_r = Ir sum_i d_i w_i a_i, tau_g = -Omega x h_r
            ir = self._ir
            hx = hy = hz = 0.0
            spins, speeds = (s1, s2, s3, s4), (w1, w2, w3, w4)
            for si, wi, (ax, ay, az) in zip(spins, speeds, self._axes, strict=True):
                hx += ir * si * wi * ax
                hy += ir * si * wi * ay
                hz += ir * si * wi * az
            p, q, r = om[0], om[1], om[2]
            tx, ty, tz = -(q * hz - r * hy), -(r * hx - p * hz), -(p * hy - q * hx)
        g3[0] = tx
        g3[1] = ty
        g3[2] = tz
        self.gyro_torque = (tx, ty, tz)
        if self._apply is not None:  # the air of this state and these rotor speeds
            self.air_row = self._apply(self.wind, w1, w2, w3, w4, f1, f2, f3, f4, tx, ty, tz)

    def rotor_speeds(self) -> tuple[float, float, float, float]:
        """The rotor speeds ``w_i = sqrt(max(f_i, 0) / k)`` [rad/s] of :attr:`forces` (the thrust
        held over the coming step; before :meth:`set_controls`, over the step just taken)."""
        ik = self._inv_k
        f1, f2, f3, f4 = self.forces
        return (
            math.sqrt((0.0 if f1 < 0.0 else f1) * ik),
            math.sqrt((0.0 if f2 < 0.0 else f2) * ik),
            math.sqrt((0.0 if f3 < 0.0 else f3) * ik),
            math.sqrt((0.0 if f4 < 0.0 else f4) * ik),
        )

    def set_air(self, wind: Sequence[float]) -> None:
        """Applies the aerodynamic wrench (quadmj.aero) of the current state, held over the next
        step, with the air moving at ``wind`` (W) [m/s]; a no-op without an air model
        (:attr:`air` None). :meth:`set_controls` calls it with the held :attr:`wind` (set it
        before, as the run loop does: ``plant.wind = ...``); it uses :attr:`forces`.

        The force (W) goes into the free joint's linear ``qfrc_applied``, the moment (B) is
        added to the gyroscopic torque in its angular entries (both free-joint dof blocks act
        at the CoM, the body origin), so the disturbance's ``xfrc_applied`` stays its own. The
        accelerometer sees the force as MuJoCo computes it from the accelerations. Sets
        :attr:`air_row` (airspeed (B), wind (W), force and moment (B): see :attr:`aero_force`,
        :attr:`aero_torque`, :attr:`airspeed`).
        """
        self.wind = (float(wind[0]), float(wind[1]), float(wind[2]))
        if self._apply is None:
            return
        ik = self._inv_k
        sqrt = math.sqrt
        f1, f2, f3, f4 = self.forces
        tx, ty, tz = self.gyro_torque
        self.air_row = self._apply(
            self.wind,
            sqrt((0.0 if f1 < 0.0 else f1) * ik),
            sqrt((0.0 if f2 < 0.0 else f2) * ik),
            sqrt((0.0 if f3 < 0.0 else f3) * ik),
            sqrt((0.0 if f4 < 0.0 else f4) * ik),
            f1,
            f2,
            f3,
            f4,
            tx,
            ty,
            tz,
        )

    @property
    def air(self) -> aero.AeroParams | None:
        """The air model's coefficients (quadmj.aero), None without one (the vacuum plant).
        Assigning None switches the air off for the following steps (e.g. a vacuum check)."""
        return self._air

    @air.setter
    def air(self, params: aero.AeroParams | None) -> None:
        self._air = params
        # the per-step wrench, reading the state and writing qfrc_applied itself (set_air)
        self._apply = (
            None
            if params is None
            else aero.plant_function(
                params,
                self._positions,
                self._qpos_mv,
                self._vel_mv,
                self._omega_mv,
                self._qfrc_lin_mv,
                self._qfrc_rot_mv,
            )
        )
        self.air_row = ()

    @property
    def airspeed(self) -> tuple[float, float, float]:
        """v_a = R^T (v - wind) (B) [m/s] of the last :meth:`set_air` (zeros without air)."""
        r = self.air_row
        return (r[0], r[1], r[2]) if r else self._zero3

    @property
    def aero_force(self) -> tuple[float, float, float]:
        """The aerodynamic force (B) [N] held over the next step (zeros without air)."""
        r = self.air_row
        return (r[6], r[7], r[8]) if r else self._zero3

    @property
    def aero_torque(self) -> tuple[float, float, float]:
        """The aerodynamic moment about the CoM (B) [N m] held over the next step."""
        r = self.air_row
        return (r[9], r[10], r[11]) if r else self._zero3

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
