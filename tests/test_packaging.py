"""Packaging: the shipped data (model, scenarios, sweeps) found through importlib.resources, the
package list of pyproject.toml, bundled-name lookup on the command line, --version and flag help."""

from __future__ import annotations

import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

import quadmj
from quadmj import resources
from quadmj.errors import ConfigError

REPO = Path(__file__).resolve().parent.parent
PYPROJECT = tomllib.loads((REPO / "pyproject.toml").read_text())


def test_the_package_list_covers_every_package_and_the_data_folders():
    """[tool.setuptools] lists packages by hand (the data folders are mapped): none forgotten."""
    st = PYPROJECT["tool"]["setuptools"]
    found = {
        ".".join(p.parent.relative_to(REPO).parts)
        for p in (REPO / "quadmj").rglob("__init__.py")
        if "__pycache__" not in p.parts
    }
    mapped = {
        "quadmj.assets": "assets",
        "quadmj.scenarios": "scenarios",
        "quadmj.sweeps": "sweeps",
        "quadmj.tunes": "tunes",
    }
    assert set(st["packages"]) == found | set(mapped)
    assert st["package-dir"] == mapped
    assert "py.typed" in st["package-data"]["quadmj"]
    assert (REPO / "quadmj" / "py.typed").is_file()


def test_the_model_and_scenarios_come_from_the_installed_data_packages():
    scene = resources.default_scene()
    assert scene.is_file() and scene.name == "scene.xml"
    assert resources.asset_path("quadrotor.xml").is_file()
    assert scene.parent == resources.asset_path("quadrotor.xml").parent
    from quadmj.plant import DEFAULT_SCENE
    from quadmj.scenario import DEFAULT_MODEL

    assert DEFAULT_SCENE == DEFAULT_MODEL == scene
    # the folders at the top of the repository are the single copy (the editable install maps
    # quadmj.assets / quadmj.scenarios onto them)
    assert scene.read_bytes() == (REPO / "assets" / "scene.xml").read_bytes()
    bundled = resources.bundled_scenarios()
    assert list(bundled) == sorted(p.stem for p in (REPO / "scenarios").glob("*.yaml"))
    for p in bundled.values():
        assert p.read_bytes() == (REPO / "scenarios" / p.name).read_bytes()


