"""Files that ship inside the quadmj package: the MJCF models, the bundled scenarios and sweeps.

The models are the scene (``assets/scene.xml``: floor, light, sky) and the vehicles
(``assets/<name>.xml``, one airframe each; :func:`bundled_vehicles`), composed by
:func:`quadmj.plant.load_spec`.

They live once, at the repository's top level (``assets/``, ``scenarios/``, ``sweeps/``); the build
installs them as the data packages ``quadmj.assets``, ``quadmj.scenarios`` and ``quadmj.sweeps``,
and this module finds them through :mod:`importlib.resources`, never through the repository
layout, so a wheel installed anywhere and an editable install behave the same. (The sweep files
name their scenarios as ``../scenarios/NAME.yaml``, which holds in both layouts.)

How a scenario argument (``quadmj TARGET``, ``quadmj-bench --scenarios TARGET``) is resolved,
by :func:`resolve_scenario_target`:

1. ``TARGET`` as a path (file or directory), relative to the working directory, if it exists;
2. otherwise, if ``TARGET`` is a bare name (no directory part): the bundled scenario of that name,
   with or without the ``.yaml`` suffix (``quadmj hover_yaw``), or, for the name ``scenarios``,
   the folder of all bundled scenarios;
3. otherwise a one-line :class:`~quadmj.errors.ConfigError` that lists the bundled names.

A sweep argument (``quadmj-sweep TARGET``) is resolved the same way against the bundled sweeps,
by :func:`resolve_sweep_target` (files only: a sweep is one file).
"""

from __future__ import annotations

from collections.abc import Callable
from importlib import resources
from pathlib import Path

from quadmj.errors import ConfigError

__all__ = [
    "ASSETS_PACKAGE",
    "SCENARIOS_PACKAGE",
    "SWEEPS_PACKAGE",
    "asset_path",
    "bundled_scenarios",
    "bundled_sweeps",
    "bundled_vehicles",
    "default_scene",
    "default_vehicle",
    "resolve_scenario_target",
    "resolve_sweep_target",
    "resolve_vehicle",
    "scenario_dir",
    "sweep_dir",
]

ASSETS_PACKAGE = "quadmj.assets"
SCENARIOS_PACKAGE = "quadmj.scenarios"
SWEEPS_PACKAGE = "quadmj.sweeps"
BUNDLED_DIR_NAME = "scenarios"
"""The bare name that means "every bundled scenario" when no such directory exists."""

_SUFFIXES = (".yaml", ".yml")

SCENE_FILE = "scene.xml"
PAPER_VEHICLE = "paper"
"""The bundled name of the paper's vehicle, whose file is ``assets/quadrotor.xml``."""
PAPER_VEHICLE_FILE = "quadrotor.xml"


def _package_dir(package: str) -> Path:
    """The directory of a data package on the file system (MuJoCo needs real paths)."""
    try:
        root = resources.files(package)
    except ModuleNotFoundError as exc:  # a broken install: the build did not map the folder
        raise FileNotFoundError(f"quadmj is installed without its data package {package}") from exc
    path = Path(str(root))
    if not path.is_dir():  # e.g. a zip import: not supported, quadmj installs unzipped
        raise FileNotFoundError(f"the data package {package} is not a directory: {root}")
    return path


def asset_path(name: str) -> Path:
    """The absolute path of a shipped model file, e.g. ``asset_path("scene.xml")``."""
    return _package_dir(ASSETS_PACKAGE) / name


def default_scene() -> Path:
    """The MJCF scene used when a scenario gives no ``plant.model`` (floor, light, sky: the
    vehicle is attached into it)."""
    return asset_path(SCENE_FILE)


def default_vehicle() -> Path:
    """The vehicle used when a scenario gives neither ``plant.vehicle`` nor ``plant.model``:
    the paper's (``assets/quadrotor.xml``)."""
    return asset_path(PAPER_VEHICLE_FILE)


