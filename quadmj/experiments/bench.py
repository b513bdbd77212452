"""The benchmark as a preset on the engine: controllers (columns) x scenarios (rows), and
optionally x vehicles.

The matrix is a sweep over a ``controller`` cases axis (:data:`COLUMNS`) on the scenarios' own
seeds (with ``vehicles``: a zipped ``plant.vehicle`` x ``controller`` group, one point per
vehicle and the columns that fly on it, :func:`vehicle_columns`), planned by
:func:`~quadmj.experiments.plan.plan` and run by :func:`~quadmj.experiments.engine.execute_runs`
(the same executors as every sweep); this module only names the columns and turns each run's
record into a matrix cell (schema in ``docs/benchmark.md``). Its tables live in
:mod:`.summary`, its plots in :mod:`.plots`, its command line in :mod:`.cli`.
"""

from __future__ import annotations

import math
import os
import platform
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from quadmj.errors import ConfigError
from quadmj.experiments.engine import execute_runs
from quadmj.experiments.executors import DEFAULT_RETRIES
from quadmj.experiments.plan import RunSpec, plan
from quadmj.experiments.spec import Axis, Sweep
from quadmj.termination import NORMAL_ENDS


@dataclass(frozen=True)
class Column:
    """A benchmark column: ``--set`` overrides applied on top of each scenario, and what it is."""

    overrides: tuple[str, ...]
    description: str
    vehicles: tuple[str, ...] | None = None
    """The bundled vehicles the column is meant for (None: any vehicle); on another one the
    bench's vehicle axis leaves it out with a note (its gains are absolute numbers)."""


COLUMNS: dict[str, Column] = {
    "paper": Column(
        ("controller.name=hierarchical_blf", "controller.gains={}", "controller.oracle=[]"),
        "hierarchical_blf, default gains for the vehicle (gains reset; the seed paper's printed"
        " gains on the paper's vehicle, time-scaled to another: quadmj.controllers.gains)",
    ),
    "paper_attitude_oracle": Column(
        ("controller.name=hierarchical_blf", "controller.gains={}", "controller.oracle=[attitude]"),
        "ablation: hierarchical_blf, default gains for the vehicle, on the TRUE attitude and the"
        " raw gyro (oracle channel 'attitude', the paper's assumption) instead of the onboard"
        " estimate",
    ),
    "paper_bounded": Column(
        (
            "controller.name=hierarchical_blf",
            "controller.gains={xy_levels: true}",
            "controller.oracle=[]",
        ),
        "hierarchical_blf, default gains for the vehicle + bounded-level x/y form (xy_levels:"
        " true)",
    ),
    "lee_oracle": Column(
        ("controller.name=lee_oracle", "controller.gains={}", "controller.oracle=[velocity]"),
        "Lee et al. SE(3) geometric control with the TRUE velocity (oracle channel), default"
        " gains for the vehicle",
    ),
    "lee_oracle_stiff": Column(
        (
            "controller.name=lee_oracle",
            "controller.gains={kx: 144, kv: 17, kR: [60, 60, 12.8], kW: [1.7, 1.7, 1.0]}",
            "controller.oracle=[velocity]",
        ),
        "lee_oracle with gains matched to the paper's position bandwidth (kx = 144 s^-2, about"
        " 12 rad/s) and a 50 rad/s attitude loop: what velocity feedback buys at equal stiffness"
        " (absolute gains for the paper's vehicle only)",
        ("paper",),
    ),
    "lee_estimated": Column(
        ("controller.name=lee_estimated", "controller.gains={}", "controller.oracle=[]"),
        "Lee et al. SE(3) geometric control, velocity from finite differences, default gains for"
        " the vehicle",
    ),
    "lee_ins": Column(
        ("controller.name=lee_ins", "controller.gains={}", "controller.oracle=[]"),
        "Lee et al. SE(3) geometric control, velocity from the onboard estimator (estimated, no"
        " oracle), default gains for the vehicle",
    ),
    "scenario": Column(
        (),
        "the scenario's own controller and gains, as written (the gains it does not set: the"
        " controller's defaults for the vehicle)",
    ),
}
"""The columns of the matrix, in order: name -> overrides and description. A new column (e.g. an
ablation) is one entry here. Every built-in column but ``lee_oracle_stiff`` flies the
controller's **default gains for the vehicle** (``controller.gains={}`` resets what a scenario
set; :mod:`quadmj.controllers.gains`: the printed gains on the paper's vehicle, time-scaled to
another). ``paper``: the seed paper's controller with those gains, on the onboard attitude
estimate like every column;
``paper_attitude_oracle``: the same on the true attitude (the estimator ablation);
``paper_bounded``: the same with the bounded-level x/y form
(CONTROL_SPEC 4.5); ``lee_oracle``: geometric SE(3) control with the true velocity (oracle);
``lee_oracle_stiff``: the oracle with gains as stiff as the paper's position loop (absolute
numbers, for the paper's vehicle only);
``lee_estimated``: the same law with a finite-difference velocity estimate; ``lee_ins``: with
the onboard estimator's velocity; ``scenario``: as written. The matrix is a sweep over this
controller axis (a ``cases`` axis, quadmj.experiments.spec)."""

