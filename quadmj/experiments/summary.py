"""The Markdown (and JSON) summaries of experiments: a sweep's ``summary.md`` (one row per cell)
and the bench's ``results.md`` / ``results.json`` (the controllers x scenarios tables)."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from quadmj.errors import ConfigError
from quadmj.experiments._format import fmt_fixed, fmt_number, fmt_value, json_safe
from quadmj.experiments.bench import DESCRIPTIONS, ORACLE_MARK
from quadmj.termination import NORMAL_ENDS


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
        early = ", ".join(f"{t} {n}" for t, n in c["terminations"].items() if t not in NORMAL_ENDS)
        cols = [f"`{c['scenario']}`", *(fmt_value(c["axes"][k]) for k in axis_keys), str(c["runs"])]
        cols += [rate, early or "–"]
        for m in present:
            s = c["metrics"].get(m)
            if not s or s["n"] == 0:
                cols.append("–")
            else:
                cols.append(
                    f"{fmt_value(s['median'])} [{fmt_value(s['p5'])}, {fmt_value(s['p95'])}]"
                )
        out.append("| " + " | ".join(cols) + " |")
    return "\n".join(out) + "\n"


# ----------------------------------------------------------------------------------------------
# The bench
# ----------------------------------------------------------------------------------------------

_SHORT = {
    "position_error_max_m": "e_max",
    "position_error_rms_m": "e_rms",
    "position_error_max_m_xyz": "e_max_xyz",
    "position_error_rms_m_xyz": "e_rms_xyz",
    "position_error_final_m": "e_final",
    "attitude_error_max_rad_rpy": "att_rpy",
    "yaw_error_max_rad": "yaw",
    "settling_time_s": "settle",
    "yaw_settling_time_s": "yaw_settle",
    "rotor_saturation_fraction": "sat",
    "rotor_speed_max_rad_s": "w_max",
    "rotor_speed_min_rad_s": "w_min",
    "barrier_margin_min": "barrier",
}


def _verdict(cell: Mapping[str, Any]) -> str:
    mark = ORACLE_MARK if cell["uses_velocity"] else ""
    if cell["status"] == "refused":
        return f"refused: {cell['refused_reason']}{mark}"
    if cell["status"] == "pass":
        return f"pass{mark}"
    if cell["status"] == "error":  # it did not finish: raised, lost its worker, out of time
        reason = cell["message"].removeprefix("error: ").replace("|", "\\|")
        return f"**ERROR** ({reason})"
    bits = []
    if cell["termination"] not in NORMAL_ENDS:
        bits.append(f"{cell['termination']} @ {cell['termination_time_s']:.2f} s")
    bad = [
        _SHORT.get(v["metric"], v["metric"]) + ("=null" if v["value"] is None else "")
        for v in cell["violations"]
    ]
    if bad:
        bits.append(", ".join(bad))
    return f"**FAIL**{mark} ({'; '.join(bits)})" if bits else f"**FAIL**{mark}"


def _vehicle_label(sc: Any) -> str:
    """The name of a scenario's vehicle: its bundled name, the file's stem, or the scene's."""
    vehicle = sc.plant.vehicle
    if vehicle is None:
        return f"the vehicle of {sc.plant.model.name}"
    from quadmj.resources import bundled_vehicles

    for name, path in bundled_vehicles().items():
        if Path(path).resolve() == Path(vehicle).resolve():
            return name
    return Path(vehicle).stem


def _scenario_controller(path: str, overrides: Sequence[str] = ()) -> str:
    """The scenario's own controller and the gains it flies: those the scenario sets that differ
    from the controller's default gains for its vehicle (after ``overrides``, e.g. the bench's
    ``plant.vehicle=...``), and which vehicle's defaults the rest are."""
    from quadmj.scenario import load_scenario

    sc = load_scenario(path, list(overrides))
    try:  # the controller's defaults for this vehicle: the same scenario with its gains reset
        defaults = load_scenario(path, [*overrides, "controller.gains={}"]).controller.gains
        cls_gains = {
            k: v for k, v in sc.controller.gains.items() if k in defaults and v != defaults[k]
        }
    except ConfigError:  # pragma: no cover - a plugin that needs the gains the scenario sets
        cls_gains = dict(sc.controller.gains)

    def show(v: Any) -> str:
        if isinstance(v, bool):
            return "true" if v else "false"
        if isinstance(v, tuple) and len(set(v)) == 1:
            return show(v[0])
        if isinstance(v, tuple):
            return "[" + ", ".join(show(x) for x in v) + "]"
        if isinstance(v, float):
            return f"{v:g}"
        return str(v)

    text = sc.controller.name
    if cls_gains:
        text += " {" + ", ".join(f"{k}: {show(v)}" for k, v in cls_gains.items()) + "}"
    if sc.controller.oracle:
        text += f" oracle: [{', '.join(sc.controller.oracle)}]"
    rest = "other gains: defaults" if cls_gains else "default gains"
    return f"`{text}` ({rest} for {_vehicle_label(sc)})"


