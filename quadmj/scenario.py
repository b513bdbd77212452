"""Scenario files: YAML in, validated, frozen, typed configuration out.

A scenario describes one benchmark run: the plant and its parameter errors, the sensors, the
disturbances, the initial state, the reference trajectory, the controller and its gains, when to
stop, and the pass/fail thresholds. The schema, with units and defaults, is documented in
``docs/scenarios.md``; the defaults themselves live only in the dataclasses below.

Every problem with a scenario raises :class:`~quadmj.errors.ConfigError` whose ``str()`` is one
line, ``<file name>: <dotted key path>: <problem>``::

    hover.yaml: controller.gains.kp: expected 3 numbers > 0 (or one number for all), got [-1, 2]
    --set: duraton: unknown key; valid keys: name, description, duration, ...

Typical use::

    scenario = load_scenario("scenarios/hover.yaml", overrides=["duration=5"])
    json.dumps(scenario.to_dict())
"""

from __future__ import annotations

import importlib
import math
import re
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import MISSING, dataclass, field, fields
from pathlib import Path
from types import MappingProxyType
from typing import Any

import numpy as np
import yaml

from quadmj._checks import boolean as _boolean
from quadmj._checks import check_keys as _check_keys
from quadmj._checks import choice as _choice
from quadmj._checks import expected as _expected
from quadmj._checks import integer as _integer
from quadmj._checks import is_number as _is_number
from quadmj._checks import join as _join
from quadmj._checks import mapping as _mapping
from quadmj._checks import missing as _missing
from quadmj._checks import number as _number
from quadmj._checks import optional_number as _optional_number
from quadmj._checks import show as _show
from quadmj._checks import string as _string
from quadmj._checks import vec3 as _vec3
from quadmj._yaml import FileProblem, parse_yaml, read_regular_file, regular_file_problem
from quadmj.aero import AERO_NUMERICS, AeroOverrides
from quadmj.errors import ConfigError
from quadmj.estimation import ALIGNMENTS, EstimatorSettings
from quadmj.resources import default_scene, default_vehicle, resolve_vehicle
from quadmj.seed_statistics import Statistics, parse_statistics
from quadmj.types import Vec3

__all__ = [
    "CONTROLLER_MODELS",
    "DEFAULT_MODEL",
    "INTEGRATORS",
    "ORACLE_CHANNELS",
    "OVERRIDE_SOURCE",
    "SENSOR_NAMES",
    "ControllerConfig",
    "InitialState",
    "PlantConfig",
    "Scenario",
    "SensorConfig",
    "SensorsConfig",
    "TerminationConfig",
    "VibrationConfig",
    "error_source",
    "load_scenario",
    "load_scenario_dict",
    "override_keys",
    "parse_yaml",
]

DEFAULT_MODEL: Path = default_scene()
"""The MJCF scene used when ``plant.model`` is not given (shipped: quadmj.resources)."""

INTEGRATORS: tuple[str, ...] = ("RK4", "Euler", "implicitfast", "implicit")
"""Accepted values of ``plant.integrator`` (MuJoCo's names, case-sensitive)."""

CONTROLLER_MODELS: tuple[str, ...] = ("nominal", "actual")
"""Accepted values of ``plant.controller_model``."""

SENSOR_NAMES: tuple[str, ...] = ("position", "accelerometer", "gyro")
"""The sensors of ``sensors``, in documented order (the only ones a controller reads)."""

REMOVED_SENSORS: Mapping[str, str] = {
    "attitude": (
        "the attitude sensor no longer exists: a controller reads only position, accelerometer "
        "and gyro, and the attitude is estimated on board (section estimator:, "
        "docs/estimation.md); remove the key (to fly on the true attitude for an ablation, use "
        "controller.oracle: [attitude])"
    ),
}
"""Sensors that earlier versions had, with the reason they are gone (naming one fails)."""

ORACLE_CHANNELS: tuple[str, ...] = ("velocity", "attitude")
"""Ground-truth channels a scenario may enable in ``controller.oracle``."""

OVERRIDE_SOURCE = "--set"
"""The source named in errors about command-line overrides."""

TIMESTEP_MIN = 1e-5
TIMESTEP_MAX = 0.01
SCALE_MAX = 10.0
MULTIPLE_RTOL = 1e-9
"""Relative tolerance when checking that a period is an integer multiple of the timestep."""

# Fields computed by the loader rather than read from the file: not keys of the document, not in
# to_dict().
_DERIVED: Mapping[str, bool] = MappingProxyType({"derived": True})


def _empty_mapping() -> Mapping[str, Any]:
    return MappingProxyType({})


# --------------------------------------------------------------------------------------------
# The typed, frozen scenario
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True, slots=True, kw_only=True)
class PlantConfig:
    """The simulated quadrotor and how it differs from the nominal model.

    Attributes:
      model: absolute path of the MJCF scene (resolved; the default is :data:`DEFAULT_MODEL`,
        floor and light without a vehicle).
      vehicle: absolute path of the vehicle MJCF attached into the scene (``plant.vehicle``: a
        bundled name, :func:`quadmj.resources.bundled_vehicles`, or a path); None when
        ``model`` is a full scene that holds its vehicle (a ``plant.model`` without
        ``plant.vehicle``). Without both keys: the paper's vehicle in the shipped scene.
      integrator: MuJoCo integrator, one of :data:`INTEGRATORS`.
      mass_scale: true mass / nominal mass.
      inertia_scale: true / nominal principal inertia, per body axis (x, y, z).
      thrust_factor_scale: true / nominal rotor thrust coefficient.
      drag_factor_scale: true / nominal rotor drag (yaw torque) coefficient.
      rotor_speed_min: lower rotor speed limit [rad/s]; None = the model's value.
      rotor_speed_max: upper rotor speed limit [rad/s]; None = the model's value.
      motor_time_constant: first-order motor lag [s]; 0 = ideal motors; None = the
        vehicle's own (its ``motor_time_constant`` numeric; ideal motors without one).
      controller_model: which parameters the controller is told: "nominal" (the unmodified
        MJCF) or "actual" (the scaled plant).
      aerodynamics: ``plant.aerodynamics`` (quadmj.aero.AeroOverrides: each coefficient
        defaults to the vehicle's MJCF numeric; ``off`` switches all of the air off), or None
        (the vehicle's own air model; the paper's vehicle has none). Left out of
        :meth:`Scenario.to_dict` when None.
    """

    model: Path
    vehicle: Path | None = None
    integrator: str = "RK4"
    mass_scale: float = 1.0
    inertia_scale: Vec3 = (1.0, 1.0, 1.0)
    thrust_factor_scale: float = 1.0
    drag_factor_scale: float = 1.0
    rotor_speed_min: float | None = None
    rotor_speed_max: float | None = None
    motor_time_constant: float | None = None
    controller_model: str = "nominal"
    aerodynamics: AeroOverrides | None = None