_TUNED_BASE = {
    "hierarchical_blf": "paper",
    "lee_oracle": "lee_oracle",
    "lee_estimated": "lee_estimated",
    "lee_ins": "lee_ins",
}


def tuned_columns(vehicle: str = "paper") -> dict[str, Column]:
    """``<column>_tuned`` for each stored tuned set (``tunes/tuned/<vehicle>/``, made by the
    ``tunes/bench_*.yaml`` tunes: the same training set and budget for every controller; see
    docs/tuning.md)."""
    from quadmj.experiments.tuned import tuned_sets

    sets = tuned_sets(vehicle)
    order = [c for c in _TUNED_BASE if c in sets] + sorted(set(sets) - set(_TUNED_BASE))
    out: dict[str, Column] = {}
    for controller in order:
        ts = sets[controller]
        base = _TUNED_BASE.get(controller, controller)
        out[f"{base}_tuned"] = Column(
            ts.overrides,
            f"{controller} with the gains tuned for the {vehicle} vehicle by the same protocol "
            f"and budget as every *_tuned column (tunes/{ts.path.parent.parent.name}/"
            f"{vehicle}/{ts.path.name})",
        )
    return out


_STATIC_COLUMNS: tuple[str, ...] = tuple(COLUMNS)
"""The columns that are not a stored tuned set (the same on every vehicle, or vehicle-bound)."""

TUNED_COLUMNS: tuple[str, ...] = tuple(f"{base}_tuned" for base in _TUNED_BASE.values())
"""The ``*_tuned`` columns of the built-in controllers (on a vehicle, each exists when
``tunes/tuned/<vehicle>/<controller>.yaml`` is stored)."""

COLUMNS.update(tuned_columns())

CONTROLLERS: dict[str, tuple[str, ...]] = {k: c.overrides for k, c in COLUMNS.items()}
"""Column name -> ``--set`` overrides (a view of :data:`COLUMNS`)."""

DESCRIPTIONS: dict[str, str] = {k: c.description for k, c in COLUMNS.items()}
"""Column name -> description (a view of :data:`COLUMNS`)."""

ORACLE_MARK = "†"

VEHICLE_AXIS = "plant.vehicle"
"""The key of the bench's vehicle axis (a sweep's ``axes: {plant.vehicle: [...]}``); a cell of
a matrix with a vehicle axis has the vehicle's label under ``vehicle``."""


@dataclass(frozen=True)
class VehicleColumns:
    """The columns of the matrix on one vehicle (the bench's vehicle axis).

    Attributes:
      name: the vehicle's label: its bundled name, or the stem of a vehicle file.
      vehicle: what ``plant.vehicle`` is set to (the bundled name, or the file's absolute path).
      columns: column name -> ``--set`` overrides of the columns that fly on this vehicle.
      descriptions: column name -> description (a tuned set names its file).
      left_out: one note per requested column that does not fly on this vehicle, and why.
    """

    name: str
    vehicle: str
    columns: Mapping[str, tuple[str, ...]]
    descriptions: Mapping[str, str]
    left_out: tuple[str, ...]


def _vehicle_name(value: str) -> tuple[str, str]:
    """(label, ``plant.vehicle`` value) of a ``--vehicles`` entry: a bundled name or a path.

    Raises:
      ConfigError: at ``--vehicles``: an unknown name (listing the bundled ones) or no such file.
    """
    from quadmj.resources import bundled_vehicles, resolve_vehicle

    path = resolve_vehicle(value, Path.cwd(), "--vehicles")
    if value in bundled_vehicles():
        return value, value
    return path.stem, str(path)


