"""Gain tuning: ``python -m quadmj.tune FILE --out DIR [--jobs N | --ray [ADDRESS]] [--trials N]``.

A tune file (``tunes/*.yaml``, schema in ``docs/tuning.md``) names a controller, a training set
(scenarios x seeds), the gains to search and an objective; Optuna proposes gains in fixed
batches, the batch's runs go to the experiment engine's executors (serial, the persistent local
pool, Ray) with its journal, and the best gains are then judged against the defaults on test
seeds the optimiser never saw::

    name: paper_turbulent
    controller: hierarchical_blf
    scenarios: [../scenarios/circle_brisk.yaml, ../scenarios/turbulence.yaml]
    set: [duration=8]
    seeds: 4                          # training seeds 0..3 per scenario
    search:
      kp: {low: 40.0, high: 640.0, log: true}   # a vector gain, broadcast to every component
      kd[2]: {low: 5.0, high: 80.0, log: true}  # one component of a vector gain
      xy_levels: [false, true]                  # a choice
    objective: {metric: position_error_rms_m, aggregate: mean}
    trials: 64
    batch: 8
    sampler: tpe                      # tpe | cmaes | random | nsga2
    seed: 0
    test_seeds: 20                    # seeds TEST_SEED_OFFSET + 0..19, evaluation only

The protocol, and why the table is the same for any executor and after a kill:

* Trial 0 is the controller's defaults (the gains the training scenarios resolve with the
  file's ``controller`` and ``set``): tuning never reports worse than them on its own objective.
* Each batch is asked of the sampler as a whole, evaluated on the executor, then told in trial
  order; a run's record does not depend on the executor, so neither does any told value.
* Every finished run is in ``DIR/journal.jsonl`` (the engine's journal). A restarted tune
  (after SIGKILL, anywhere) rebuilds the study by asking the same batches of a sampler seeded
  the same way: the runs found in the journal are not run again, so the study, the trials and
  the outputs are the ones an uninterrupted tune writes.
* A run that ends early, is refused or raises gets a penalty (:func:`run_value`), never NaN.

The seam for a different evaluation (a synthetic objective in the tests, a batched simulator)
is the engine's: :func:`run_tune` takes an executor, and an executor takes a group runner.
"""

from __future__ import annotations

import math
import re
import time
import warnings
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, cast

from quadmj.errors import ConfigError
from quadmj.experiments.spec import _seeds, _yaml_value, document_header, load_document

if TYPE_CHECKING:
    import optuna

    from quadmj.controllers.base import Controller
    from quadmj.experiments.executors import Executor
    from quadmj.experiments.plan import RunSpec

TEST_SEED_OFFSET = 1_000_000
"""Test seed i is TEST_SEED_OFFSET + i: disjoint from any training seed below it."""

SAMPLERS = ("tpe", "cmaes", "random", "nsga2")
AGGREGATES = ("mean", "median", "p95", "cvar")
DIRECTIONS = ("minimize", "maximize")
DEFAULT_PENALTY = 10.0
DEFAULT_CVAR_ALPHA = 0.2
TRIALS_MAX = 100_000

MACHINE_METRICS = frozenset(
    {"wall_s", "realtime_factor", "controller_step_us_mean", "controller_step_us_p99"}
)
"""Metrics of the machine, not of the run: the objective would differ between repeats."""

_TUNE_KEYS = (
    "name",
    "description",
    "controller",
    "vehicle",
    "scenarios",
    "set",
    "seeds",
    "search",
    "objective",
    "trials",
    "batch",
    "sampler",
    "seed",
    "test_seeds",
)
_OBJECTIVE_KEYS = ("metric", "aggregate", "direction", "penalty", "alpha")
_PARAM = re.compile(r"([A-Za-z_]\w*)(?:\[(\d+)\])?")


# ----------------------------------------------------------------------------------------------
# The tune file
# ----------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Param:
    """One searched dimension.

    Attributes:
      name: as written in ``search`` (the Optuna parameter and the table column): ``kp``
        (a scalar gain, or a vector gain broadcast to every component), ``kp[2]`` (one
        component), ``xy_levels``.
      gain: the controller gain it sets; index: the component, or None.
      low, high, log: a continuous range (log: sampled uniformly in log space).
      choices: the values of a choice (then low/high are None).
      default: the value of trial 0 (the controller's default, as the scenarios resolve it;
        1.0 for a relative range).
      relative: the range is a factor on the default (``relative: true``): the trial's gain is
        the factor times the default, component by component (a vector keeps its shape), so
        one search describes every vehicle, whatever its derived defaults.
    """

    name: str
    gain: str
    index: int | None
    default: Any
    low: float | None = None
    high: float | None = None
    log: bool = False
    choices: tuple[Any, ...] | None = None
    relative: bool = False

    def value(self, sampled: Any, base: Any) -> Any:
        """The gain (or component) a sampled value sets; ``base`` is the default it replaces."""
        return _times(sampled, base) if self.relative else sampled

    @property
    def default_outside(self) -> bool:
        """The default (trial 0) lies outside the searched range."""
        if self.choices is not None or self.low is None or self.high is None:
            return False
        return not self.low <= self.default <= self.high

    def distribution(self) -> optuna.distributions.BaseDistribution:
        from optuna.distributions import CategoricalDistribution, FloatDistribution

        if self.choices is not None:
            return CategoricalDistribution(self.choices)
        assert self.low is not None and self.high is not None
        return FloatDistribution(self.low, self.high, log=self.log)