@dataclass(frozen=True, slots=True, kw_only=True)
class VibrationConfig:
    """The rotors' vibration as one IMU sensor sees it (``sensors.<accelerometer|gyro>.vibration``,
    quadmj.sensors): each rotor adds a sinusoid at its speed (1P) and at twice it (2P) on each
    axis, of the amplitudes below, with a random phase per rotor and axis. Units are the
    sensor's (m/s^2, rad/s).

    Attributes:
      amplitude: per rotor, the 1P amplitude on body x, y, z (a number: the same on each axis).
      harmonic2: per rotor, the 2P amplitude on body x, y, z.
    """

    amplitude: Vec3 = (0.0, 0.0, 0.0)
    harmonic2: Vec3 = (0.0, 0.0, 0.0)


@dataclass(frozen=True, slots=True, kw_only=True)
class SensorConfig:
    """One sensor's error model. Units are the sensor's own (m, m/s^2, rad/s, rad).

    Attributes:
      noise_std: white-noise standard deviation per axis.
      bias_walk_std: bias random-walk density [units/sqrt(s)].
      bias_initial_std: standard deviation of the initial bias.
      rate: sample rate [Hz] with zero-order hold between samples; None = every physics step.
      latency: measurement delay [s], an integer multiple of the timestep.
      vibration: the rotors' vibration (accelerometer and gyro only), None: none.
      sample_substeps: derived: physics steps per sample (1 when ``rate`` is None).
      latency_steps: derived: ``latency`` in physics steps.
    """

    noise_std: float = 0.0
    bias_walk_std: float = 0.0
    bias_initial_std: float = 0.0
    rate: float | None = None
    latency: float = 0.0
    vibration: VibrationConfig | None = None
    sample_substeps: int = field(default=1, metadata=_DERIVED)
    latency_steps: int = field(default=0, metadata=_DERIVED)


@dataclass(frozen=True, slots=True, kw_only=True)
class SensorsConfig:
    """The three sensors a controller sees (see :class:`quadmj.types.Measurement`).

    Attributes:
      position: position of the IMU site in W [m].
      accelerometer: specific force in B [m/s^2].
      gyro: body rates in B [rad/s].
    """

    position: SensorConfig = field(default_factory=SensorConfig)
    accelerometer: SensorConfig = field(default_factory=SensorConfig)
    gyro: SensorConfig = field(default_factory=SensorConfig)


@dataclass(frozen=True, slots=True, kw_only=True)
class InitialState:
    """The state at t = 0.

    Attributes:
      position: CoM position in W [m].
      attitude: roll, pitch, yaw, Z-Y-X Euler angles [rad].
      velocity: linear velocity in W [m/s].
      angular_velocity: body rates in B [rad/s].
    """

    position: Vec3 = (0.0, 0.0, 3.0)
    attitude: Vec3 = (0.0, 0.0, 0.0)
    velocity: Vec3 = (0.0, 0.0, 0.0)
    angular_velocity: Vec3 = (0.0, 0.0, 0.0)


@dataclass(frozen=True, slots=True, kw_only=True)
class ControllerConfig:
    """Which controller flies and how.

    Attributes:
      name: registry name of the controller.
      gains: the gains as the controller's ``validate_gains`` returned them, read-only (nested
        mappings are read-only too; lists and arrays became tuples): the scenario's explicit
        gains over the controller's defaults for the nominal model of ``plant``'s vehicle
        (``default_gains``; the printed gains on the paper's vehicle).
      oracle: enabled ground-truth channels, a subset of :data:`ORACLE_CHANNELS`.
    """

    name: str = "hierarchical_blf"
    gains: Mapping[str, Any] = field(default_factory=_empty_mapping)
    oracle: tuple[str, ...] = ()


@dataclass(frozen=True, slots=True, kw_only=True)
class TerminationConfig:
    """When an episode stops early.

    Attributes:
      fly_away_m: stop when the position error norm exceeds this [m].
      ground_z: stop when the true CoM height drops below this [m]; None disables the check.
      check_barrier: stop when the controller reports a crossed barrier.
      touchdown: reaching the floor (``ground_z`` or a floor contact) is the scenario's end, a
        landing (``touched_down``, a pass), not the ``ground_contact`` failure. Left out of
        :meth:`Scenario.to_dict` when False.
    """

    fly_away_m: float = 5.0
    ground_z: float | None = 0.05
    check_barrier: bool = True
    touchdown: bool = False


