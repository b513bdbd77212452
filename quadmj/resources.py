"""Files that ship inside the quadmj package: the MJCF model, the bundled scenarios and sweeps.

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
by :func:`resolve_sweep_target` (files only: a sweep is one file), and a tune argument
(``quadmj-tune TARGET``) against the bundled tunes (``tunes/``, the data package ``quadmj.tunes``)
by :func:`resolve_tune_target`.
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
    "TUNES_PACKAGE",
    "asset_path",
    "bundled_scenarios",
    "bundled_sweeps",
    "bundled_tunes",
    "default_scene",
    "resolve_scenario_target",
    "resolve_sweep_target",
    "resolve_tune_target",
    "scenario_dir",
    "sweep_dir",
    "tune_dir",
]

ASSETS_PACKAGE = "quadmj.assets"
SCENARIOS_PACKAGE = "quadmj.scenarios"
SWEEPS_PACKAGE = "quadmj.sweeps"
TUNES_PACKAGE = "quadmj.tunes"
BUNDLED_DIR_NAME = "scenarios"
"""The bare name that means "every bundled scenario" when no such directory exists."""

_SUFFIXES = (".yaml", ".yml")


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
    """The MJCF scene used when a scenario gives no ``plant.model``."""
    return asset_path("scene.xml")


def scenario_dir() -> Path:
    """The directory that holds the bundled scenario files."""
    return _package_dir(SCENARIOS_PACKAGE)


def sweep_dir() -> Path:
    """The directory that holds the bundled sweep files."""
    return _package_dir(SWEEPS_PACKAGE)


def tune_dir() -> Path:
    """The directory that holds the bundled tune files."""
    return _package_dir(TUNES_PACKAGE)


def _yaml_files(folder: Path) -> dict[str, Path]:
    files = (p for p in folder.iterdir() if p.suffix in _SUFFIXES and p.is_file())
    return dict(sorted((p.stem, p) for p in files))


def bundled_scenarios() -> dict[str, Path]:
    """Bundled scenario name (file stem) -> path, sorted by name."""
    return _yaml_files(scenario_dir())


def bundled_sweeps() -> dict[str, Path]:
    """Bundled sweep name (file stem) -> path, sorted by name."""
    return _yaml_files(sweep_dir())


def bundled_tunes() -> dict[str, Path]:
    """Bundled tune name (file stem) -> path, sorted by name."""
    return _yaml_files(tune_dir())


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


def resolve_tune_target(target: str | Path) -> Path:
    """A tune file from a command-line argument: the path if it exists, else the bundled tune
    of that name (``quadmj-tune smoke``).

    Raises:
      ConfigError: the path does not exist and names no bundled tune (one line, listing them).
    """
    return _resolve(target, bundled_tunes, "tune", None)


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