@dataclass(frozen=True)
class Objective:
    """One objective: a metric per run, aggregated over the training runs.

    Attributes:
      metric: a column of a run's metrics (``position_error_rms_m``, ``tilt_max_rad``, a vector
        component such as ``position_error_max_m_z``).
      aggregate: ``mean``, ``median``, ``p95`` (the value 95 % of runs do at least as well as)
        or ``cvar`` (the mean of the worst ``ceil(alpha n)`` runs).
      direction: ``minimize`` or ``maximize``.
      penalty: the scale of the penalised values (see :func:`run_value`), in the metric's unit.
    """

    metric: str
    aggregate: str = "mean"
    direction: str = "minimize"
    penalty: float = DEFAULT_PENALTY
    alpha: float = DEFAULT_CVAR_ALPHA

    @property
    def label(self) -> str:
        return f"{self.aggregate} {self.metric}"


@dataclass(frozen=True)
class TuneSpec:
    """A validated tune file (see :func:`load_tune`).

    Attributes:
      base: the overrides every run starts from: the controller's (name, gains reset to its
        defaults, its required oracle channels), the vehicle's, then the file's ``set``.
      base_gains: the gains those overrides resolve (every gain, vectors as tuples): trial 0.
    """

    name: str
    description: str
    source: Path
    controller: str
    scenarios: tuple[Path, ...]
    base: tuple[str, ...]
    base_gains: Mapping[str, Any]
    params: tuple[Param, ...]
    objectives: tuple[Objective, ...]
    seeds: tuple[int, ...]
    test_seeds: tuple[int, ...]
    trials: int = 64
    batch: int = 8
    sampler: str = "tpe"
    seed: int = 0
    scenario_names: tuple[str, ...] = ()
    durations: Mapping[str, float] = field(default_factory=dict)
    default_gains: Mapping[str, Any] | None = None
    """The controller's defaults on the tune's vehicle (its derived gains; None: the class's own
    defaults, the paper's vehicle): what ``best.yaml`` is written against."""

    @property
    def multi(self) -> bool:
        return len(self.objectives) > 1

    @property
    def defaults(self) -> dict[str, Any]:
        return {p.name: p.default for p in self.params}

    def with_trials(self, trials: int) -> TuneSpec:
        from dataclasses import replace

        return replace(self, trials=_count(trials, "--trials", TRIALS_MAX))


def _count(v: Any, key: str, hi: int, lo: int = 1) -> int:
    if isinstance(v, bool) or not isinstance(v, int) or not lo <= v <= hi:
        raise ConfigError(key, f"expected an integer in [{lo}, {hi}], got {v!r}")
    return v


def _real(v: Any, key: str) -> float:
    if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
        raise ConfigError(key, f"expected a finite number, got {v!r}")
    return float(v)


def _metric_names() -> frozenset[str]:
    """Every metric column a run can have (vector metrics by component)."""
    from quadmj.experiments.tables import metric_columns
    from quadmj.metrics import METRIC_DOCS

    names: set[str] = set()
    for name in METRIC_DOCS:
        if name.endswith(("_xyz", "_rpy")):
            names.update(c for c, _ in metric_columns(name, [0.0, 0.0, 0.0]))
        else:
            names.add(name)
    return frozenset(n for n in names if not n.startswith("uses_"))