@dataclass(frozen=True, slots=True, kw_only=True)
class Scenario:
    """A fully validated scenario. Build it with :func:`load_scenario`.

    Attributes:
      name: scenario name (default: the file stem).
      description: free text.
      duration: simulated time [s].
      timestep: physics step [s].
      control_period: controller update period [s], an integer multiple of ``timestep``.
      control_substeps: derived: ``control_period / timestep``.
      record_rate: rows per second in the ``.rrd`` [Hz], dividing the physics rate
        ``1 / timestep``; None (default): every physics step. Metrics always use every step.
      seed: seed of every random stream in the run.
      plant: the simulated vehicle.
      sensors: the sensor error models.
      estimator: the onboard attitude estimator's alignment and gains (quadmj.estimation).
      disturbances: the raw ``disturbances`` mapping, read-only; build it with
        ``quadmj.disturbances.build_disturbances(scenario.disturbances, timestep, rng)``.
      initial: the initial state.
      reference: the raw ``reference`` mapping without ``origin``, read-only; build it with
        ``quadmj.trajectories.build_trajectory(reference, reference_origin)``.
      reference_origin: ``reference.origin`` if given, else ``initial.position`` [m].
      controller: controller name, validated gains and oracle channels.
      termination: early-stop rules.
      thresholds: metric name -> limit (a float, or a tuple for vector metrics), read-only.
      statistics: judge the scenario over seeds 0..N-1 (:class:`quadmj.seed_statistics.Statistics`);
        None (default): one run, of ``seed``.
      source_path: the scenario file (not compared by ``==``).
    """

    name: str
    description: str = ""
    duration: float
    timestep: float = 0.001
    control_period: float
    control_substeps: int = field(default=1, metadata=_DERIVED)
    record_rate: float | None = None
    seed: int = 0
    plant: PlantConfig
    sensors: SensorsConfig = field(default_factory=SensorsConfig)
    estimator: EstimatorSettings = field(default_factory=EstimatorSettings)
    disturbances: Mapping[str, Any] = field(default_factory=_empty_mapping)
    initial: InitialState = field(default_factory=InitialState)
    reference: Mapping[str, Any]
    reference_origin: Vec3 = field(metadata=_DERIVED)
    controller: ControllerConfig = field(default_factory=ControllerConfig)
    termination: TerminationConfig = field(default_factory=TerminationConfig)
    thresholds: Mapping[str, float | tuple[float, ...]] = field(default_factory=_empty_mapping)
    statistics: Statistics | None = None
    source_path: Path = field(compare=False, metadata=_DERIVED)

    def to_dict(self) -> dict[str, Any]:
        """The fully resolved scenario as plain, JSON-serialisable data.

        Every default is filled in, ``plant.model`` is an absolute path and ``reference.origin``
        is explicit, so ``load_scenario_dict(s.to_dict(), ...) == s``. Derived fields
        (``control_substeps``, sensor step counts) and ``source_path`` are not included.

        Returns:
          A dict of str, float, int, bool, None, list and dict only.
        """
        out: dict[str, Any] = {}
        for f in fields(self):
            if f.metadata.get("derived"):
                continue
            value = getattr(self, f.name)
            if f.name == "statistics" and value is None:
                continue  # absent, as in the files that predate it (keeps sweep run keys)
            if f.name == "reference":
                out[f.name] = {**_thaw(value), "origin": list(self.reference_origin)}
            else:
                out[f.name] = _thaw(value)
        if not self.termination.touchdown:  # as before the key existed
            del out["termination"]["touchdown"]
        for sensor in out["sensors"].values():
            if sensor["vibration"] is None:  # as before the key existed
                del sensor["vibration"]
        air = self.plant.aerodynamics
        if air is None:  # as before the key existed (every earlier result's scenario)
            del out["plant"]["aerodynamics"]
        else:
            out["plant"]["aerodynamics"] = air.to_data()
        return out


# --------------------------------------------------------------------------------------------
# Public loaders
# --------------------------------------------------------------------------------------------


def load_scenario(path: str | Path, overrides: Sequence[str] = ()) -> Scenario:
    """Read, override and validate a scenario file.

    Args:
      path: the YAML scenario file.
      overrides: ``key.path=value`` strings (the CLI's ``--set``), applied in order to the parsed
        document before validation; ``value`` is parsed as YAML.

    Returns:
      The validated scenario.

    Raises:
      ConfigError: the file is missing, unreadable, not a regular file, larger than 1 MiB, not
        YAML (or YAML with anchors, aliases, tags or more than 32 levels of nesting, see
        :mod:`quadmj._yaml`), or any value is wrong. The error's ``str()`` is one line naming
        the file (or ``--set``), the key and the problem.
    """
    path = Path(path)
    source = path.name or str(path)
    doc = read_yaml_file(path)
    if doc is None:
        raise ConfigError("", "file is empty; expected a mapping of scenario keys", source)
    return _load(doc, source, path.parent, overrides)


def read_yaml_file(path: Path) -> Any:
    """A YAML file (scenario or sweep) parsed by quadmj's one safe reader (:mod:`quadmj._yaml`).

    Raises:
      ConfigError: one line naming the file: not a readable regular file, too large, or not
        YAML that the safe reader accepts.
    """
    source = path.name or str(path)
    try:
        text = read_regular_file(path)
    except FileProblem as problem:
        raise ConfigError("", str(problem), source) from None
    try:
        return parse_yaml(text)
    except yaml.YAMLError as err:
        raise _yaml_error(err, source) from None


def load_scenario_dict(
    doc: Mapping[str, Any],
    source: str,
    base_dir: Path,
    overrides: Sequence[str] = (),
) -> Scenario:
    """Validate a scenario given as a mapping (e.g. built in code or read from ``to_dict()``).

    Args:
      doc: the scenario document, as ``yaml.safe_load`` would return it.
      source: a name for the document, used in error messages and as the default ``name`` (its
        stem); ``source_path`` becomes ``base_dir / source``.
      base_dir: directory that a relative ``plant.model`` is resolved against.
      overrides: ``key.path=value`` strings, as for :func:`load_scenario`.

    Returns:
      The validated scenario.

    Raises:
      ConfigError: as for :func:`load_scenario`.
    """
    return _load(doc, source, Path(base_dir), overrides)


# --------------------------------------------------------------------------------------------
# Error plumbing
# --------------------------------------------------------------------------------------------


class _CrossError(ConfigError):
    """A ConfigError about a combination of keys; ``related`` decides whether ``--set`` is named."""

    def __init__(self, key: str, message: str, related: Iterable[str]):
        super().__init__(key, message)
        self.related = tuple(related)


def _one_line(text: str) -> str:
    return " ".join(str(text).split())