def vehicle_columns(
    vehicles: Sequence[str],
    controllers: Sequence[str] | Mapping[str, Sequence[str]] | None = None,
) -> list[VehicleColumns]:
    """The columns of the matrix on each vehicle.

    ``controllers`` are column names (default: every column, with every built-in ``*_tuned``
    column) or a mapping name -> overrides (custom columns, the same on every vehicle). A
    ``*_tuned`` column flies the vehicle's own stored set (``tunes/tuned/<vehicle>/``); a
    vehicle without one, and a vehicle-bound column (``lee_oracle_stiff``) on another vehicle,
    leave the column out with a note.

    Raises:
      ConfigError: an unknown or repeated vehicle, an unknown column, or no column on any vehicle.
    """
    if not vehicles:
        raise ConfigError("--vehicles", "no vehicle given")
    names = [_vehicle_name(str(v)) for v in vehicles]
    labels = [n for n, _ in names]
    if len(set(labels)) != len(labels):
        given = ", ".join(map(str, vehicles))
        raise ConfigError("--vehicles", f"a vehicle is named twice: {given}")
    bundled = {n for n, v in names if n == v}
    tuned = {n: tuned_columns(n) if n in bundled else {} for n in labels}
    if isinstance(controllers, Mapping):
        custom = {str(k): tuple(v) for k, v in controllers.items()}
        if not custom:
            raise ConfigError("--controllers", "no controller given")
        return [
            VehicleColumns(n, v, dict(custom), {k: "custom column" for k in custom}, ())
            for n, v in names
        ]
    wanted = list(controllers) if controllers is not None else [*_STATIC_COLUMNS, *TUNED_COLUMNS]
    known = {*CONTROLLERS, *TUNED_COLUMNS, *(c for t in tuned.values() for c in t)}
    for col in wanted:
        if col not in known:
            raise ConfigError(
                "--controllers",
                f"unknown controller column {col!r}; available: {', '.join(sorted(known))}",
            )
    if not wanted:
        raise ConfigError("--controllers", "no controller given")
    out = []
    for name, vehicle in names:
        columns: dict[str, tuple[str, ...]] = {}
        descriptions: dict[str, str] = {}
        notes: list[str] = []
        for col in wanted:
            if col in _STATIC_COLUMNS:
                c = COLUMNS[col]
                if c.vehicles is not None and name not in c.vehicles:
                    notes.append(
                        f"{col}: left out: its gains are absolute numbers for the "
                        f"{', '.join(c.vehicles)} vehicle"
                    )
                    continue
            elif col in tuned[name]:
                c = tuned[name][col]
            else:
                notes.append(
                    f"{col}: left out: no stored tuned set for the {name} vehicle "
                    f"(tunes/tuned/{name}/)"
                )
                continue
            columns[col] = c.overrides
            descriptions[col] = c.description
        out.append(VehicleColumns(name, vehicle, columns, descriptions, tuple(notes)))
    if not any(v.columns for v in out):
        raise ConfigError("--controllers", "no requested column flies on any given vehicle")
    return out


def scenario_files(targets: Sequence[str | Path]) -> list[Path]:
    """Scenario files from directories (their ``*.yaml``, sorted) and files, in order.

    A target that does not exist as a path may name a bundled scenario, or be ``scenarios`` for all
    of them (:func:`quadmj.resources.resolve_scenario_target`).

    Raises:
      ConfigError: a target does not exist, or a directory holds no scenario.
    """
    from quadmj.resources import resolve_scenario_target

    out: list[Path] = []
    for target in targets:
        p = resolve_scenario_target(target)
        if p.is_dir():
            files = sorted(f for f in p.iterdir() if f.suffix in (".yaml", ".yml"))
            if not files:
                raise ConfigError("", "no *.yaml scenarios in this directory", str(p))
            out.extend(files)
        elif p.exists():
            out.append(p)
        else:
            raise ConfigError("", "file not found", str(p))
    if not out:
        raise ConfigError("--scenarios", "no scenario given")
    return out


