"""The docs match the code: every command-line example in README.md and docs/*.md parses with the
real parser (flags, scenario paths and names, --set overrides, bench columns, --metric patterns),
and docs/benchmark.md lists exactly the bench's columns and summary fields."""

from __future__ import annotations

import argparse
import fnmatch
import importlib
import re
import shlex
from pathlib import Path

import pytest

from quadmj.errors import ConfigError

REPO = Path(__file__).resolve().parent.parent
DOCS = [REPO / "README.md", *sorted((REPO / "docs").glob("*.md"))]

# console script -> module (pyproject.toml [project.scripts] is the truth; checked below)
SCRIPTS = {
    "quadmj": "quadmj.run",
    "quadmj-compare": "quadmj.compare",
    "quadmj-bench": "quadmj.bench",
    "quadmj-sweep": "quadmj.sweep",
    "quadmj-tune": "quadmj.tune",
}
_PROG = re.compile(r"^(?:python3? -m (quadmj\.\w+)|(quadmj(?:-\w+)?))(?=\s|$)")


def _code_blocks(text: str) -> list[str]:
    return re.findall(r"^```[\w-]*\n(.*?)^```", text, flags=re.S | re.M)


def _commands() -> list[tuple[str, str, list[str]]]:
    """(where, module, argv) for every quadmj command in the docs' code blocks."""
    out = []
    for doc in DOCS:
        for block in _code_blocks(doc.read_text()):
            for raw in block.replace("\\\n", " ").splitlines():
                for part in re.split(r"&&|\|\||;|\|", raw):
                    cmd = part.strip()
                    m = _PROG.match(cmd)
                    if not m:
                        continue
                    module = m.group(1) or SCRIPTS.get(m.group(2))
                    if module is None:
                        continue
                    argv = shlex.split(cmd[m.end() :], comments=True)
                    out.append((f"{doc.name}: {cmd}", module, argv))
    return out


COMMANDS = _commands()


def _parser(module: str) -> argparse.ArgumentParser:
    mod = importlib.import_module(module)
    for name in ("build_parser", "_parser"):
        if hasattr(mod, name):
            return getattr(mod, name)()
    raise AssertionError(f"{module} has no build_parser()")


def _options(parser: argparse.ArgumentParser) -> set[str]:
    return {s for a in parser._actions for s in a.option_strings}


def test_the_docs_have_command_examples_for_every_cli():
    modules = {m for _, m, _ in COMMANDS}
    assert {"quadmj.run", "quadmj.bench", "quadmj.compare"} <= modules, modules


def test_the_scripts_table_is_pyproject():
    import tomllib

    scripts = tomllib.loads((REPO / "pyproject.toml").read_text())["project"]["scripts"]
    for name, target in scripts.items():
        assert SCRIPTS.get(name) == target.split(":")[0], f"{name} missing from SCRIPTS here"


@pytest.mark.parametrize("where, module, argv", COMMANDS, ids=[c[0] for c in COMMANDS])
def test_every_documented_command_parses(where, module, argv, monkeypatch):
    try:
        importlib.import_module(module)
    except ModuleNotFoundError:
        pytest.fail(f"{where}: no module {module}")
    parser = _parser(module)
    if any("[" in a or a == "..." for a in argv):
        # a synopsis (`CMD A B [--opt X] [--flag NAME ...]`): its flags must exist
        flags = {a.strip("[]") for a in argv if a.strip("[").startswith("-")}
        unknown = flags - _options(parser)
        assert not unknown, f"{where}: unknown flags {unknown}"
        return
    monkeypatch.chdir(REPO)  # the examples are written for the repository's top level
    parser.error = lambda message: pytest.fail(f"{where}: {message}")  # type: ignore[method-assign]
    args = parser.parse_args(argv)
    check = _CHECKS.get(module)
    if check is not None:
        check(where, args)