def _yaml_error(err: yaml.YAMLError, source: str) -> ConfigError:
    if isinstance(err, yaml.reader.ReaderError):  # a character YAML does not allow
        char = err.character
        code = char if isinstance(char, int) else ord(char)
        detail = f"character #x{code:04x} at position {err.position}: {err.reason}"
        return ConfigError("", f"could not parse YAML: {detail}", source)
    mark = getattr(err, "problem_mark", None)
    problem = getattr(err, "problem", None)
    context = getattr(err, "context", None)
    detail = str(err)
    if problem:
        detail = f"{context}: {problem}" if context else str(problem)
    key = f"line {mark.line + 1}" if mark is not None else ""
    return ConfigError(key, f"could not parse YAML: {_one_line(detail)}", source)


def _matches(key: str, paths: Iterable[str]) -> bool:
    return any(key == p or key.startswith((p + ".", p + "[")) for p in paths)


def override_keys(overrides: Sequence[str]) -> list[str]:
    """The dotted key paths that ``key.path=value`` overrides set (malformed items skipped)."""
    if isinstance(overrides, str):
        overrides = (overrides,)
    keys = []
    for item in overrides:
        if isinstance(item, str) and "=" in item:
            parts = [p.strip() for p in item.partition("=")[0].split(".")]
            if all(parts):
                keys.append(".".join(parts))
    return keys


def error_source(keys: Iterable[str], source: str, overrides: Sequence[str]) -> str:
    """Which source to name for a problem found after loading (e.g. while building the run).

    Returns:
      :data:`OVERRIDE_SOURCE` when an override set one of ``keys``, a key inside one of them, or
      a section that holds one of them; else ``source``.
    """
    keys = list(keys)
    set_keys = override_keys(overrides)
    hit = _matches
    if any(hit(k, set_keys) or any(hit(p, [k]) for p in set_keys) for k in keys):
        return OVERRIDE_SOURCE
    return source


def _finish(err: ConfigError, source: str, overridden: Sequence[str]) -> ConfigError:
    keys = (err.key, *getattr(err, "related", ()))
    if err.source:
        where = err.source
    elif any(_matches(k, overridden) or any(_matches(p, [k]) for p in overridden) for k in keys):
        # the key was set by --set, lies inside a value --set gave, or holds a key --set created
        # (an unknown section "nope" from --set nope.key=1)
        where = OVERRIDE_SOURCE
    else:
        where = source
    return ConfigError(_one_line(err.key), _one_line(err.message), where)


def _load(doc: Any, source: str, base_dir: Path, overrides: Sequence[str]) -> Scenario:
    if isinstance(overrides, str):  # a lone string would be applied character by character
        overrides = (overrides,)
    overridden: list[str] = []
    try:
        if not isinstance(doc, Mapping):
            raise ConfigError(
                "", f"expected a mapping of scenario keys at the top level, got {_show(doc)}"
            )
        raw = _thaw(doc)
        overridden = _apply_overrides(raw, overrides)
        return _build(raw, source, base_dir)
    except ConfigError as err:
        raise _finish(err, source, overridden) from None


# --------------------------------------------------------------------------------------------
# Overrides
# --------------------------------------------------------------------------------------------


def _argv_text(item: str) -> str:
    """An argument as text: under a non-UTF-8 locale Python keeps undecodable bytes of argv as
    lone surrogates (surrogateescape); UTF-8 bytes are recovered, anything else is an error."""
    try:
        item.encode("utf-8")
        return item
    except UnicodeEncodeError:
        pass
    try:
        return item.encode("utf-8", "surrogateescape").decode("utf-8")
    except UnicodeError:
        raise ConfigError(
            "", f"malformed override {_show(item)}: expected UTF-8 text", OVERRIDE_SOURCE
        ) from None


def _apply_overrides(doc: dict[str, Any], overrides: Sequence[str]) -> list[str]:
    """Apply ``key.path=value`` overrides to ``doc`` in place; return the key paths set."""
    paths: list[str] = []
    for item in overrides:
        if not isinstance(item, str) or "=" not in item:
            raise ConfigError(
                "", f"malformed override {_show(item)}: expected key.path=value", OVERRIDE_SOURCE
            )
        item = _argv_text(item)
        key, _, text = item.partition("=")
        parts = [p.strip() for p in key.split(".")]
        if not all(parts):
            raise ConfigError(
                "",
                f"malformed override {_show(item)}: empty key in key.path=value",
                OVERRIDE_SOURCE,
            )
        key = ".".join(parts)
        index_match = _INDEX.fullmatch(parts[-1])
        if index_match:  # one component of a vector: ``initial.attitude[1]=0.2``
            parts[-1] = index_match.group(1)
        try:
            value = parse_yaml(text)
        except yaml.YAMLError as err:
            detail = _yaml_error(err, OVERRIDE_SOURCE).message
            raise ConfigError(key, f"value {_show(text)}: {detail}", OVERRIDE_SOURCE) from None
        node = doc
        for i, part in enumerate(parts[:-1]):
            item_match = _INDEX.fullmatch(part)  # an item of a list: ``force[0].value``
            child = node.get(item_match.group(1) if item_match else part)
            if item_match and isinstance(child, list):
                k = int(item_match.group(2))
                if k >= len(child):
                    raise ConfigError(
                        ".".join(parts[: i + 1]),
                        f"has {len(child)} items, so [{k}] is out of range",
                        OVERRIDE_SOURCE,
                    )
                child = child[k]
            elif item_match:
                raise ConfigError(
                    ".".join(parts[: i + 1]),
                    f"is {_show(child)}, not a list, so {key} cannot be set",
                    OVERRIDE_SOURCE,
                )
            elif child is None:
                child = node[part] = {}
            if not isinstance(child, dict):
                raise ConfigError(
                    ".".join(parts[: i + 1]),
                    f"is {_show(child)}, not a mapping, so {key} cannot be set",
                    OVERRIDE_SOURCE,
                )
            node = child
        if index_match:
            value = _set_component(node, parts, int(index_match.group(2)), value)
            key = ".".join(parts)
        node[parts[-1]] = value
        paths.append(_INDEX_ANY.sub("", key).split("[")[0] if "[" in key else key)
    return paths


