"""docs/architecture.md is true of the code: its layer table names every module of quadmj and
only modules that exist, every import points to the same or a lower layer, and quadmj's modules
import each other in no circle.

The imports are read from the source with ``ast`` (module-level and inside functions alike: a
deferred import is still a dependency), except those under ``if TYPE_CHECKING:``. The layers and
the known exceptions are parsed from the doc itself.
"""

from __future__ import annotations

import ast
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
PACKAGE = ROOT / "quadmj"
DOC = ROOT / "docs" / "architecture.md"


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def package_modules() -> dict[str, Path]:
    """Every module of the quadmj package (packages by their ``__init__``)."""
    return {_module_name(p): p for p in sorted(PACKAGE.rglob("*.py"))}


def _is_type_checking(test: ast.expr) -> bool:
    return (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING") or (
        isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING"
    )


def imports_of(name: str, path: Path, modules: set[str]) -> set[str]:
    """The quadmj modules that ``name`` imports (``from pkg import mod`` counts as ``pkg.mod``
    when ``mod`` is a module), none under ``if TYPE_CHECKING:``."""
    is_package = path.name == "__init__.py"
    found: set[str] = set()

    def resolve(node: ast.ImportFrom) -> str:
        if not node.level:
            return node.module or ""
        base = name.split(".")
        base = base if is_package else base[:-1]
        base = base[: len(base) - (node.level - 1)]
        return ".".join([*base, *([node.module] if node.module else [])])

    def visit(node: ast.AST) -> None:
        for child in ast.iter_child_nodes(node):
            if isinstance(child, ast.If) and _is_type_checking(child.test):
                for other in child.orelse:
                    visit_one(other)
                continue
            visit_one(child)

    def visit_one(node: ast.AST) -> None:
        if isinstance(node, ast.Import):
            found.update(a.name for a in node.names if a.name.split(".")[0] == "quadmj")
        elif isinstance(node, ast.ImportFrom):
            module = resolve(node)
            if module.split(".")[0] == "quadmj":
                for alias in node.names:
                    sub = f"{module}.{alias.name}"
                    found.add(sub if sub in modules else module)
        visit(node)

    visit(ast.parse(path.read_text(encoding="utf-8"), filename=str(path)))
    found.discard(name)
    return found


def import_graph() -> dict[str, set[str]]:
    modules = package_modules()
    names = set(modules)
    graph = {}
    for name, path in modules.items():
        # an import of a module that is not in the package (a typo, a removed module) stays
        # in the graph: the layer check reports it
        graph[name] = imports_of(name, path, names)
    return graph


_ROW = re.compile(r"^\|\s*(\d+)\s+[^|]*\|\s*`([\w.*]+)`\s*\|")
_EXCEPTION = re.compile(r"^- `([\w.]+) -> ([\w.]+)`")


def doc_layers() -> dict[str, int]:
    """Module (or ``package.*``) -> layer number, from the doc's table."""
    layers: dict[str, int] = {}
    for line in DOC.read_text(encoding="utf-8").splitlines():
        m = _ROW.match(line)
        if m:
            assert m.group(2) not in layers, f"{m.group(2)} has two rows in {DOC.name}"
            layers[m.group(2)] = int(m.group(1))
    return layers


def doc_exceptions() -> set[tuple[str, str]]:
    """The upward imports the doc lists under "Known exceptions"."""
    text = DOC.read_text(encoding="utf-8")
    section = text.split("### Known exceptions", 1)[1].split("\n#", 1)[0]
    return {
        (m.group(1), m.group(2)) for line in section.splitlines() if (m := _EXCEPTION.match(line))
    }


def layer_of(module: str, layers: dict[str, int]) -> int | None:
    """The layer of a module: its own row, else the row ``<package>.*`` of the nearest package
    that is it or holds it."""
    if module in layers:
        return layers[module]
    parts = module.split(".")
    for k in range(len(parts), 0, -1):
        star = ".".join(parts[:k]) + ".*"
        if star in layers:
            return layers[star]
    return None