def _objective(raw: Any, where: str) -> Objective:
    if isinstance(raw, str):
        raw = {"metric": raw}
    if not isinstance(raw, Mapping):
        raise ConfigError(where, f"expected {{metric: NAME, aggregate: ...}}, got {raw!r}")
    for k in raw:
        if k not in _OBJECTIVE_KEYS:
            raise ConfigError(f"{where}.{k}", f"unknown key; valid: {', '.join(_OBJECTIVE_KEYS)}")
    metric = raw.get("metric")
    if not isinstance(metric, str) or not metric:
        raise ConfigError(f"{where}.metric", f"expected a metric name, got {metric!r}")
    if metric in MACHINE_METRICS:
        raise ConfigError(
            f"{where}.metric",
            f"{metric} measures the machine, not the run: tuning on it would not repeat",
        )
    known = _metric_names()
    if metric not in known:
        import difflib

        near = difflib.get_close_matches(metric, sorted(known), n=3)
        hint = f"; did you mean {', '.join(near)}?" if near else " (see docs/metrics.md)"
        raise ConfigError(f"{where}.metric", f"unknown metric {metric!r}{hint}")
    aggregate = raw.get("aggregate", "mean")
    if aggregate not in AGGREGATES:
        raise ConfigError(
            f"{where}.aggregate", f"expected one of {', '.join(AGGREGATES)}, got {aggregate!r}"
        )
    direction = raw.get("direction", "minimize")
    if direction not in DIRECTIONS:
        raise ConfigError(
            f"{where}.direction", f"expected one of {', '.join(DIRECTIONS)}, got {direction!r}"
        )
    penalty = _real(raw.get("penalty", DEFAULT_PENALTY), f"{where}.penalty")
    if penalty <= 0:
        raise ConfigError(f"{where}.penalty", f"expected a number > 0, got {penalty!r}")
    alpha = _real(raw.get("alpha", DEFAULT_CVAR_ALPHA), f"{where}.alpha")
    if not 0 < alpha <= 1:
        raise ConfigError(f"{where}.alpha", f"expected a number in (0, 1], got {alpha!r}")
    if "alpha" in raw and aggregate != "cvar":
        raise ConfigError(f"{where}.alpha", "only the cvar aggregate takes alpha")
    return Objective(metric, aggregate, direction, penalty, alpha)


def _times(factor: float, base: Any) -> Any:
    """A relative range's gain: the factor times the default (each component of a vector)."""
    return [factor * b for b in base] if isinstance(base, tuple) else factor * base


def _param(name: Any, spec: Any, cls: type[Controller], base_gains: Mapping[str, Any]) -> Param:
    where = f"search.{name}"
    m = _PARAM.fullmatch(name) if isinstance(name, str) else None
    if m is None:
        raise ConfigError(where, "expected a gain name, or a vector gain's component (kp[2])")
    gain, index = m.group(1), (int(m.group(2)) if m.group(2) is not None else None)
    if gain not in cls.GAINS:
        raise ConfigError(
            where,
            f"unknown gain of controller {cls.name!r}; its gains: {', '.join(sorted(cls.GAINS))}",
        )
    base = base_gains[gain]
    relative = isinstance(spec, Mapping) and spec.get("relative", False) is True
    if isinstance(spec, Mapping) and not isinstance(spec.get("relative", False), bool):
        raise ConfigError(f"{where}.relative", f"expected true or false, got {spec['relative']!r}")
    if index is not None:
        if not isinstance(base, tuple):
            raise ConfigError(where, f"{gain} is not a vector gain: search it as {gain}")
        if index >= len(base):
            raise ConfigError(where, f"{gain} has {len(base)} components, so [{index}] is out")
        default = base[index]
    elif isinstance(base, tuple) and not relative:
        if len(set(base)) != 1:
            comps = ", ".join(f"{gain}[{i}]" for i in range(len(base)))
            raise ConfigError(
                where,
                f"the default {list(base)} is not one number for every component, so trial 0 "
                f"cannot be the default: search {comps} instead",
            )
        default = base[0]
    else:
        default = base
    scaled = default  # what a relative range multiplies (a whole vector: every component)

    def gain_value(v: Any) -> Any:
        return _times(v, base if index is None else base[index]) if relative else v

    def check_value(v: Any, key: str) -> None:
        """The value must be a gain the controller accepts (bad input now, not a refusal per
        run later)."""
        if index is None:
            trial: Any = gain_value(v)
        else:
            comps = list(base)
            comps[index] = gain_value(v)
            trial = comps
        try:
            cls.validate_gains({**_plain(base_gains), gain: trial})
        except ConfigError as err:
            raise ConfigError(key, f"{v!r} is not a valid {gain}: {err.message}") from None

    if isinstance(spec, list):
        if not spec:
            raise ConfigError(where, "expected at least one choice, got []")
        choices = []
        for i, v in enumerate(spec):
            if not (v is None or isinstance(v, bool | int | float | str)):
                raise ConfigError(f"{where}[{i}]", f"a choice is a number, bool or text: {v!r}")
            check_value(v, f"{where}[{i}]")
            choices.append(v)
        if len(set(map(repr, choices))) != len(choices):
            raise ConfigError(where, f"the choices repeat: {spec!r}")
        if not any(_same(default, c) for c in choices):
            raise ConfigError(
                where, f"the default {default!r} is not among the choices (trial 0 is it)"
            )
        default = next(c for c in choices if _same(default, c))
        return Param(name, gain, index, default, choices=tuple(choices))
    if not isinstance(spec, Mapping):
        raise ConfigError(
            where, f"expected {{low: L, high: H[, log: true]}} or a list of choices, got {spec!r}"
        )
    for k in spec:
        if k not in ("low", "high", "log", "relative"):
            raise ConfigError(
                f"{where}.{k}", "unknown key; a range has low, high, log and relative"
            )
    for k in ("low", "high"):
        if k not in spec:
            raise ConfigError(f"{where}.{k}", "required key missing")
    low, high = _real(spec["low"], f"{where}.low"), _real(spec["high"], f"{where}.high")
    log = spec.get("log", False)
    if not isinstance(log, bool):
        raise ConfigError(f"{where}.log", f"expected true or false, got {log!r}")
    if (
        isinstance(scaled, bool | str)
        or scaled is None
        or (
            isinstance(scaled, tuple)
            and any(isinstance(c, bool | str) or c is None for c in scaled)
        )
    ):
        raise ConfigError(where, f"{gain} is {default!r}, not a number: give a list of choices")
    if low == high:
        raise ConfigError(where, f"empty range: low = high = {low:g}")
    if low > high:
        raise ConfigError(where, f"inverted range: low {low:g} > high {high:g}")
    if log and low <= 0:
        raise ConfigError(f"{where}.low", f"a log range must lie above zero, got low = {low:g}")
    check_value(low, f"{where}.low")
    check_value(high, f"{where}.high")
    if relative:
        default = 1.0  # trial 0: the factor 1, the defaults themselves
    if log and default <= 0:
        raise ConfigError(
            where, f"the default {default:g} cannot be trial 0 of a log range (it is not > 0)"
        )
    # a default outside the range is still trial 0 (Optuna takes an enqueued value outside its
    # distribution); the sampler proposes only inside; the report says so
    return Param(name, gain, index, float(default), low, high, log, relative=relative)