_INDEX = re.compile(r"(.+)\[(\d+)\]")
"""A part of an override key may index a list: ``name[i]`` (a vector component when last)."""
_INDEX_ANY = re.compile(r"\[\d+\].*$")

_VECTOR_DEFAULTS: Mapping[str, type] = MappingProxyType(
    {"plant": PlantConfig, "initial": InitialState, "termination": TerminationConfig}
)
"""Sections whose vector fields an indexed override may start from the default of."""


def _set_component(node: dict[str, Any], parts: Sequence[str], index: int, value: Any) -> list:
    """``node[parts[-1]]`` (or its schema default) as a list with component ``index`` replaced."""
    key = ".".join(parts)
    current = node.get(parts[-1])
    if current is None and len(parts) == 2 and parts[0] in _VECTOR_DEFAULTS:
        try:
            current = _default(_VECTOR_DEFAULTS[parts[0]], parts[1])
        except KeyError:
            current = None
    if not isinstance(current, list | tuple):
        raise ConfigError(
            key,
            f"is {_show(current)}, not a list, so component [{index}] cannot be set",
            OVERRIDE_SOURCE,
        )
    if index >= len(current):
        raise ConfigError(
            key, f"has {len(current)} components, so [{index}] is out of range", OVERRIDE_SOURCE
        )
    out = list(current)
    out[index] = value
    return out


# --------------------------------------------------------------------------------------------
# Value checkers (raise ConfigError without a source; _load adds it)
# --------------------------------------------------------------------------------------------


def _positive_scale(value: Any, key: str) -> float:
    return _number(value, key, lo=0.0, hi=SCALE_MAX, lo_open=True)


def _schema_keys(cls: type) -> tuple[str, ...]:
    return tuple(f.name for f in fields(cls) if not f.metadata.get("derived"))


def _default(cls: type, name: str) -> Any:
    for f in fields(cls):
        if f.name == name:
            if f.default is not MISSING:
                return f.default
            if f.default_factory is not MISSING:
                return f.default_factory()
    raise KeyError(f"{cls.__name__}.{name} has no default")  # a bug here, not in the file


def _get(section: Mapping[str, Any], cls: type, name: str) -> Any:
    return section[name] if name in section else _default(cls, name)


def _steps(period: float, dt: float) -> int | None:
    """``period / dt`` if that is an integer (to :data:`MULTIPLE_RTOL`), else None."""
    n = round(period / dt)
    return n if abs(period - n * dt) <= MULTIPLE_RTOL * max(period, dt) else None


# --------------------------------------------------------------------------------------------
# Freezing and thawing
# --------------------------------------------------------------------------------------------


def _freeze(value: Any) -> Any:
    """Read-only deep copy: mappings -> MappingProxyType, lists/arrays -> tuples."""
    if isinstance(value, Mapping):
        return MappingProxyType({k: _freeze(v) for k, v in value.items()})
    if isinstance(value, np.ndarray):
        return _freeze(value.tolist())
    if isinstance(value, list | tuple):
        return tuple(_freeze(v) for v in value)
    if isinstance(value, np.generic):
        return value.item()
    return value


def _thaw(value: Any) -> Any:
    """Plain deep copy: mappings -> dict, sequences -> list, Paths -> str, numpy -> Python."""
    if isinstance(value, Mapping):
        return {k: _thaw(v) for k, v in value.items()}
    if hasattr(value, "__dataclass_fields__"):
        return {
            f.name: _thaw(getattr(value, f.name))
            for f in fields(value)
            if not f.metadata.get("derived")
        }
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, list | tuple):
        return [_thaw(v) for v in value]
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, Path):
        return str(value)
    return value


# --------------------------------------------------------------------------------------------
# Collaborators: the modules that own the reference, disturbance, controller and metric schemas.
# Imported when used (not at import time) so that tests can substitute them in sys.modules.
# --------------------------------------------------------------------------------------------


# --------------------------------------------------------------------------------------------
# Section validators
# --------------------------------------------------------------------------------------------


def _build(doc: dict[str, Any], source: str, base_dir: Path) -> Scenario:
    _check_keys(doc, "", _schema_keys(Scenario))

    name = doc.get("name")
    name = Path(source).stem if name is None else _string(name, "name", nonempty=True)
    if any(c in name for c in "/\\") or not name.isprintable():
        raise _expected("name", "a name without '/', '\\' or control characters", name)
    description = doc.get("description")
    description = "" if description is None else _string(description, "description")

    if "duration" not in doc:
        raise _missing("duration", "a number > 0 (the simulated time in s)")
    duration = _number(doc["duration"], "duration", lo=0.0, lo_open=True)
    dt = _number(_get(doc, Scenario, "timestep"), "timestep", lo=TIMESTEP_MIN, hi=TIMESTEP_MAX)

    period_raw = doc.get("control_period")
    control_period = (
        dt if period_raw is None else _number(period_raw, "control_period", lo=0.0, lo_open=True)
    )
    substeps = _steps(control_period, dt)
    if substeps is None or substeps < 1:
        raise _CrossError(
            "control_period",
            f"expected an integer multiple (>= 1) of timestep {dt:g} s, got {control_period:g}",
            ["timestep"],
        )
    record_rate = _optional_number(doc.get("record_rate"), "record_rate", lo=0.0, lo_open=True)
    if record_rate is not None and (_steps(1.0 / record_rate, dt) or 0) < 1:
        raise _CrossError(
            "record_rate",
            f"{record_rate:g} Hz does not divide the physics rate 1/timestep = {1 / dt:g} Hz; "
            f"use 1/(n*timestep) Hz, e.g. {1 / dt:g}, {1 / (10 * dt):g}, {1 / (100 * dt):g}",
            ["timestep"],
        )
    seed = _integer(_get(doc, Scenario, "seed"), "seed", lo=0)

    plant = _plant(_mapping(doc.get("plant"), "plant"), base_dir)
    sensors = _sensors(_mapping(doc.get("sensors"), "sensors"), dt)
    estimator = _estimator(_mapping(doc.get("estimator"), "estimator"))
    initial = _initial(_mapping(doc.get("initial"), "initial"))
    termination = _termination(_mapping(doc.get("termination"), "termination"))
    if termination.ground_z is not None and initial.position[2] <= termination.ground_z:
        raise _CrossError(
            "initial.position",
            f"expected a start above termination.ground_z = {termination.ground_z:g} m (the "
            f"episode would end at once), got z = {initial.position[2]:g} m",
            ["termination.ground_z"],
        )
    disturbances = _disturbances(_mapping(doc.get("disturbances"), "disturbances"), dt, seed)
    reference, origin = _reference(doc.get("reference"), initial.position)
    controller = _controller(_mapping(doc.get("controller"), "controller"), plant)
    thresholds = _thresholds(_mapping(doc.get("thresholds"), "thresholds"))
    statistics = _statistics(doc.get("statistics"))

    return Scenario(
        name=name,
        description=description,
        duration=duration,
        timestep=dt,
        control_period=control_period,
        control_substeps=substeps,
        record_rate=record_rate,
        seed=seed,
        plant=plant,
        sensors=sensors,
        estimator=estimator,
        disturbances=disturbances,
        initial=initial,
        reference=reference,
        reference_origin=origin,
        controller=controller,
        termination=termination,
        thresholds=thresholds,
        statistics=statistics,
        source_path=(base_dir / source).resolve(),
    )


