"""Monte-Carlo sweeps: ``python -m quadmj.sweep FILE --out DIR [--jobs N] [--ray [ADDRESS]]``.

A sweep file (``sweeps/*.yaml``, schema in ``docs/sweeps.md``) names one or more scenarios,
``--set`` overrides for every run, axes whose product gives the cells, and seeds run in every
cell::

    name: mass_noise
    scenarios: [../scenarios/noise_mocap.yaml]   # relative to the sweep file
    set: [duration=10]
    axes:
      plant.mass_scale: [0.8, 0.9, 1.0, 1.1, 1.2]          # a list of --set values
      initial.attitude[1]: {start: -0.3, stop: 0.3, num: 7} # one vector component, a linspace
      plant.motor_time_constant: {start: 0, stop: 0.04, step: 0.01}
      plant.inertia_scale: {uniform: [0.8, 1.2], n: 10}     # drawn from a seeded generator
      zip: {initial.attitude[0]: [0.1, 0.2], initial.attitude[2]: [0.3, 0.4]}  # pairwise
      form: {cases: {paper: [controller.gains={}], bounded: ["controller.gains={xy_levels: 1}"]}}
    seeds: 100                                   # 0..99 in every cell, or a list

It writes, into ``--out``: ``results.parquet`` and ``results.csv`` (one row per run),
``summary.md``, ``summary.json`` and PNG plots (per cell: success rate with a Wilson 95 %
interval, each metric's median, p5 and p95), and ``journal.jsonl``, the append-only record of
finished runs that makes a killed sweep resumable: rerun the same command and the runs already in
the journal are skipped (each run is keyed by a hash of its fully resolved scenario, seed included).

The executors (a local pool of persistent worker processes, or Ray tasks) give the same table row
for row and value for value; only the timing columns (:data:`TIMING_COLUMNS`) differ.

Exit codes: 0 when the sweep ran (failing runs are results), 2 on bad input (one line on stderr
naming the file, the key and the problem), 3 when a worker failed, 130/143 when interrupted (the
journal keeps what finished).
"""

from __future__ import annotations

import argparse
import datetime as _dt
import hashlib
import itertools
import json
import math
import os
import re
import shlex
import signal
import sys
import time
import zlib
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from quadmj import __version__, _cli
from quadmj.errors import ConfigError
from quadmj.outputs import process_tag, remove_stale_temporaries

JOURNAL_FORMAT = 1
"""Bumped when a journal record changes meaning (part of every run's key)."""

TIMING_COLUMNS: tuple[str, ...] = (
    "wall_s",
    "startup_s",
    "realtime_factor",
    "controller_step_us_mean",
    "controller_step_us_p99",
)
"""Columns that measure the machine, not the run: they differ between executors and repeats."""

FIXED_COLUMNS: tuple[str, ...] = (
    "run_id",
    "scenario",
    "seed",
    "status",
    "passed",
    "termination",
    "message",
    "wall_s",
    "startup_s",
    "recording",
)
"""Columns of every results table besides the axes and the metrics."""

RANGE_MAX = 100_000
"""The most values one axis may expand to."""

DEFAULT_SUMMARY_METRICS: tuple[str, ...] = (
    "position_error_max_m",
    "position_error_rms_m",
    "position_error_final_m",
    "rotor_saturation_fraction",
)
WILSON_Z = 1.959963984540054  # the 97.5 % quantile of the standard normal: a 95 % interval
RECORD_MODES = ("none", "failures", "all")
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


# ----------------------------------------------------------------------------------------------
# The sweep file
# ----------------------------------------------------------------------------------------------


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


def sweep_from_dict(doc: Any, source: Path) -> Sweep:
    """Validates a parsed sweep document; ``source`` is the file (paths are relative to it).

    Raises:
      ConfigError: naming the key and the problem (the caller adds the file).
    """
    if not isinstance(doc, Mapping):
        raise ConfigError("", f"expected a mapping of sweep keys at the top level, got {doc!r}")
    for k in doc:
        if k not in _SWEEP_KEYS:
            raise ConfigError(str(k), f"unknown key; valid keys: {', '.join(_SWEEP_KEYS)}")
    name = doc.get("name", source.stem)
    if not isinstance(name, str) or not name or any(c in name for c in "/\\"):
        raise ConfigError("name", f"expected a non-empty name without '/', got {name!r}")
    description = doc.get("description") or ""
    if not isinstance(description, str):
        raise ConfigError("description", f"expected text, got {description!r}")
    if "scenarios" not in doc:
        raise ConfigError("scenarios", "required key missing (scenario files, relative to here)")
    scenarios = _scenario_paths(doc["scenarios"], source.parent)
    overrides = doc.get("set") or []
    if isinstance(overrides, str):
        overrides = [overrides]
    if not isinstance(overrides, list) or not all(
        isinstance(o, str) and "=" in o for o in overrides
    ):
        raise ConfigError("set", f"expected a list of key.path=value strings, got {overrides!r}")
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
    from quadmj.scenario import read_yaml_file

    path = Path(path)
    source = path.name or str(path)
    doc = read_yaml_file(path)
    if doc is None:
        raise ConfigError("", "file is empty; expected a mapping of sweep keys", source)
    try:
        return sweep_from_dict(doc, path.resolve())
    except ConfigError as err:
        raise ConfigError(err.key, err.message, err.source or source) from None


# ----------------------------------------------------------------------------------------------
# Planning: every run, resolved and keyed
# ----------------------------------------------------------------------------------------------


@dataclass
class RunSpec:
    """One run of a sweep.

    Attributes:
      index: position in the sweep (the row order of the results).
      key: sha256 of the fully resolved scenario (seed included) and the journal format: the
        identity of a run for resuming.
      file: the scenario file; overrides: every ``--set`` string applied, in order.
      axes: column name -> label of this run's point.
      scenario: the resolved scenario (None when ``refused`` says why it is not valid).
    """

    index: int
    key: str
    file: Path
    overrides: tuple[str, ...]
    axes: dict[str, Any]
    scenario: Any = None
    refused: str | None = None

    @property
    def run_id(self) -> str:
        return self.key[:16]