def _table(
    rows: list[str],
    cols: list[str],
    grid: dict[tuple[str, str], str],
    headers: dict[str, str],
    first: str = "scenario",
) -> list[str]:
    head = [first, *(headers[c] for c in cols)]
    lines = ["| " + " | ".join(head) + " |", "|" + "|".join(["---"] + [":-:"] * len(cols)) + "|"]
    for r in rows:
        lines.append("| " + " | ".join([f"`{r}`", *(grid.get((r, c), "") for c in cols)]) + " |")
    return lines


def _run_lines(meta: Mapping[str, Any], n_cells: int) -> list[str]:
    """The bench header's lines on the run itself: command, date and wall time, machine, versions
    and, in quick mode, the cap."""
    v = meta.get("versions", {})
    out = [
        f"- command: `{meta['command']}`",
        f"- date: {meta['date']}; wall time {meta['wall_s']:.0f} s for {n_cells} cells"
        f" ({meta['jobs']} job(s))",
        f"- machine: {meta['machine']}",
        "- versions: "
        + ", ".join(f"{k} {v[k]}" for k in ("quadmj", "mujoco", "numpy", "python") if k in v)
        + (f", git {str(v['git_commit'])[:12]}" if v.get("git_commit") else ""),
    ]
    if meta.get("quick") is not None:
        out.append(f"- **quick mode**: durations capped at {meta['quick']:g} s (smoke test only)")
    return out


def bench_markdown(cells: Sequence[Mapping[str, Any]], meta: Mapping[str, Any]) -> str:
    """The bench's ``results.md``: header, legend and one table per metric group."""
    rows: list[str] = []
    cols: list[str] = []
    files: dict[str, str] = {}
    by: dict[tuple[str, str], Mapping[str, Any]] = {}
    for c in cells:
        if c["scenario"] not in rows:
            rows.append(c["scenario"])
            files[c["scenario"]] = c["scenario_file"]
        if c["controller"] not in cols:
            cols.append(c["controller"])
        by[(c["scenario"], c["controller"])] = c
    oracle_cols = {c["controller"] for c in cells if c["uses_velocity"]}
    headers = {c: f"{c}{ORACLE_MARK}" if c in oracle_cols else c for c in cols}
    vehicle = meta.get("vehicle")
    title = "# quadmj benchmark: controllers side by side"
    if vehicle is not None:
        title += f" on the `{vehicle}` vehicle"
    out = [
        title,
        "",
        *_run_lines(meta, len(cells)),
    ]
    if vehicle is not None:
        out.append(
            f"- vehicle: `{vehicle}`, on every cell (`--set {meta['vehicle_override']}` before"
            " the column's overrides); every column that resets the gains flies the"
            " controller's default gains for this vehicle (docs/vehicles.md, \"Controllers on"
            " each vehicle\"); the thresholds are each scenario's own"
        )
    out += ["", "Columns (each a set of `--set` overrides on top of the scenario):", ""]
    descriptions = {**DESCRIPTIONS, **meta.get("descriptions", {})}
    for col in cols:
        ov = " ".join(f"`{o}`" for o in meta["controllers"].get(col, ())) or "(none)"
        out.append(f"- **{headers[col]}**: {descriptions.get(col, 'custom column')}; {ov}")
    for note in meta.get("left_out", ()):
        out.append(f"- *{note}*")
    out += [
        "",
        f"{ORACLE_MARK} reads the true velocity through the oracle channel (`uses_velocity: "
        "true`): an upper bound for velocity feedback, not a velocity-free controller.",
        "",
        "## Verdict against each scenario's own thresholds",
        "",
        "`pass` = completed and every threshold met. FAIL lists the early stop (reason @ time) "
        "and the failed thresholds (e_max/e_rms/e_final: position error max/RMS/final, _xyz: per "
        "axis, att_rpy: attitude error, settle: settling time, sat: rotor saturation, w_max: "
        "rotor speed, barrier: barrier margin; =null: the metric does not exist for this "
        "controller, e.g. no barrier, or never settled, and a null never passes). The last column "
        "names the scenario's own controller and the gains it flies: those the scenario sets that "
        "differ from the controller's default gains for the vehicle, the rest those defaults.",
        "",
    ]
    grid = {k: _verdict(c) for k, c in by.items()}
    scen_ctrl = {}
    on_vehicle = [meta["vehicle_override"]] if vehicle is not None else []
    for r in rows:
        try:
            scen_ctrl[r] = _scenario_controller(files[r], on_vehicle)
        except (ConfigError, OSError):
            scen_ctrl[r] = "?"
        grid[(r, "_gate")] = scen_ctrl[r]
    hdr = {**headers, "_gate": "scenario's controller"}
    out += _table(rows, [*cols, "_gate"], grid, hdr)

    def metric_table(title: str, note: str, fmt) -> None:
        nonlocal out
        out += ["", f"## {title}", "", note, ""] if note else ["", f"## {title}", ""]
        g = {}
        for k, c in by.items():
            if c["status"] == "refused":
                g[k] = "refused"
            else:
                s = fmt(c)
                early = c["termination"] is not None and c["termination"] not in NORMAL_ENDS
                g[k] = f"{s} ⚠" if early else s
        out += _table(rows, cols, g, headers)

    metric_table(
        "Position error RMS / max [mm]",
        "Over the whole run (up to an early stop, marked ⚠). Truth vs raw reference.",
        lambda c: (
            f"{fmt_number(c['summary']['position_rms_mm'])} / "
            f"{fmt_number(c['summary']['position_max_mm'])}"
        ),
    )
    metric_table(
        "Attitude error max [mrad]",
        "Max over roll, pitch, yaw of |true Euler - the controller's own commanded attitude| "
        "(attitude_error_max_rad_rpy): the baselines are measured against their own command, "
        "so this compares inner-loop tracking, not the same quantity across designs.",
        lambda c: fmt_number(c["summary"]["attitude_max_mrad"]),
    )
    metric_table(
        "Barrier margin min [-]",
        "min of 1 - |e|/kb over the roll/pitch barriers (hierarchical_blf only; – elsewhere; "
        "<= 0 means crossed).",
        lambda c: fmt_fixed(c["summary"]["barrier_margin_min"], 3),
    )
    metric_table(
        "Rotor saturation [% of physics steps]",
        "Share of physics steps with a rotor command at a limit (rotor_saturation_fraction).",
        lambda c: fmt_number(c["summary"]["rotor_saturation_pct"]),
    )
    refused = [c for c in cells if c["status"] == "refused"]
    if refused:
        out += ["", "## Refused cells", ""]
        for c in refused:
            out.append(f"- `{c['scenario']}` × {c['controller']}: {c['refused_reason']}")
    return "\n".join(out) + "\n"


