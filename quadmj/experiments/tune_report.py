"""The outputs of a tune (:mod:`quadmj.experiments.tune`): the trial table, ``best.yaml``, the
report against the defaults on the test seeds, the plots and the study's Optuna journal.

Every output is a function of the tune file and the run records alone (the date, the wall time
and the executor's name aside), so a resumed tune writes what an uninterrupted one does.
"""

from __future__ import annotations

import datetime as _dt
import json
import os
import warnings
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from quadmj.experiments._format import atomic_write, fmt_value, json_safe
from quadmj.experiments.statistics import wilson
from quadmj.experiments.tune import Evaluation, TuneResult, TuneSpec, gains_mapping

TRIAL_FIXED = ("number", "batch")


def value_columns(spec: TuneSpec) -> list[str]:
    """``value`` (one objective) or ``value_0``, ``value_1``, ... (several)."""
    if not spec.multi:
        return ["value"]
    return [f"value_{i}" for i in range(len(spec.objectives))]


def trial_rows(result: TuneResult) -> list[dict[str, Any]]:
    """One row per trial: number, batch, each searched gain, the value(s), per scenario each
    objective's aggregate and the passed/completed fractions, run counts, state, best."""
    spec = result.spec
    rows = []
    for t in result.trials:
        ev = t.evaluation
        row: dict[str, Any] = {"number": t.number, "batch": t.batch}
        for p in spec.params:
            row[p.name] = t.params[p.name]
        row.update(zip(value_columns(spec), ev.values, strict=True))
        for scen, per in ev.per_scenario.items():
            for k, v in per.items():
                row[f"{scen}.{k}"] = v
        row["runs"] = len(ev.outcomes)
        row["early"] = ev.outcomes.count("early")
        row["failed"] = ev.outcomes.count("failed")
        row["state"] = t.state
        row["best"] = t.number in result.best
        rows.append(row)
    return rows


def write_trials(result: TuneResult, out: Path) -> list[Path]:
    """``trials.parquet`` and ``trials.csv``."""
    import pyarrow.csv as pacsv
    import pyarrow.parquet as pq

    from quadmj.experiments.tables import to_table

    table = to_table(trial_rows(result))
    pq_path, csv_path = out / "trials.parquet", out / "trials.csv"
    atomic_write(pq_path, lambda p: pq.write_table(table, p))
    atomic_write(csv_path, lambda p: pacsv.write_csv(table, p))
    return [pq_path, csv_path]


def write_runs(result: TuneResult, out: Path) -> list[Path]:
    """``results.parquet`` / ``.csv``: every run (phase, trial), as a sweep's results table."""
    from quadmj.experiments.tables import table_rows, to_table, write_table

    return write_table(to_table(table_rows(result.runs, result.records)), out)


def best_yaml(result: TuneResult, command: str) -> str:
    """The chosen trial's ``controller.gains`` mapping, with how to use it."""
    import yaml

    spec = result.spec
    t = result.trials[result.chosen]
    gains = gains_mapping(spec, t.params)
    vals = ", ".join(
        f"{o.label} {fmt_value(v, 4)}"
        for o, v in zip(spec.objectives, t.evaluation.values, strict=True)
    )
    head = [
        f"# Tuned gains of {spec.controller}: trial {t.number} of tune {spec.name!r} ({vals} on",
        f"# {len(spec.scenarios)} scenario(s) x {len(spec.seeds)} training seed(s)).",
        f"# Made by: {command}",
        "# A controller.gains mapping (the gains that differ from the controller's defaults). Use:",
        f"#   quadmj SCENARIO --set controller.name={spec.controller} "
        '--set "controller.gains=$(cat best.yaml)"',
        f"# or, in a scenario file: controller: {{name: {spec.controller}, gains: <this mapping>}}",
    ]
    if not gains:
        return "\n".join([*head, "{}"]) + "\n"
    body = yaml.safe_dump(gains, sort_keys=False, default_flow_style=None, width=100)
    return "\n".join(head) + "\n" + body