def run_key(scenario_dict: Mapping[str, Any]) -> str:
    """The key of a run: a hash of its resolved scenario (seed included)."""
    blob = json.dumps(
        {"format": JOURNAL_FORMAT, "quadmj": __version__, "scenario": scenario_dict},
        sort_keys=True,
        separators=(",", ":"),
    )
    return hashlib.sha256(blob.encode()).hexdigest()


@dataclass
class _ScenarioFile:
    path: Path
    doc: Any
    source: str


def _read_scenario(path: Path) -> _ScenarioFile:
    from quadmj.scenario import read_yaml_file

    doc = read_yaml_file(path)
    if doc is None:
        raise ConfigError("", "file is empty; expected a mapping of scenario keys", path.name)
    return _ScenarioFile(path, doc, path.name)


def _load(sf: _ScenarioFile, overrides: Sequence[str]):
    from quadmj.scenario import load_scenario_dict

    return load_scenario_dict(sf.doc, sf.source, sf.path.parent, overrides)


def plan_runs(
    cases: Iterable[tuple[Path, Sequence[str], Mapping[str, Any]]],
    *,
    invalid: str = "error",
    blame: Callable[[ConfigError, Mapping[str, Any]], ConfigError] | None = None,
) -> list[RunSpec]:
    """Resolves and keys runs given as (scenario file, overrides, axis labels).

    Args:
      cases: the runs, in order.
      invalid: ``"error"``: a run whose scenario does not validate raises ConfigError;
        ``"refuse"``: it becomes a refused run (not executed; the bench's refused cells).
      blame: maps a scenario error of a run to the error reported (e.g. naming the sweep axis).
    """
    files: dict[Path, _ScenarioFile] = {}
    out: list[RunSpec] = []
    for index, (path, overrides, labels) in enumerate(cases):
        sf = files.get(path)
        if sf is None:
            sf = files[path] = _read_scenario(path)
            _load(sf, ())  # the scenario as written must be valid: bad input, not a result
        ov = tuple(overrides)
        try:
            scenario = _load(sf, ov)
        except ConfigError as err:
            if invalid == "error":
                raise (blame(err, labels) if blame else err) from None
            reason = f"{err.key}: {err.message}" if err.key else err.message
            blob = json.dumps([JOURNAL_FORMAT, str(path), ov, reason])
            key = hashlib.sha256(blob.encode()).hexdigest()
            out.append(RunSpec(index, key, path, ov, dict(labels), None, " ".join(reason.split())))
            continue
        out.append(RunSpec(index, run_key(scenario.to_dict()), path, ov, dict(labels), scenario))
    return out


def plan(sweep: Sweep, *, invalid: str = "error") -> list[RunSpec]:
    """Every run of a sweep, scenario-major, then the axes in file order, then the seeds.

    ``invalid="refuse"`` turns a point whose scenario does not validate into a refused run
    (see :func:`plan_runs`) instead of an error.

    Raises:
      ConfigError: a scenario is invalid as written (named by the scenario file), with the
        sweep's ``set`` (``<sweep>: set: ...``) or at some axis point (``<sweep>: axes.<key>``).
    """
    src = sweep.source.name
    points = list(itertools.product(*[range(len(dim[0])) for dim in sweep.dims]))
    axes_of: dict[str, Axis] = {a.key: a for a in sweep.axes}

    def cases() -> Iterable[tuple[Path, list[str], dict[str, Any]]]:
        for path in sweep.scenarios:
            sf = _read_scenario(path)
            try:
                _load(sf, sweep.set)
            except ConfigError as err:
                if err.source == "--set":
                    msg = f"{err.key}: {err.message} (in {path.name})"
                    raise ConfigError("set", msg, src) from None
                raise
            for point in points:
                labels: dict[str, Any] = {}
                ov = list(sweep.set)
                for dim, k in zip(sweep.dims, point, strict=True):
                    for axis in dim:
                        labels[axis.key] = axis.labels[k]
                        ov.extend(axis.overrides[k])
                ov.extend(sweep.per_scenario.get(path, ()))
                for seed in sweep.seeds if sweep.seeds is not None else (None,):
                    yield path, [*ov, f"seed={seed}"] if seed is not None else ov, labels

    def blame(err: ConfigError, labels: Mapping[str, Any]) -> ConfigError:
        key = err.key or ""
        for name, axis in axes_of.items():
            ov_keys = {o.partition("=")[0] for ovs in axis.overrides for o in ovs}
            ov_keys = {k.split("[")[0] for k in ov_keys}
            if any(key == k or key.startswith((k + ".", k + "[")) for k in ov_keys):
                return ConfigError(
                    f"axes.{name}",
                    f"value {labels.get(name)!r}: {key}: {err.message}",
                    src,
                )
        point = ", ".join(f"{k}={_fmt(v)}" for k, v in labels.items())
        return ConfigError("axes", f"at {point}: {key}: {err.message}", src)

    return plan_runs(cases(), invalid=invalid, blame=blame)


# ----------------------------------------------------------------------------------------------
# Executing one run (in a worker)
# ----------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Task:
    """What a worker needs to do one run (picklable; the scenario travels as its document)."""

    index: int
    key: str
    doc: Any
    source: str
    base_dir: str
    overrides: tuple[str, ...]
    record: str = "none"
    record_dir: str | None = None
    series: bool = False


_MODELS: dict[Any, Any] = {}  # compiled models of this worker process, reused across runs


