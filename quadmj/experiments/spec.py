"""The sweep file: parsing and validating ``sweeps/*.yaml`` into a frozen :class:`Sweep`.

A sweep names scenarios, ``--set`` overrides for every run, axes whose product gives the cells
(lists, ranges, seeded random samples, named cases, zipped groups) and the seeds run in every
cell; the schema is in ``docs/sweeps.md``. Nothing here runs anything: :mod:`.plan` resolves the
runs.
"""

from __future__ import annotations

import json
import math
import re
import zlib
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, TypeVar

from quadmj.errors import ConfigError
from quadmj.experiments.records import FIXED_COLUMNS

T = TypeVar("T")

RANGE_MAX = 100_000
"""The most values one axis may expand to."""

DEFAULT_SUMMARY_METRICS: tuple[str, ...] = (
    "position_error_max_m",
    "position_error_rms_m",
    "position_error_final_m",
    "rotor_saturation_fraction",
)
"""The metrics shown in ``summary.md`` when the sweep file names none."""
_KEY = re.compile(r"[A-Za-z_]\w*(?:\[\d+\])?(?:\.[A-Za-z_]\w*(?:\[\d+\])?)*")
_SWEEP_KEYS = (
    "name",
    "description",
    "scenarios",
    "set",
    "axes",
    "seeds",
    "sample_seed",
    "summary",
    "plot",
)


@dataclass(frozen=True)
class Axis:
    """One axis of a sweep: a column name and, per point, its label and its overrides.

    Attributes:
      key: the column name: a scenario key path (``plant.mass_scale``, ``initial.attitude[1]``)
        or, for a ``cases`` axis, a free name.
      labels: the value shown in the column, per point (a number, bool or string).
      overrides: the ``--set`` strings applied for each point.
    """

    key: str
    labels: tuple[Any, ...]
    overrides: tuple[tuple[str, ...], ...]

    def __len__(self) -> int:
        return len(self.labels)


@dataclass(frozen=True)
class Sweep:
    """A validated sweep file (see :func:`load_sweep`).

    Attributes:
      dims: the dimensions of the product; each is a group of axes of equal length that vary
        together (one axis, or a ``zip`` group).
      seeds: the seeds run in every cell; None runs each scenario's own seed once.
    """

    name: str
    description: str
    source: Path
    scenarios: tuple[Path, ...]
    set: tuple[str, ...] = ()
    dims: tuple[tuple[Axis, ...], ...] = ()
    seeds: tuple[int, ...] | None = None
    sample_seed: int = 0
    summary: tuple[str, ...] = DEFAULT_SUMMARY_METRICS
    plot: Mapping[str, Any] = field(default_factory=dict)
    per_scenario: Mapping[Path, tuple[str, ...]] = field(default_factory=dict)
    """Overrides appended for one scenario's runs (the bench's ``--quick`` duration cap)."""

    @property
    def axes(self) -> tuple[Axis, ...]:
        return tuple(a for dim in self.dims for a in dim)

    @property
    def n_cells(self) -> int:
        return len(self.scenarios) * math.prod(len(d[0]) for d in self.dims)

    @property
    def n_runs(self) -> int:
        return self.n_cells * (len(self.seeds) if self.seeds is not None else 1)


def _yaml_value(value: Any, key: str) -> str:
    """A parsed YAML value as ``--set`` text (JSON is YAML; floats keep every digit)."""

    def check(v: Any) -> None:
        if isinstance(v, float) and not math.isfinite(v):
            raise ConfigError(key, f"values must be finite, got {v!r}")
        if isinstance(v, Mapping):
            for x in v.values():
                check(x)
        elif isinstance(v, list | tuple):
            for x in v:
                check(x)

    check(value)
    try:
        return json.dumps(value, separators=(", ", ": "))
    except TypeError:
        raise ConfigError(key, f"cannot use {value!r} as a value") from None


def _label(value: Any) -> Any:
    if value is None or isinstance(value, bool | int | float | str):
        return value
    return json.dumps(value, separators=(", ", ": "))


def _is_real(v: Any) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)


def _round(v: float) -> float:
    """Twelve significant digits: 0.1 * 3 is 0.3 in a range, not 0.30000000000000004."""
    return float(f"{v:.12g}")