def _same(a: Any, b: Any) -> bool:
    """Equal, with a bool never equal to a number (True is not 1 here)."""
    if isinstance(a, bool) or isinstance(b, bool):
        return type(a) is type(b) and a == b
    return bool(a == b)


def _plain(gains: Mapping[str, Any]) -> dict[str, Any]:
    return {k: list(v) if isinstance(v, tuple) else v for k, v in gains.items()}


def tune_from_dict(doc: Any, source: Path) -> TuneSpec:
    """Validates a parsed tune document; ``source`` is the file (paths are relative to it).

    Loads every training scenario with the base overrides (no run): bad input shows here.

    Raises:
      ConfigError: naming the key and the problem (the caller adds the file).
    """
    from quadmj.controllers import registry
    from quadmj.experiments.plan import _load, read_scenario

    name, description, scenarios, overrides = document_header(
        doc, source, _TUNE_KEYS, "tune", "the training scenarios"
    )

    controller = doc.get("controller")
    base: list[str] = []
    if controller is not None:
        if not isinstance(controller, str) or controller not in registry.available():
            raise ConfigError(
                "controller",
                f"expected a registered controller ({', '.join(registry.available())}), "
                f"got {controller!r}",
            )
        cls = registry.get(controller)
        oracle = ", ".join(getattr(cls, "oracle_channels", ()))
        base += [
            f"controller.name={controller}",
            "controller.gains={}",
            f"controller.oracle=[{oracle}]",
        ]
    vehicle = doc.get("vehicle")
    if vehicle is not None:
        if not isinstance(vehicle, str) or not vehicle:
            raise ConfigError("vehicle", f"expected a vehicle name or file, got {vehicle!r}")
        base.append(f"plant.vehicle={_yaml_value(vehicle, 'vehicle')}")
        if not _has_vehicle_library():
            if vehicle != "paper":
                raise ConfigError(
                    "vehicle",
                    f"this quadmj has no vehicle library (no plant.vehicle): only 'paper', "
                    f"the shipped model, got {vehicle!r}",
                )
            base.pop()  # the paper's vehicle is the only one, and the default
    base += overrides

    names: list[str] = []
    durations: dict[str, float] = {}
    resolved_gains: Mapping[str, Any] | None = None
    resolved_ctl: str | None = None
    for path in scenarios:
        sf = read_scenario(path)
        _load(sf, ())  # valid as written
        try:
            sc = _load(sf, base)
        except ConfigError as err:
            if err.source == "--set":
                raise ConfigError(
                    "vehicle" if "plant.vehicle" in err.key else "set",
                    f"{err.key}: {err.message} (in {path.name})",
                ) from None
            raise
        if sc.name in durations:
            raise ConfigError("scenarios", f"two training scenarios are named {sc.name!r}")
        names.append(sc.name)
        durations[sc.name] = float(sc.duration)
        gains = dict(sc.controller.gains)
        if resolved_ctl is None:
            resolved_ctl, resolved_gains = sc.controller.name, gains
        elif sc.controller.name != resolved_ctl:
            raise ConfigError(
                "controller",
                f"the scenarios fly different controllers ({resolved_ctl}, "
                f"{sc.controller.name}): name one here",
            )
        elif gains != resolved_gains:
            diff = sorted(k for k in gains if gains[k] != resolved_gains.get(k))  # type: ignore[union-attr]
            raise ConfigError(
                "controller",
                f"the scenarios resolve different gains ({', '.join(diff)}): name the "
                "controller here (its gains start from the defaults) or set them in set",
            )
    assert resolved_ctl is not None and resolved_gains is not None
    cls = registry.get(resolved_ctl)
    default_gains: Mapping[str, Any] | None = None
    if vehicle is not None and controller is not None and base[: len(base) - len(overrides)]:
        # the vehicle's derived defaults, without the file's set: best.yaml is relative to them
        plain = _load(read_scenario(scenarios[0]), base[: len(base) - len(overrides)])
        default_gains = dict(plain.controller.gains)

    search = doc.get("search")
    if not isinstance(search, Mapping) or not search:
        raise ConfigError(
            "search", f"expected a mapping of gain -> range or choices, got {search!r}"
        )
    params = tuple(_param(k, v, cls, resolved_gains) for k, v in search.items())
    by_gain: dict[str, list[Param]] = {}
    for p in params:
        by_gain.setdefault(p.gain, []).append(p)
    for gain, ps in by_gain.items():
        if len(ps) > 1 and any(p.index is None for p in ps):
            raise ConfigError(
                f"search.{ps[-1].name}", f"{gain} is searched both whole and by component"
            )
        if len({p.index for p in ps}) != len(ps):
            raise ConfigError(f"search.{ps[-1].name}", "searched twice")

    raw_obj = doc.get("objective")
    if raw_obj is None:
        raise ConfigError("objective", "required key missing ({metric: NAME, aggregate: mean})")
    if isinstance(raw_obj, list):
        if not raw_obj:
            raise ConfigError("objective", "expected at least one objective, got []")
        objectives = tuple(_objective(o, f"objective[{i}]") for i, o in enumerate(raw_obj))
    else:
        objectives = (_objective(raw_obj, "objective"),)
    if len({(o.metric, o.aggregate) for o in objectives}) != len(objectives):
        raise ConfigError("objective", "an objective appears twice")

    trials = _count(doc.get("trials", 64), "trials", TRIALS_MAX)
    batch = _count(doc.get("batch", 8), "batch", 10_000)
    sampler = doc.get("sampler", "tpe")
    if sampler not in SAMPLERS:
        raise ConfigError("sampler", f"expected one of {', '.join(SAMPLERS)}, got {sampler!r}")
    if sampler == "cmaes" and len(objectives) > 1:
        raise ConfigError("sampler", "cmaes optimises one objective: use tpe or nsga2 for a list")
    if sampler == "cmaes" and not any(p.choices is None for p in params):
        raise ConfigError("sampler", "cmaes needs at least one numeric range in search")
    if sampler == "nsga2" and batch < 2:
        raise ConfigError("batch", "nsga2 breeds a generation per batch: expected batch >= 2")
    seed = _count(doc.get("seed", 0), "seed", 2**32 - 1, lo=0)

    train = _seeds(doc.get("seeds", 1))
    assert train is not None
    raw_test = doc.get("test_seeds", 20)
    if isinstance(raw_test, int) and not isinstance(raw_test, bool):
        _count(raw_test, "test_seeds", 100_000)
        test = tuple(TEST_SEED_OFFSET + i for i in range(raw_test))
    else:
        try:
            test = _seeds(raw_test) or ()
        except ConfigError as err:
            raise ConfigError("test_seeds", err.message) from None
    shared = sorted(set(train) & set(test))
    if shared:
        raise ConfigError(
            "test_seeds", f"seeds {shared[:5]} are also training seeds: the sets must be disjoint"
        )
    return TuneSpec(
        name=name,
        description=description,
        source=source,
        controller=resolved_ctl,
        scenarios=scenarios,
        base=tuple(base),
        base_gains=resolved_gains,
        params=params,
        objectives=objectives,
        seeds=train,
        test_seeds=test,
        trials=trials,
        batch=batch,
        sampler=sampler,
        seed=seed,
        scenario_names=tuple(names),
        durations=durations,
        default_gains=default_gains,
    )


