"""The YAML reader for scenario files and ``--set`` values: safe, bounded, and strict.

``yaml.safe_load`` builds no arbitrary objects, but it can still be abused by a file that is
small on disk and huge in memory, or that is not a file at all. This module closes those holes:

* **No anchors, aliases or tags.** A 450-byte document with nested aliases (``&a``/``*a``,
  "billion laughs") expands to gigabytes when it is constructed; scenarios need none of these, so
  the composer refuses the first anchor, alias or explicit tag (``!!float``, ``!foo``) it meets,
  before anything is built. Rejecting is simpler than bounding an expansion and gives a clear rule
  ("write the value out") instead of a limit nobody can predict.
* **A nesting limit** (:data:`MAX_DEPTH` levels of mappings/sequences), checked while composing, so
  ``[[[[...]]]]`` is an error on one line instead of a ``RecursionError``.
* **A size limit** (:data:`MAX_BYTES`), checked with ``fstat`` before a byte is read.
* **Only regular files** are read: a FIFO, a device, a directory or a symlink loop gets its own
  message. The file is opened with ``O_NONBLOCK`` and checked with ``fstat`` on the open
  descriptor, so a FIFO (or a file swapped for one) can never block the reader.
* **Duplicate keys are errors**; ``1e-5`` is a float (YAML 1.1 would read a string); dates are
  plain strings (a scenario has no dates, and ``2020-13-45`` would crash the date constructor).
* Any value the constructor cannot build (e.g. an integer of 5000 digits) is a ``yaml.YAMLError``
  with its position, never a bare ``ValueError``.

libyaml's C parser (``yaml.CParser``) is used when PyYAML was built with it; the composer, the
constructor and the resolver are the same Python classes in both cases, so the two loaders accept
the same documents and build the same values (``tests/test_yaml.py`` checks both).
"""

from __future__ import annotations

import errno
import os
import re
import stat
from pathlib import Path
from typing import Any

import yaml
from yaml.composer import Composer
from yaml.constructor import ConstructorError, SafeConstructor
from yaml.events import (
    AliasEvent,
    CollectionStartEvent,
)
from yaml.nodes import MappingNode, Node, ScalarNode
from yaml.resolver import Resolver

__all__ = [
    "HAVE_LIBYAML",
    "LOADERS",
    "MAX_BYTES",
    "MAX_DEPTH",
    "FileProblem",
    "parse_yaml",
    "read_regular_file",
    "regular_file_problem",
]

MAX_BYTES = 1 << 20
"""Largest scenario file read [bytes] (1 MiB; the shipped scenarios are about 1 KiB)."""

MAX_DEPTH = 32
"""Deepest nesting of mappings and sequences (the scenario schema needs at most 5)."""

try:
    from yaml.cyaml import CParser as _CParser  # type: ignore[attr-defined]  # stubs: no re-export

    HAVE_LIBYAML = True
except ImportError:  # PyYAML built without libyaml
    HAVE_LIBYAML = False


class _Resolver(Resolver):
    """YAML 1.1 implicit types, plus exponent floats without a dot, minus timestamps."""


# PyYAML follows YAML 1.1, where a float needs a dot: "1e-5" would be the *string* '1e-5'.
_Resolver.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"^[-+]?[0-9][0-9_]*(?:\.[0-9_]*)?[eE][-+]?[0-9]+$"),
    list("-+0123456789"),
)
# No implicit timestamps: "2020-01-01" stays a string (and "2020-13-45" no ValueError).
_Resolver.yaml_implicit_resolvers = {
    first: [(tag, rx) for tag, rx in resolvers if tag != "tag:yaml.org,2002:timestamp"]
    for first, resolvers in _Resolver.yaml_implicit_resolvers.items()
}