def _values(key: str, spec: Any, sample_seed: int) -> list[Any]:
    """The values of one axis spec (a list, a range, a random sample)."""
    if isinstance(spec, list):
        if not spec:
            raise ConfigError(key, "expected at least one value, got []")
        return list(spec)
    if not isinstance(spec, Mapping):
        raise ConfigError(
            key,
            "expected a list of values, {start, stop, num}, {start, stop, step}, "
            f"{{uniform: [lo, hi], n: N}} or {{cases: {{...}}}}, got {spec!r}",
        )
    keys = set(spec)
    if keys == {"uniform", "n"}:
        bounds = spec["uniform"]
        if not (
            isinstance(bounds, list)
            and len(bounds) == 2
            and all(_is_real(b) for b in bounds)
            and bounds[0] < bounds[1]
        ):
            raise ConfigError(f"{key}.uniform", f"expected [lo, hi] with lo < hi, got {bounds!r}")
        n = spec["n"]
        if not (isinstance(n, int) and not isinstance(n, bool) and 1 <= n <= RANGE_MAX):
            raise ConfigError(f"{key}.n", f"expected an integer in [1, {RANGE_MAX}], got {n!r}")
        import numpy as np

        # One generator per axis, from the sweep's sample_seed and the axis key: adding,
        # removing or reordering other axes does not change this axis' draws.
        rng = np.random.default_rng([sample_seed, zlib.crc32(key.encode())])
        return [float(x) for x in rng.uniform(float(bounds[0]), float(bounds[1]), n)]
    if "start" in keys or "stop" in keys:
        extra = keys - {"start", "stop", "num", "step"}
        if extra:
            raise ConfigError(
                f"{key}.{sorted(extra)[0]}", "unknown key; a range has start, stop, num or step"
            )
        for k in ("start", "stop"):
            if k not in spec:
                raise ConfigError(f"{key}.{k}", "required key missing")
            if not _is_real(spec[k]):
                raise ConfigError(f"{key}.{k}", f"expected a number, got {spec[k]!r}")
        start, stop = float(spec["start"]), float(spec["stop"])
        if ("num" in spec) == ("step" in spec):
            raise ConfigError(key, "a range takes exactly one of num (a linspace) or step")
        if "num" in spec:
            num = spec["num"]
            if not (isinstance(num, int) and not isinstance(num, bool) and 1 <= num <= RANGE_MAX):
                raise ConfigError(
                    f"{key}.num", f"expected an integer in [1, {RANGE_MAX}], got {num!r}"
                )
            if num == 1:
                return [_round(start)]
            return [_round(start + (stop - start) * k / (num - 1)) for k in range(num)]
        step = spec["step"]
        if not _is_real(step) or step == 0 or (stop - start) * step < 0:
            raise ConfigError(
                f"{key}.step",
                f"expected a non-zero number that goes from {start:g} towards {stop:g}, "
                f"got {step!r}",
            )
        count = math.floor((stop - start) / step + 1e-9) + 1  # stop included when on the grid
        if count > RANGE_MAX:
            raise ConfigError(key, f"the range has {count} values, more than {RANGE_MAX}")
        return [_round(start + k * step) for k in range(count)]
    raise ConfigError(
        key,
        "expected a list of values, {start, stop, num}, {start, stop, step}, "
        f"{{uniform: [lo, hi], n: N}} or {{cases: {{...}}}}, got keys {sorted(keys)}",
    )


def _cases(key: str, spec: Any, where: str) -> Axis:
    if not isinstance(spec, Mapping) or not spec:
        raise ConfigError(f"{where}.cases", "expected a mapping of case name -> list of overrides")
    labels, overrides = [], []
    for name, ov in spec.items():
        if isinstance(ov, str):
            ov = [ov]
        if ov is None:
            ov = []
        if not isinstance(ov, list) or not all(isinstance(o, str) and "=" in o for o in ov):
            raise ConfigError(
                f"{where}.cases.{name}", f"expected a list of key.path=value strings, got {ov!r}"
            )
        labels.append(str(name))
        overrides.append(tuple(ov))
    return Axis(key, tuple(labels), tuple(overrides))