def bundled_vehicles() -> dict[str, Path]:
    """Bundled vehicle name -> MJCF path, sorted by name: ``paper`` (``quadrotor.xml``) and
    every other ``assets/<name>.xml`` but the scene."""
    folder = _package_dir(ASSETS_PACKAGE)
    out = {PAPER_VEHICLE: folder / PAPER_VEHICLE_FILE}
    for p in folder.iterdir():
        if p.suffix == ".xml" and p.is_file() and p.name not in (SCENE_FILE, PAPER_VEHICLE_FILE):
            out[p.stem] = p
    return dict(sorted(out.items()))


def resolve_vehicle(value: str, base_dir: Path, key: str = "plant.vehicle") -> Path:
    """The vehicle MJCF a scenario names (``plant.vehicle``), as an absolute path.

    A bare name (no directory part, no ``.xml`` suffix) is a bundled vehicle
    (:func:`bundled_vehicles`); anything else is a path, relative to ``base_dir`` (the scenario
    file's directory) unless absolute (``~`` is expanded).

    Raises:
      ConfigError: at ``key``: an unknown name (one line listing the bundled ones) or a path that
        is not a file.
    """
    path = Path(value).expanduser()
    if path.name == value and path.suffix != ".xml":
        bundled = bundled_vehicles()
        if value in bundled:
            return bundled[value]
        names = ", ".join(bundled)
        raise ConfigError(
            key,
            f"no bundled vehicle {value!r} (bundled: {names}); or give the path of a vehicle "
            "MJCF (ending in .xml)",
        )
    path = (path if path.is_absolute() else base_dir / path).resolve()
    if not path.is_file():
        raise ConfigError(key, f"vehicle file not found: {path}")
    return path


def scenario_dir() -> Path:
    """The directory that holds the bundled scenario files."""
    return _package_dir(SCENARIOS_PACKAGE)


def sweep_dir() -> Path:
    """The directory that holds the bundled sweep files."""
    return _package_dir(SWEEPS_PACKAGE)


def _yaml_files(folder: Path) -> dict[str, Path]:
    files = (p for p in folder.iterdir() if p.suffix in _SUFFIXES and p.is_file())
    return dict(sorted((p.stem, p) for p in files))


def bundled_scenarios() -> dict[str, Path]:
    """Bundled scenario name (file stem) -> path, sorted by name."""
    return _yaml_files(scenario_dir())


def bundled_sweeps() -> dict[str, Path]:
    """Bundled sweep name (file stem) -> path, sorted by name."""
    return _yaml_files(sweep_dir())


def resolve_scenario_target(target: str | Path) -> Path:
    """A scenario file or directory from a command-line argument (see the module docstring).

    Raises:
      ConfigError: the path does not exist and names no bundled scenario (one line, listing them).
    """
    return _resolve(target, bundled_scenarios, "scenario", scenario_dir)


def resolve_sweep_target(target: str | Path) -> Path:
    """A sweep file from a command-line argument: the path if it exists, else the bundled sweep
    of that name (``quadmj-sweep roa``).

    Raises:
      ConfigError: the path does not exist and names no bundled sweep (one line, listing them).
    """
    return _resolve(target, bundled_sweeps, "sweep", None)


def _resolve(
    target: str | Path,
    bundled_of: Callable[[], dict[str, Path]],
    kind: str,
    folder: Callable[[], Path] | None,
) -> Path:
    path = Path(target)
    if path.exists():
        return path
    text = str(target)
    if path.name == text and text not in ("", ".", ".."):  # a bare name, no directory part
        stem = path.stem if path.suffix in _SUFFIXES else text
        bundled = bundled_of()
        if stem in bundled:
            return bundled[stem]
        if folder is not None and text == BUNDLED_DIR_NAME:
            return folder()
        names = ", ".join(bundled)
        raise ConfigError(
            "", f"file not found, and no bundled {kind} of that name (bundled: {names})", text
        )
    raise ConfigError("", "file not found", text)