class _GuardedComposer(Composer):
    """PyYAML's composer, refusing anchors, aliases, explicit tags and deep nesting."""

    def __init__(self) -> None:
        super().__init__()
        self._depth = 0

    def compose_node(self, parent: Node | None, index: Any) -> Node | None:
        event = self.peek_event()  # type: ignore[attr-defined]  # a mixin: the parser has it
        if isinstance(event, AliasEvent):
            raise yaml.composer.ComposerError(
                None,
                None,
                f"aliases (*{event.anchor}) are not allowed in scenario files; write the value out",
                event.start_mark,  # type: ignore[arg-type]  # libyaml's Mark has the same fields
            )
        if getattr(event, "anchor", None) is not None:
            raise yaml.composer.ComposerError(
                None,
                None,
                f"anchors (&{event.anchor}) are not allowed in scenario files",
                event.start_mark,
            )
        tag = getattr(event, "tag", None)
        if tag is not None:  # both parsers give None unless the document spells a tag out
            raise yaml.composer.ComposerError(
                None,
                None,
                f"tags ({tag}) are not allowed in scenario files",
                event.start_mark,
            )
        if isinstance(event, CollectionStartEvent):
            self._depth += 1
            try:
                if self._depth > MAX_DEPTH:
                    raise yaml.composer.ComposerError(
                        None,
                        None,
                        f"nested more than {MAX_DEPTH} levels deep",
                        event.start_mark,  # type: ignore[arg-type]  # libyaml Mark
                    )
                return super().compose_node(parent, index)
            finally:
                self._depth -= 1
        return super().compose_node(parent, index)


class _StrictConstructor(SafeConstructor):
    """SafeConstructor that rejects duplicate keys and never leaks a bare ValueError."""

    def construct_object(self, node: Node, deep: bool = False) -> Any:
        try:
            return super().construct_object(node, deep=deep)
        except (ValueError, TypeError, OverflowError, ArithmeticError) as exc:
            raise ConstructorError(
                None, None, f"cannot read value: {exc}", node.start_mark
            ) from None

    def construct_mapping(self, node: MappingNode, deep: bool = False) -> dict[Any, Any]:
        seen: set[Any] = set()
        for key_node, _ in node.value:
            if not isinstance(key_node, ScalarNode) or key_node.tag == "tag:yaml.org,2002:merge":
                continue
            key = self.construct_object(key_node, deep=True)
            if key in seen:
                raise ConstructorError(None, None, f"duplicate key {key!r}", key_node.start_mark)
            seen.add(key)
        return super().construct_mapping(node, deep=deep)


class PyLoader(yaml.reader.Reader, yaml.scanner.Scanner, yaml.parser.Parser, _GuardedComposer,
               _StrictConstructor, _Resolver):  # fmt: skip
    """The pure-Python loader."""

    def __init__(self, stream: str) -> None:
        yaml.reader.Reader.__init__(self, stream)
        yaml.scanner.Scanner.__init__(self)
        yaml.parser.Parser.__init__(self)
        _GuardedComposer.__init__(self)
        _StrictConstructor.__init__(self)
        _Resolver.__init__(self)


LOADERS: dict[str, type] = {"python": PyLoader}
"""The available loaders by name: "python" always, "libyaml" when PyYAML has its C parser."""

if HAVE_LIBYAML:
    # The Python composer comes first in the MRO, so it (not CParser's built-in one) turns the
    # C parser's events into nodes: the guards above apply unchanged.
    class CLoader(_GuardedComposer, _CParser, _StrictConstructor, _Resolver):
        """libyaml's parser with the same composer, constructor and resolver."""

        def __init__(self, stream: str) -> None:
            _CParser.__init__(self, stream)
            _GuardedComposer.__init__(self)
            _StrictConstructor.__init__(self)
            _Resolver.__init__(self)

    LOADERS["libyaml"] = CLoader

_DEFAULT_LOADER = LOADERS["libyaml" if HAVE_LIBYAML else "python"]


