"""The one set of value checks behind every scenario message.

The scenario loader (``quadmj.scenario``), the controllers' gain validation
(``quadmj.controllers.base``) and the sections that trajectories and disturbances own all check
values with these functions, so every problem reads the same way, on one line, naming the key:

* a wrong value: ``<key>: expected <what>, got <value>``, e.g. ``expected a number > 0, got -1``,
  ``expected 3 numbers >= 0, got [1, 2]``, ``expected one of RK4, Euler, got 'rk4'``;
* a missing value: ``<key>: missing required key`` (``; expected <what>`` when that helps);
* an unknown key: ``<key>: unknown key; valid keys: a, b, c`` (``gain``/``gains`` for gains).

Values are shown as YAML would spell them (``null``, ``true``, ``'text'``, ``[1, 2]``), shortened
to 60 characters. Each check raises :class:`~quadmj.errors.ConfigError` with the key relative to
the section it was given; the caller (ultimately the scenario loader) prefixes the section path
and the file.

The underscore names at the end (``_number(m, name, prefix, ...)`` and friends) are the
section-style forms the trajectory and disturbance validators call: a mapping, a key name in it
and the section prefix.
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from quadmj.errors import ConfigError
from quadmj.types import Vec3

__all__ = [
    "boolean",
    "check_keys",
    "choice",
    "expected",
    "integer",
    "is_number",
    "join",
    "mapping",
    "missing",
    "number",
    "optional_number",
    "range_text",
    "show",
    "string",
    "vector",
]

SHOW_LIMIT = 60
"""Characters of a value shown in a message."""


# --------------------------------------------------------------------------------------------
# Showing values and composing messages
# --------------------------------------------------------------------------------------------


def show(value: Any, limit: int = SHOW_LIMIT) -> str:
    """``value`` as YAML-ish text on one line, e.g. ``[-1, 2]``, ``'abc'``, ``null``."""
    text = " ".join(_render(value, 0).split())
    return text if len(text) <= limit else text[: limit - 3] + "..."


def _render(value: Any, depth: int) -> str:
    if depth > 8:
        return "..."
    if value is None:
        return "null"
    if isinstance(value, bool | np.bool_):
        return "true" if value else "false"
    if isinstance(value, str):
        return repr(value[:200])
    if isinstance(value, np.generic):
        return _render(value.item(), depth)
    if isinstance(value, np.ndarray):
        return _render(value.tolist(), depth)
    if isinstance(value, int) and value.bit_length() > 64:
        return f"an integer of {len(str(abs(value)))} digits"
    if isinstance(value, Mapping):
        items = list(value.items())[:8]
        body = ", ".join(f"{_render(k, depth + 1)}: {_render(v, depth + 1)}" for k, v in items)
        return "{" + body + (", ..." if len(value) > 8 else "") + "}"
    if isinstance(value, list | tuple):
        body = ", ".join(_render(v, depth + 1) for v in value[:16])
        return "[" + body + (", ..." if len(value) > 16 else "") + "]"
    return repr(value)


def join(prefix: str, key: Any) -> str:
    """``prefix.key``, ``prefix[i]`` for an index key ``"[i]"``, or ``key`` alone."""
    key = str(key)
    if not prefix:
        return key
    return f"{prefix}{key}" if key.startswith("[") else f"{prefix}.{key}"


def expected(key: str, what: str, value: Any) -> ConfigError:
    """The error ``<key>: expected <what>, got <value>``."""
    return ConfigError(key, f"expected {what}, got {show(value)}")


def missing(key: str, what: str = "") -> ConfigError:
    """The error ``<key>: missing required key[; expected <what>]``."""
    return ConfigError(key, "missing required key" + (f"; expected {what}" if what else ""))


def range_text(
    lo: float | None = None,
    hi: float | None = None,
    lo_open: bool = False,
    hi_open: bool = False,
    noun: str = "a number",
) -> str:
    """``a number > 0``, ``a number in (0, 10]``, ``3 numbers >= 0`` ... for a message."""
    if lo is not None and hi is not None:
        return f"{noun} in {'(' if lo_open else '['}{lo:g}, {hi:g}{')' if hi_open else ']'}"
    if lo is not None:
        return f"{noun} {'>' if lo_open else '>='} {lo:g}"
    if hi is not None:
        return f"{noun} {'<' if hi_open else '<='} {hi:g}"
    return noun


# --------------------------------------------------------------------------------------------
# Checks of one value
# --------------------------------------------------------------------------------------------


def is_number(value: Any) -> bool:
    """A finite real number that is not a boolean."""
    if not isinstance(value, numbers.Real) or isinstance(value, bool | np.bool_):
        return False
    try:
        return math.isfinite(value)
    except OverflowError:  # an int too large for a float
        return False


def _in_range(x: float, lo: float | None, hi: float | None, lo_open: bool, hi_open: bool) -> bool:
    if lo is not None and (x <= lo if lo_open else x < lo):
        return False
    return not (hi is not None and (x >= hi if hi_open else x > hi))


def number(
    value: Any,
    key: str,
    *,
    lo: float | None = None,
    hi: float | None = None,
    lo_open: bool = False,
    hi_open: bool = False,
) -> float:
    """A finite number within the given bounds, as a float."""
    if is_number(value) and _in_range(float(value), lo, hi, lo_open, hi_open):
        return float(value)
    raise expected(key, range_text(lo, hi, lo_open, hi_open), value)


def optional_number(value: Any, key: str, **limits: Any) -> float | None:
    """``null`` or a number as for :func:`number`."""
    if value is None:
        return None
    if is_number(value) and _in_range(
        float(value),
        limits.get("lo"),
        limits.get("hi"),
        limits.get("lo_open", False),
        limits.get("hi_open", False),
    ):
        return float(value)
    what = range_text(
        limits.get("lo"),
        limits.get("hi"),
        limits.get("lo_open", False),
        limits.get("hi_open", False),
    )
    raise expected(key, f"null or {what}", value)


def integer(value: Any, key: str, *, lo: int | None = 0) -> int:
    """An integer (not a boolean, not a float) >= ``lo``."""
    if (
        isinstance(value, numbers.Integral)
        and not isinstance(value, bool | np.bool_)
        and (lo is None or int(value) >= lo)
    ):
        return int(value)
    raise expected(key, range_text(lo, None, noun="an integer"), value)


def string(value: Any, key: str, *, nonempty: bool = False) -> str:
    """A string (with ``nonempty``: one with a non-blank character)."""
    if isinstance(value, str) and (not nonempty or value.strip()):
        return value
    raise expected(key, "a non-empty string" if nonempty else "a string", value)


def choice(value: Any, key: str, choices: Sequence[str]) -> str:
    """One of ``choices`` (case-sensitive)."""
    if isinstance(value, str) and value in choices:
        return value
    raise expected(key, f"one of {', '.join(choices)}", value)


def boolean(value: Any, key: str) -> bool:
    """``true`` or ``false`` (not 0/1)."""
    if isinstance(value, bool | np.bool_):
        return bool(value)
    raise expected(key, "true or false", value)


def vector(
    value: Any,
    key: str,
    n: int = 3,
    *,
    lo: float | None = None,
    hi: float | None = None,
    lo_open: bool = False,
    hi_open: bool = False,
    broadcast: bool = False,
) -> tuple[float, ...]:
    """A list of ``n`` numbers within the bounds; with ``broadcast`` one number stands for all."""
    if isinstance(value, np.ndarray):
        value = value.tolist()

    def ok(x: Any) -> bool:
        return is_number(x) and _in_range(float(x), lo, hi, lo_open, hi_open)

    if broadcast and ok(value):
        return (float(value),) * n
    if isinstance(value, list | tuple) and len(value) == n and all(ok(v) for v in value):
        return tuple(float(v) for v in value)
    what = range_text(lo, hi, lo_open, hi_open, noun=f"{n} numbers")
    raise expected(key, what + (" (or one number for all)" if broadcast else ""), value)


def vec3(value: Any, key: str, **limits: Any) -> Vec3:
    """A 3-vector, as for :func:`vector`."""
    x, y, z = vector(value, key, 3, **limits)
    return (x, y, z)


def mapping(value: Any, key: str) -> dict[Any, Any]:
    """A section: ``null`` is empty, anything else must be a mapping (returned as a dict copy)."""
    if value is None:
        return {}
    if not isinstance(value, Mapping):
        raise expected(key, "a mapping", value)
    return dict(value)


def item_list(value: Any, key: str, min_len: int = 0, what: str = "items") -> Sequence[Any]:
    """A list (not a string) of at least ``min_len`` elements."""
    if isinstance(value, Sequence) and not isinstance(value, str) and len(value) >= min_len:
        return value
    raise expected(key, f"a list of at least {min_len} {what}", value)


def check_keys(
    section: Mapping[Any, Any],
    prefix: str,
    valid: Sequence[str],
    *,
    noun: str = "key",
    context: str = "",
) -> None:
    """Every key of ``section`` is one of ``valid``, else ``unknown key; valid keys: ...``."""
    for k in section:
        if k not in valid:
            where = f" {context}" if context else ""
            raise ConfigError(
                join(prefix, k), f"unknown {noun}{where}; valid {noun}s: {', '.join(valid)}"
            )


# --------------------------------------------------------------------------------------------
# Section-style forms: (mapping, name, prefix) -> value, for the trajectory and disturbance
# validators
# --------------------------------------------------------------------------------------------

_REQUIRED: Any = object()

_CHECKS: Mapping[str, dict[str, Any]] = {
    "": {},
    "positive": {"lo": 0.0, "lo_open": True},
    "non-negative": {"lo": 0.0},
}

_join = join
_fmt = show
_expected = expected
_missing = missing
_mapping = mapping
_list = item_list


def _check_keys(m: Mapping[str, Any], valid: Sequence[str], prefix: str) -> None:
    check_keys(m, prefix, valid)


def _to_float(value: Any, key: str, check: str = "") -> float:
    """One number; ``check``: "" (any), "positive" (> 0) or "non-negative" (>= 0)."""
    return number(value, key, **_CHECKS[check])


def _number(
    m: Mapping[str, Any],
    name: str,
    prefix: str,
    default: Any = _REQUIRED,
    check: str = "",
) -> float:
    key = join(prefix, name)
    if name not in m or m[name] is None:
        if default is _REQUIRED:
            raise missing(key, range_text(**_CHECKS[check]))
        return float(default)
    return _to_float(m[name], key, check)


def _to_vec3(value: Any, key: str, check: str = "") -> Vec3:
    return vec3(value, key, **_CHECKS[check])


def _vec3(
    m: Mapping[str, Any], name: str, prefix: str, default: Any = _REQUIRED, check: str = ""
) -> Vec3:
    key = join(prefix, name)
    if name not in m or m[name] is None:
        if default is _REQUIRED:
            raise missing(key, range_text(**_CHECKS[check], noun="3 numbers"))
        return (float(default[0]), float(default[1]), float(default[2]))
    return _to_vec3(m[name], key, check)


def _choice(
    m: Mapping[str, Any], name: str, prefix: str, valid: Sequence[str], default: str
) -> str:
    value = m.get(name)
    return choice(default if value is None else value, join(prefix, name), valid)