def _ci(k: int, n: int) -> str:
    lo_hi = wilson(k, n)
    if lo_hi is None:
        return "–"
    return f"{k}/{n} = {k / n:.2f} [{lo_hi[0]:.2f}, {lo_hi[1]:.2f}]"


def _pct(values: Sequence[float], q: float) -> float:
    import numpy as np

    return float(np.percentile(np.asarray(values, dtype=float), q))


def _importances(result: TuneResult) -> dict[str, float] | str:
    """PED-ANOVA importances of the first objective, or why there are none."""
    import optuna

    spec = result.spec
    if len(spec.params) < 2:
        return "one searched gain: nothing to compare"
    if len(result.trials) < 3:
        return "fewer than 3 trials"
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            imp = optuna.importance.get_param_importances(
                result.study,
                evaluator=optuna.importance.PedAnovaImportanceEvaluator(),
                target=(lambda t: t.values[0]) if spec.multi else None,
            )
    except (RuntimeError, ValueError) as exc:
        return f"not computed ({exc})"
    return {k: float(v) for k, v in imp.items()}


def report_markdown(result: TuneResult, meta: Mapping[str, Any]) -> str:
    """``report.md``: the setup, the best gains, defaults vs tuned on the training and test
    seeds, importances and (several objectives) the Pareto front."""
    spec = result.spec
    best = result.trials[result.chosen]
    base = result.trials[0]
    out = [f"# Tuning `{spec.name}`", ""]
    if spec.description:
        out += [" ".join(spec.description.split()), ""]
    test_desc = (
        f"{len(spec.test_seeds)} seeds from {spec.test_seeds[0]}" if spec.test_seeds else "none"
    )
    out += [
        f"- command: `{meta['command']}`",
        f"- date: {meta['date']}; {meta['runs']} runs ({meta['executed']} executed now, "
        f"{meta['runs'] - meta['executed']} from the journal) in {meta['wall_s']:.1f} s with "
        f"{meta['executor']}",
        f"- versions: {', '.join(f'{k} {v}' for k, v in meta['versions'].items() if v)}",
        f"- controller: `{spec.controller}`; base overrides: "
        + (", ".join(f"`{o}`" for o in spec.base) or "none"),
        f"- training set: {', '.join(f'`{n}`' for n in spec.scenario_names)} x seeds "
        f"{_seed_text(spec.seeds)}; test seeds: {test_desc} (disjoint, never seen by the "
        "optimiser)",
        f"- budget: {spec.trials} trials in batches of {spec.batch}, sampler `{spec.sampler}`, "
        f"seed {spec.seed}; trial 0 = the defaults",
        "- objective: "
        + "; ".join(
            f"{o.direction} {o.label}"
            + (f" (alpha {o.alpha:g})" if o.aggregate == "cvar" else "")
            + f", penalty {o.penalty:g}"
            for o in spec.objectives
        ),
        "",
        "Penalties (docs/tuning.md): a run that ends early after a fraction f of its duration "
        "counts penalty x (2 - f); a refused or failed run, or a missing metric, 2 x penalty.",
        "",
        f"## Gains: defaults (trial 0) and tuned (trial {best.number})",
        "",
        "| gain | searched | default | tuned |",
        "|---|---|--:|--:|",
    ]
    for p in spec.params:
        rng = (
            "{" + ", ".join(fmt_value(c) for c in p.choices) + "}"
            if p.choices is not None
            else f"[{fmt_value(p.low)}, {fmt_value(p.high)}]" + (" log" if p.log else "")
        )
        out.append(
            f"| `{p.name}` | {rng} | {fmt_value(p.default, 4)} | "
            f"{fmt_value(best.params[p.name], 4)} |"
        )
    outside = [p for p in spec.params if p.default_outside]
    if outside:
        out += [
            "",
            "Outside the searched range, so only trial 0 flies them: "
            + ", ".join(f"`{p.name}` = {fmt_value(p.default, 4)}" for p in outside)
            + ".",
        ]
    out += ["", "## Training seeds (what the optimiser saw)", ""]
    out += ["| | defaults (trial 0) | tuned |", "|---|--:|--:|"]
    for i, o in enumerate(spec.objectives):
        out.append(
            f"| {o.label} | {fmt_value(base.evaluation.values[i], 4)} | "
            f"{fmt_value(best.evaluation.values[i], 4)} |"
        )
    penalised = sum(
        len(t.evaluation.outcomes) - t.evaluation.outcomes.count("completed") for t in result.trials
    )
    out += [
        "",
        f"{len(result.trials)} trials; {penalised} of "
        f"{sum(len(t.evaluation.outcomes) for t in result.trials)} training runs ended early or "
        "failed (penalised).",
        "",
    ]
    if result.test:
        out += _test_section(spec, result.test)
    imp = _importances(result)
    out += ["## Parameter importances", ""]
    if isinstance(imp, str):
        out += [f"Not shown: {imp}.", ""]
    else:
        out += [
            f"PED-ANOVA (Optuna's default, deterministic) on {spec.objectives[0].label}: how much"
            " each gain matters for reaching the best 10 % of trials.",
            "",
            "| gain | importance |",
            "|---|--:|",
        ]
        out += [f"| `{k}` | {v:.3f} |" for k, v in imp.items()]
        out.append("")
    if spec.multi:
        out += [
            "## Pareto front",
            "",
            "| trial | " + " | ".join(o.label for o in spec.objectives) + " |",
        ]
        out.append("|--:|" + "--:|" * len(spec.objectives))
        for n in result.best:
            vals = " | ".join(fmt_value(v, 4) for v in result.trials[n].evaluation.values)
            mark = " (chosen)" if n == result.chosen else ""
            out.append(f"| {n}{mark} | {vals} |")
        out += ["", f"best.yaml holds the front's best {spec.objectives[0].label}.", ""]
    return "\n".join(out) + "\n"


