"""The scenario YAML reader under attack: aliases, nesting, size, odd files, both parsers."""

from __future__ import annotations

import os
import threading
from pathlib import Path

import pytest
import yaml

from quadmj import _yaml
from quadmj._yaml import LOADERS, MAX_BYTES, MAX_DEPTH, parse_yaml
from quadmj.errors import ConfigError
from quadmj.scenario import load_scenario

SCENARIOS = Path(__file__).resolve().parent.parent / "scenarios"
LOADER_NAMES = sorted(LOADERS)

# The classic "billion laughs": 9 levels of 9 aliases each, 9^9 strings once expanded.
LAUGHS = "".join(
    f"{c}: &{c} [{', '.join([f'*{p}'] * 9)}]\n" for p, c in zip("abcdefgh", "bcdefghi", strict=True)
)
LAUGHS = 'a: &a ["lol","lol","lol","lol","lol","lol","lol","lol","lol"]\n' + LAUGHS


def load_error(path: Path) -> str:
    with pytest.raises(ConfigError) as info:
        load_scenario(path)
    message = str(info.value)
    assert "\n" not in message
    return message


@pytest.mark.parametrize("loader", LOADER_NAMES)
def test_billion_laughs_is_refused_at_the_first_anchor(loader: str) -> None:
    assert 400 <= len(LAUGHS) <= 500
    with pytest.raises(yaml.YAMLError, match=r"anchors \(&a\) are not allowed"):
        parse_yaml(LAUGHS, loader)
    with pytest.raises(yaml.YAMLError, match=r"aliases \(\*a\) are not allowed"):
        parse_yaml("x: *a\n", loader)


def test_billion_laughs_file_names_the_line(tmp_path: Path) -> None:
    path = tmp_path / "laughs.yaml"
    path.write_text(LAUGHS)
    assert load_error(path) == (
        "laughs.yaml: line 1: could not parse YAML: anchors (&a) are not allowed in scenario files"
    )


@pytest.mark.parametrize("loader", LOADER_NAMES)
def test_deep_nesting_is_an_error_not_a_recursion_error(loader: str) -> None:
    ok = "[" * MAX_DEPTH + "]" * MAX_DEPTH
    assert parse_yaml(ok, loader) is not None
    for text in ("[" * (MAX_DEPTH + 1) + "]" * (MAX_DEPTH + 1), "- " * 5000 + "1", "[" * 200_000):
        with pytest.raises(yaml.YAMLError, match="nest"):
            parse_yaml(text, loader)
    deep = "".join("  " * i + "k:\n" for i in range(500))
    with pytest.raises(yaml.YAMLError, match=f"nested more than {MAX_DEPTH} levels"):
        parse_yaml(deep, loader)


@pytest.mark.parametrize("loader", LOADER_NAMES)
def test_tags_and_unbuildable_values_are_yaml_errors(loader: str) -> None:
    for text in ("a: !!float x", "a: !!python/object:os.system x", "a: !!set {1}", "a: ! [1]"):
        with pytest.raises(yaml.YAMLError, match="tags .* are not allowed"):
            parse_yaml(text, loader)
    with pytest.raises(yaml.YAMLError, match="cannot read value: Exceeds the limit"):
        parse_yaml("a: 1" + "0" * 5000, loader)
    with pytest.raises(yaml.YAMLError, match="duplicate key 'a'"):
        parse_yaml("a: 1\nb: 2\na: 3\n", loader)
    # dates are strings (and an impossible date no ValueError); exponent floats are floats
    assert parse_yaml("a: 2020-13-45\nb: 2020-01-01\nc: 1e-5\nd: 1.5e+3", loader) == {
        "a": "2020-13-45",
        "b": "2020-01-01",
        "c": 1e-5,
        "d": 1500.0,
    }


def test_both_parsers_read_the_shipped_scenarios_alike() -> None:
    if len(LOADERS) < 2:
        pytest.skip("PyYAML without libyaml")
    for path in sorted(SCENARIOS.glob("*.yaml")):
        text = path.read_text()
        assert parse_yaml(text, "python") == parse_yaml(text, "libyaml"), path.name
        assert parse_yaml(text, "python") == yaml.safe_load(text), path.name  # no surprises


def test_the_c_parser_is_used_when_present() -> None:
    if not _yaml.HAVE_LIBYAML:
        pytest.skip("PyYAML without libyaml")
    assert _yaml._DEFAULT_LOADER is LOADERS["libyaml"]


def test_a_huge_file_is_refused_before_reading(tmp_path: Path) -> None:
    path = tmp_path / "huge.yaml"
    with path.open("wb") as f:  # sparse: 46 MB on paper, nothing on disk, nothing to read
        f.truncate(46_000_000)
    assert load_error(path) == "huge.yaml: file is 43.9 MiB, larger than the 1 MiB limit"
    path.write_text("a: 1\n" * (MAX_BYTES // 5 + 1))
    assert load_error(path).startswith("huge.yaml: file is 1 MiB, larger than the 1 MiB limit")
    with pytest.raises(yaml.YAMLError, match="longer than the 1 MiB limit"):
        parse_yaml("#" * (MAX_BYTES + 1))


def test_a_fifo_is_refused_without_blocking(tmp_path: Path) -> None:
    fifo = tmp_path / "pipe.yaml"
    os.mkfifo(fifo)
    messages: list[str] = []
    worker = threading.Thread(target=lambda: messages.append(load_error(fifo)), daemon=True)
    worker.start()
    worker.join(timeout=20)
    assert not worker.is_alive(), "reading a FIFO blocked"
    assert messages == ["pipe.yaml: is a FIFO (named pipe), not a regular file"]


def test_odd_files_each_get_their_own_message(tmp_path: Path) -> None:
    (tmp_path / "loop_a.yaml").symlink_to(tmp_path / "loop_b.yaml")
    (tmp_path / "loop_b.yaml").symlink_to(tmp_path / "loop_a.yaml")
    assert load_error(tmp_path / "loop_a.yaml") == (
        "loop_a.yaml: symlink loop (too many levels of symbolic links)"
    )
    (tmp_path / "dangling.yaml").symlink_to(tmp_path / "nowhere.yaml")
    assert load_error(tmp_path / "dangling.yaml") == "dangling.yaml: broken symlink"
    assert load_error(tmp_path / "missing.yaml") == "missing.yaml: file not found"
    (tmp_path / "dir.yaml").mkdir()
    assert load_error(tmp_path / "dir.yaml") == "dir.yaml: is a directory, not a file"
    if Path("/dev/null").exists():
        assert load_error(Path("/dev/null")) == "null: is a device, not a regular file"
    (tmp_path / "latin1.yaml").write_bytes(b"name: caf\xe9\n")
    assert load_error(tmp_path / "latin1.yaml") == (
        "latin1.yaml: could not read file: not UTF-8 text"
    )
    (tmp_path / "ctrl.yaml").write_text("duration: 1\x01\n")
    assert load_error(tmp_path / "ctrl.yaml").startswith(
        "ctrl.yaml: could not parse YAML: character #x0001 at position 11: "
    )


def test_an_unreadable_file_says_so(tmp_path: Path) -> None:
    if os.geteuid() == 0:
        pytest.skip("root reads everything")
    path = tmp_path / "secret.yaml"
    path.write_text("duration: 1\n")
    path.chmod(0)
    assert load_error(path) == "secret.yaml: permission denied"