def _controller_columns(
    controllers: Sequence[str] | Mapping[str, Sequence[str]] | None,
) -> dict[str, tuple[str, ...]]:
    if controllers is None:
        return dict(CONTROLLERS)
    if isinstance(controllers, Mapping):
        return {str(k): tuple(v) for k, v in controllers.items()}
    out: dict[str, tuple[str, ...]] = {}
    for name in controllers:
        if name not in CONTROLLERS:
            raise ConfigError(
                "--controllers",
                f"unknown controller column {name!r}; available: {', '.join(CONTROLLERS)}",
            )
        out[name] = CONTROLLERS[name]
    if not out:
        raise ConfigError("--controllers", "no controller given")
    return out


def _quick_override(path: Path, quick: float | None) -> list[str]:
    """``duration=min(d, quick)`` for ``--quick`` (loads the scenario once to read d)."""
    if quick is None:
        return []
    from quadmj.scenario import load_scenario

    d = load_scenario(path).duration
    return [f"duration={min(d, float(quick))!r}"]


def _summary(metrics: Mapping[str, Any]) -> dict[str, Any]:
    def mm(key: str) -> float | None:
        v = metrics.get(key)
        return None if v is None else 1e3 * v

    att = metrics.get("attitude_error_max_rad_rpy")
    att_vals = [a for a in att if a is not None] if att else []
    sat = metrics.get("rotor_saturation_fraction")
    return {
        "position_rms_mm": mm("position_error_rms_m"),
        "position_max_mm": mm("position_error_max_m"),
        "attitude_max_mrad": 1e3 * max(att_vals) if att_vals else None,
        "barrier_margin_min": metrics.get("barrier_margin_min"),
        "rotor_saturation_pct": None if sat is None else 100.0 * sat,
    }


def _cell(run: RunSpec, rec: Mapping[str, Any], column: str) -> dict[str, Any]:
    """A matrix cell (docs/benchmark.md) from a sweep run and its record."""
    sc = run.scenario
    metrics = dict(rec["metrics"])
    refused = rec["status"] == "refused"
    reason = rec["message"][len("refused: ") :] if refused else None
    vehicle = {"vehicle": run.axes[VEHICLE_AXIS]} if VEHICLE_AXIS in run.axes else {}
    return {
        "scenario": sc.name if sc is not None else run.file.stem,
        "scenario_file": str(run.file),
        **vehicle,
        "controller": column,
        "overrides": list(run.overrides),
        "controller_name": sc.controller.name if sc is not None else None,
        "status": rec["status"],
        "passed": bool(rec["passed"]),
        "termination": rec["termination"],
        "termination_time_s": metrics.get("simulated_time_s"),
        "message": rec["message"],
        "refused_reason": reason,
        "uses_velocity": bool(
            metrics.get("uses_velocity", sc is not None and "velocity" in sc.controller.oracle)
        ),
        "summary": _summary(metrics),
        "violations": list(rec["violations"]),
        "thresholds": (
            {k: list(v) if isinstance(v, tuple) else v for k, v in sc.thresholds.items()}
            if sc is not None
            else {}
        ),
        "metrics": metrics,
        "wall_s": rec["wall_s"],
        "series": rec.get("series") or {"t": [], "position_error_m": []},
    }


def as_sweep(
    scenario_paths: Sequence[str | Path],
    controllers: Sequence[str] | Mapping[str, Sequence[str]] | None = None,
    quick: float | None = None,
    vehicles: Sequence[str] | None = None,
):
    """The matrix as a sweep: the scenarios x a ``controller`` cases axis (one run per cell, the
    scenario's own seed), with ``--quick`` as a per-scenario duration cap.

    With ``vehicles`` (bundled names or vehicle files), the axis is a zipped group of a
    ``plant.vehicle`` axis and the ``controller`` axis: one point per vehicle and each column
    that flies on it (:func:`vehicle_columns`), vehicle-major; None flies each scenario's own
    vehicle."""
    if quick is not None and not (quick > 0 and math.isfinite(quick)):
        raise ConfigError("--quick", f"expected a positive number of seconds, got {quick!r}")
    files = scenario_files(scenario_paths)
    if vehicles is None:
        columns = _controller_columns(controllers)
        axis = Axis("controller", tuple(columns), tuple(tuple(ov) for ov in columns.values()))
        dims: tuple[tuple[Axis, ...], ...] = ((axis,),)
        description = "controllers x scenarios"
    else:
        points = [
            (v, c, ov)
            for v in vehicle_columns(vehicles, controllers)
            for c, ov in v.columns.items()
        ]
        vaxis = Axis(
            VEHICLE_AXIS,
            tuple(v.name for v, _, _ in points),
            tuple((f"{VEHICLE_AXIS}={v.vehicle}",) for v, _, _ in points),
        )
        caxis = Axis("controller", tuple(c for _, c, _ in points), tuple(ov for _, _, ov in points))
        dims = ((vaxis, caxis),)
        description = "vehicles x controllers x scenarios"
    return Sweep(
        name="bench",
        description=description,
        source=Path("bench"),
        scenarios=tuple(files),
        dims=dims,
        per_scenario={f: tuple(_quick_override(f, quick)) for f in files},
    )