def _plant(section: dict[str, Any], base_dir: Path) -> PlantConfig:
    _check_keys(section, "plant", _schema_keys(PlantConfig))
    model_raw = section.get("model")
    vehicle_raw = section.get("vehicle")
    vehicle: Path | None = None
    if vehicle_raw is not None:
        vehicle = resolve_vehicle(
            _string(vehicle_raw, "plant.vehicle", nonempty=True), base_dir, "plant.vehicle"
        )
    if model_raw is None:
        model = DEFAULT_MODEL
        if not model.is_file():
            raise ConfigError("plant.model", f"default model not found: {model}")
        if vehicle is None:
            vehicle = default_vehicle()
    else:
        rel = Path(_string(model_raw, "plant.model", nonempty=True)).expanduser()
        model = (rel if rel.is_absolute() else base_dir / rel).resolve()
        problem = regular_file_problem(model)
        if problem == "file not found":
            raise ConfigError("plant.model", f"model file not found: {model}")
        if problem:
            raise ConfigError(
                "plant.model", f"expected a regular model file, got {model}: {problem}"
            )

    inertia_raw = _get(section, PlantConfig, "inertia_scale")
    if _is_number(inertia_raw) and 0 < inertia_raw <= SCALE_MAX:
        inertia: Vec3 = (float(inertia_raw),) * 3  # type: ignore[assignment]
    elif (
        isinstance(inertia_raw, list | tuple)
        and len(inertia_raw) == 3
        and all(_is_number(v) and 0 < v <= SCALE_MAX for v in inertia_raw)
    ):
        inertia = _vec3(inertia_raw, "plant.inertia_scale", lo=0.0, lo_open=True)
    else:
        raise _expected(
            "plant.inertia_scale",
            f"a number in (0, {SCALE_MAX:g}] or 3 such numbers (x, y, z)",
            inertia_raw,
        )

    speed_min = _optional_number(
        _get(section, PlantConfig, "rotor_speed_min"), "plant.rotor_speed_min", lo=0.0
    )
    speed_max = _optional_number(
        _get(section, PlantConfig, "rotor_speed_max"),
        "plant.rotor_speed_max",
        lo=0.0,
        lo_open=True,
    )
    if speed_min is not None and speed_max is not None and speed_max <= speed_min:
        raise _CrossError(
            "plant.rotor_speed_max",
            f"expected a number > plant.rotor_speed_min = {speed_min:g} rad/s, got {speed_max:g}",
            ["plant.rotor_speed_min"],
        )

    return PlantConfig(
        model=model,
        vehicle=vehicle,
        integrator=_choice(
            _get(section, PlantConfig, "integrator"), "plant.integrator", INTEGRATORS
        ),
        mass_scale=_positive_scale(_get(section, PlantConfig, "mass_scale"), "plant.mass_scale"),
        inertia_scale=inertia,
        thrust_factor_scale=_positive_scale(
            _get(section, PlantConfig, "thrust_factor_scale"), "plant.thrust_factor_scale"
        ),
        drag_factor_scale=_positive_scale(
            _get(section, PlantConfig, "drag_factor_scale"), "plant.drag_factor_scale"
        ),
        rotor_speed_min=speed_min,
        rotor_speed_max=speed_max,
        motor_time_constant=_optional_number(
            _get(section, PlantConfig, "motor_time_constant"), "plant.motor_time_constant", lo=0.0
        ),
        controller_model=_choice(
            _get(section, PlantConfig, "controller_model"),
            "plant.controller_model",
            CONTROLLER_MODELS,
        ),
        aerodynamics=_aerodynamics(section.get("aerodynamics")),
    )


def _aerodynamics(raw: Any) -> AeroOverrides | None:
    """``plant.aerodynamics``: null (the vehicle's), ``off``, or a mapping of overrides."""
    key = "plant.aerodynamics"
    if raw is None:
        return None
    if raw == "off" or raw is False:
        return AeroOverrides(off=True)
    if not isinstance(raw, Mapping):
        raise _expected(key, "off or a mapping of coefficients", raw)
    _check_keys(raw, key, (*AERO_NUMERICS, "ground_effect"))
    values: dict[str, Any] = {}
    for name in AERO_NUMERICS:
        value = raw.get(name)
        if value is None:
            continue
        if name == "frame_drag":
            values[name] = _vec3(value, f"{key}.{name}", lo=0.0)
        else:
            values[name] = _number(value, f"{key}.{name}", lo=0.0)
    ground = raw.get("ground_effect")
    if ground is not None:
        values["ground_effect"] = _boolean(ground, f"{key}.ground_effect")
    return AeroOverrides(**values)