def _worker_init() -> None:
    """Pool initializer: import once, and leave Ctrl-C to the parent (it stops the pool)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    import quadmj.simulate  # noqa: F401  (the expensive import, done once per worker)


def execute(task: Task) -> dict[str, Any]:
    """Runs one task; returns its record (a plain JSON-able dict, see :func:`_record`)."""
    from quadmj.errors import InitialStateError
    from quadmj.plant import ModelError
    from quadmj.scenario import load_scenario_dict
    from quadmj.simulate import run

    t0 = time.perf_counter()
    rec: dict[str, Any] = {"key": task.key, "status": "refused", "passed": False}
    rpath: Path | None = None
    tmp: Path | None = None
    try:
        scenario = load_scenario_dict(task.doc, task.source, Path(task.base_dir), task.overrides)
        if task.record != "none":
            assert task.record_dir is not None
            rdir = Path(task.record_dir)
            rdir.mkdir(parents=True, exist_ok=True)
            rpath = rdir / f"{scenario.name}-{task.key[:16]}.rrd"
            tmp = rdir / f".{rpath.name}.{process_tag()}.tmp"
        result = run(
            scenario, progress=False, models=_MODELS, keep_episode=task.series, recording=tmp
        )
    except Exception as exc:
        if tmp is not None:
            tmp.unlink(missing_ok=True)
        if not isinstance(exc, ConfigError | InitialStateError | ModelError):
            # a bug (e.g. an exception in a controller): a result of status "error", retried
            # on resume; the sweep exits 3
            rec["status"] = "error"
            message = f"error: {type(exc).__name__}: {' '.join(str(exc).split())}"
        else:
            reason = exc.message if isinstance(exc, ConfigError) else str(exc)
            if isinstance(exc, ConfigError) and exc.key:
                reason = f"{exc.key}: {reason}"
            message = f"refused: {' '.join(reason.split())}"
        rec.update(
            termination=None,
            message=message,
            metrics={},
            violations=[],
            wall_s=time.perf_counter() - t0,
            startup_s=None,
            recording=None,
        )
        return rec
    rec.update(
        status="pass" if result.passed else "fail",
        passed=result.passed,
        termination=result.termination.value,
        message=result.message,
        metrics=result.metrics,
        violations=result.violations,
        wall_s=result.wall_s,
        startup_s=result.startup_s,
        recording=None,
    )
    if tmp is not None and rpath is not None:
        if task.record == "all" or not result.passed:
            os.replace(tmp, rpath)
            rec["recording"] = str(rpath)
        else:
            tmp.unlink(missing_ok=True)
    if task.series:
        from quadmj.bench import _series

        rec["series"] = _series(result)
    rec["wall_s"] = time.perf_counter() - t0
    return rec


# ----------------------------------------------------------------------------------------------
# Executors
# ----------------------------------------------------------------------------------------------


def _serial(tasks: Sequence[Task], jobs: int, on_record: Callable[[dict[str, Any]], None]) -> None:
    for t in tasks:
        on_record(execute(t))


def _local_pool(
    tasks: Sequence[Task], jobs: int, on_record: Callable[[dict[str, Any]], None]
) -> None:
    import multiprocessing as mp

    # spawn: a clean interpreter per worker (no inherited threads or MuJoCo state); each worker
    # then lives for the whole sweep and keeps its compiled models.
    with mp.get_context("spawn").Pool(min(jobs, len(tasks)), initializer=_worker_init) as pool:
        for rec in pool.imap_unordered(execute, tasks, chunksize=1):
            on_record(rec)


def _ray_executor(address: str | None) -> Callable[..., None]:
    def run_on_ray(
        tasks: Sequence[Task], jobs: int, on_record: Callable[[dict[str, Any]], None]
    ) -> None:
        try:
            import ray
        except ImportError:
            raise ConfigError("--ray", "ray is not installed: pip install 'quadmj[ray]'") from None
        started = not ray.is_initialized()
        if started:
            if address:
                ray.init(address=address, log_to_driver=False)
            else:
                ray.init(num_cpus=jobs, include_dashboard=False, log_to_driver=False)
        try:
            remote = ray.remote(num_cpus=1, max_retries=0)(execute)
            pending = [remote.remote(t) for t in tasks]
            while pending:
                done, pending = ray.wait(pending, num_returns=1)
                for ref in done:
                    on_record(ray.get(ref))
        finally:
            if started:
                ray.shutdown()

    return run_on_ray


# ----------------------------------------------------------------------------------------------
# The journal: append-only, one JSON line per finished run
# ----------------------------------------------------------------------------------------------


_RECORD_FIELDS: Mapping[str, tuple[type, ...]] = {
    "key": (str,),
    "status": (str,),
    "passed": (bool,),
    "termination": (str, type(None)),
    "message": (str,),
    "metrics": (dict,),
    "violations": (list,),
    "wall_s": (int, float),
    "startup_s": (int, float, type(None)),
}


def _valid_record(rec: Any) -> bool:
    """A journal record has every field a row needs, of the right type (else it is re-run)."""
    return isinstance(rec, dict) and all(
        isinstance(rec.get(k, _MISSING), types) for k, types in _RECORD_FIELDS.items()
    )


_MISSING = object()


class Journal:
    """``DIR/journal.jsonl``: one line ``{"key": ..., "record": {...}}`` per finished run.

    Lines are written whole and flushed after every run (a killed process loses nothing that
    returned) and fsynced at least every second; on opening, a line that does not parse (a write
    cut short) is dropped and the file rewritten without it, atomically.
    """

    SYNC_S = 1.0

    def __init__(self, path: Path):
        self.path = path
        self.records: dict[str, dict[str, Any]] = {}
        good: list[str] = []
        dirty = False
        if path.exists():
            raw = path.read_bytes()
            for line in raw.split(b"\n"):
                if not line.strip():
                    continue
                try:
                    item = json.loads(line)
                    key, rec = item["key"], item["record"]
                    if not isinstance(key, str) or not _valid_record(rec):
                        raise ValueError
                except (ValueError, KeyError, TypeError):
                    dirty = True
                    continue
                self.records[key] = rec
                good.append(line.decode())
            if raw and not raw.endswith(b"\n"):
                dirty = True
        if dirty:
            tmp = path.with_name(path.name + ".tmp")
            tmp.write_text("".join(g + "\n" for g in good), encoding="utf-8")
            os.replace(tmp, path)
        path.parent.mkdir(parents=True, exist_ok=True)
        self._fh = open(path, "a", encoding="utf-8")  # noqa: SIM115 (closed in close())
        self._synced = time.monotonic()

    def append(self, key: str, record: Mapping[str, Any]) -> None:
        self.records[key] = dict(record)
        self._fh.write(json.dumps({"key": key, "record": record}, allow_nan=True) + "\n")
        self._fh.flush()
        if time.monotonic() - self._synced > self.SYNC_S:
            os.fsync(self._fh.fileno())
            self._synced = time.monotonic()

    def close(self) -> None:
        if not self._fh.closed:
            self._fh.flush()
            os.fsync(self._fh.fileno())
            self._fh.close()


def execute_runs(
    runs: Sequence[RunSpec],
    out: Path | None,
    *,
    jobs: int = 1,
    ray: str | bool | None = None,
    record: str = "none",
    series: bool = False,
    progress: bool | None = None,
    desc: str = "runs",
    log: Callable[[RunSpec, dict[str, Any]], None] | None = None,
) -> list[dict[str, Any]]:
    """Runs (or resumes) the runs; returns one record per run, in run order.

    Args:
      runs: from :func:`plan` or :func:`plan_runs`.
      out: the sweep's directory: its journal is read (finished runs are skipped) and appended
        to; None keeps no journal (nothing is resumable).
      jobs: worker processes (1: in this process); with ``ray``, the CPUs of a local Ray.
      ray: None/False: the local executor; True or "": a local Ray instance; an address: that
        Ray cluster.
      record: ``none``, ``failures`` or ``all``: which runs write a ``.rrd`` into ``out/runs``.
      series: also keep the downsampled position-error series per run (the bench's plot).
      progress: a tqdm bar over runs (None: when stderr is a terminal).
      log: called in the parent with each finished run and its record (e.g. a progress line).
    """
    if record not in RECORD_MODES:
        raise ConfigError("--record", f"expected one of {', '.join(RECORD_MODES)}, got {record!r}")
    journal = Journal(out / "journal.jsonl") if out is not None else None
    done: dict[str, dict[str, Any]] = {
        k: v for k, v in (journal.records.items() if journal else ()) if v["status"] != "error"
    }
    by_key: dict[str, list[RunSpec]] = {}
    for r in runs:
        by_key.setdefault(r.key, []).append(r)
    docs: dict[Path, _ScenarioFile] = {}
    tasks: list[Task] = []
    for key, group in by_key.items():
        r = group[0]
        if key in done:
            continue
        if r.refused is not None:
            rec = {
                "key": key,
                "status": "refused",
                "passed": False,
                "termination": None,
                "message": f"refused: {r.refused}",
                "metrics": {},
                "violations": [],
                "wall_s": 0.0,
                "startup_s": None,
                "recording": None,
            }
            done[key] = rec
            if journal:
                journal.append(key, rec)
            continue
        sf = docs.get(r.file) or docs.setdefault(r.file, _read_scenario(r.file))
        tasks.append(
            Task(
                r.index,
                key,
                sf.doc,
                sf.source,
                str(sf.path.parent),
                r.overrides,
                record,
                str(out / "runs") if out is not None else None,
                series,
            )
        )
    if record != "none" and out is None:
        raise ConfigError("--record", "recordings need an output directory")
    if ray is not None and ray is not False:
        executor = _ray_executor(ray if isinstance(ray, str) and ray else None)
    elif jobs <= 1 or len(tasks) <= 1:
        executor = _serial
    else:
        executor = _local_pool
    bar = None
    if tasks:
        from tqdm import tqdm

        bar = tqdm(
            total=len(tasks),
            desc=desc,
            unit="run",
            # no bar without a stderr (started with 2>&-: sys.stderr is None), else as asked
            disable=(
                sys.stderr is None
                or ((not sys.stderr.isatty()) if progress is None else not progress)
            ),
            file=sys.stderr,
            dynamic_ncols=True,
        )

    def on_record(rec: dict[str, Any]) -> None:
        done[rec["key"]] = rec
        if journal:
            journal.append(rec["key"], rec)
        if bar is not None:
            bar.update(1)
        if log is not None:
            for r in by_key[rec["key"]]:
                log(r, rec)

    try:
        if tasks:
            executor(tasks, jobs, on_record)
    finally:
        if bar is not None:
            bar.close()
        if journal:
            journal.close()
    return [done[r.key] for r in runs]


# ----------------------------------------------------------------------------------------------
# The results table
# ----------------------------------------------------------------------------------------------

_COMPONENTS = {"_xyz": ("_x", "_y", "_z"), "_rpy": ("_roll", "_pitch", "_yaw")}


def metric_columns(name: str, value: Any) -> list[tuple[str, Any]]:
    """A metric as (column, value) pairs: a vector metric gives one column per component.

    ``position_error_max_m_xyz`` -> ``position_error_max_m_x``, ``_y``, ``_z``;
    ``attitude_error_max_rad_rpy`` -> ``..._rad_roll``, ``_pitch``, ``_yaw``; other vectors
    get ``_0``, ``_1``, ...
    """
    if not isinstance(value, list | tuple):
        return [(name, value)]
    for suffix, parts in _COMPONENTS.items():
        if name.endswith(suffix) and len(value) == len(parts):
            stem = name[: -len(suffix)]
            return [(stem + p, v) for p, v in zip(parts, value, strict=True)]
    return [(f"{name}_{i}", v) for i, v in enumerate(value)]


def table_rows(runs: Sequence[RunSpec], records: Sequence[Mapping[str, Any]]) -> list[dict]:
    """One flat row per run: run_id, scenario, the axes, seed, status, ..., every metric."""
    rows = []
    for r, rec in zip(runs, records, strict=True):
        row: dict[str, Any] = {
            "run_id": r.run_id,
            "scenario": r.scenario.name if r.scenario is not None else r.file.stem,
        }
        row.update(r.axes)
        row.update(
            {
                "seed": r.scenario.seed if r.scenario is not None else None,
                "status": rec["status"],
                "passed": bool(rec["passed"]),
                "termination": rec["termination"],
                "message": rec["message"],
                "wall_s": rec["wall_s"],
                "startup_s": rec["startup_s"],
                "recording": rec.get("recording"),
            }
        )
        for name, value in rec["metrics"].items():
            row.update(metric_columns(name, value))
        rows.append(row)
    return rows


def _column(values: list[Any]):
    import pyarrow as pa

    present = [v for v in values if v is not None]
    if present and all(isinstance(v, bool) for v in present):
        return pa.array(values, type=pa.bool_())
    if present and all(isinstance(v, int) and not isinstance(v, bool) for v in present):
        return pa.array(values, type=pa.int64())
    if present and all(isinstance(v, int | float) and not isinstance(v, bool) for v in present):
        return pa.array([None if v is None else float(v) for v in values], type=pa.float64())
    if not present:
        return pa.array(values, type=pa.null())
    return pa.array([None if v is None else str(v) for v in values], type=pa.string())


def to_table(rows: Sequence[Mapping[str, Any]]):
    """The rows as a pyarrow Table (columns in first-seen order, missing values null)."""
    import pyarrow as pa

    names: dict[str, None] = {}
    for row in rows:
        for k in row:
            names.setdefault(k, None)
    return pa.table({n: _column([row.get(n) for row in rows]) for n in names})


def _atomic(path: Path, write: Callable[[Path], object]) -> None:
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    write(tmp)
    os.replace(tmp, path)


def write_table(table, out: Path) -> list[Path]:
    """``results.parquet`` and ``results.csv``, each written to a temporary name and renamed."""
    import pyarrow.csv as pacsv
    import pyarrow.parquet as pq

    out.mkdir(parents=True, exist_ok=True)
    pq_path, csv_path = out / "results.parquet", out / "results.csv"
    _atomic(pq_path, lambda p: pq.write_table(table, p))
    # null columns have no CSV form: write them as empty strings
    import pyarrow as pa

    csv_table = table
    for i, f in enumerate(table.schema):
        if pa.types.is_null(f.type):
            csv_table = csv_table.set_column(i, f.name, pa.array([None] * len(table), pa.string()))
    _atomic(csv_path, lambda p: pacsv.write_csv(csv_table, p))
    return [pq_path, csv_path]


# ----------------------------------------------------------------------------------------------
# The summary
# ----------------------------------------------------------------------------------------------


def wilson(k: int, n: int, z: float = WILSON_Z) -> tuple[float, float] | None:
    """The Wilson score interval of a success rate k/n (95 % by default); None for n = 0."""
    if n <= 0:
        return None
    p = k / n
    denom = 1.0 + z * z / n
    centre = (p + z * z / (2 * n)) / denom
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / denom
    lo = 0.0 if k == 0 else max(0.0, centre - half)  # exact ends: rounding leaves 3e-18
    hi = 1.0 if k == n else min(1.0, centre + half)
    return (lo, hi)


def _percentiles(values: Sequence[float]) -> dict[str, float | int | None]:
    import numpy as np

    v = np.asarray([x for x in values if x is not None and math.isfinite(x)], dtype=float)
    if v.size == 0:
        return {"n": 0, "median": None, "p5": None, "p95": None}
    p5, med, p95 = np.percentile(v, [5, 50, 95])
    return {"n": int(v.size), "median": float(med), "p5": float(p5), "p95": float(p95)}


def summarize(rows: Sequence[Mapping[str, Any]], axis_keys: Sequence[str]) -> list[dict]:
    """Per cell (scenario x axis point, over its seeds): success rate with its Wilson 95 %
    interval, the terminations, and every numeric metric's median, p5 and p95."""
    groups: dict[tuple, list[Mapping[str, Any]]] = {}
    for row in rows:
        groups.setdefault((row["scenario"], *(row.get(k) for k in axis_keys)), []).append(row)
    skip = set(FIXED_COLUMNS) | set(axis_keys)
    cells = []
    for gk, grp in groups.items():
        n = len(grp)
        k = sum(1 for r in grp if r["passed"])
        lo_hi = wilson(k, n)
        terms: dict[str, int] = {}
        for r in grp:
            t = r["termination"] or "refused"
            terms[t] = terms.get(t, 0) + 1
        metrics: dict[str, Any] = {}
        names: dict[str, None] = {}
        for r in grp:
            for c, v in r.items():
                if c not in skip and (v is None or (_is_num(v))):
                    names.setdefault(c, None)
        for c in names:
            metrics[c] = _percentiles([float(r[c]) for r in grp if _is_num(r.get(c))])
        cells.append(
            {
                "scenario": gk[0],
                "axes": dict(zip(axis_keys, gk[1:], strict=True)),
                "runs": n,
                "passed": k,
                "success_rate": k / n,
                "wilson95": list(lo_hi) if lo_hi else None,
                "terminations": terms,
                "metrics": metrics,
            }
        )
    return cells


def _is_num(v: Any) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool)