def cycles(graph: dict[str, set[str]]) -> list[set[str]]:
    """The strongly connected components with more than one module (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    out: list[set[str]] = []

    def strong(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in graph.get(v, ()):
            if w not in graph:
                continue
            if w not in index:
                strong(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = set()
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.add(w)
                if w == v:
                    break
            if len(component) > 1:
                out.append(component)

    for v in sorted(graph):
        if v not in index:
            strong(v)
    return out


# --- the checks -------------------------------------------------------------------------------


def test_the_import_reader_sees_what_it_must_and_skips_type_checking(tmp_path):
    # an independent truth for the reader: a small package of known imports
    root = tmp_path / "quadmj"
    (root / "sub").mkdir(parents=True)
    (root / "__init__.py").write_text("")
    (root / "a.py").write_text(
        "from typing import TYPE_CHECKING\n"
        "import quadmj.b\n"
        "from quadmj import c\n"
        "from quadmj.sub import d as dee\n"
        "if TYPE_CHECKING:\n"
        "    from quadmj import e\n"
        "else:\n"
        "    from quadmj import f\n"
        "def later():\n"
        "    from .sub.d import thing\n"
    )
    (root / "sub" / "__init__.py").write_text("from . import d\nfrom .. import b\n")
    for name in ("b", "c", "e", "f"):
        (root / f"{name}.py").write_text("")
    (root / "sub" / "d.py").write_text("")
    modules = {"quadmj", "quadmj.a", "quadmj.b", "quadmj.c", "quadmj.e", "quadmj.f"}
    modules |= {"quadmj.sub", "quadmj.sub.d"}
    got = imports_of("quadmj.a", root / "a.py", modules)
    assert got == {"quadmj.b", "quadmj.c", "quadmj.sub.d", "quadmj.f"}
    assert imports_of("quadmj.sub", root / "sub" / "__init__.py", modules) == {
        "quadmj.sub.d",
        "quadmj.b",
    }
    assert cycles({"x": {"y"}, "y": {"z"}, "z": {"x"}, "w": {"x"}}) == [{"x", "y", "z"}]
    assert cycles({"x": {"y"}, "y": set()}) == []


def test_no_import_cycles_among_quadmj_modules():
    found = cycles(import_graph())
    assert found == [], f"import cycles among quadmj modules: {found}"


def test_the_layer_table_names_every_module_and_only_existing_ones():
    layers = doc_layers()
    modules = package_modules()
    assert layers, f"no layer table found in {DOC}"
    missing_rows = sorted(m for m in modules if layer_of(m, layers) is None)
    assert missing_rows == [], f"modules without a row in {DOC.name}: {missing_rows}"
    absent = []
    for row in layers:
        if row.endswith(".*"):
            package = PACKAGE.parent.joinpath(*row[:-2].split("."))
            exists = (package / "__init__.py").is_file()
        else:
            exists = row in modules
        if not exists:
            absent.append(row)
    assert absent == [], f"rows of {DOC.name} naming no module: {absent}"


def test_every_import_points_to_the_same_or_a_lower_layer():
    layers = doc_layers()
    allowed = doc_exceptions()
    upward = []
    for module, targets in sorted(import_graph().items()):
        mine = layer_of(module, layers)
        if mine is None:
            continue  # reported by the table test
        for target in sorted(targets):
            theirs = layer_of(target, layers)
            assert theirs is not None, f"{module} imports {target}, which has no row"
            if theirs > mine and (module, target) not in allowed:
                upward.append(f"{module} (layer {mine}) -> {target} (layer {theirs})")
    assert upward == [], "imports that point up:\n" + "\n".join(upward)


def test_the_known_exceptions_are_still_needed():
    # an exception fixed in the code must leave the doc, so the list never hides a new one
    layers = doc_layers()
    graph = import_graph()
    stale = []
    for module, target in sorted(doc_exceptions()):
        mine, theirs = layer_of(module, layers), layer_of(target, layers)
        if target not in graph.get(module, set()) or (
            mine is not None and theirs is not None and theirs <= mine
        ):
            stale.append(f"{module} -> {target}")
    assert stale == [], f"known exceptions in {DOC.name} that no longer point up: {stale}"


@pytest.mark.parametrize("name", ["quadmj.simulate", "quadmj.recording.writer"])
def test_the_graph_holds_the_imports_the_layers_rest_on(name):
    # guards the reader against silently seeing nothing in the real package
    graph = import_graph()
    assert graph[name], f"no imports read from {name}"
    assert "quadmj.scenario" in graph["quadmj.simulate"]
    assert "quadmj.recording.review" in graph["quadmj.recording.writer"]