def _axis(key: Any, spec: Any, sample_seed: int) -> Axis:
    where = f"axes.{key}"
    if isinstance(spec, Mapping) and set(spec) == {"cases"}:
        if not isinstance(key, str) or not re.fullmatch(r"[A-Za-z_][\w.]*", key):
            raise ConfigError(where, "a cases axis needs a name (letters, digits, _ and .)")
        return _cases(key, spec["cases"], where)
    if not isinstance(key, str) or not _KEY.fullmatch(key):
        raise ConfigError(
            where,
            "expected a scenario key path (e.g. plant.mass_scale, initial.attitude[1])",
        )
    values = _values(where, spec, sample_seed)
    return Axis(
        key,
        tuple(_label(v) for v in values),
        tuple((f"{key}={_yaml_value(v, where)}",) for v in values),
    )


def _zip(spec: Any, sample_seed: int, where: str) -> tuple[Axis, ...]:
    if not isinstance(spec, Mapping) or len(spec) < 1:
        raise ConfigError(where, f"expected a mapping of axes of equal length, got {spec!r}")
    group = tuple(_axis(k, v, sample_seed) for k, v in spec.items())
    lengths = {a.key: len(a) for a in group}
    if len(set(lengths.values())) > 1:
        shown = ", ".join(f"{k}: {n}" for k, n in lengths.items())
        raise ConfigError(where, f"zipped axes must have equal lengths, got {shown}")
    return group


def _scenario_paths(raw: Any, base: Path) -> tuple[Path, ...]:
    if isinstance(raw, str):
        raw = [raw]
    if not isinstance(raw, list) or not raw:
        raise ConfigError("scenarios", f"expected a list of scenario files, got {raw!r}")
    out: list[Path] = []
    for i, item in enumerate(raw):
        if not isinstance(item, str) or not item:
            raise ConfigError(f"scenarios[{i}]", f"expected a path, got {item!r}")
        p = Path(item).expanduser()
        p = (p if p.is_absolute() else base / p).resolve()
        if not p.exists() and Path(item).name == item:  # a bare name: a bundled scenario?
            from quadmj.resources import bundled_scenarios

            bundled = bundled_scenarios()
            stem = Path(item).stem if Path(item).suffix in (".yaml", ".yml") else item
            if stem in bundled:
                p = Path(bundled[stem])
        if p.is_dir():
            files = sorted(f for f in p.iterdir() if f.suffix in (".yaml", ".yml"))
            if not files:
                raise ConfigError(f"scenarios[{i}]", f"no *.yaml scenarios in {p}")
            out.extend(files)
        elif p.is_file():
            out.append(p)
        else:
            raise ConfigError(f"scenarios[{i}]", f"file not found: {p}")
    return tuple(out)


def _seeds(raw: Any) -> tuple[int, ...] | None:
    if raw is None:
        return None

    def is_int(v: Any) -> bool:
        return isinstance(v, int) and not isinstance(v, bool)

    if is_int(raw):
        if not 1 <= raw <= RANGE_MAX:
            raise ConfigError("seeds", f"expected a count in [1, {RANGE_MAX}], got {raw}")
        return tuple(range(raw))
    if isinstance(raw, list) and raw and all(is_int(s) and s >= 0 for s in raw):
        if len(set(raw)) != len(raw):
            raise ConfigError("seeds", f"the seeds repeat: {raw!r}")
        return tuple(raw)
    raise ConfigError(
        "seeds", f"expected a count N (seeds 0..N-1) or a list of integers >= 0, got {raw!r}"
    )


def document_header(
    doc: Any, source: Path, valid_keys: Sequence[str], kind: str, scenarios_hint: str
) -> tuple[str, str, tuple[Path, ...], list[str]]:
    """The keys a sweep file and a tune file share, validated: ``name`` (default: the file's
    stem), ``description``, ``scenarios`` (required; paths relative to ``source``) and ``set``.
    ``kind`` names the document in the top-level error; ``scenarios_hint`` says what a missing
    ``scenarios`` should hold.

    Raises:
      ConfigError: an unknown key, or one of these keys malformed.
    """
    if not isinstance(doc, Mapping):
        raise ConfigError("", f"expected a mapping of {kind} keys at the top level, got {doc!r}")
    for k in doc:
        if k not in valid_keys:
            raise ConfigError(str(k), f"unknown key; valid keys: {', '.join(valid_keys)}")
    name = doc.get("name", source.stem)
    if not isinstance(name, str) or not name or any(c in name for c in "/\\"):
        raise ConfigError("name", f"expected a non-empty name without '/', got {name!r}")
    description = doc.get("description") or ""
    if not isinstance(description, str):
        raise ConfigError("description", f"expected text, got {description!r}")
    if "scenarios" not in doc:
        raise ConfigError("scenarios", f"required key missing ({scenarios_hint})")
    scenarios = _scenario_paths(doc["scenarios"], source.parent)
    overrides = doc.get("set") or []
    if isinstance(overrides, str):
        overrides = [overrides]
    if not isinstance(overrides, list) or not all(
        isinstance(o, str) and "=" in o for o in overrides
    ):
        raise ConfigError("set", f"expected a list of key.path=value strings, got {overrides!r}")
    return name, description, scenarios, overrides