def _check_run(where: str, args: argparse.Namespace) -> None:
    from quadmj.resources import resolve_scenario_target
    from quadmj.scenario import load_scenario

    target = resolve_scenario_target(args.target)
    files = sorted(target.glob("*.yaml")) if target.is_dir() else [target]
    assert files, where
    for f in files[:3]:
        try:
            load_scenario(f, args.overrides)  # the --set overrides are valid keys and values
        except ConfigError as exc:
            pytest.fail(f"{where}: {exc}")


def _check_bench(where: str, args: argparse.Namespace) -> None:
    from quadmj import bench

    try:
        bench.scenario_files(args.scenarios)
    except ConfigError as exc:
        pytest.fail(f"{where}: {exc}")
    columns = [c.strip() for c in args.controllers.split(",") if c.strip()]
    unknown = set(columns) - set(bench.CONTROLLERS)
    assert not unknown, f"{where}: no bench column {unknown}"


def _check_compare(where: str, args: argparse.Namespace) -> None:
    from quadmj.metrics import METRIC_DOCS

    for pattern in args.metric or ():
        assert fnmatch.filter(METRIC_DOCS, pattern), f"{where}: --metric {pattern} matches nothing"
    for p in (args.baseline, args.new):
        # real repository paths must exist; runs/, old/ and /tmp/ are the reader's own outputs
        if p.parts and p.parts[0] == "baselines":
            assert (REPO / p).exists(), f"{where}: {p} does not exist"


def _check_tune(where: str, args: argparse.Namespace) -> None:
    from quadmj.resources import resolve_tune_target
    from quadmj.tune import load_tune

    try:
        load_tune(resolve_tune_target(args.file))  # the tune file exists and validates
    except ConfigError as exc:
        pytest.fail(f"{where}: {exc}")


_CHECKS = {
    "quadmj.run": _check_run,
    "quadmj.bench": _check_bench,
    "quadmj.compare": _check_compare,
    "quadmj.tune": _check_tune,
}


def test_the_metric_check_would_catch_a_wrong_pattern():
    from quadmj.metrics import METRIC_DOCS

    assert fnmatch.filter(METRIC_DOCS, "position_error_*")
    assert not fnmatch.filter(METRIC_DOCS, "rmse_*")  # the example issue 14 found


# ------------------------------------------------------------------------------------------------
# docs/benchmark.md against quadmj.bench


def _section(text: str, heading: str) -> str:
    start = text.index(heading)
    end = text.find("\n#", start + len(heading))
    return text[start : end if end > 0 else None]


def _table_first_column(section: str) -> list[str]:
    rows = [line for line in section.splitlines() if line.startswith("| `")]
    return [re.match(r"\| `([^`]+)`", r).group(1) for r in rows]  # type: ignore[union-attr]


def test_the_bench_columns_in_the_docs_are_the_code_columns():
    from quadmj.bench import CONTROLLERS

    text = (REPO / "docs" / "benchmark.md").read_text()
    documented = _table_first_column(_section(text, "### The columns"))
    assert documented == list(CONTROLLERS)
    # the --controllers option lists them too
    m = re.search(r"\| `--controllers a,b,\.\.\.` \| columns to run, from `([^`]+)`", text)
    assert m, "docs/benchmark.md: no --controllers row"
    assert [c.strip() for c in m.group(1).split(",")] == list(CONTROLLERS)


def test_the_bench_summary_fields_in_the_docs_are_the_code_fields():
    from quadmj.bench import _summary

    text = (REPO / "docs" / "benchmark.md").read_text()
    m = re.search(r'"summary": \{(.*?)\}', text, flags=re.S)
    assert m, "docs/benchmark.md: no summary in the results.json sketch"
    documented = re.findall(r'"(\w+)"', m.group(1))
    assert documented == list(_summary({}))


def test_the_bench_options_in_the_docs_are_the_parser_options():
    from quadmj.bench import build_parser

    text = (REPO / "docs" / "benchmark.md").read_text()
    rows = re.findall(r"^\| `(--[\w-]+)", _section(text, "## Running the matrix"), flags=re.M)
    real = _options(build_parser()) - {"-h", "--help"}
    assert set(rows) == real