def _has_vehicle_library() -> bool:
    """Whether the scenario schema has ``plant.vehicle`` (the vehicle library)."""
    from dataclasses import fields

    from quadmj.scenario import PlantConfig

    return any(f.name == "vehicle" for f in fields(PlantConfig))


def load_tune(path: str | Path) -> TuneSpec:
    """Reads and validates a tune file.

    Raises:
      ConfigError: one line, ``<file>: <key>: <problem>``.
    """
    return load_document(path, "tune", tune_from_dict)


# ----------------------------------------------------------------------------------------------
# Gains of a trial, and its runs
# ----------------------------------------------------------------------------------------------


def trial_gains(spec: TuneSpec, params: Mapping[str, Any]) -> dict[str, Any]:
    """The gains a trial sets: each searched gain whole (a component searched: the vector with
    its other components at their defaults)."""
    out: dict[str, Any] = {}
    for p in spec.params:
        v = params[p.name]
        base = spec.base_gains[p.gain]
        if p.index is None:
            out[p.gain] = p.value(v, base)
        else:
            vec = out.setdefault(p.gain, list(base))
            vec[p.index] = p.value(v, base[p.index])
    return out


def gain_overrides(spec: TuneSpec, params: Mapping[str, Any]) -> list[str]:
    """The ``--set`` strings of a trial's gains."""
    return [
        f"controller.gains.{g}={_yaml_value(v, f'search.{g}')}"
        for g, v in trial_gains(spec, params).items()
    ]


