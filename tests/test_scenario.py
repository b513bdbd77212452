"""Tests for quadmj.scenario: parsing, validation, one-line errors, overrides, to_dict."""

from __future__ import annotations

import dataclasses
import json
import math
import re
import sys
import textwrap
import types
from pathlib import Path
from typing import Any

import pytest

from quadmj import scenario as sc
from quadmj.errors import ConfigError
from quadmj.resources import default_scene
from quadmj.scenario import Scenario, load_scenario, load_scenario_dict

DOCS = Path(__file__).resolve().parent.parent / "docs" / "scenarios.md"

MINIMAL = """\
duration: 2.0
plant: {model: scene.xml}
reference: {type: paper}
controller: {name: hierarchical_blf}
"""


@pytest.fixture
def scene(tmp_path: Path) -> Path:
    path = tmp_path / "scene.xml"
    path.write_text("<mujoco/>\n")
    return path


def write(tmp_path: Path, text: str, name: str = "s.yaml") -> Path:
    path = tmp_path / name
    path.write_text(textwrap.dedent(text))
    return path


def load(tmp_path: Path, text: str, overrides: tuple[str, ...] = ()) -> Scenario:
    return load_scenario(write(tmp_path, text), overrides)


def error(tmp_path: Path, text: str, overrides: tuple[str, ...] = (), name: str = "s.yaml") -> str:
    """The one-line message of the ConfigError that loading ``text`` raises."""
    with pytest.raises(ConfigError) as info:
        load_scenario(write(tmp_path, text, name), overrides)
    message = str(info.value)
    assert "\n" not in message
    return message


def with_lines(*lines: str) -> str:
    return MINIMAL + "".join(line + "\n" for line in lines)


# --------------------------------------------------------------------------------------------
# Fakes for the collaborators, so that these tests pin scenario.py's side of the contract
# --------------------------------------------------------------------------------------------


class FakeController:
    name = "fake"
    oracle_channels: tuple[str, ...] = ()

    @classmethod
    def validate_gains(cls, gains: Any) -> dict[str, Any]:
        out = {"kp": (1.0, 1.0, 1.0), "mode": "a"}
        for key, value in (gains or {}).items():
            if key not in out:
                raise ConfigError(str(key), "unknown gain")
            if key == "kp" and (not isinstance(value, list) or len(value) != 3):
                raise ConfigError("kp", f"expected 3 positive numbers, got {value!r}")
            out[key] = tuple(value) if isinstance(value, list) else value
        return out


class FakeOracleController(FakeController):
    name = "fake_oracle"
    oracle_channels = ("velocity",)


@pytest.fixture
def fake_registry(monkeypatch: pytest.MonkeyPatch) -> types.ModuleType:
    module = types.ModuleType("quadmj.controllers.registry")
    classes = {"fake": FakeController, "fake_oracle": FakeOracleController}
    module.available = lambda: sorted(classes)  # type: ignore[attr-defined]
    module.get = lambda name: classes[name]  # type: ignore[attr-defined]
    monkeypatch.setitem(sys.modules, "quadmj.controllers.registry", module)
    return module


@pytest.fixture
def fake_trajectories(monkeypatch: pytest.MonkeyPatch) -> list[tuple[Any, Any]]:
    calls: list[tuple[Any, Any]] = []
    module = types.ModuleType("quadmj.trajectories")

    def build_trajectory(cfg: Any, origin: Any) -> object:
        calls.append((cfg, origin))
        if cfg.get("type") != "paper":
            raise ConfigError("type", f"unknown trajectory type {cfg.get('type')!r}")
        if "radius" in cfg and not cfg["radius"] > 0:
            raise ConfigError("radius", "expected a number > 0")
        return object()

    module.build_trajectory = build_trajectory  # type: ignore[attr-defined]
    monkeypatch.setitem(sys.modules, "quadmj.trajectories", module)
    return calls


@pytest.fixture
def fake_disturbances(monkeypatch: pytest.MonkeyPatch) -> list[tuple[Any, Any]]:
    calls: list[tuple[Any, Any]] = []
    module = types.ModuleType("quadmj.disturbances")

    def build_disturbances(cfg: Any, dt: float, rng: Any) -> list[object]:
        calls.append((cfg, dt))
        for i, item in enumerate((cfg or {}).get("force", [])):
            if item.get("frequency", 1.0) <= 0:
                raise ConfigError(f"force[{i}].frequency", "expected a number > 0")
        return []

    module.build_disturbances = build_disturbances  # type: ignore[attr-defined]
    monkeypatch.setitem(sys.modules, "quadmj.disturbances", module)
    return calls


@pytest.fixture
def fake_metrics(monkeypatch: pytest.MonkeyPatch) -> None:
    module = types.ModuleType("quadmj.metrics")
    module.KNOWN_METRICS = frozenset(  # type: ignore[attr-defined]
        {"position_error_rms_m", "position_error_max_m_xyz", "barrier_margin_min"}
    )
    monkeypatch.setitem(sys.modules, "quadmj.metrics", module)


# --------------------------------------------------------------------------------------------
# Valid files and defaults
# --------------------------------------------------------------------------------------------