def _seed_text(seeds: Sequence[int]) -> str:
    if list(seeds) == list(range(seeds[0], seeds[0] + len(seeds))) and len(seeds) > 2:
        return f"{seeds[0]}..{seeds[-1]}"
    return ", ".join(map(str, seeds))


def _test_section(spec: TuneSpec, test: Mapping[str, Evaluation]) -> list[str]:
    d, t = test["defaults"], test["tuned"]
    out = [
        "## Test seeds (never seen by the optimiser)",
        "",
        "Rates with their Wilson 95 % intervals; the objective's metric per run (penalised as "
        "in training), its median and p95 over the runs.",
        "",
        "| | defaults | tuned |",
        "|---|--:|--:|",
    ]
    for i, o in enumerate(spec.objectives):
        out.append(f"| {o.label} | {fmt_value(d.values[i], 4)} | {fmt_value(t.values[i], 4)} |")
        for q, name in ((50, "median"), (95, "p95")):
            out.append(
                f"| {o.metric}: {name} | {fmt_value(_pct(d.run_values[i], q), 4)} | "
                f"{fmt_value(_pct(t.run_values[i], q), 4)} |"
            )
    n = len(d.outcomes)
    out.append(
        f"| completed (no early stop) | {_ci(d.outcomes.count('completed'), n)} | "
        f"{_ci(t.outcomes.count('completed'), n)} |"
    )
    out.append(f"| passed (every threshold) | {_ci(sum(d.passed), n)} | {_ci(sum(t.passed), n)} |")
    out += ["", "Per scenario:", ""]
    head = ["scenario", "runs"]
    for o in spec.objectives:
        head += [f"{o.label}: defaults", "tuned"]
    head += ["passed: defaults", "tuned"]
    out.append("| " + " | ".join(head) + " |")
    out.append("|---|" + "--:|" * (len(head) - 1))
    runs_per = len(spec.test_seeds)
    for scen in spec.scenario_names:
        if scen not in d.per_scenario:
            continue
        a, b = d.per_scenario[scen], t.per_scenario[scen]
        cols = [f"`{scen}`", str(runs_per)]
        for o in spec.objectives:
            cols += [fmt_value(a[o.metric], 4), fmt_value(b[o.metric], 4)]
        ka, kb = round(a["passed"] * runs_per), round(b["passed"] * runs_per)
        cols += [_ci(ka, runs_per), _ci(kb, runs_per)]
        out.append("| " + " | ".join(cols) + " |")
    out.append("")
    return out