def gains_mapping(spec: TuneSpec, params: Mapping[str, Any]) -> dict[str, Any]:
    """The ``controller.gains`` mapping that reproduces a trial's resolved gains from the
    controller's defaults: every gain that differs from them (``set``'s and the trial's)."""
    from quadmj.controllers import registry

    cls = registry.get(spec.controller)
    given = {**_plain(spec.base_gains), **trial_gains(spec, params)}
    resolved = cls.validate_gains(given)  # a broadcast value as the vector it resolves to
    # the defaults on the tune's vehicle (derived per vehicle), else the controller's own
    defaults = cls.validate_gains(_plain(spec.default_gains or {}))
    return {k: given[k] for k in given if resolved[k] != defaults[k]}


def plan_trials(
    spec: TuneSpec,
    trials: Sequence[tuple[int, Mapping[str, Any]]],
    seeds: Sequence[int],
    phase: str,
) -> list[RunSpec]:
    """The runs of some trials (number, params): trial-major, then scenario, then seed."""
    from quadmj.experiments.plan import plan_runs

    cases = []
    for number, params in trials:
        ov = [*spec.base, *gain_overrides(spec, params)]
        for path in spec.scenarios:
            for seed in seeds:
                cases.append((path, [*ov, f"seed={seed}"], {"phase": phase, "trial": number}))
    return plan_runs(cases, invalid="refuse")


# ----------------------------------------------------------------------------------------------
# The objective: one value per run, aggregated per trial
# ----------------------------------------------------------------------------------------------


def _metric(rec: Mapping[str, Any], metric: str) -> Any:
    from quadmj.experiments.tables import metric_columns

    metrics = rec.get("metrics") or {}
    if metric in metrics:
        return metrics[metric]
    for name, value in metrics.items():
        if isinstance(value, list | tuple):
            for col, v in metric_columns(name, value):
                if col == metric:
                    return v
    return None


def run_outcome(rec: Mapping[str, Any]) -> str:
    """``completed``, ``early`` (a stop before the end), ``failed`` (refused or raised)."""
    if rec["status"] in ("refused", "error"):
        return "failed"
    return "completed" if rec["termination"] == "completed" else "early"


def run_value(rec: Mapping[str, Any], objective: Objective, duration: float) -> float:
    """One run's value of an objective's metric, penalised when there is no fair one.

    * completed: the metric (a missing or non-finite one: ``2 * penalty``);
    * ended early (fly-away, ground contact, a crossed barrier, a non-finite state) after a
      fraction ``f`` of the duration: ``penalty * (2 - f)``, between ``penalty`` and
      ``2 * penalty`` (flying longer is better);
    * refused (the gains or the initial state rejected) or raised: ``2 * penalty``.

    Signs flip for ``maximize``. The penalty must exceed any completed run's value (10 by
    default: a position error beyond the 5 m fly-away limit cannot complete).
    """
    sign = 1.0 if objective.direction == "minimize" else -1.0
    worst = sign * 2.0 * objective.penalty
    outcome = run_outcome(rec)
    if outcome == "failed":
        return worst
    if outcome == "early":
        t = _metric(rec, "simulated_time_s")
        f = min(max(float(t) / duration, 0.0), 1.0) if isinstance(t, int | float) else 0.0
        return sign * objective.penalty * (2.0 - f)
    v = _metric(rec, objective.metric)
    if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
        return worst
    return float(v)


def aggregate(values: Sequence[float], objective: Objective) -> float:
    """The objective's aggregate of per-run values (see :class:`Objective`)."""
    import numpy as np

    v = np.asarray(values, dtype=float)
    if v.size == 0:
        raise ValueError("no values to aggregate")
    bad_high = objective.direction == "minimize"
    if objective.aggregate == "mean":
        return float(v.mean())
    if objective.aggregate == "median":
        return float(np.median(v))
    if objective.aggregate == "p95":
        return float(np.percentile(v, 95 if bad_high else 5))
    k = math.ceil(objective.alpha * v.size)
    worst = np.sort(v)[::-1] if bad_high else np.sort(v)
    return float(worst[:k].mean())


