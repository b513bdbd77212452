"""Validation helpers for the scenario sections that trajectories and disturbances own.

Each raises :class:`~quadmj.errors.ConfigError` with the dotted key path relative to the
section (the scenario loader prefixes it), e.g. ``params.radius: expected a positive number,
got -1``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

from quadmj.errors import ConfigError
from quadmj.types import Vec3

_REQUIRED: Any = object()


def _join(prefix: str, key: str) -> str:
    if not prefix:
        return key
    if key.startswith("["):
        return f"{prefix}{key}"
    return f"{prefix}.{key}"


def _fmt(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


def _is_real(value: Any) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool)


def _mapping(value: Any, key: str) -> Mapping[str, Any]:
    """``value`` as a mapping (``None`` -> empty), else a ConfigError at ``key``."""
    if value is None:
        return {}
    if not isinstance(value, Mapping):
        raise ConfigError(key, f"expected a mapping, got {_fmt(value)}")
    return value


def _check_keys(m: Mapping[str, Any], valid: Sequence[str], prefix: str) -> None:
    for k in m:
        if k not in valid:
            raise ConfigError(_join(prefix, str(k)), f"unknown key; valid keys: {', '.join(valid)}")


def _to_float(value: Any, key: str, check: str = "") -> float:
    """Validate one number. ``check``: "" (any), "positive" or "non-negative"."""
    article = {"": "a", "positive": "a positive", "non-negative": "a non-negative"}[check]
    if not _is_real(value):
        raise ConfigError(key, f"expected {article} number, got {_fmt(value)}")
    x = float(value)
    if not math.isfinite(x):
        raise ConfigError(key, f"expected {article} finite number, got {_fmt(value)}")
    if (check == "positive" and not x > 0.0) or (check == "non-negative" and not x >= 0.0):
        raise ConfigError(key, f"expected {article} number, got {_fmt(value)}")
    return x


def _number(
    m: Mapping[str, Any],
    name: str,
    prefix: str,
    default: Any = _REQUIRED,
    check: str = "",
) -> float:
    key = _join(prefix, name)
    if name not in m or m[name] is None:
        if default is _REQUIRED:
            raise ConfigError(key, "missing required key")
        return float(default)
    return _to_float(m[name], key, check)


def _to_vec3(value: Any, key: str, check: str = "") -> Vec3:
    article = {"": "", "positive": " positive", "non-negative": " non-negative"}[check]
    ok = isinstance(value, Sequence) and not isinstance(value, str) and len(value) == 3
    ok = ok and all(_is_real(v) and math.isfinite(v) for v in value)
    if ok and check == "positive":
        ok = all(v > 0 for v in value)
    elif ok and check == "non-negative":
        ok = all(v >= 0 for v in value)
    if not ok:
        raise ConfigError(key, f"expected a list of 3{article} numbers, got {_fmt(value)}")
    return (float(value[0]), float(value[1]), float(value[2]))


def _vec3(
    m: Mapping[str, Any], name: str, prefix: str, default: Any = _REQUIRED, check: str = ""
) -> Vec3:
    key = _join(prefix, name)
    if name not in m or m[name] is None:
        if default is _REQUIRED:
            raise ConfigError(key, "missing required key")
        return (float(default[0]), float(default[1]), float(default[2]))
    return _to_vec3(m[name], key, check)


def _list(value: Any, key: str, min_len: int = 0, what: str = "items") -> Sequence[Any]:
    if not isinstance(value, Sequence) or isinstance(value, str) or len(value) < min_len:
        raise ConfigError(key, f"expected a list of at least {min_len} {what}, got {_fmt(value)}")
    return value


def _choice(
    m: Mapping[str, Any], name: str, prefix: str, valid: Sequence[str], default: str
) -> str:
    key = _join(prefix, name)
    value = m.get(name, default)
    if value is None:
        value = default
    if not isinstance(value, str) or value not in valid:
        raise ConfigError(key, f"unknown {name} {_fmt(value)}; valid: {', '.join(valid)}")
    return value