def test_minimal_file_fills_every_default(tmp_path: Path, scene: Path) -> None:
    s = load(tmp_path, MINIMAL)
    assert s.name == "s"
    assert s.description == ""
    assert s.duration == 2.0
    assert s.timestep == 0.001
    assert s.control_period == 0.001
    assert s.control_substeps == 1
    assert s.seed == 0
    assert s.plant == sc.PlantConfig(model=scene.resolve())
    assert s.plant.integrator == "RK4"
    assert s.plant.inertia_scale == (1.0, 1.0, 1.0)
    assert s.plant.rotor_speed_min is None and s.plant.rotor_speed_max is None
    assert s.plant.motor_time_constant is None  # the vehicle's own lag (none: ideal motors)
    assert s.plant.vehicle is None  # plant.model alone: a full scene
    assert s.plant.controller_model == "nominal"
    assert s.sensors == sc.SensorsConfig()
    for name in sc.SENSOR_NAMES:
        sensor = getattr(s.sensors, name)
        assert (sensor.noise_std, sensor.bias_walk_std, sensor.bias_initial_std) == (0, 0, 0)
        assert sensor.rate is None and sensor.latency == 0.0
        assert sensor.sample_substeps == 1 and sensor.latency_steps == 0
    assert dict(s.disturbances) == {}
    assert s.initial == sc.InitialState()
    assert s.initial.position == (0.0, 0.0, 3.0)
    assert dict(s.reference) == {"type": "paper"}
    assert s.reference_origin == s.initial.position
    assert s.controller.name == "hierarchical_blf"
    assert s.controller.oracle == ()
    assert s.termination == sc.TerminationConfig(fly_away_m=5.0, ground_z=0.05, check_barrier=True)
    assert dict(s.thresholds) == {}
    assert s.source_path == (tmp_path / "s.yaml").resolve()


def test_full_file(tmp_path: Path, scene: Path) -> None:
    s = load(
        tmp_path,
        """\
        name: hover_yaw
        description: "hover with a yaw step"
        duration: 40
        timestep: 0.0005
        control_period: 0.0025
        seed: 7
        plant:
          model: scene.xml
          integrator: implicitfast
          mass_scale: 1.2
          inertia_scale: [1.1, 1.2, 0.9]
          thrust_factor_scale: 0.95
          drag_factor_scale: 1.05
          rotor_speed_min: 50
          rotor_speed_max: 900
          motor_time_constant: 0.02
          controller_model: actual
        sensors:
          gyro: {noise_std: 0.01, bias_walk_std: 0.001, bias_initial_std: 0.02, rate: 500,
                 latency: 0.002}
        initial:
          position: [1, 2, 3]
          attitude: [0.1, -0.2, 3.0]
          velocity: [0.5, 0, 0]
          angular_velocity: [0, 0, 1]
        reference: {type: paper, origin: [0, 0, 2]}
        controller: {name: hierarchical_blf, oracle: []}
        termination: {fly_away_m: 3, ground_z: null, check_barrier: false}
        thresholds: {position_error_rms_m: 0.1, position_error_max_m_xyz: [0.1, 0.1, 0.2]}
        """,
    )
    assert s.name == "hover_yaw" and s.seed == 7
    assert s.control_period == 0.0025 and s.control_substeps == 5
    assert s.plant.integrator == "implicitfast"
    assert s.plant.inertia_scale == (1.1, 1.2, 0.9)
    assert (s.plant.rotor_speed_min, s.plant.rotor_speed_max) == (50.0, 900.0)
    assert s.plant.controller_model == "actual"
    assert s.sensors.gyro.rate == 500.0 and s.sensors.gyro.sample_substeps == 4
    assert s.sensors.gyro.latency_steps == 4
    assert s.sensors.position == sc.SensorConfig()
    assert s.initial.attitude == (0.1, -0.2, 3.0)
    assert dict(s.reference) == {"type": "paper"}  # origin stripped
    assert s.reference_origin == (0.0, 0.0, 2.0)
    assert s.termination.ground_z is None and s.termination.check_barrier is False
    assert s.thresholds["position_error_rms_m"] == 0.1
    assert s.thresholds["position_error_max_m_xyz"] == (0.1, 0.1, 0.2)


def test_scalar_inertia_scale_is_broadcast(tmp_path: Path, scene: Path) -> None:
    s = load(
        tmp_path, MINIMAL.replace("{model: scene.xml}", "{model: scene.xml, inertia_scale: 2}")
    )
    assert s.plant.inertia_scale == (2.0, 2.0, 2.0)