def _fmt(v: Any, digits: int = 3) -> str:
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


def summary_markdown(
    cells: Sequence[Mapping[str, Any]],
    axis_keys: Sequence[str],
    metrics: Sequence[str],
    meta: Mapping[str, Any],
) -> str:
    """The ``summary.md`` document: header and one row per cell."""
    out = [
        f"# Sweep `{meta['name']}`",
        "",
    ]
    if meta.get("description"):
        out += [" ".join(str(meta["description"]).split()), ""]
    out += [
        f"- command: `{meta['command']}`",
        f"- date: {meta['date']}; {meta['runs']} runs ({meta['executed']} executed now,"
        f" {meta['resumed']} from the journal) in {meta['wall_s']:.1f} s with {meta['executor']}",
        f"- versions: {', '.join(f'{k} {v}' for k, v in meta['versions'].items() if v)}",
        "",
        "Success: the run completed and met every threshold of its scenario. Rate with its Wilson"
        " 95 % interval; metrics as median [p5, p95] over the cell's runs (seeds).",
        "",
    ]
    present = [m for m in metrics if any(m in c["metrics"] for c in cells)]
    head = ["scenario", *axis_keys, "runs", "success [95 % CI]", "early stops", *present]
    out.append("| " + " | ".join(head) + " |")
    n_left = 1 + len(axis_keys)
    out.append("|" + "|".join(["---"] * n_left + ["--:"] * (len(head) - n_left)) + "|")
    for c in cells:
        ci = c["wilson95"]
        rate = f"{c['success_rate']:.2f} [{ci[0]:.2f}, {ci[1]:.2f}]" if ci else "–"
        early = ", ".join(f"{t} {n}" for t, n in c["terminations"].items() if t != "completed")
        cols = [f"`{c['scenario']}`", *(_fmt(c["axes"][k]) for k in axis_keys), str(c["runs"])]
        cols += [rate, early or "–"]
        for m in present:
            s = c["metrics"].get(m)
            if not s or s["n"] == 0:
                cols.append("–")
            else:
                cols.append(f"{_fmt(s['median'])} [{_fmt(s['p5'])}, {_fmt(s['p95'])}]")
        out.append("| " + " | ".join(cols) + " |")
    return "\n".join(out) + "\n"