@dataclass
class Evaluation:
    """A trial's (or the test set's) runs, judged.

    Attributes:
      values: per objective, the aggregate over all runs.
      per_scenario: scenario -> per objective the aggregate over its runs, the passed and
        completed fractions.
      run_values: per objective, per run (plan order) the penalised value.
      outcomes: per run: completed / early / failed; passed: per run; statuses: per run, the
        record's status (pass, fail, refused, error).
    """

    values: list[float]
    per_scenario: dict[str, dict[str, float]]
    run_values: list[list[float]]
    outcomes: list[str]
    passed: list[bool]
    statuses: list[str]


def evaluate(
    spec: TuneSpec, runs: Sequence[RunSpec], records: Sequence[Mapping[str, Any]]
) -> Evaluation:
    """Judges one trial's runs (any phase) against the spec's objectives."""
    scen_of = []
    for r in runs:
        scen_of.append(r.scenario.name if r.scenario is not None else _stem_name(spec, r.file))
    run_values = [
        [run_value(rec, o, spec.durations[s]) for rec, s in zip(records, scen_of, strict=True)]
        for o in spec.objectives
    ]
    outcomes = [run_outcome(rec) for rec in records]
    passed = [bool(rec["passed"]) for rec in records]
    per: dict[str, dict[str, float]] = {}
    for name in spec.scenario_names:
        idx = [i for i, s in enumerate(scen_of) if s == name]
        if not idx:
            continue
        row: dict[str, float] = {}
        for o, vals in zip(spec.objectives, run_values, strict=True):
            row[o.metric] = aggregate([vals[i] for i in idx], o)
        row["passed"] = sum(passed[i] for i in idx) / len(idx)
        row["completed"] = sum(outcomes[i] == "completed" for i in idx) / len(idx)
        per[name] = row
    return Evaluation(
        values=[aggregate(v, o) for v, o in zip(run_values, spec.objectives, strict=True)],
        per_scenario=per,
        run_values=run_values,
        outcomes=outcomes,
        passed=passed,
        statuses=[str(rec["status"]) for rec in records],
    )


def _stem_name(spec: TuneSpec, path: Path) -> str:
    return spec.scenario_names[list(spec.scenarios).index(path)]


# ----------------------------------------------------------------------------------------------
# The study
# ----------------------------------------------------------------------------------------------


def make_sampler(spec: TuneSpec) -> optuna.samplers.BaseSampler:
    """The spec's sampler, seeded (a fresh one replays the same proposals)."""
    import optuna

    if spec.sampler == "tpe":
        # constant liar: the trials of a batch asked before it is told count as bad guesses,
        # so one batch spreads out instead of proposing one point eight times
        return optuna.samplers.TPESampler(seed=spec.seed, constant_liar=True)
    if spec.sampler == "random":
        return optuna.samplers.RandomSampler(seed=spec.seed)
    if spec.sampler == "nsga2":
        return optuna.samplers.NSGAIISampler(population_size=spec.batch, seed=spec.seed)
    # CMA-ES starts at the centre of the box (of log space for a log range): optuna 4.9
    # deprecated x0; trial 0 still evaluates the defaults first
    return optuna.samplers.CmaEsSampler(
        seed=spec.seed, n_startup_trials=1, warn_independent_sampling=False
    )


def new_study(spec: TuneSpec, storage: Any = None) -> optuna.Study:
    """A study (in memory unless ``storage`` is given) with trial 0 (the defaults) queued."""
    import optuna

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    study = optuna.create_study(
        storage=storage,
        sampler=make_sampler(spec),
        directions=[cast(Any, o.direction) for o in spec.objectives],
        study_name=spec.name,
    )
    study.enqueue_trial(spec.defaults)
    return study


@dataclass
class TrialResult:
    number: int
    batch: int
    params: dict[str, Any]
    evaluation: Evaluation
    state: str = "COMPLETE"


@dataclass
class TuneResult:
    """What :func:`run_tune` found."""

    spec: TuneSpec
    study: Any
    storage: Any
    """The study's (in-memory) storage."""
    trials: list[TrialResult]
    best: list[int]
    """The trial numbers of the best (one) or of the Pareto front (several objectives)."""
    chosen: int
    """The trial written to best.yaml and tested: the best, or the front's best first value."""
    test: dict[str, Evaluation]
    """``defaults`` and ``tuned`` on the test seeds."""
    runs: list[Any]
    records: list[dict[str, Any]]
    executor: str
    executed: int
    wall_s: float


def _warn_once() -> Callable[[str], None]:
    import sys

    seen: set[str] = set()

    def warn(line: str) -> None:
        if line not in seen and sys.stderr is not None:
            seen.add(line)
            print(line, file=sys.stderr, flush=True)

    return warn