def test_default_model_is_the_repo_asset(
    tmp_path: Path, scene: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setattr(sc, "DEFAULT_MODEL", scene)
    s = load(tmp_path, "duration: 1\nreference: {type: paper}\n")
    assert s.plant.model == scene
    monkeypatch.undo()
    # the shipped scene, found through importlib.resources (quadmj.assets), an absolute path
    assert default_scene() == sc.DEFAULT_MODEL and sc.DEFAULT_MODEL.is_absolute()
    assert sc.DEFAULT_MODEL.name == "scene.xml" and sc.DEFAULT_MODEL.is_file()


def test_exponent_floats_without_a_dot_are_numbers(tmp_path: Path, scene: Path) -> None:
    s = load(tmp_path, with_lines("timestep: 1e-4", "control_period: 2E-3"))
    assert s.timestep == 1e-4 and s.control_substeps == 20


def test_load_scenario_dict_programmatic(tmp_path: Path, scene: Path) -> None:
    doc = {"duration": 1, "plant": {"model": str(scene)}, "reference": {"type": "paper"}}
    s = load_scenario_dict(doc, "from_code", tmp_path)
    assert s.name == "from_code" and s.plant.model == scene.resolve()
    assert doc == {"duration": 1, "plant": {"model": str(scene)}, "reference": {"type": "paper"}}
    with pytest.raises(ConfigError, match=r"^from_code: duration: expected a number > 0, got 0$"):
        load_scenario_dict({**doc, "duration": 0}, "from_code", tmp_path)


# --------------------------------------------------------------------------------------------
# One test per kind of bad input
# --------------------------------------------------------------------------------------------


def test_missing_file(tmp_path: Path) -> None:
    with pytest.raises(ConfigError) as info:
        load_scenario(tmp_path / "nope.yaml")
    assert str(info.value) == "nope.yaml: file not found"


def test_malformed_yaml_names_the_line(tmp_path: Path) -> None:
    message = error(tmp_path, "duration: 2\nplant:\n  model: [a, b\nseed: 1\n", name="x.yaml")
    assert re.match(r"^x\.yaml: line \d+: could not parse YAML: .+", message), message
    message = error(tmp_path, "duration: 2\nplant: 1\n  seed: 2\n", name="x.yaml")
    assert message.startswith("x.yaml: line 3: could not parse YAML: "), message


def test_duplicate_key_is_a_yaml_error(tmp_path: Path, scene: Path) -> None:
    message = error(tmp_path, MINIMAL + "duration: 3\n")
    assert message == "s.yaml: line 5: could not parse YAML: duplicate key 'duration'"


def test_top_level_not_a_mapping(tmp_path: Path) -> None:
    message = error(tmp_path, "- duration: 2\n")
    assert message == (
        "s.yaml: expected a mapping of scenario keys at the top level, got [{'duration': 2}]"
    )
    assert error(tmp_path, "") == "s.yaml: file is empty; expected a mapping of scenario keys"


def test_unknown_key(tmp_path: Path, scene: Path) -> None:
    message = error(tmp_path, MINIMAL.replace("{model: scene.xml}", "{mas_scale: 2}"))
    assert message.startswith(
        "s.yaml: plant.mas_scale: unknown key; valid keys: model, vehicle, integrator, mass_scale, "
    )
    message = error(tmp_path, with_lines("duraton: 3"))
    assert message.startswith("s.yaml: duraton: unknown key; valid keys: name, description, ")
    assert "control_substeps" not in message and "source_path" not in message
    message = error(tmp_path, with_lines("sensors: {gyro: {noise: 1}}"))
    assert message.startswith("s.yaml: sensors.gyro.noise: unknown key; valid keys: noise_std, ")
    assert error(tmp_path, with_lines("sensors: {gps: {}}")).startswith(
        "s.yaml: sensors.gps: unknown key; valid keys: position, accelerometer, gyro"
    )


@pytest.mark.parametrize(
    ("line", "expected"),
    [
        ("seed: 1.5", "seed: expected an integer >= 0, got 1.5"),
        ("seed: -1", "seed: expected an integer >= 0, got -1"),
        ("name: [a]", "name: expected a non-empty string, got ['a']"),
        ("description: 3", "description: expected a string, got 3"),
        ("plant: 5", "plant: expected a mapping, got 5"),
        ("plant: {model: 5}", "plant.model: expected a non-empty string, got 5"),
        ("plant: {model: scene.xml, mass_scale: true}", "plant.mass_scale: expected a number in"),
        ("plant: {model: scene.xml, mass_scale: '2'}", "plant.mass_scale: expected a number in"),
        (
            "plant: {model: scene.xml, integrator: rk4}",
            "plant.integrator: expected one of RK4, Euler, implicitfast, implicit, got 'rk4'",
        ),
        (
            "plant: {model: scene.xml, controller_model: true_values}",
            "plant.controller_model: expected one of nominal, actual, got 'true_values'",
        ),
        (
            "termination: {check_barrier: 1}",
            "termination.check_barrier: expected true or false, got 1",
        ),
        ("termination: {ground_z: low}", "termination.ground_z: expected null or a number, got"),
        ("sensors: {gyro: 3}", "sensors.gyro: expected a mapping, got 3"),
        (
            "controller: {name: hierarchical_blf, oracle: velocity}",
            "controller.oracle: expected a list of oracle channels (velocity, attitude), got "
            "'velocity'",
        ),
        (
            "thresholds: {position_error_rms_m: fast}",
            "thresholds.position_error_rms_m: expected a number or a list of numbers, got 'fast'",
        ),
    ],
)
def test_wrong_type(tmp_path: Path, scene: Path, line: str, expected: str) -> None:
    text = MINIMAL
    section = line.split(":", 1)[0]
    if section in ("plant", "controller"):  # replace the minimal section instead of repeating it
        text = "\n".join(x for x in MINIMAL.splitlines() if not x.startswith(section)) + "\n"
    message = error(tmp_path, text + line + "\n")
    assert message.startswith(f"s.yaml: {expected}"), message


def test_bool_and_nonfinite_numbers_are_rejected(tmp_path: Path, scene: Path) -> None:
    assert error(tmp_path, MINIMAL.replace("duration: 2.0", "duration: true")) == (
        "s.yaml: duration: expected a number > 0, got true"
    )
    assert error(tmp_path, MINIMAL.replace("duration: 2.0", "duration: .inf")) == (
        "s.yaml: duration: expected a number > 0, got inf"
    )
    assert error(tmp_path, with_lines("initial: {velocity: [0, .nan, 0]}")) == (
        "s.yaml: initial.velocity: expected 3 numbers, got [0, nan, 0]"
    )


def test_wrong_vector_length(tmp_path: Path, scene: Path) -> None:
    assert error(tmp_path, with_lines("initial: {position: [0, 0]}")) == (
        "s.yaml: initial.position: expected 3 numbers, got [0, 0]"
    )
    assert error(tmp_path, with_lines("initial: {attitude: 0}")) == (
        "s.yaml: initial.attitude: expected 3 numbers, got 0"
    )
    text = MINIMAL.replace("{model: scene.xml}", "{model: scene.xml, inertia_scale: [1, 2]}")
    assert error(tmp_path, text) == (
        "s.yaml: plant.inertia_scale: expected a number in (0, 10] or 3 such numbers (x, y, z), "
        "got [1, 2]"
    )
    text = MINIMAL.replace("{type: paper}", "{type: paper, origin: [1, 2, 3, 4]}")
    assert error(tmp_path, text) == (
        "s.yaml: reference.origin: expected 3 numbers, got [1, 2, 3, 4]"
    )


def test_out_of_range(tmp_path: Path, scene: Path) -> None:
    text = MINIMAL.replace("{model: scene.xml}", "{model: scene.xml, mass_scale: -1}")
    assert error(tmp_path, text) == "s.yaml: plant.mass_scale: expected a number in (0, 10], got -1"
    assert error(tmp_path, MINIMAL.replace("duration: 2.0", "duration: 0")) == (
        "s.yaml: duration: expected a number > 0, got 0"
    )
    assert error(tmp_path, with_lines("timestep: 0.05")) == (
        "s.yaml: timestep: expected a number in [1e-05, 0.01], got 0.05"
    )
    assert error(tmp_path, with_lines("sensors: {accelerometer: {noise_std: -0.1}}")) == (
        "s.yaml: sensors.accelerometer.noise_std: expected a number >= 0, got -0.1"
    )
    assert error(tmp_path, with_lines("sensors: {gyro: {rate: 0}}")) == (
        "s.yaml: sensors.gyro.rate: expected null or a number > 0, got 0"
    )
    assert error(tmp_path, with_lines("termination: {fly_away_m: 0}")) == (
        "s.yaml: termination.fly_away_m: expected a number > 0, got 0"
    )
    text = MINIMAL.replace("{model: scene.xml}", "{model: scene.xml, motor_time_constant: -1}")
    assert error(tmp_path, text) == (
        "s.yaml: plant.motor_time_constant: expected null or a number >= 0, got -1"
    )


def test_rotor_speed_max_above_min(tmp_path: Path, scene: Path) -> None:
    text = MINIMAL.replace(
        "{model: scene.xml}", "{model: scene.xml, rotor_speed_min: 500, rotor_speed_max: 400}"
    )
    assert error(tmp_path, text) == (
        "s.yaml: plant.rotor_speed_max: expected a number > plant.rotor_speed_min = 500 rad/s, "
        "got 400"
    )


def test_initial_attitude_and_height(tmp_path: Path, scene: Path) -> None:
    message = error(tmp_path, with_lines("initial: {attitude: [0, 1.6, 0]}"))
    assert message == (
        "s.yaml: initial.attitude: expected |pitch| < pi/2 (the Z-Y-X Euler singularity), "
        "got pitch 1.6"
    )
    message = error(tmp_path, with_lines("initial: {position: [0, 0, 0.01]}"))
    assert message.startswith(
        "s.yaml: initial.position: expected a start above termination.ground_z = 0.05 m "
    )
    assert message.endswith("got z = 0.01 m")
    s = load(
        tmp_path, with_lines("initial: {position: [0, 0, 0]}", "termination: {ground_z: null}")
    )
    assert s.initial.position == (0.0, 0.0, 0.0)


def test_required_keys(tmp_path: Path, scene: Path) -> None:
    text = "\n".join(x for x in MINIMAL.splitlines() if not x.startswith("duration")) + "\n"
    assert error(tmp_path, text) == (
        "s.yaml: duration: missing required key; expected a number > 0 (the simulated time in s)"
    )
    text = "\n".join(x for x in MINIMAL.splitlines() if not x.startswith("reference")) + "\n"
    assert error(tmp_path, text).startswith(
        "s.yaml: reference: missing required key; expected a mapping such as {type: paper}"
    )


def test_control_period_must_be_a_multiple_of_timestep(tmp_path: Path, scene: Path) -> None:
    assert error(tmp_path, with_lines("control_period: 0.0025")) == (
        "s.yaml: control_period: expected an integer multiple (>= 1) of timestep 0.001 s, "
        "got 0.0025"
    )
    assert error(tmp_path, with_lines("control_period: 0.0005")).startswith(
        "s.yaml: control_period: expected an integer multiple (>= 1) of timestep 0.001 s, "
        "got 0.0005"
    )
    s = load(tmp_path, with_lines("control_period: 0.003"))  # 3 * 0.001 up to rounding
    assert s.control_substeps == 3 and s.control_period == 0.003
    s = load(tmp_path, with_lines("timestep: 0.0002", "control_period: 0.002"))
    assert s.control_substeps == 10


def test_sensor_rate_and_latency_must_fit_the_timestep(tmp_path: Path, scene: Path) -> None:
    message = error(tmp_path, with_lines("sensors: {position: {rate: 300}}"))
    assert message.startswith(
        "s.yaml: sensors.position.rate: expected 1/(n*timestep) Hz, e.g. 1000, 500, 250 (1/rate "
        "an integer multiple of timestep 0.001 s), got 300 (1/rate = 0.00333333 s)"
    ), message
    assert error(tmp_path, with_lines("sensors: {gyro: {rate: 2000}}")) == (
        "s.yaml: sensors.gyro.rate: expected at most the physics rate 1/timestep = 1000 Hz, "
        "got 2000"
    )
    assert error(tmp_path, with_lines("sensors: {accelerometer: {latency: 0.0015}}")) == (
        "s.yaml: sensors.accelerometer.latency: expected an integer multiple of timestep 0.001 s, "
        "got 0.0015"
    )
    s = load(tmp_path, with_lines("sensors: {position: {rate: 100, latency: 0.02}}"))
    assert s.sensors.position.sample_substeps == 10 and s.sensors.position.latency_steps == 20


def test_missing_model_file(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    message = error(tmp_path, MINIMAL)  # no scene fixture: scene.xml does not exist
    assert message == f"s.yaml: plant.model: model file not found: {tmp_path.resolve()}/scene.xml"
    monkeypatch.setattr(sc, "DEFAULT_MODEL", tmp_path / "assets" / "scene.xml")
    message = error(tmp_path, "duration: 1\nreference: {type: paper}\n")
    assert message.startswith("s.yaml: plant.model: default model not found: ")


def test_model_path_is_relative_to_the_scenario_file(tmp_path: Path) -> None:
    (tmp_path / "models").mkdir()
    (tmp_path / "models" / "quad.xml").write_text("<mujoco/>\n")
    (tmp_path / "scenarios").mkdir()
    path = write(
        tmp_path / "scenarios",
        "duration: 1\nplant: {model: ../models/quad.xml}\nreference: {type: paper}\n",
    )
    assert load_scenario(path).plant.model == (tmp_path / "models" / "quad.xml").resolve()


def test_oracle_channels(tmp_path: Path, scene: Path) -> None:
    text = MINIMAL.replace("{name: hierarchical_blf}", "{name: hierarchical_blf, oracle: [speed]}")
    assert error(tmp_path, text) == (
        "s.yaml: controller.oracle: expected oracle channels from velocity, attitude, got 'speed'"
    )
    # any controller may fly on the true attitude (an ablation); velocity needs a declaration
    text = MINIMAL.replace(
        "{name: hierarchical_blf}", "{name: hierarchical_blf, oracle: [attitude]}"
    )
    assert load(tmp_path, text).controller.oracle == ("attitude",)
    text = MINIMAL.replace(
        "{name: hierarchical_blf}", "{name: hierarchical_blf, oracle: [velocity]}"
    )
    assert error(tmp_path, text) == (
        "s.yaml: controller.oracle: controller 'hierarchical_blf' cannot use oracle channel "
        "velocity; remove it"
    )


def test_the_attitude_sensor_is_gone_and_says_why(tmp_path: Path, scene: Path) -> None:
    message = error(tmp_path, with_lines("sensors: {attitude: {noise_std: 0.001}}"))
    assert message.startswith("s.yaml: sensors.attitude: the attitude sensor no longer exists")
    assert "estimated on board" in message and "controller.oracle: [attitude]" in message


def test_estimator_section(tmp_path: Path, scene: Path) -> None:
    s = load(tmp_path, MINIMAL)
    assert s.estimator.alignment == "aligned" and s.estimator.misalignment == (0.0, 0.0, 0.0)
    s = load(
        tmp_path,
        with_lines("estimator: {alignment: level, misalignment: [0.1, 0, 0.2], k_attitude: 3}"),
    )
    assert s.estimator.alignment == "level"
    assert s.estimator.misalignment == (0.1, 0.0, 0.2) and s.estimator.k_attitude == 3.0
    assert error(tmp_path, with_lines("estimator: {alignment: gps}")) == (
        "s.yaml: estimator.alignment: expected one of aligned, level, got 'gps'"
    )
    assert error(tmp_path, with_lines("estimator: {k_bias: -1}")).startswith(
        "s.yaml: estimator.k_bias: expected"
    )
    assert error(tmp_path, with_lines("estimator: {misalignment: [2, 0, 0]}")).startswith(
        "s.yaml: estimator.misalignment: expected angles below pi/2"
    )
    assert error(tmp_path, with_lines("estimator: {gain: 1}")).startswith(
        "s.yaml: estimator.gain: unknown key; valid keys: alignment, misalignment"
    )


# --------------------------------------------------------------------------------------------
# Collaborators: controllers, trajectories, disturbances, metrics
# --------------------------------------------------------------------------------------------


def test_unknown_controller(tmp_path: Path, scene: Path, fake_registry: Any) -> None:
    text = MINIMAL.replace("hierarchical_blf", "pid")
    assert error(tmp_path, text) == (
        "s.yaml: controller.name: expected a registered controller (fake, fake_oracle), got 'pid'"
    )


def test_gains_are_validated_and_frozen(tmp_path: Path, scene: Path, fake_registry: Any) -> None:
    text = MINIMAL.replace("{name: hierarchical_blf}", "{name: fake, gains: {kp: [-1, 2]}}")
    assert error(tmp_path, text) == (
        "s.yaml: controller.gains.kp: expected 3 positive numbers, got [-1, 2]"
    )
    text = MINIMAL.replace("{name: hierarchical_blf}", "{name: fake, gains: {kp: [1, 2, 3]}}")
    s = load(tmp_path, text)
    assert dict(s.controller.gains) == {"kp": (1, 2, 3), "mode": "a"}
    with pytest.raises(TypeError):
        s.controller.gains["kp"] = 1  # type: ignore[index]


def test_controller_that_needs_an_oracle(tmp_path: Path, scene: Path, fake_registry: Any) -> None:
    text = MINIMAL.replace("{name: hierarchical_blf}", "{name: fake_oracle}")
    assert error(tmp_path, text).startswith(
        "s.yaml: controller.oracle: controller 'fake_oracle' reads ground truth through oracle "
        "channel(s) velocity"
    )
    s = load(
        tmp_path, text.replace("{name: fake_oracle}", "{name: fake_oracle, oracle: [velocity]}")
    )
    assert s.controller.oracle == ("velocity",)
    text = MINIMAL.replace("{name: hierarchical_blf}", "{name: fake, oracle: [velocity]}")
    assert error(tmp_path, text) == (
        "s.yaml: controller.oracle: controller 'fake' cannot use oracle channel velocity; remove it"
    )
    # the partner key came from --set, so --set is named
    assert error(tmp_path, text, ("controller.name=fake",)).startswith("--set: controller.oracle")


def test_controller_plugin_that_cannot_be_imported(
    tmp_path: Path, scene: Path, fake_registry: Any
) -> None:
    def get(name: str) -> Any:
        raise ModuleNotFoundError("No module named 'my_plugin'", name="my_plugin")

    fake_registry.get = get
    assert error(tmp_path, MINIMAL.replace("hierarchical_blf", "fake")) == (
        "s.yaml: controller.name: controller 'fake' could not be imported: "
        "No module named 'my_plugin'"
    )


def test_real_controller_registry(tmp_path: Path, scene: Path) -> None:
    pytest.importorskip("quadmj.controllers.registry")
    s = load(tmp_path, MINIMAL)
    assert len(s.controller.gains) > 0  # defaults filled in by validate_gains
    message = error(tmp_path, MINIMAL.replace("hierarchical_blf", "nonexistent"))
    assert message.startswith("s.yaml: controller.name: expected a registered controller (")
    assert "hierarchical_blf" in message
    text = MINIMAL.replace("{name: hierarchical_blf}", "{name: hierarchical_blf, gains: {zz: 1}}")
    assert error(tmp_path, text).startswith("s.yaml: controller.gains.zz: ")


def test_reference_is_built_with_origin(
    tmp_path: Path, scene: Path, fake_trajectories: list[Any]
) -> None:
    load(tmp_path, MINIMAL.replace("{type: paper}", "{type: paper, origin: [1, 2, 3]}"))
    assert fake_trajectories[-1] == ({"type": "paper"}, (1.0, 2.0, 3.0))
    load(tmp_path, with_lines("initial: {position: [4, 5, 6]}"))
    assert fake_trajectories[-1] == ({"type": "paper"}, (4.0, 5.0, 6.0))
    assert error(tmp_path, MINIMAL.replace("{type: paper}", "{type: paper, radius: -1}")) == (
        "s.yaml: reference.radius: expected a number > 0"
    )
    assert error(tmp_path, MINIMAL.replace("{type: paper}", "5")) == (
        "s.yaml: reference: expected a mapping, got 5"
    )


def test_disturbances_are_validated_and_stored(
    tmp_path: Path, scene: Path, fake_disturbances: list[Any]
) -> None:
    s = load(tmp_path, with_lines("timestep: 0.002", "disturbances: {force: [{frequency: 2}]}"))
    assert fake_disturbances[-1] == ({"force": [{"frequency": 2}]}, 0.002)
    assert s.disturbances["force"][0]["frequency"] == 2
    with pytest.raises(TypeError):
        s.disturbances["force"] = ()  # type: ignore[index]
    message = error(
        tmp_path, with_lines("disturbances: {force: [{frequency: 1}, {frequency: -1}]}")
    )
    assert message == "s.yaml: disturbances.force[1].frequency: expected a number > 0"
    assert error(tmp_path, with_lines("disturbances: [1]")) == (
        "s.yaml: disturbances: expected a mapping, got [1]"
    )


def test_threshold_names_are_checked(tmp_path: Path, scene: Path, fake_metrics: None) -> None:
    s = load(tmp_path, with_lines("thresholds: {barrier_margin_min: 0.1}"))
    assert s.thresholds == {"barrier_margin_min": 0.1}
    message = error(tmp_path, with_lines("thresholds: {rmse: 0.1}"))
    assert message.startswith("s.yaml: thresholds.rmse: unknown metric; valid metrics: ")
    assert "position_error_rms_m" in message


# --------------------------------------------------------------------------------------------
# --set overrides
# --------------------------------------------------------------------------------------------


def test_override_number(tmp_path: Path, scene: Path) -> None:
    s = load(tmp_path, MINIMAL, ("duration=5",))
    assert s.duration == 5.0
    s = load(tmp_path, MINIMAL, ("timestep=5e-4", "control_period = 0.002"))
    assert s.timestep == 5e-4 and s.control_substeps == 4


def test_override_list_and_nested(tmp_path: Path, scene: Path, fake_registry: Any) -> None:
    text = MINIMAL.replace("hierarchical_blf", "fake")
    s = load(tmp_path, text, ("controller.gains.kp=[1,2,3]", "sensors.gyro.noise_std=0.01"))
    assert s.controller.gains["kp"] == (1, 2, 3)
    assert s.sensors.gyro.noise_std == 0.01
    s = load(tmp_path, text, ("plant.mass_scale=2", "plant.mass_scale=3"))  # last one wins
    assert s.plant.mass_scale == 3.0
    s = load(tmp_path, text, ("initial.position=[0, 0, 1]",))
    assert s.initial.position == (0.0, 0.0, 1.0) and s.reference_origin == (0.0, 0.0, 1.0)


def test_override_does_not_touch_the_file(tmp_path: Path, scene: Path) -> None:
    path = write(tmp_path, MINIMAL)
    load_scenario(path, ["duration=9"])
    assert path.read_text() == MINIMAL
    assert load_scenario(path).duration == 2.0


def test_override_unknown_key_names_set(tmp_path: Path, scene: Path) -> None:
    message = error(tmp_path, MINIMAL, ("duraton=5",))
    assert message.startswith("--set: duraton: unknown key; valid keys: name, description, ")
    message = error(tmp_path, MINIMAL, ("plant.mas_scale=2",))
    assert message.startswith("--set: plant.mas_scale: unknown key; valid keys: model, ")


def test_override_bad_value_names_set(tmp_path: Path, scene: Path) -> None:
    assert error(tmp_path, MINIMAL, ("plant.mass_scale=-1",)) == (
        "--set: plant.mass_scale: expected a number in (0, 10], got -1"
    )
    assert error(tmp_path, MINIMAL, ("control_period=0.0025",)).startswith(
        "--set: control_period: expected an integer multiple (>= 1) of timestep 0.001 s, got 0.0025"
    )
    # a cross-field error caused by an overridden partner key names --set as well
    assert error(tmp_path, with_lines("control_period: 0.002"), ("timestep=0.0015",)).startswith(
        "--set: control_period: expected an integer multiple (>= 1) of timestep 0.0015 s, got 0.002"
    )


def test_error_in_file_still_names_file_with_overrides(tmp_path: Path, scene: Path) -> None:
    message = error(tmp_path, with_lines("seed: -1"), ("duration=5",))
    assert message == "s.yaml: seed: expected an integer >= 0, got -1"


@pytest.mark.parametrize(
    ("override", "expected"),
    [
        ("duration5", "--set: malformed override 'duration5': expected key.path=value"),
        ("=5", "--set: malformed override '=5': empty key in key.path=value"),
        ("plant..mass_scale=2", "--set: malformed override 'plant..mass_scale=2': empty key"),
        ("duration=[1", "--set: duration: value '[1': could not parse YAML: "),
        ("duration.x=1", "--set: duration: is 2.0, not a mapping, so duration.x cannot be set"),
    ],
)
def test_override_bad_syntax(tmp_path: Path, scene: Path, override: str, expected: str) -> None:
    assert error(tmp_path, MINIMAL, (override,)).startswith(expected)


def test_override_creates_missing_sections(tmp_path: Path, scene: Path) -> None:
    s = load(tmp_path, MINIMAL + "sensors:\n", ("sensors.gyro.rate=500", "seed=3"))
    assert s.sensors.gyro.rate == 500.0 and s.seed == 3


# --------------------------------------------------------------------------------------------
# to_dict, immutability, docs
# --------------------------------------------------------------------------------------------


def test_to_dict_round_trip(tmp_path: Path, scene: Path) -> None:
    s = load(
        tmp_path,
        with_lines(
            "control_period: 0.004",
            "seed: 3",
            "initial: {position: [1, 2, 3], attitude: [0, 0, 1]}",
            "sensors: {gyro: {noise_std: 0.01, rate: 250, latency: 0.003}}",
            "termination: {ground_z: null}",
            "thresholds: {position_error_rms_m: 0.2, position_error_max_m_xyz: [1, 1, 2]}",
            "disturbances: {force: [{type: step, value: [0.5, 0, 0], time: 1}]}",
        ),
        ("plant.inertia_scale=1.5",),
    )
    d = s.to_dict()
    assert json.loads(json.dumps(d)) == d  # plain JSON types only
    assert list(d) == [
        "name", "description", "duration", "timestep", "control_period", "record_rate", "seed",
        "plant", "sensors", "estimator", "disturbances", "initial", "reference", "controller",
        "termination",
        "thresholds",
    ]  # fmt: skip
    assert d["plant"]["model"] == str(scene.resolve())
    assert d["plant"]["inertia_scale"] == [1.5, 1.5, 1.5]
    assert d["reference"]["origin"] == [1.0, 2.0, 3.0]
    assert d["control_period"] == 0.004
    assert "sample_substeps" not in d["sensors"]["gyro"]
    again = load_scenario_dict(json.loads(json.dumps(d)), "other.yaml", tmp_path / "elsewhere")
    assert again == s
    assert again.control_substeps == s.control_substeps
    assert again.sensors.gyro.sample_substeps == 4
    assert again.to_dict() == d


def test_to_dict_round_trip_with_collaborators(
    tmp_path: Path,
    scene: Path,
    fake_registry: Any,
    fake_trajectories: Any,
    fake_disturbances: Any,
) -> None:
    s = load(
        tmp_path,
        MINIMAL.replace("hierarchical_blf", "fake") + "disturbances: {force: [{frequency: 3}]}\n",
    )
    d = s.to_dict()
    assert d["controller"]["gains"] == {"kp": [1.0, 1.0, 1.0], "mode": "a"}
    assert d["disturbances"] == {"force": [{"frequency": 3}]}
    assert load_scenario_dict(d, "s.yaml", tmp_path) == s


def test_scenario_is_frozen(tmp_path: Path, scene: Path) -> None:
    s = load(tmp_path, with_lines("disturbances: {force: [{type: constant, value: [1, 2, 0]}]}"))
    with pytest.raises(dataclasses.FrozenInstanceError):
        s.duration = 3.0  # type: ignore[misc]
    with pytest.raises(dataclasses.FrozenInstanceError):
        s.plant.mass_scale = 3.0  # type: ignore[misc]
    with pytest.raises(dataclasses.FrozenInstanceError):
        s.sensors.gyro.noise_std = 3.0  # type: ignore[misc]
    with pytest.raises(TypeError):
        s.reference["type"] = "x"  # type: ignore[index]
    with pytest.raises(TypeError):
        s.thresholds["x"] = 1.0  # type: ignore[index]
    assert s.disturbances["force"][0]["value"] == (1, 2, 0)  # nested lists became tuples
    with pytest.raises(TypeError):
        s.disturbances["force"][0]["value"] = 3  # type: ignore[index]


def test_every_key_is_documented() -> None:
    if not DOCS.exists():
        pytest.skip("docs/scenarios.md missing")
    text = DOCS.read_text()
    sections = {
        "plant": sc.PlantConfig,
        "initial": sc.InitialState,
        "controller": sc.ControllerConfig,
        "termination": sc.TerminationConfig,
        "sensors.<name>": sc.SensorConfig,
    }
    keys = [f"`{k}`" for k in sc._schema_keys(Scenario)] + ["`origin`"]
    for prefix, cls in sections.items():
        keys += [f"`{prefix}.{k}`" for k in sc._schema_keys(cls)]
    missing = [k for k in keys if k not in text]
    assert not missing, f"undocumented keys in docs/scenarios.md: {missing}"


def test_dataclass_defaults_match_the_docs() -> None:
    """The docs' default column quotes the dataclass defaults (spot check of numbers)."""
    if not DOCS.exists():
        pytest.skip("docs/scenarios.md missing")
    text = DOCS.read_text()
    assert "| `timestep` | s | `0.001` |" in text
    assert "| `termination.fly_away_m` | m | `5.0` |" in text
    assert "| `termination.ground_z` | m | `0.05` |" in text
    assert "| `initial.position` | m | `[0, 0, 3]` |" in text
    assert math.isclose(_field_default(Scenario, "timestep"), 0.001)
    assert _field_default(sc.TerminationConfig, "fly_away_m") == 5.0
    assert _field_default(sc.TerminationConfig, "ground_z") == 0.05
    assert _field_default(sc.InitialState, "position") == (0.0, 0.0, 3.0)


def _field_default(cls: type, name: str) -> Any:
    return sc._default(cls, name)
