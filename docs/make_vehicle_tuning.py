"""The per-vehicle tuning table, docs/results/tuning/vehicles.md, from the tune summaries.

Reads ``docs/results/tuning/<vehicle>/<key>/summary.json`` (the per-vehicle ``bench_<vehicle>_
<key>`` tunes; the paper's vehicle: ``docs/results/tuning/<key>/summary.json``) and writes, per
vehicle and controller, the defaults (trial 0: the vehicle's derived gains) against the tuned set
on the test seeds: the mean RMS position error per scenario (penalised as in training when a run
stops early) and the runs that completed, with Wilson 95 % intervals; then the comparisons
between the paper's controller and each Lee baseline on the same test seeds.

    python docs/make_vehicle_tuning.py            # rewrites docs/results/tuning/vehicles.md

Nothing is run: the numbers are the tunes' (``python -m quadmj.tune tunes/bench_<vehicle>_<key>.yaml
--out runs/tune_bench/<vehicle>/<key> --jobs 1 --no-progress``, copied here).
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent / "results" / "tuning"
VEHICLES = ("paper", "crazyflie", "hummingbird", "px4_quadx")
KEYS = {
    "paper": "hierarchical_blf",
    "lee_oracle": "lee_oracle",
    "lee_estimated": "lee_estimated",
    "lee_ins": "lee_ins",
}
SCENARIOS = ("turbulence", "noise_gnss")
TEST_SEEDS = 5
"""Test seeds per scenario in every bench_* tune (``test_seeds: 5``)."""


def _summary(vehicle: str, key: str) -> dict | None:
    folder = ROOT / key if vehicle == "paper" else ROOT / vehicle / key
    path = folder / "summary.json"
    return json.loads(path.read_text(encoding="utf-8")) if path.is_file() else None


def _wilson(k: int, n: int) -> str:
    from quadmj.experiments.statistics import wilson

    lo_hi = wilson(k, n)
    assert lo_hi is not None
    return f"{k}/{n} [{lo_hi[0]:.2f}, {lo_hi[1]:.2f}]"


def _cell(per: dict) -> str:
    """``0.0382 m, 5/5 [0.57, 1.00]`` (all completed) or ``16.2 (0/5 [0.00, 0.43])`` (a
    penalised mean: some run stopped early)."""
    k = round(per["completed"] * TEST_SEEDS)
    value = per["position_error_rms_m"]
    if k == TEST_SEEDS:
        return f"{value:.3g} m, {_wilson(k, TEST_SEEDS)}"
    return f"{value:.3g} ({_wilson(k, TEST_SEEDS)} completed)"


def _value(s: dict, which: str, scenario: str) -> tuple[float, bool]:
    per = s["test"][which]["per_scenario"][scenario]
    return per["position_error_rms_m"], round(per["completed"] * TEST_SEEDS) == TEST_SEEDS


def _gains(s: dict) -> str:
    if not s["gains"]:
        return "= defaults (no trial beat trial 0)"
    params = s["params"]
    return ", ".join(
        f"{k} {str(v).lower()}" if isinstance(v, bool) else f"{k} x{v:.3g}"
        for k, v in params.items()
    )


def table() -> str:
    lines = [
        "# Tuned sets per vehicle: defaults against tuned, on the test seeds",
        "",
        "Made by `python docs/make_vehicle_tuning.py` from the `summary.json` of each tune "
        "(`docs/results/tuning/<vehicle>/<key>/`; the paper's vehicle: "
        "`docs/results/tuning/<key>/`). Every tune is the benchmark's protocol "
        '(`docs/tuning.md`, "Tuned sets per vehicle"): turbulence and noise_gnss at 20 s, '
        "training seeds 0 and 1, 24 trials in batches of 8 (TPE, seed 0), trial 0 = the "
        "vehicle's derived default gains; judged on 5 test seeds per scenario (1000000..1000004). "
        "A cell is the mean RMS position error over the 5 test runs with the runs that completed "
        "(Wilson 95 % interval); when a run stopped early the mean is the penalised one "
        "(10 x (2 - fraction flown)), not metres. The tuned gains are factors on the vehicle's "
        "derived defaults (the paper's vehicle: the absolute gains, "
        "`docs/results/tuning/README.md`).",
        "",
        "| vehicle | controller | turbulence: defaults | tuned | noise_gnss: defaults | tuned "
        "| tuned gains |",
        "|---|---|--:|--:|--:|--:|---|",
    ]
    missing = []
    for vehicle in VEHICLES:
        for key, controller in KEYS.items():
            s = _summary(vehicle, key)
            if s is None:
                missing.append(f"{vehicle}/{key}")
                continue
            cells = []
            for scenario in SCENARIOS:
                for which in ("defaults", "tuned"):
                    cells.append(_cell(s["test"][which]["per_scenario"][scenario]))
            gains = _gains(s) if vehicle != "paper" else "(see README.md)"
            lines.append(f"| {vehicle} | `{controller}` | " + " | ".join(cells) + f" | {gains} |")
    lines += [
        "",
        "## The paper's controller against each Lee baseline, on the same test seeds",
        "",
        "The ratio of the two mean RMS position errors, where both completed all 5 test runs "
        "(defaults against defaults, tuned against tuned); otherwise who completed all 5.",
        "",
        "| vehicle | scenario | gains | vs `lee_oracle` | vs `lee_estimated` | vs `lee_ins` |",
        "|---|---|---|--:|--:|--:|",
    ]
    for vehicle in VEHICLES:
        paper = _summary(vehicle, "paper")
        if paper is None:
            continue
        for scenario in SCENARIOS:
            for which in ("defaults", "tuned"):
                p, p_ok = _value(paper, which, scenario)
                cells = []
                for key in ("lee_oracle", "lee_estimated", "lee_ins"):
                    s = _summary(vehicle, key)
                    if s is None:
                        cells.append("(not tuned)")
                        continue
                    q, q_ok = _value(s, which, scenario)
                    if p_ok and q_ok:
                        r = q / p
                        cells.append(
                            f"paper {r:.2g}x better" if r >= 1 else f"Lee {1 / r:.2g}x better"
                        )
                    elif p_ok:
                        cells.append("only the paper's completes")
                    elif q_ok:
                        cells.append("only Lee completes")
                    else:
                        cells.append("neither completes")
                lines.append(f"| {vehicle} | {scenario} | {which} | " + " | ".join(cells) + " |")
    if missing:
        lines += ["", "Not tuned (yet): " + ", ".join(missing) + "."]
    return "\n".join(lines) + "\n"


def main() -> int:
    out = ROOT / "vehicles.md"
    out.write_text(table(), encoding="utf-8")
    print(f"wrote {out}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