def test_scenario_targets_resolve_path_first_then_bundled_name(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    bundled = resources.bundled_scenarios()
    assert resources.resolve_scenario_target("hover_yaw") == bundled["hover_yaw"]
    assert resources.resolve_scenario_target("hover_yaw.yaml") == bundled["hover_yaw"]
    assert resources.resolve_scenario_target("scenarios") == resources.scenario_dir()
    # an existing path wins over the bundled name
    (tmp_path / "hover_yaw.yaml").write_text("duration: 1\n")
    (tmp_path / "scenarios").mkdir()
    assert resources.resolve_scenario_target("hover_yaw.yaml") == Path("hover_yaw.yaml")
    assert resources.resolve_scenario_target("scenarios") == Path("scenarios")
    # ... but a bare name without the suffix still means the bundled one
    assert resources.resolve_scenario_target("hover_yaw") == bundled["hover_yaw"]
    with pytest.raises(ConfigError) as info:
        resources.resolve_scenario_target("hover_ya")
    msg = str(info.value)
    assert msg.startswith("hover_ya: file not found, and no bundled scenario of that name")
    assert "\n" not in msg and all(name in msg for name in bundled)
    with pytest.raises(ConfigError, match=r"^sub/hover_yaw: file not found$"):
        resources.resolve_scenario_target("sub/hover_yaw")  # a path is never a bundled name


def test_bundled_sweeps_are_the_top_level_folder_and_their_scenarios_resolve(tmp_path, monkeypatch):
    """The sweeps ship beside the scenarios, so their ../scenarios/NAME.yaml paths hold in a
    checkout and in an installed wheel alike; a bare name finds a bundled sweep from anywhere."""
    from quadmj.sweep import load_sweep

    bundled = resources.bundled_sweeps()
    assert list(bundled) == sorted(p.stem for p in (REPO / "sweeps").glob("*.yaml"))
    assert resources.sweep_dir().parent == resources.scenario_dir().parent
    monkeypatch.chdir(tmp_path)
    for name, path in bundled.items():
        assert path.read_bytes() == (REPO / "sweeps" / path.name).read_bytes()
        assert resources.resolve_sweep_target(name) == path
        sweep = load_sweep(resources.resolve_sweep_target(f"{name}.yaml"))
        assert all(p.parent == resources.scenario_dir() for p in sweep.scenarios), name
    (tmp_path / "smoke.yaml").write_text("name: mine\n")
    assert resources.resolve_sweep_target("smoke.yaml") == Path("smoke.yaml")  # a path wins
    with pytest.raises(ConfigError) as info:
        resources.resolve_sweep_target("smok")
    msg = str(info.value)
    assert msg.startswith("smok: file not found, and no bundled sweep of that name (bundled: ")
    assert "\n" not in msg and all(name in msg for name in bundled)
    with pytest.raises(ConfigError, match=r"^scenarios: file not found"):
        resources.resolve_sweep_target("scenarios")  # no folder form for sweeps


def test_the_sweep_cli_runs_a_bundled_sweep_by_name_from_anywhere(tmp_path):
    proc = _cli("quadmj.sweep", "smoke", "--dry-run", "--out", "out", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.startswith("smoke: 1 scenario(s) x 4 point(s) x 2 seed(s) = 8 runs")
    bad = _cli("quadmj.sweep", "no_such_sweep", "--out", "out", cwd=tmp_path)
    assert bad.returncode == 2 and not (tmp_path / "out").exists()
    lines = bad.stderr.strip().splitlines()
    assert (
        len(lines) == 1 and "no bundled sweep of that name (bundled: gusts_noise, roa" in lines[0]
    )


def test_bundled_tunes_resolve_by_name_and_their_scenarios_are_the_bundled_ones(
    tmp_path, monkeypatch
):
    from quadmj.tune import load_tune

    bundled = resources.bundled_tunes()
    assert list(bundled) == sorted(p.stem for p in (REPO / "tunes").glob("*.yaml"))
    assert {"smoke", "paper_turbulent"} <= set(bundled)
    assert resources.tune_dir().parent == resources.scenario_dir().parent
    monkeypatch.chdir(tmp_path)
    for name, path in bundled.items():
        assert resources.resolve_tune_target(name) == path
        spec = load_tune(resources.resolve_tune_target(f"{name}.yaml"))
        assert all(p.parent == resources.scenario_dir() for p in spec.scenarios), name
    proc = _cli("quadmj.tune", "smoke", "--dry-run", "--out", "out", cwd=tmp_path)
    assert proc.returncode == 0 and proc.stdout.startswith("smoke: hierarchical_blf"), proc.stderr


def _cli(*args: str, cwd: Path) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", *args],
        capture_output=True,
        text=True,
        cwd=cwd,
        timeout=120,
        check=False,
    )


def test_the_cli_runs_a_bundled_scenario_by_name_from_anywhere(tmp_path):
    proc = _cli("quadmj.run", "step_x", "--set", "duration=0.3", "--out", "out", cwd=tmp_path)
    assert proc.returncode in (0, 1), proc.stderr
    assert "step_x" in proc.stdout and (tmp_path / "out" / "step_x.metrics.json").is_file()
    bad = _cli("quadmj.run", "no_such_scenario", cwd=tmp_path)
    assert bad.returncode == 2
    lines = bad.stderr.strip().splitlines()
    assert len(lines) == 1 and "(bundled: circle, circle_brisk, " in lines[0]
    assert ", figure8, " in lines[0] and lines[0].endswith(", yaw_drift_120s)")


def test_make_env_takes_a_bundled_name(tmp_path, monkeypatch):
    from quadmj.env import make_env

    monkeypatch.chdir(tmp_path)
    env = make_env("step_x", ["duration=0.01"])
    assert env.task.scenario.name == "step_x"


CLI_MODULES = sorted({t.split(":")[0] for t in PYPROJECT["project"]["scripts"].values()})


@pytest.mark.parametrize("module", CLI_MODULES)
def test_every_cli_has_version_and_help_for_every_flag(module, capsys):
    """Every console script of pyproject.toml (quadmj, quadmj-compare, quadmj-bench, ...)."""
    import importlib

    mod = importlib.import_module(module)
    parser = mod.build_parser() if hasattr(mod, "build_parser") else mod._parser()
    for action in parser._actions:
        assert action.help, f"{module}: {action.option_strings or action.dest} has no help"
    assert mod.main(["--version"]) == 0
    assert capsys.readouterr().out.strip() == f"quadmj {quadmj.__version__}"


def test_the_version_is_the_distribution_version():
    from importlib.metadata import version

    assert quadmj.__version__ == version("quadmj") == PYPROJECT["project"]["version"]
