"""Helpers shared by the engine's modules: numbers as text, JSON-safe values, atomic writes."""

from __future__ import annotations

import math
import os
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any


def is_num(v: Any) -> bool:
    """An int or float, not a bool."""
    return isinstance(v, int | float) and not isinstance(v, bool)


def fmt_value(v: Any, digits: int = 3) -> str:
    """A table cell: three significant digits, "–" for a missing or non-finite value."""
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "–"
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if v == 0:
            return "0"
        return f"{v:.{digits}g}"
    return str(v)


def json_safe(x: Any) -> Any:
    """``x`` with non-finite floats as None and tuples as lists (strict JSON)."""
    if isinstance(x, float):
        return x if math.isfinite(x) else None
    if isinstance(x, Mapping):
        return {str(k): json_safe(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [json_safe(v) for v in x]
    return x


def atomic_write(path: Path, write: Callable[[Path], object]) -> None:
    """``write`` a temporary file beside ``path``, then rename it over ``path``."""
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    write(tmp)
    os.replace(tmp, path)


def fmt_number(v: float | None, digits: int = 3) -> str:
    """A number with ``digits`` significant digits (integers above 1000), "–" when missing."""
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "–"
    if v == 0:
        return "0"
    a = abs(v)
    if a >= 1000:
        return f"{v:.0f}"
    return f"{v:.{digits}g}" if a < 1 else f"{v:.{max(digits - 1 - int(math.log10(a)), 0)}f}"


def fmt_fixed(v: float | None, decimals: int) -> str:
    """A number with a fixed count of decimals, "–" when missing."""
    if v is None or not math.isfinite(v):
        return "–"
    return f"{v:.{decimals}f}"
