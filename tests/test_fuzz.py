"""Property-based attacks on the scenario loader and ``--set``: whatever the document or the
override, the result is a valid :class:`Scenario` or a one-line :class:`ConfigError`, nothing else
(no ValueError, TypeError, KeyError, RecursionError, no multi-line message, no scenario that
cannot be written as JSON)."""

from __future__ import annotations

import copy
import json
import re
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import pytest
import yaml

hypothesis = pytest.importorskip("hypothesis")
from hypothesis import HealthCheck, example, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

from quadmj.errors import ConfigError  # noqa: E402
from quadmj.scenario import Scenario, load_scenario  # noqa: E402

SCENARIOS = Path(__file__).resolve().parent.parent / "scenarios"
BASES = {p.stem: yaml.safe_load(p.read_text()) for p in sorted(SCENARIOS.glob("*.yaml"))}

SETTINGS = settings(
    max_examples=200,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture],
    derandomize=True,  # the same examples every run: a failure reproduces, CI never flakes
)


def _paths(node: Any, prefix: str = "") -> Iterator[str]:
    """Every key path of a document, including list items as ``key[i]``."""
    if isinstance(node, dict):
        for key, value in node.items():
            path = f"{prefix}.{key}" if prefix else str(key)
            yield path
            yield from _paths(value, path)
    elif isinstance(node, list):
        for i, value in enumerate(node):
            yield f"{prefix}[{i}]"
            yield from _paths(value, f"{prefix}[{i}]")


def _schema_paths() -> list[str]:
    """Key paths from the shipped scenarios and one fully resolved scenario (every default)."""
    found: set[str] = set()
    for doc in BASES.values():
        found.update(_paths(doc))
    resolved = load_scenario(SCENARIOS / "hover_yaw.yaml").to_dict()
    found.update(p for p in _paths(resolved) if not p.startswith(("plant.model", "description")))
    return sorted(found)


PATHS = _schema_paths()
WORDS = sorted({p.rsplit(".", 1)[-1].split("[")[0] for p in PATHS} | {"type", "params", "paper"})

scalars = st.one_of(
    st.none(),
    st.booleans(),
    st.integers(min_value=-5, max_value=5),
    st.integers(),
    st.integers(min_value=10**300, max_value=10**400),  # too large for a float
    st.floats(allow_nan=True, allow_infinity=True),
    st.floats(min_value=1e-6, max_value=100.0),
    st.text(max_size=12),
    st.sampled_from(WORDS),
)
values = st.recursive(
    scalars,
    lambda inner: st.one_of(
        st.lists(inner, max_size=4),
        st.dictionaries(st.one_of(st.sampled_from(WORDS), st.text(max_size=6)), inner, max_size=4),
    ),
    max_leaves=12,
)

# Fragments of YAML syntax, glued at random: text that is almost YAML, aliases, tags, nesting.
TOKENS = [
    "duration: ", "plant:", "reference: ", "controller:", "{type: paper}", "\n", "  ", "- ",
    "[", "]", "{", "}", ", ", ": ", "&a ", "*a", "!!float ", "!tag ", "<<: ", "? ", "'", '"',
    "1e5", "-1", ".nan", "null", "true", "0x1F", "2020-13-45", "#", "|", ">", "\t", "%YAML 1.1\n",
    "---\n", "...\n", "\x00", "\u2028", "9" * 30,
]  # fmt: skip
yamlish = st.lists(st.one_of(st.sampled_from(TOKENS), st.sampled_from(WORDS)), max_size=40).map(
    "".join
)


def _set(doc: dict[str, Any], path: str, value: Any) -> None:
    """Sets (or with ``value is _DELETE`` removes) ``path`` in ``doc``, creating mappings."""
    parts = re.findall(r"[^.\[\]]+|\[\d+\]", path)
    node: Any = doc
    for part in parts[:-1]:
        key: Any = int(part[1:-1]) if part.startswith("[") else part
        if isinstance(node, dict):
            node = node.setdefault(key, {})
        elif isinstance(node, list) and isinstance(key, int) and key < len(node):
            node = node[key]
        else:
            return  # the path runs through a scalar: nothing to set
    last: Any = parts[-1]
    last = int(last[1:-1]) if last.startswith("[") else last
    if isinstance(node, dict):
        if value is _DELETE:
            node.pop(last, None)
        else:
            node[last] = value
    elif isinstance(node, list) and isinstance(last, int) and last < len(node):
        if value is _DELETE:
            del node[last]
        else:
            node[last] = value


_DELETE = object()


def outcome(load: Callable[[], Scenario]) -> str:
    """Runs a load; a valid Scenario or a one-line ConfigError pass, anything else fails."""
    try:
        scenario = load()
    except ConfigError as err:
        message = str(err)
        assert message and "\n" not in message and "\r" not in message, repr(message)
        return "error"
    assert isinstance(scenario, Scenario)
    json.dumps(scenario.to_dict(), allow_nan=False)  # what metrics.json will hold
    return "ok"


@pytest.fixture(scope="module")
def workdir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return tmp_path_factory.mktemp("fuzz")


@SETTINGS
@given(
    base=st.sampled_from(sorted(BASES)),
    edits=st.lists(
        st.tuples(st.sampled_from(PATHS), st.one_of(values, st.just(_DELETE))), max_size=4
    ),
)
def test_a_mutated_scenario_is_valid_or_a_config_error(workdir, base, edits):
    doc = copy.deepcopy(BASES[base])
    for path, value in edits:
        _set(doc, path, value)
    path = workdir / "mutated.yaml"
    path.write_text(yaml.safe_dump(doc, allow_unicode=True))
    outcome(lambda: load_scenario(path))


@SETTINGS
@given(text=st.one_of(yamlish, st.text(max_size=200)))
def test_random_text_is_valid_or_a_config_error(workdir, text):
    path = workdir / "random.yaml"
    path.write_text(text, encoding="utf-8", errors="surrogatepass")
    outcome(lambda: load_scenario(path))


@SETTINGS
@given(
    base=st.sampled_from(sorted(BASES)),
    key=st.one_of(
        st.sampled_from(PATHS),
        st.lists(st.sampled_from(WORDS), min_size=1, max_size=4).map(".".join),
        st.text(max_size=15),
    ),
    value=st.one_of(
        values.map(lambda v: yaml.safe_dump(v, default_flow_style=True).strip()),
        yamlish,
        st.text(max_size=30),
    ),
)
@example(base="hover_yaw", key="duration", value="1" + "0" * 400)  # was an OverflowError
@example(base="hover_yaw", key="controller.gains.kp", value="[1, 2, 1" + "0" * 400 + "]")
def test_any_set_override_is_valid_or_a_config_error(base, key, value):
    outcome(lambda: load_scenario(SCENARIOS / f"{base}.yaml", [f"{key}={value}"]))


def test_the_strategies_reach_both_outcomes(workdir):
    """Guards the test itself: the edits produce valid scenarios as well as errors."""
    ok = outcome(lambda: load_scenario(SCENARIOS / "hover_yaw.yaml", ["duration=3"]))
    bad = outcome(lambda: load_scenario(SCENARIOS / "hover_yaw.yaml", ["duration=[1, {a: 2}]"]))
    assert (ok, bad) == ("ok", "error")
    assert "initial.attitude[1]" in PATHS and "controller.gains.kp" in PATHS