def _sensors(section: dict[str, Any], dt: float) -> SensorsConfig:
    for name, why in REMOVED_SENSORS.items():
        if name in section:
            raise ConfigError(f"sensors.{name}", why)
    _check_keys(section, "sensors", _schema_keys(SensorsConfig))
    return SensorsConfig(
        **{
            name: _sensor(_mapping(section.get(name), f"sensors.{name}"), f"sensors.{name}", dt)
            for name in _schema_keys(SensorsConfig)
        }
    )


def _sensor(section: dict[str, Any], prefix: str, dt: float) -> SensorConfig:
    _check_keys(section, prefix, _schema_keys(SensorConfig))

    def std(name: str) -> float:
        return _number(_get(section, SensorConfig, name), f"{prefix}.{name}", lo=0.0)

    rate = _optional_number(
        _get(section, SensorConfig, "rate"), f"{prefix}.rate", lo=0.0, lo_open=True
    )
    sample_substeps = 1
    if rate is not None:
        period = 1.0 / rate
        n = _steps(period, dt)
        if n is None or n < 1:
            too_fast = period < dt
            raise _CrossError(
                f"{prefix}.rate",
                (
                    f"expected at most the physics rate 1/timestep = {1 / dt:g} Hz, got {rate:g}"
                    if too_fast
                    else f"expected 1/(n*timestep) Hz, e.g. {1 / dt:g}, {1 / (2 * dt):g}, "
                    f"{1 / (4 * dt):g} (1/rate an integer multiple of timestep {dt:g} s), got "
                    f"{rate:g} (1/rate = {period:g} s)"
                ),
                ["timestep"],
            )
        sample_substeps = n

    latency = _number(_get(section, SensorConfig, "latency"), f"{prefix}.latency", lo=0.0)
    latency_steps = _steps(latency, dt)
    if latency_steps is None:
        raise _CrossError(
            f"{prefix}.latency",
            f"expected an integer multiple of timestep {dt:g} s, got {latency:g}",
            ["timestep"],
        )

    return SensorConfig(
        noise_std=std("noise_std"),
        bias_walk_std=std("bias_walk_std"),
        bias_initial_std=std("bias_initial_std"),
        rate=rate,
        latency=latency,
        vibration=_vibration(section.get("vibration"), f"{prefix}.vibration"),
        sample_substeps=sample_substeps,
        latency_steps=latency_steps,
    )


def _vibration(raw: Any, key: str) -> VibrationConfig | None:
    """``sensors.<name>.vibration``: null (none) or a mapping of amplitudes, each a number
    (every axis) or 3 numbers, >= 0; for the accelerometer and the gyro only."""
    if raw is None:
        return None
    if key.startswith("sensors.position."):
        raise ConfigError(
            key,
            "vibration is a term of the accelerometer and the gyro (the rotors shake the IMU), "
            "not of the position sensor",
        )
    section = _mapping(raw, key)
    _check_keys(section, key, _schema_keys(VibrationConfig))
    values: dict[str, Vec3] = {}
    for name in _schema_keys(VibrationConfig):
        value = section.get(name)
        if value is None:
            continue
        if isinstance(value, list | tuple):
            values[name] = _vec3(value, f"{key}.{name}", lo=0.0)
        else:
            a = _number(value, f"{key}.{name}", lo=0.0)
            values[name] = (a, a, a)
    return VibrationConfig(**values)


def _estimator(section: dict[str, Any]) -> EstimatorSettings:
    _check_keys(section, "estimator", _schema_keys(EstimatorSettings))

    def gain(name: str, **limits: Any) -> float:
        return _number(_get(section, EstimatorSettings, name), f"estimator.{name}", **limits)

    misalignment = _vec3(_get(section, EstimatorSettings, "misalignment"), "estimator.misalignment")
    if max(abs(a) for a in misalignment) >= math.pi / 2:
        raise ConfigError(
            "estimator.misalignment",
            f"expected angles below pi/2 rad in magnitude, got {_show(list(misalignment))}",
        )
    return EstimatorSettings(
        alignment=_choice(
            _get(section, EstimatorSettings, "alignment"), "estimator.alignment", ALIGNMENTS
        ),
        misalignment=misalignment,
        k_attitude=gain("k_attitude", lo=0.0, lo_open=True),
        k_bias=gain("k_bias", lo=0.0),
        position_bandwidth=gain("position_bandwidth", lo=0.0, lo_open=True),
        bias_max=gain("bias_max", lo=0.0, lo_open=True),
    )


def _initial(section: dict[str, Any]) -> InitialState:
    _check_keys(section, "initial", _schema_keys(InitialState))
    vec = {
        name: _vec3(_get(section, InitialState, name), f"initial.{name}")
        for name in _schema_keys(InitialState)
    }
    roll, pitch, _yaw = vec["attitude"]
    if abs(pitch) >= math.pi / 2:
        raise ConfigError(
            "initial.attitude",
            f"expected |pitch| < pi/2 (the Z-Y-X Euler singularity), got pitch {pitch:g}",
        )
    if abs(roll) > math.pi:
        raise ConfigError("initial.attitude", f"expected |roll| <= pi, got roll {roll:g}")
    return InitialState(**vec)


def _termination(section: dict[str, Any]) -> TerminationConfig:
    _check_keys(section, "termination", _schema_keys(TerminationConfig))
    return TerminationConfig(
        fly_away_m=_number(
            _get(section, TerminationConfig, "fly_away_m"),
            "termination.fly_away_m",
            lo=0.0,
            lo_open=True,
        ),
        ground_z=_optional_number(
            _get(section, TerminationConfig, "ground_z"), "termination.ground_z"
        ),
        check_barrier=_boolean(
            _get(section, TerminationConfig, "check_barrier"), "termination.check_barrier"
        ),
        touchdown=_boolean(_get(section, TerminationConfig, "touchdown"), "termination.touchdown"),
    )