def plot_tune(result: TuneResult, out: Path) -> list[Path]:
    """``history.png``, ``importances.png`` (two gains or more) and, for several objectives,
    ``pareto.png`` (Optuna's matplotlib plots)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import optuna
    import optuna.visualization.matplotlib as ovm

    spec = result.spec
    study = result.study
    target = (lambda t: t.values[0]) if spec.multi else None
    label = spec.objectives[0].label
    written: list[Path] = []

    def save(ax: Any, name: str) -> None:
        fig = ax.figure if hasattr(ax, "figure") else ax.flat[0].figure
        fig.set_size_inches(8, 5)
        fig.tight_layout()
        path = out / name
        atomic_write(path, lambda p: fig.savefig(p, dpi=100, format="png"))
        plt.close(fig)
        written.append(path)

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # optuna's ExperimentalWarning for the plots
        ax = ovm.plot_optimization_history(study, target=target, target_name=label)
        ax.set_title(f"tune {spec.name}: {label}")
        if all(v > 0 for t in result.trials for v in t.evaluation.values[:1]):
            ax.set_yscale("log")
        save(ax, "history.png")
        imp = _importances(result)
        if not isinstance(imp, str):
            ax = ovm.plot_param_importances(
                study,
                evaluator=optuna.importance.PedAnovaImportanceEvaluator(),
                target=target,
                target_name=label,
            )
            save(ax, "importances.png")
        if spec.multi and len(spec.objectives) in (2, 3):
            ax = ovm.plot_pareto_front(study, target_names=[o.label for o in spec.objectives])
            save(ax, "pareto.png")
    return written


def export_study(result: TuneResult, out: Path) -> Path:
    """``study.journal``: the study in Optuna's journal format (``optuna-dashboard`` reads it).

    An export, rewritten whole each time: the tune resumes from the run journal, not from it.
    """
    import optuna
    from optuna.storages.journal import JournalFileBackend, JournalStorage

    path = out / "study.journal"
    tmp = out / f".study.journal.{os.getpid()}.tmp"
    tmp.unlink(missing_ok=True)
    storage = JournalStorage(JournalFileBackend(str(tmp)))
    optuna.copy_study(
        from_study_name=result.study.study_name,
        from_storage=result.storage,
        to_storage=storage,
    )
    os.replace(tmp, path)
    return path


def write_outputs(result: TuneResult, out: Path, command: str, plots: bool = True) -> list[Path]:
    """Every output of a tune into ``out``; returns the files written."""
    from quadmj.simulate import versions

    spec = result.spec
    written = write_trials(result, out)
    written += write_runs(result, out)
    best = out / "best.yaml"
    text = best_yaml(result, command)
    atomic_write(best, lambda p: p.write_text(text, encoding="utf-8"))
    written.append(best)
    meta = {
        "name": spec.name,
        "command": command,
        "date": _dt.datetime.now(_dt.UTC).strftime("%Y-%m-%d %H:%M UTC"),
        "versions": versions(),
        "runs": len({r.key for r in result.runs}),
        "executed": result.executed,
        "wall_s": result.wall_s,
        "executor": result.executor,
    }
    md = out / "report.md"
    text = report_markdown(result, meta)
    atomic_write(md, lambda p: p.write_text(text, encoding="utf-8"))
    written.append(md)
    summary = {
        "meta": meta,
        "chosen": result.chosen,
        "best": result.best,
        "params": result.trials[result.chosen].params,
        "gains": gains_mapping(spec, result.trials[result.chosen].params),
        "train": {
            "defaults": result.trials[0].evaluation.values,
            "tuned": result.trials[result.chosen].evaluation.values,
        },
        "test": {
            k: {"values": v.values, "per_scenario": v.per_scenario} for k, v in result.test.items()
        },
    }
    js = out / "summary.json"
    blob = json.dumps(json_safe(summary), indent=1, allow_nan=False) + "\n"
    atomic_write(js, lambda p: p.write_text(blob, encoding="utf-8"))
    written.append(js)
    written.append(export_study(result, out))
    if plots:
        written += plot_tune(result, out)
    return written