def parse_yaml(text: str, loader: str | None = None) -> Any:
    """Parse YAML the way scenario files and ``--set`` values are parsed.

    Args:
      text: YAML text.
      loader: "libyaml" or "python"; default: libyaml when available.

    Returns:
      The parsed document (None for an empty one): dicts, lists, str, int, float, bool, None.

    Raises:
      yaml.YAMLError: the text is not valid YAML, is nested too deeply, uses an anchor, alias or
        tag, repeats a key, holds a value that cannot be built, or is longer than
        :data:`MAX_BYTES` characters.
    """
    if len(text) > MAX_BYTES:
        raise yaml.YAMLError(f"text is longer than the {_size(MAX_BYTES)} limit")
    cls = _DEFAULT_LOADER if loader is None else LOADERS[loader]
    ldr = cls(text)
    try:
        return ldr.get_single_data()
    finally:
        ldr.dispose()


class FileProblem(Exception):
    """A scenario path that cannot be read as a regular file; ``str()`` is the one-line reason."""


def _size(n: int) -> str:
    return f"{n / (1 << 20):.3g} MiB" if n >= 1 << 20 else f"{n} bytes"


def _kind(mode: int) -> str | None:
    """Why a file of this mode is not a regular file (None: it is one)."""
    if stat.S_ISREG(mode):
        return None
    if stat.S_ISDIR(mode):
        return "is a directory, not a file"
    if stat.S_ISFIFO(mode):
        return "is a FIFO (named pipe), not a regular file"
    if stat.S_ISCHR(mode) or stat.S_ISBLK(mode):
        return "is a device, not a regular file"
    if stat.S_ISSOCK(mode):
        return "is a socket, not a regular file"
    return "is not a regular file"


def regular_file_problem(path: str | Path) -> str | None:
    """Why ``path`` is not an existing regular file (None when it is one); never blocks."""
    path = os.fspath(path)
    try:
        return _kind(os.stat(path).st_mode)
    except OSError as err:
        return _os_reason(err, path)


def read_regular_file(path: str | Path, limit: int = MAX_BYTES) -> str:
    """The UTF-8 text of a regular file of at most ``limit`` bytes, without ever blocking.

    Raises:
      FileProblem: missing, a broken symlink, a symlink loop, a directory, FIFO, device or socket,
        larger than ``limit``, unreadable, or not UTF-8.
    """
    path = os.fspath(path)
    try:
        st = os.stat(path)
    except OSError as err:
        raise FileProblem(_os_reason(err, path)) from None
    reason = _kind(st.st_mode)
    if reason:
        raise FileProblem(reason)
    if st.st_size > limit:
        raise FileProblem(f"file is {_size(st.st_size)}, larger than the {_size(limit)} limit")
    flags = os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_NOCTTY", 0)
    try:
        fd = os.open(path, flags)
    except OSError as err:
        raise FileProblem(_os_reason(err, path)) from None
    try:
        st = os.fstat(fd)  # the file actually opened (it may have been replaced since stat)
        reason = _kind(st.st_mode)
        if reason:
            raise FileProblem(reason)
        chunks = []
        total = 0
        while True:
            chunk = os.read(fd, min(1 << 16, limit + 1 - total))
            if not chunk:
                break
            chunks.append(chunk)
            total += len(chunk)
            if total > limit:
                raise FileProblem(f"file is larger than the {_size(limit)} limit")
    except OSError as err:
        raise FileProblem(_os_reason(err, path)) from None
    finally:
        os.close(fd)
    try:
        return b"".join(chunks).decode("utf-8")
    except UnicodeDecodeError:
        raise FileProblem("could not read file: not UTF-8 text") from None


def _os_reason(err: OSError, path: str) -> str:
    if err.errno == errno.ENOENT:
        return "broken symlink" if os.path.islink(path) else "file not found"
    if err.errno == errno.ELOOP:
        return "symlink loop (too many levels of symbolic links)"
    if err.errno == errno.EACCES:
        return "permission denied"
    if err.errno == errno.ENOTDIR:
        return "file not found (a parent is not a directory)"
    if err.errno == errno.ENAMETOOLONG:
        return "file name too long"
    return f"could not read file: {err.strerror or err}"
