"""Planning: every run of a sweep resolved into a validated scenario and keyed.

:func:`plan` expands a :class:`~quadmj.experiments.spec.Sweep` (scenario-major, then the axes in
file order, then the seeds); :func:`plan_runs` resolves any list of (scenario file, overrides,
labels) given by another driver (the bench, a tuner). A run's key is a hash of its fully resolved
scenario: the identity under which the journal keeps it.
"""

from __future__ import annotations

import hashlib
import itertools
import json
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from quadmj import __version__
from quadmj.errors import ConfigError
from quadmj.experiments._format import fmt_value
from quadmj.experiments.spec import Axis, Sweep

JOURNAL_FORMAT = 1
"""Bumped when a journal record changes meaning (part of every run's key)."""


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
class ScenarioFile:
    """A scenario file read once: its parsed document, its directory, its name for errors."""

    path: Path
    doc: Any
    source: str


def read_scenario(path: Path) -> ScenarioFile:
    """Reads a scenario file (its document; validated later, with each run's overrides)."""
    from quadmj.scenario import read_yaml_file

    doc = read_yaml_file(path)
    if doc is None:
        raise ConfigError("", "file is empty; expected a mapping of scenario keys", path.name)
    return ScenarioFile(path, doc, path.name)


def _load(sf: ScenarioFile, overrides: Sequence[str]):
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
    files: dict[Path, ScenarioFile] = {}
    out: list[RunSpec] = []
    for index, (path, overrides, labels) in enumerate(cases):
        sf = files.get(path)
        if sf is None:
            sf = files[path] = read_scenario(path)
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
            sf = read_scenario(path)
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
        point = ", ".join(f"{k}={fmt_value(v)}" for k, v in labels.items())
        return ConfigError("axes", f"at {point}: {key}: {err.message}", src)

    return plan_runs(cases(), invalid=invalid, blame=blame)