def sweep_from_dict(doc: Any, source: Path) -> Sweep:
    """Validates a parsed sweep document; ``source`` is the file (paths are relative to it).

    Raises:
      ConfigError: naming the key and the problem (the caller adds the file).
    """
    name, description, scenarios, overrides = document_header(
        doc, source, _SWEEP_KEYS, "sweep", "scenario files, relative to here"
    )
    sample_seed = doc.get("sample_seed", 0)
    if isinstance(sample_seed, bool) or not (isinstance(sample_seed, int) and sample_seed >= 0):
        raise ConfigError("sample_seed", f"expected an integer >= 0, got {sample_seed!r}")
    axes_raw = doc.get("axes") or {}
    if not isinstance(axes_raw, Mapping):
        raise ConfigError("axes", f"expected a mapping of key -> values, got {axes_raw!r}")
    dims: list[tuple[Axis, ...]] = []
    for key, spec in axes_raw.items():
        if key == "zip":
            groups = spec if isinstance(spec, list) else [spec]
            for i, g in enumerate(groups):
                where = "axes.zip" + (f"[{i}]" if len(groups) > 1 else "")
                dims.append(_zip(g, sample_seed, where))
        else:
            dims.append((_axis(key, spec, sample_seed),))
    seen: set[str] = set()
    for dim in dims:
        for a in dim:
            if a.key in seen:
                raise ConfigError(f"axes.{a.key}", "the axis appears twice")
            if a.key in FIXED_COLUMNS:
                raise ConfigError(f"axes.{a.key}", "the name of a fixed results column")
            seen.add(a.key)
    summary = doc.get("summary", list(DEFAULT_SUMMARY_METRICS))
    if not isinstance(summary, list) or not all(isinstance(m, str) for m in summary):
        raise ConfigError("summary", f"expected a list of metric column names, got {summary!r}")
    plot = doc.get("plot") or {}
    if not isinstance(plot, Mapping) or set(plot) - {"x", "y", "metric"}:
        raise ConfigError("plot", f"expected a mapping with x, y and/or metric, got {plot!r}")
    for k in ("x", "y"):
        if k in plot and plot[k] not in seen:
            raise ConfigError(f"plot.{k}", f"{plot[k]!r} is not an axis of this sweep")
    sweep = Sweep(
        name=name,
        description=description,
        source=source,
        scenarios=scenarios,
        set=tuple(overrides),
        dims=tuple(dims),
        seeds=_seeds(doc.get("seeds")),
        sample_seed=sample_seed,
        summary=tuple(summary),
        plot=dict(plot),
    )
    if sweep.n_runs > 10 * RANGE_MAX:
        raise ConfigError("axes", f"the sweep has {sweep.n_runs} runs, more than {10 * RANGE_MAX}")
    return sweep


def load_sweep(path: str | Path) -> Sweep:
    """Reads and validates a sweep file.

    Raises:
      ConfigError: one line, ``<file>: <key>: <problem>``.
    """
    return load_document(path, "sweep", sweep_from_dict)


def load_document(path: str | Path, kind: str, from_dict: Callable[[Any, Path], T]) -> T:
    """Reads a YAML experiment file (``kind``: sweep or tune) and validates it with
    ``from_dict(doc, resolved path)``.

    Raises:
      ConfigError: one line, ``<file>: <key>: <problem>`` (an empty file included).
    """
    from quadmj.scenario import read_yaml_file

    path = Path(path)
    source = path.name or str(path)
    doc = read_yaml_file(path)
    if doc is None:
        raise ConfigError("", f"file is empty; expected a mapping of {kind} keys", source)
    try:
        return from_dict(doc, path.resolve())
    except ConfigError as err:
        raise ConfigError(err.key, err.message, err.source or source) from None