def _numeric_labels(labels: Sequence[Any]) -> bool:
    return all(_is_num(v) for v in labels)


def _band(
    ax: Any,
    xs: Sequence[Any],
    mid: Sequence[Any],
    lo: Sequence[Any],
    hi: Sequence[Any],
    numeric: bool,
    label: str | None = None,
    color: Any = None,
) -> Any:
    """One curve with its band: a shaded interval over a numeric axis, error bars over labels.

    Returns the curve's colour (so the next panel can reuse it)."""
    import numpy as np

    (line,) = ax.plot(xs, mid, "-o" if numeric else "o", ms=4, label=label, color=color)
    colour = line.get_color()
    if numeric:
        ax.fill_between(xs, lo, hi, color=colour, alpha=0.2)
    else:
        ax.errorbar(
            xs,
            mid,
            yerr=[np.subtract(mid, lo), np.subtract(hi, mid)],
            fmt="none",
            ecolor=colour,
            capsize=3,
        )
    return colour


def plot_summary(
    sweep: Sweep, cells: Sequence[Mapping[str, Any]], out: Path, metric: str | None = None
) -> list[Path]:
    """Plots of the summary: a heat map for two varying axes, curves for one, a scatter for a
    zipped group; panels per scenario (and per further axis). Returns the PNGs written."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    metric = metric or sweep.plot.get("metric") or (sweep.summary[0] if sweep.summary else None)
    varying = [d for d in sweep.dims if len(d[0]) > 1]
    if not varying:
        return []
    dim_of = {a.key: d for d in varying for a in d}
    chosen: list[tuple[Axis, ...]] = []
    for k in ("x", "y"):
        if k in sweep.plot and sweep.plot[k] in dim_of and dim_of[sweep.plot[k]] not in chosen:
            chosen.append(dim_of[sweep.plot[k]])
    for d in varying:
        if len(chosen) >= 2 or ("x" in sweep.plot and len(chosen) >= 1 and "y" not in sweep.plot):
            break
        if d not in chosen:
            chosen.append(d)
    if "x" in sweep.plot and "y" not in sweep.plot:
        chosen = chosen[:1]
    rest = [d for d in varying if d not in chosen]
    scenarios = list(dict.fromkeys(c["scenario"] for c in cells))

    def panel_key(c: Mapping[str, Any]) -> tuple:
        return (c["scenario"] if len(scenarios) > 1 else "", *(c["axes"][d[0].key] for d in rest))

    panels = list(dict.fromkeys(panel_key(c) for c in cells))[:12]

    def title(pk: tuple) -> str:
        bits = [pk[0]] if pk[0] else []
        bits += [f"{d[0].key}={_fmt(v)}" for d, v in zip(rest, pk[1:], strict=True)]
        return ", ".join(bits)

    def mval(c: Mapping[str, Any], q: str = "median") -> float:
        s = c["metrics"].get(metric or "")
        return np.nan if not s or s.get(q) is None else float(s[q])

    written: list[Path] = []
    scatter = (
        len(chosen) == 1
        and len(chosen[0]) >= 2
        and all(_numeric_labels(a.labels) for a in chosen[0][:2])
    )
    if len(chosen) == 2 or scatter:
        if scatter:
            ax_x, ax_y = chosen[0][0], chosen[0][1]
        else:
            ax_x, ax_y = chosen[0][0], chosen[1][0]
        fig, axes = plt.subplots(len(panels), 2, figsize=(11, 4.3 * len(panels)), squeeze=False)
        for row, pk in enumerate(panels):
            sub = [c for c in cells if panel_key(c) == pk]
            for col, (what, cmap) in enumerate((("success", "RdYlGn"), (metric, "viridis"))):
                ax = axes[row][col]
                vals = [c["success_rate"] if what == "success" else mval(c) for c in sub]
                if scatter:
                    xs = [c["axes"][ax_x.key] for c in sub]
                    ys = [c["axes"][ax_y.key] for c in sub]
                    sc = ax.scatter(xs, ys, c=vals, cmap=cmap, s=28, edgecolors="k", linewidths=0.3)
                    fig.colorbar(sc, ax=ax, shrink=0.85)
                else:
                    xl = list(ax_x.labels)
                    yl = list(ax_y.labels)
                    z = np.full((len(yl), len(xl)), np.nan)
                    for c, v in zip(sub, vals, strict=True):
                        z[yl.index(c["axes"][ax_y.key]), xl.index(c["axes"][ax_x.key])] = v
                    vmin, vmax = (0.0, 1.0) if what == "success" else (None, None)
                    im = ax.imshow(
                        np.ma.masked_invalid(z),
                        origin="lower",
                        aspect="auto",
                        cmap=cmap,
                        vmin=vmin,
                        vmax=vmax,
                    )
                    fig.colorbar(im, ax=ax, shrink=0.85)
                    step_x = max(1, len(xl) // 12)
                    step_y = max(1, len(yl) // 12)
                    ax.set_xticks(range(0, len(xl), step_x), [_fmt(v) for v in xl[::step_x]])
                    ax.set_yticks(range(0, len(yl), step_y), [_fmt(v) for v in yl[::step_y]])
                    ax.tick_params(axis="x", rotation=45)
                ax.set_xlabel(ax_x.key)
                ax.set_ylabel(ax_y.key)
                label = "success rate" if what == "success" else f"{metric} (median)"
                ax.set_title(f"{label}\n{title(pk)}".strip(), fontsize=9)
        fig.suptitle(f"sweep {sweep.name}", fontsize=11)
        fig.tight_layout()
        p = out / ("scatter.png" if scatter else "heatmap.png")
        fig.savefig(p, dpi=100)
        plt.close(fig)
        written.append(p)
        return written

    # one axis: curves, one line per panel key
    axis = chosen[0][0]
    numeric = _numeric_labels(axis.labels)
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(12, 4.5))
    for pk in panels:
        sub = [c for c in cells if panel_key(c) == pk]
        sub.sort(key=lambda c: list(axis.labels).index(c["axes"][axis.key]))
        xs = [
            c["axes"][axis.key] if numeric else list(axis.labels).index(c["axes"][axis.key])
            for c in sub
        ]
        rate = [c["success_rate"] for c in sub]
        lo = [c["wilson95"][0] for c in sub]
        hi = [c["wilson95"][1] for c in sub]
        colour = _band(a1, xs, rate, lo, hi, numeric, label=title(pk) or sweep.name)
        med = [mval(c) for c in sub]
        p5 = [mval(c, "p5") for c in sub]
        p95 = [mval(c, "p95") for c in sub]
        _band(a2, xs, med, p5, p95, numeric, color=colour)
    for a in (a1, a2):
        a.set_xlabel(axis.key)
        a.grid(True, alpha=0.3)
        if not numeric:
            a.set_xticks(range(len(axis.labels)), [_fmt(v) for v in axis.labels], rotation=30)
    a1.set_ylabel("success rate (Wilson 95 %)")
    a1.set_ylim(-0.02, 1.02)
    a2.set_ylabel(f"{metric} (median, p5-p95)")
    a1.legend(fontsize=7)
    fig.suptitle(f"sweep {sweep.name}", fontsize=11)
    fig.tight_layout()
    p = out / "curves.png"
    fig.savefig(p, dpi=100)
    plt.close(fig)
    written.append(p)
    return written


# ----------------------------------------------------------------------------------------------
# Running a sweep end to end
# ----------------------------------------------------------------------------------------------


def run_sweep(
    sweep: Sweep,
    out: Path,
    *,
    jobs: int = 1,
    ray: str | bool | None = None,
    record: str = "none",
    progress: bool | None = None,
    plots: bool = True,
    command: str = "",
) -> dict[str, Any]:
    """Plans, executes (resuming from ``out/journal.jsonl``) and writes every output.

    Returns:
      The ``summary.json`` document.
    """
    t0 = time.perf_counter()
    runs = plan(sweep)
    out.mkdir(parents=True, exist_ok=True)
    if (out / "runs").is_dir():  # recordings half-written by a killed sweep of this host
        remove_stale_temporaries(out / "runs", None)
    journal_before = Journal(out / "journal.jsonl")
    journal_before.close()
    resumed = len({r.key for r in runs} & set(journal_before.records))
    records = execute_runs(
        runs, out, jobs=jobs, ray=ray, record=record, progress=progress, desc=sweep.name
    )
    rows = table_rows(runs, records)
    table = to_table(rows)
    written = write_table(table, out)
    axis_keys = [a.key for a in sweep.axes]
    cells = summarize(rows, axis_keys)
    from quadmj.simulate import versions

    executor = (
        f"Ray ({ray if isinstance(ray, str) and ray else 'local'})"
        if ray not in (None, False)
        else f"{jobs} local job(s)"
    )
    meta = {
        "name": sweep.name,
        "description": sweep.description,
        "sweep_file": str(sweep.source),
        "command": command or f"python -m quadmj.sweep {sweep.source}",
        "date": _dt.datetime.now(_dt.UTC).strftime("%Y-%m-%d %H:%M UTC"),
        "versions": versions(),
        "runs": len(runs),
        "unique_runs": len({r.key for r in runs}),
        "executed": len({r.key for r in runs}) - resumed,
        "resumed": resumed,
        "wall_s": time.perf_counter() - t0,
        "executor": executor,
        "axes": axis_keys,
        "seeds": list(sweep.seeds) if sweep.seeds is not None else None,
        "errors": sum(1 for r in rows if r["status"] == "error"),
        "first_error": next((r["message"] for r in rows if r["status"] == "error"), None),
    }
    doc = _json_safe({"meta": meta, "cells": cells})
    js = out / "summary.json"
    _atomic(js, lambda p: p.write_text(json.dumps(doc, indent=1, allow_nan=False) + "\n"))
    md = out / "summary.md"
    text = summary_markdown(cells, axis_keys, sweep.summary, meta)
    _atomic(md, lambda p: p.write_text(text, encoding="utf-8"))
    written += [js, md]
    if plots:
        written += plot_summary(sweep, cells, out)
    doc["written"] = [str(p) for p in written]
    return doc


def _json_safe(x: Any) -> Any:
    if isinstance(x, float):
        return x if math.isfinite(x) else None
    if isinstance(x, Mapping):
        return {str(k): _json_safe(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [_json_safe(v) for v in x]
    return x


# ----------------------------------------------------------------------------------------------
# Command line
# ----------------------------------------------------------------------------------------------


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="python -m quadmj.sweep",
        description=(
            "Run a sweep file (scenarios x axes x seeds) and write results.parquet/.csv, a "
            "summary (Markdown, JSON) and plots. A killed sweep resumes when rerun."
        ),
    )
    p.add_argument(
        "file",
        type=Path,
        help="the sweep YAML file (see docs/sweeps.md), or the name of a sweep bundled with "
        "quadmj (e.g. smoke; an unknown name lists them)",
    )
    p.add_argument(
        "--out",
        type=Path,
        required=True,
        help="output directory; rerunning with the same directory resumes (finished runs are "
        "kept in DIR/journal.jsonl)",
    )
    p.add_argument(
        "--jobs",
        type=int,
        default=os.cpu_count() or 1,
        help="worker processes, each importing once and reusing compiled models "
        f"(default: the number of CPUs, {os.cpu_count()}); 1 runs in this process; with --ray, "
        "the CPUs given to a local Ray instance",
    )
    p.add_argument(
        "--ray",
        nargs="?",
        const="",
        default=None,
        metavar="ADDRESS",
        help="run the runs as Ray tasks: on a local Ray instance (no ADDRESS) or on the cluster "
        "at ADDRESS (e.g. ray://head:10001 or auto); needs pip install 'quadmj[ray]'",
    )
    p.add_argument(
        "--record",
        choices=RECORD_MODES,
        default="none",
        help="write a Rerun recording (.rrd) into DIR/runs/ for no run (default), the failed "
        "runs, or all runs",
    )
    p.add_argument("--no-plots", action="store_true", help="write no PNG plots")
    bar = p.add_mutually_exclusive_group()
    bar.add_argument(
        "--progress",
        dest="progress",
        action="store_true",
        default=None,
        help="show the progress bar even when stderr is not a terminal",
    )
    bar.add_argument("--no-progress", dest="progress", action="store_false", help="no progress bar")
    p.add_argument(
        "--dry-run",
        action="store_true",
        help="validate the sweep and print how many runs it has, run nothing",
    )
    p.add_argument("--version", action="version", version=f"quadmj {__version__}")
    _cli.add_debug_flag(p)
    return p


@_cli.command("quadmj.sweep")
def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    raw = list(sys.argv[1:] if argv is None else argv)
    args = _cli.parse_args(parser, raw)
    if isinstance(args, int):  # --help/--version (0) or a usage error (2, already printed)
        return args
    previous = signal.getsignal(signal.SIGTERM)
    signal.signal(signal.SIGTERM, _on_sigterm)
    try:
        if args.jobs < 1:
            raise ConfigError("--jobs", f"expected a positive integer, got {args.jobs}")
        from quadmj.resources import resolve_sweep_target

        sweep = load_sweep(resolve_sweep_target(args.file))  # a path, else a bundled sweep
        if not args.dry_run:
            from quadmj.preflight import check_output_dir

            check_output_dir(args.out)
        if args.dry_run:
            runs = plan(sweep)
            print(
                f"{sweep.name}: {len(sweep.scenarios)} scenario(s) x "
                f"{sweep.n_cells // len(sweep.scenarios)} point(s) x "
                f"{len(sweep.seeds) if sweep.seeds else 1} seed(s) = {len(runs)} runs "
                f"({len({r.key for r in runs})} distinct)"
            )
            return 0
        doc = run_sweep(
            sweep,
            args.out,
            jobs=args.jobs,
            ray=args.ray,
            record=args.record,
            progress=args.progress,
            plots=not args.no_plots,
            command=shlex.join(["python", "-m", "quadmj.sweep", *raw]),
        )
    except ConfigError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(
            f"interrupted: finished runs are kept in {args.out}/journal.jsonl; rerun the same "
            "command to resume",
            file=sys.stderr,
        )
        return 130
    except _Terminated:
        print(
            f"terminated: finished runs are kept in {args.out}/journal.jsonl; rerun the same "
            "command to resume",
            file=sys.stderr,
        )
        return 143
    finally:
        signal.signal(signal.SIGTERM, previous)
    m = doc["meta"]
    n_pass = sum(c["passed"] for c in doc["cells"])
    print(
        f"{m['name']}: {m['runs']} runs ({m['executed']} run now, {m['resumed']} resumed), "
        f"{n_pass} passed, {len(doc['cells'])} cells; {m['wall_s']:.1f} s; wrote "
        f"{', '.join(doc['written'])}"
    )
    if m["errors"]:
        print(
            f"error: {m['errors']} run(s) raised an exception (status 'error' in the results, "
            f"e.g. {m['first_error']}); a rerun retries them",
            file=sys.stderr,
        )
        return 3
    return 0


class _Terminated(BaseException):  # not an Exception: a run's `except Exception` must not eat it
    """SIGTERM arrived: unwind (the pool is terminated, the journal closed), then exit 143."""


def _on_sigterm(signum: int, frame: Any) -> None:
    raise _Terminated()


if __name__ == "__main__":
    raise SystemExit(main())