def run_cell(path: str | Path, column: str, overrides: Sequence[str], quick: float | None = None):
    """Runs one scenario x controller cell; returns its result dict (see docs/benchmark.md).

    A controller that cannot be configured for the scenario or refuses the initial state gives
    ``status: "refused"``; the scenario file itself must be valid (ConfigError otherwise).
    """
    return run_matrix([path], {column: tuple(overrides)}, quick)[0]


def run_matrix(
    scenario_paths: Sequence[str | Path],
    controllers: Sequence[str] | Mapping[str, Sequence[str]] | None = None,
    quick: float | None = None,
    *,
    jobs: int = 1,
    log=None,
    ray: str | bool | None = None,
    retries: int = DEFAULT_RETRIES,
    run_timeout: float | None = None,
    batch: int = 1,
    vehicles: Sequence[str] | None = None,
) -> list[dict[str, Any]]:
    """Runs every controller column on every scenario, as a sweep (the engine's executors).

    Args:
      scenario_paths: scenario files and/or directories (their ``*.yaml``).
      controllers: column names from :data:`COLUMNS` (default: all), or a mapping
        column name -> ``--set`` overrides for custom columns.
      quick: cap every scenario's duration at this many seconds (smoke tests).
      jobs: worker processes (1: sequential in this process).
      log: a text stream for one progress line per cell (None: silent).
      ray: run the cells as Ray tasks (see :func:`quadmj.experiments.engine.execute_runs`).
      retries, run_timeout: a lost worker's retries and a cell's time limit (as for a sweep).
      batch: cells a worker advances together (quadmj.batch; 1: off).
      vehicles: fly every scenario on each of these vehicles (bundled names or vehicle files;
        ``--set plant.vehicle=...``), with the columns that fly on each (:func:`vehicle_columns`);
        None: each scenario's own vehicle.

    Returns:
      One dict per cell, scenario-major, then vehicle, then the columns in the given order (see
      docs/benchmark.md; ``series`` holds the downsampled position-error norm for plotting);
      with ``vehicles`` each cell has a ``vehicle`` key (the vehicle's label).

    Raises:
      ConfigError: a scenario path is missing or a scenario file (as written) is invalid, or an
        unknown controller column.
    """
    sweep = as_sweep(scenario_paths, controllers, quick, vehicles)
    runs = plan(sweep, invalid="refuse")
    total = len(runs)
    counter = [0]

    def report(run: RunSpec, rec: Mapping[str, Any]) -> None:
        if log is None:
            return
        counter[0] += 1
        status = rec["status"]
        if status == "fail" and rec["termination"] not in NORMAL_ENDS:
            status += f" ({rec['termination']})"
        name = run.scenario.name if run.scenario is not None else run.file.stem
        vehicle = f"{run.axes[VEHICLE_AXIS]:<12} " if VEHICLE_AXIS in run.axes else ""
        log.write(
            f"[{counter[0]:>3}/{total}] {name:<18} {vehicle}{run.axes['controller']:<14}"
            f" {status:<24} {rec['wall_s']:6.2f} s\n"
        )
        log.flush()

    records = execute_runs(
        runs,
        None,
        jobs=jobs,
        ray=ray,
        series=True,
        progress=False,
        log=report,
        retries=retries,
        run_timeout=run_timeout,
        batch=batch,
    )
    return [_cell(r, rec, r.axes["controller"]) for r, rec in zip(runs, records, strict=True)]


def machine() -> str:
    """The operating system, the CPU model and the count of logical CPUs, in one line."""
    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return f"{platform.system()} {platform.release()}, {cpu}, {os.cpu_count()} logical CPU(s)"