def vehicles_markdown(
    cells: Sequence[Mapping[str, Any]],
    meta: Mapping[str, Any],
    per_vehicle: Mapping[str, Mapping[str, Any]],
) -> str:
    """The ``results.md`` index of a bench with a vehicle axis: per vehicle and column, how many
    cells pass and how many stopped early, and a link to the vehicle's own ``results.md``.

    ``per_vehicle``: vehicle label -> its ``results.md`` meta (``controllers``, ``left_out``).
    """
    vehicles = list(per_vehicle)
    cols: list[str] = []
    for c in cells:
        if c["controller"] not in cols:
            cols.append(c["controller"])
    scenarios = list(dict.fromkeys(c["scenario"] for c in cells))
    out = [
        "# quadmj benchmark: vehicles x controllers x scenarios",
        "",
        *_run_lines(meta, len(cells)),
    ]
    out += [
        f"- scenarios ({len(scenarios)}): " + ", ".join(f"`{s}`" for s in scenarios),
        "",
        "One folder per vehicle (`<vehicle>/results.md`, `results.json` and the plots): the"
        " scenarios x columns of that vehicle, every cell with `--set plant.vehicle=<vehicle>`;"
        " every column that resets the gains flies the controller's default gains for that"
        " vehicle (docs/vehicles.md). Each cell is judged by its scenario's own thresholds"
        " (written for the scenario's vehicle, the paper's for the bundled scenarios): the"
        " metrics tables of each vehicle are the comparison, this table only counts.",
        "",
        "Cells that pass / cells (early stops: fly-away, ground contact, barrier crossed, ...;"
        " refused); – : the column does not fly on that vehicle (see the notes).",
        "",
    ]
    grid: dict[tuple[str, str], str] = {}
    for name in vehicles:
        for col in cols:
            sub = [c for c in cells if c.get("vehicle") == name and c["controller"] == col]
            if not sub:
                grid[(name, col)] = "–"
                continue
            n_pass = sum(c["status"] == "pass" for c in sub)
            early = sum(
                c["status"] != "refused"
                and c["termination"] is not None
                and c["termination"] not in NORMAL_ENDS
                for c in sub
            )
            refused = sum(c["status"] == "refused" for c in sub)
            text = f"{n_pass}/{len(sub)}"
            extra = [f"{early} early stop(s)"] if early else []
            extra += [f"{refused} refused"] if refused else []
            grid[(name, col)] = text + (f" ({', '.join(extra)})" if extra else "")
    headers = {c: c for c in cols}
    lines = _table(vehicles, cols, grid, headers, first="vehicle")
    out += [
        ln.replace(f"| `{n}` |", f"| [`{n}`]({n}/results.md) |", 1)
        for ln, n in zip(lines, ["", "", *vehicles], strict=True)
    ]
    notes = [(n, note) for n, m in per_vehicle.items() for note in m.get("left_out", ())]
    if notes:
        out += ["", "Left out:", ""]
        out += [f"- `{n}`: {note}" for n, note in notes]
    return "\n".join(out) + "\n"


def bench_json(cells: Sequence[Mapping[str, Any]], meta: Mapping[str, Any]) -> dict[str, Any]:
    """The bench's ``results.json`` (cells without their plot series)."""
    return json_safe(
        {
            "meta": dict(meta),
            "cells": [{k: v for k, v in c.items() if k != "series"} for c in cells],
        }
    )