def run_tune(
    spec: TuneSpec,
    out: Path,
    executor: Executor,
    *,
    progress: bool | None = None,
    test: bool = True,
) -> TuneResult:
    """Tunes (resuming from ``out/journal.jsonl``), then tests defaults and the best.

    Args:
      executor: where the runs run (left open; the caller closes it).
      progress: a tqdm bar over runs (None: when stderr is a terminal).
      test: also run the test seeds (False: optimisation only).
    """
    import sys

    from tqdm import tqdm

    from quadmj.experiments.engine import execute_runs
    from quadmj.experiments.journal import Journal

    t0 = time.perf_counter()
    out.mkdir(parents=True, exist_ok=True)
    j = Journal(out / "journal.jsonl")
    known = {k for k, v in j.records.items() if v["status"] != "error"}
    j.close()
    per_trial = len(spec.scenarios) * len(spec.seeds)
    total = spec.trials * per_trial + (
        2 * len(spec.scenarios) * len(spec.test_seeds) if test else 0
    )
    bar = tqdm(
        total=total,
        desc=spec.name,
        unit="run",
        disable=(
            sys.stderr is None or ((not sys.stderr.isatty()) if progress is None else not progress)
        ),
        file=sys.stderr,
        dynamic_ncols=True,
    )
    all_runs: list[Any] = []
    all_records: list[dict[str, Any]] = []
    executed = 0
    warn = _warn_once()

    def execute(runs: Sequence[RunSpec]) -> list[dict[str, Any]]:
        nonlocal executed
        fresh = {r.key for r in runs} - known
        bar.update(len(runs) - sum(1 for r in runs if r.key in fresh))

        def log(run: RunSpec, rec: Mapping[str, Any]) -> None:
            bar.update(1)

        records = execute_runs(runs, out, executor=executor, progress=False, log=log)
        executed += len(fresh)
        known.update(fresh)
        for rec in records:
            if rec["status"] == "error":
                warn(f"warning: a run raised or was lost (penalised): {rec['message']}")
        all_runs.extend(runs)
        all_records.extend(records)
        return records

    import optuna

    storage = optuna.storages.InMemoryStorage()
    study = new_study(spec, storage)
    dists = {p.name: p.distribution() for p in spec.params}
    results: list[TrialResult] = []
    try:
        for b, first in enumerate(range(0, spec.trials, spec.batch)):
            with warnings.catch_warnings():
                # trial 0's default outside its range: Optuna warns, and takes it (documented)
                warnings.filterwarnings("ignore", message="Fixed parameter .* is out of range")
                asked = [study.ask(dists) for _ in range(min(spec.batch, spec.trials - first))]
            pairs = [(t.number, dict(t.params)) for t in asked]
            runs = plan_trials(spec, pairs, spec.seeds, "train")
            records = execute(runs)
            for i, (t, (number, params)) in enumerate(zip(asked, pairs, strict=True)):
                sl = slice(i * per_trial, (i + 1) * per_trial)
                ev = evaluate(spec, runs[sl], records[sl])
                study.tell(t, ev.values if spec.multi else ev.values[0])
                results.append(TrialResult(number, b, params, ev))
            if not spec.multi:
                bar.set_postfix_str(f"best {study.best_value:.4g}", refresh=False)
        if spec.multi:
            front = sorted(t.number for t in study.best_trials)
            sign = 1.0 if spec.objectives[0].direction == "minimize" else -1.0
            chosen = min(front, key=lambda n: (sign * results[n].evaluation.values[0], n))
        else:
            chosen = min(
                (r.number for r in results),
                key=lambda n: (
                    (1.0 if spec.objectives[0].direction == "minimize" else -1.0)
                    * results[n].evaluation.values[0],
                    n,
                ),
            )
            front = [chosen]
        tested: dict[str, Evaluation] = {}
        if test:
            pairs = [(0, results[0].params), (chosen, results[chosen].params)]
            runs = plan_trials(spec, pairs, spec.test_seeds, "test")
            records = execute(runs)
            n = len(spec.scenarios) * len(spec.test_seeds)
            tested["defaults"] = evaluate(spec, runs[:n], records[:n])
            tested["tuned"] = evaluate(spec, runs[n:], records[n:])
    finally:
        bar.close()
    return TuneResult(
        spec=spec,
        study=study,
        storage=storage,
        trials=results,
        best=front,
        chosen=chosen,
        test=tested,
        runs=all_runs,
        records=all_records,
        executor=executor.describe(),
        executed=executed,
        wall_s=time.perf_counter() - t0,
    )


# The stored tuned sets (the benchmark's *_tuned columns) live in quadmj.experiments.tuned
from quadmj.experiments.tuned import TUNED_DIR, TunedSet, tuned_sets  # noqa: E402, F401