def _disturbances(section: dict[str, Any], dt: float, seed: int) -> Mapping[str, Any]:
    module = importlib.import_module("quadmj.disturbances")
    try:
        module.build_disturbances(_thaw(section), dt, np.random.default_rng(seed))
    except ConfigError as err:
        raise err.under("disturbances") from None
    return _freeze(section)


def _reference(raw: Any, initial_position: Vec3) -> tuple[Mapping[str, Any], Vec3]:
    if raw is None:
        raise _missing("reference", "a mapping such as {type: paper}")
    section = _mapping(raw, "reference")
    origin_raw = section.pop("origin", None)
    origin = initial_position if origin_raw is None else _vec3(origin_raw, "reference.origin")
    module = importlib.import_module("quadmj.trajectories")
    try:
        module.build_trajectory(_thaw(section), origin)
    except ConfigError as err:
        raise err.under("reference") from None
    return _freeze(section), origin


def _nominal_vehicles(plant: PlantConfig) -> tuple[Any, Any]:
    """The nominal model of the scenario's vehicle and of the paper's, from which the
    controller's default gains are derived (quadmj.vehicle_models), or (None, None) when the
    files do not make a quadmj quadrotor: the pre-flight check (and ``simulate.build``) then
    refuses them with its own one-line error before any physics; the gains stay the printed."""
    models = importlib.import_module("quadmj.vehicle_models")
    model_error = importlib.import_module("quadmj.plant").ModelError
    try:
        vehicle = models.nominal_vehicle(plant.model, plant.vehicle)
        reference = models.reference_vehicle()
    except (OSError, ValueError, model_error):
        return None, None
    if vehicle.thrust_to_weight <= 1.0:  # no default gains (nor any flight) without hover
        raise ConfigError(
            "plant.vehicle" if plant.vehicle is not None else "plant.model",
            f"the vehicle cannot hover: its largest collective thrust is "
            f"{vehicle.thrust_to_weight:.3g} times its weight (the rotor speed range)",
        )
    return vehicle, reference


def _controller(section: dict[str, Any], plant: PlantConfig) -> ControllerConfig:
    _check_keys(section, "controller", _schema_keys(ControllerConfig))
    name = _string(_get(section, ControllerConfig, "name"), "controller.name", nonempty=True)
    gains_raw = _mapping(section.get("gains"), "controller.gains")
    registry = importlib.import_module("quadmj.controllers.registry")
    available = list(registry.available())
    if name not in available:
        raise _expected(
            "controller.name", f"a registered controller ({', '.join(sorted(available))})", name
        )
    try:
        cls = registry.get(name)
    except ConfigError as err:
        raise err.under("controller") from None
    except ImportError as err:  # a registered plugin whose module is missing or broken
        raise ConfigError(
            "controller.name", f"controller {name!r} could not be imported: {err}"
        ) from err
    # a Controller: defaults per vehicle, from its nominal model (the files, not the mismatch
    # overrides); a duck-typed class with validate_gains only: its own defaults
    derives = hasattr(cls, "default_gains")
    vehicle, reference = _nominal_vehicles(plant) if derives else (None, None)
    try:
        if derives:
            gains = cls.validate_gains(_thaw(gains_raw), vehicle=vehicle, reference=reference)
        else:
            gains = cls.validate_gains(_thaw(gains_raw))
    except ConfigError as err:
        raise err.under("controller.gains") from None

    oracle_raw = _get(section, ControllerConfig, "oracle")
    oracle_raw = [] if oracle_raw is None else oracle_raw
    if not isinstance(oracle_raw, list | tuple):
        raise _expected(
            "controller.oracle",
            f"a list of oracle channels ({', '.join(ORACLE_CHANNELS)})",
            oracle_raw,
        )
    for channel in oracle_raw:
        if channel not in ORACLE_CHANNELS:
            raise _expected(
                "controller.oracle", f"oracle channels from {', '.join(ORACLE_CHANNELS)}", channel
            )
    if len(set(oracle_raw)) != len(oracle_raw):
        raise _expected("controller.oracle", "each channel at most once", oracle_raw)

    uses = tuple(getattr(cls, "oracle_channels", ()))
    allowed = uses + tuple(getattr(cls, "optional_oracle_channels", ()))
    needed = [c for c in uses if c not in oracle_raw]
    if needed:
        raise _CrossError(
            "controller.oracle",
            f"controller {name!r} reads ground truth through oracle channel(s) "
            f"{', '.join(needed)}; enable them with controller.oracle: [{', '.join(needed)}] "
            "(results then list them in oracle_channels)",
            ["controller.name"],
        )
    extra = [c for c in oracle_raw if c not in allowed]
    if extra:
        raise _CrossError(
            "controller.oracle",
            f"controller {name!r} cannot use oracle channel {', '.join(extra)}; remove it",
            ["controller.name"],
        )
    return ControllerConfig(name=name, gains=_freeze(gains), oracle=tuple(oracle_raw))


def _thresholds(section: dict[str, Any]) -> Mapping[str, float | tuple[float, ...]]:
    known = importlib.import_module("quadmj.metrics").KNOWN_METRICS
    out: dict[str, float | tuple[float, ...]] = {}
    for name, limit in section.items():
        key = _join("thresholds", name)
        if name not in known:
            raise ConfigError(key, f"unknown metric; valid metrics: {', '.join(sorted(known))}")
        if _is_number(limit):
            out[name] = float(limit)
        elif isinstance(limit, list | tuple) and limit and all(_is_number(v) for v in limit):
            out[name] = tuple(float(v) for v in limit)
        else:
            raise _expected(key, "a number or a list of numbers", limit)
    return MappingProxyType(out)


def _statistics(section: Any) -> Statistics | None:
    if section is None:
        return None
    known = importlib.import_module("quadmj.metrics").KNOWN_METRICS
    return parse_statistics(section, known)
