"""Air results per vehicle (issue 21 point 5) into docs/results/air/: results.md, .json, a plot.

For each vehicle with air numerics (hummingbird, crazyflie, px4_quadx) this runs its shipped air
scenarios (``scenarios/<vehicle>_{circle_air,figure8_air,wind_dryden,gust,ground_effect}.yaml``)
with the paper's controller (``hierarchical_blf``, which models no drag) and the three Lee
baselines (``lee_estimated``, ``lee_ins``, ``lee_oracle`` with its velocity oracle), each with its
default gains for the vehicle; the Dryden scenarios over seeds 0..N-1 (``--seeds``). It then
measures the steady errors against their closed forms (hovering in a constant 5 m/s wind: the
steady tilt and offset; level flight at constant speed in still air: the steady tilt) and the
onboard estimator's tilt error with the air on and off (``plant.aerodynamics=off``).

    python docs/make_air_results.py                 # about 4 min of CPU
    python docs/make_air_results.py --jobs 2 --seeds 10 --out docs/results/air

The closed forms are solved here from AERO_SPEC section 2 directly (the equations written out
below, not quadmj.aero's code), with the coefficients read from the vehicle's compiled MJCF (its
one source): all four rotors at one thrust ``t``, body rates zero, so every hub sees the CoM's
airspeed; the runs hover 20 m up, where the ground effect is below 3e-6 of the thrust.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from collections.abc import Sequence
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np

REPO = Path(__file__).resolve().parent.parent
OUT = REPO / "docs" / "results" / "air"
VEHICLES = ("hummingbird", "crazyflie", "px4_quadx")
KINDS = ("circle_air", "figure8_air", "wind_dryden", "gust", "ground_effect")
CONTROLLERS: dict[str, tuple[str, ...]] = {
    "paper": ("controller.name=hierarchical_blf",),
    "lee_estimated": ("controller.name=lee_estimated",),
    "lee_ins": ("controller.name=lee_ins",),
    "lee_oracle": ("controller.name=lee_oracle", "controller.oracle=[velocity]"),
}
OFF_KINDS = ("circle_air", "figure8_air", "ground_effect")  # in a vacuum, wind does nothing
WIND = 5.0  # m/s, the constant wind of the steady-hover check
LEVEL_SPEED = {"hummingbird": 3.0, "crazyflie": 2.0, "px4_quadx": 3.0}  # m/s, level flight
ALTITUDE = 20.0  # m, for the steady checks (ground effect (R/4z)^2 < 3e-6)


def _one(job: tuple[str, str, str, tuple[str, ...]]) -> dict[str, Any]:
    """Run one scenario file with overrides; the numbers the tables need."""
    from quadmj.scenario import load_scenario
    from quadmj.simulate import run

    key, kind, path, overrides = job
    sc = load_scenario(path, ["statistics=null", *overrides])
    bias = kind in KINDS and "|paper|air|0" in key  # the thrust-axis tilt bias, seed 0
    keep = kind in ("steady", "level") or bias
    r = run(sc, keep_episode=keep)
    m = r.metrics
    out: dict[str, Any] = {
        "key": key,
        "termination": r.termination.value,
        "completed": r.termination.value in ("completed", "touched_down"),
        "passed": bool(r.passed),
        "position_error_max_m": m.get("position_error_max_m"),
        "position_error_rms_m": m.get("position_error_rms_m"),
        "tilt_estimate_error_max_rad": m.get("tilt_estimate_error_max_rad"),
        "tilt_estimate_error_rms_rad": m.get("tilt_estimate_error_rms_rad"),
        "rotor_saturation_fraction": m.get("rotor_saturation_fraction"),
        "simulated_time_s": m.get("simulated_time_s"),
    }
    if bias:
        s = r.episode.series
        f = np.asarray(s["measurement/specific_force"])
        late = int(3.0 / sc.timestep)
        ang = np.arctan2(np.hypot(f[late:, 0], f[late:, 1]), f[late:, 2])
        out["thrust_axis_tilt_bias_mean_rad"] = float(ang.mean())
        out["thrust_axis_tilt_bias_max_rad"] = float(ang.max())
        out["airspeed_max_m_s"] = float(
            np.linalg.norm(np.asarray(s["truth/airspeed"]), axis=1).max()
        )
        out["aero_force_xy_max_n"] = float(np.hypot(*np.asarray(s["aero/force"])[:, :2].T).max())
    if kind in ("steady", "level"):
        s = r.episode.series
        q = np.asarray(s["truth/quaternion"])
        tilt = np.arccos(np.clip(1.0 - 2.0 * (q[:, 1] ** 2 + q[:, 2] ** 2), -1.0, 1.0))
        n = len(tilt)
        w = slice(n - int(1.0 / sc.timestep), n)  # the last second
        out["tilt_rad"] = float(tilt[w].mean())
        out["tilt_spread_rad"] = float(np.ptp(tilt[w]))
        out["offset_x_m"] = float(np.asarray(s["error/position"])[w, 0].mean())
        out["speed_m_s"] = float(np.linalg.norm(np.asarray(s["truth/velocity"])[w], axis=1).mean())
        out["reference_acceleration_max_m_s2"] = float(
            np.linalg.norm(np.asarray(s["reference/acceleration"])[w], axis=1).max()
        )
    return out


# ------------------------------------------------------------------ closed forms (AERO_SPEC 2)


def _vehicle(vehicle: str) -> dict[str, Any]:
    """Mass, g, k, the air coefficients and the controllers' gains, from the vehicle's MJCF."""
    from quadmj.plant import aero_params
    from quadmj.scenario import load_scenario
    from quadmj.simulate import build

    path = REPO / "scenarios" / f"{vehicle}_gust.yaml"
    setup = build(load_scenario(path, ["statistics=null"]))
    a = aero_params(setup.plant.model)
    assert a is not None
    nom = setup.nominal
    gains = {}
    for name, ov in CONTROLLERS.items():
        gains[name] = build(load_scenario(path, ["statistics=null", *ov])).controller.gains
    return {
        "mass": nom.mass,
        "g": nom.gravity,
        "k": nom.thrust_factor,
        "k_d": a.rotor_drag,
        "k_z": a.induced_inflow,
        "k_h": a.translational_lift,
        "c_d": tuple(a.frame_drag),
        "gains": gains,
    }


def _aero_world(veh: dict[str, Any], theta: float, t: float, air_x: float) -> np.ndarray:
    """World-frame aerodynamic force (thrust excluded) on the vehicle pitched by ``theta`` about y,
    four rotors at thrust ``t`` each, the air moving at ``-air_x`` along world x relative to it."""
    c, s = math.cos(theta), math.sin(theta)
    rot = np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])
    v_a = rot.T @ np.array([air_x, 0.0, 0.0])  # body airspeed; Omega = 0: every hub sees v_a
    w = math.sqrt(t / veh["k"])
    per_rotor = np.array(
        [-w * veh["k_d"] * v_a[0], -w * veh["k_d"] * v_a[1], -w * veh["k_z"] * v_a[2]]
    )
    per_rotor[2] += veh["k_h"] * (v_a[0] ** 2 + v_a[1] ** 2)  # translational lift
    frame = -np.linalg.norm(v_a) * np.asarray(veh["c_d"]) * v_a
    return rot @ (4.0 * per_rotor + frame)


def equilibrium(veh: dict[str, Any], air_x: float) -> tuple[float, float]:
    """Pitch and per-rotor thrust of the unaccelerated equilibrium with airspeed ``air_x`` along
    world x: world x and z forces zero (Newton on (theta, t) with a numerical Jacobian)."""

    def res(x: np.ndarray) -> np.ndarray:
        theta, t = x
        f = _aero_world(veh, theta, t, air_x)
        f += 4.0 * t * np.array([math.sin(theta), 0.0, math.cos(theta)])
        return np.array([f[0], f[2] - veh["mass"] * veh["g"]])

    x = np.array([0.0, veh["mass"] * veh["g"] / 4.0])
    for _ in range(50):
        r = res(x)
        jac = np.empty((2, 2))
        for j, h in enumerate((1e-7, 1e-7 * x[1])):
            d = np.zeros(2)
            d[j] = h
            jac[:, j] = (res(x + d) - r) / h
        step = np.linalg.solve(jac, r)
        x = x - step
        if np.abs(step).max() < 1e-15:
            break
    return float(x[0]), float(x[1])


def steady_offset(veh: dict[str, Any], controller: str, theta: float, t: float) -> float:
    """The x offset where the controller's position law balances the aerodynamic x force:
    the paper's m kp tanh(e) (xy_levels false: CONTROL_SPEC 4), Lee's m kx e."""
    a_x = float(_aero_world(veh, theta, t, -WIND)[0])
    g = veh["gains"][controller]
    m = veh["mass"]
    if controller == "paper":
        if g["xy_levels"]:
            lp = g["Lp"]
            return lp / g["kp"][0] * math.atanh(a_x / (m * lp))
        return math.atanh(a_x / (m * g["kp"][0]))
    return a_x / (m * g["kx"][0])


# ------------------------------------------------------------------ the jobs


def _jobs(seeds: int) -> list[tuple[str, str, str, tuple[str, ...]]]:
    jobs = []
    for v in VEHICLES:
        for kind in KINDS:
            path = str(REPO / "scenarios" / f"{v}_{kind}.yaml")
            n = seeds if kind == "wind_dryden" else 1  # the others have no random input
            for c, ov in CONTROLLERS.items():
                for s in range(n):
                    jobs.append((f"{v}|{kind}|{c}|air|{s}", kind, path, (*ov, f"seed={s}")))
                if kind in OFF_KINDS:
                    off = (*ov, "plant.aerodynamics=off")
                    jobs.append((f"{v}|{kind}|{c}|off|0", kind, path, off))
        gust = str(REPO / "scenarios" / f"{v}_gust.yaml")
        wind = f"disturbances.wind=[{{type: constant, value: [{WIND}, 0, 0]}}]"
        hover = (wind, f"initial.position=[0, 0, {ALTITUDE}]", "duration=20")
        for c, ov in CONTROLLERS.items():
            jobs.append((f"{v}|steady|{c}|air|0", "steady", gust, (*ov, *hover)))
        speed = LEVEL_SPEED[v]
        radius = 2000.0  # so wide it is a straight line: V^2/R <= 4.5e-3 m/s^2
        period = 2.0 * math.pi * radius / speed
        circle = (
            f"reference={{type: circle, params: {{radius: {radius}, period: {period!r}, ramp: 5}}}}"
        )
        level = ("disturbances={}", f"initial.position=[0, 0, {ALTITUDE}]", "duration=20", circle)
        for c, ov in CONTROLLERS.items():
            jobs.append((f"{v}|level|{c}|air|0", "level", gust, (*ov, *level)))
    return jobs


def _stat(rows: list[dict[str, Any]], key: str, how: str = "median") -> float | None:
    vals = [r[key] for r in rows if r.get(key) is not None]
    if not vals:
        return None
    return float(np.median(vals) if how == "median" else np.max(vals))


def summarise(results: list[dict[str, Any]], seeds: int) -> dict[str, Any]:
    by: dict[tuple[str, ...], list[dict[str, Any]]] = {}
    for r in results:
        v, kind, c, air, _ = r["key"].split("|")
        by.setdefault((v, kind, c, air), []).append(r)
    out: dict[str, Any] = {"seeds": seeds, "wind_m_s": WIND, "vehicles": {}}
    for v in VEHICLES:
        veh = _vehicle(v)
        d: dict[str, Any] = {"scenarios": {}, "steady_hover": {}, "level_flight": {}}
        for kind in KINDS:
            for c in CONTROLLERS:
                rows = by[(v, kind, c, "air")]
                cell = {
                    "runs": len(rows),
                    "completed": sum(r["completed"] for r in rows) / len(rows),
                    "passed": sum(r["passed"] for r in rows) / len(rows),
                    "position_error_max_m": _stat(rows, "position_error_max_m"),
                    "position_error_rms_m": _stat(rows, "position_error_rms_m"),
                    "tilt_estimate_error_max_rad": _stat(rows, "tilt_estimate_error_max_rad"),
                    "terminations": sorted({r["termination"] for r in rows}),
                }
                if c == "paper":
                    r0 = next(r for r in rows if r["key"].endswith("|0"))
                    for k in ("thrust_axis_tilt_bias_mean_rad", "thrust_axis_tilt_bias_max_rad",
                              "airspeed_max_m_s", "aero_force_xy_max_n"):  # fmt: skip
                        cell[k] = r0[k]
                if (v, kind, c, "off") in by:
                    off = by[(v, kind, c, "off")][0]
                    keys = ("termination", "position_error_max_m", "position_error_rms_m",
                            "tilt_estimate_error_max_rad")  # fmt: skip
                    cell["off"] = {k: off[k] for k in keys}
                d["scenarios"].setdefault(kind, {})[c] = cell
        theta, t = equilibrium(veh, -WIND)
        for c in CONTROLLERS:
            r = by[(v, "steady", c, "air")][0]
            d["steady_hover"][c] = {
                "tilt_rad": r["tilt_rad"],
                "tilt_closed_form_rad": abs(theta),
                "offset_x_m": r["offset_x_m"],
                "offset_closed_form_m": steady_offset(veh, c, theta, t),
                "termination": r["termination"],
            }
        for c in CONTROLLERS:
            r = by[(v, "level", c, "air")][0]
            th, _ = equilibrium(veh, r["speed_m_s"])
            lean = math.atan(r["reference_acceleration_max_m_s2"] / veh["g"])  # centripetal, V^2/R
            d["level_flight"][c] = {
                "speed_m_s": r["speed_m_s"],
                "tilt_rad": r["tilt_rad"],
                "tilt_closed_form_rad": math.acos(math.cos(th) * math.cos(lean)),
                "tilt_closed_form_straight_rad": abs(th),
                "reference_acceleration_max_m_s2": r["reference_acceleration_max_m_s2"],
            }
        out["vehicles"][v] = d
    return out


def _mm(x: float | None) -> str:
    return "-" if x is None else f"{1e3 * x:.3g}"


def _head(first: str) -> list[str]:
    cols = (first, *CONTROLLERS)
    return ["| " + " | ".join(cols) + " |", "|---" * len(cols) + "|"]


INTRO = (
    "Each vehicle flies in its own air (the MJCF's coefficients); every controller with its "
    "default gains for the vehicle. Dryden scenarios: seeds 0..{n}, medians over the seeds; the "
    "others have no random input (one run). *completed*: the share of runs that ended normally "
    "(completed, or touched down on a ground-effect descent); *passes*: the share that also met "
    "the scenario's thresholds, which were set from the paper's controller (measured x 1.5), so "
    "for the Lee baselines they are the paper's numbers, not theirs."
)
STEADY = (
    "Steady hover in a constant {w:g} m/s wind, 20 m up (mean of the last second of 20 s) "
    "against the closed form (tilt: the equilibrium of AERO_SPEC 2, the same for every "
    "controller; offset: where the position law balances the aerodynamic force, the paper's "
    "`m kp tanh(e)`, Lee's `m kx e`):"
)
LEVEL = (
    "Level flight at constant speed in still air (the last second of 20 s on a circle of radius "
    "2 km after a 5 s spin-up, 20 m up) against the closed form at the measured speed: the "
    "equilibrium pitch combined with the circle's centripetal lean atan(V^2/(R g)) (at most "
    "4.6e-4 rad):"
)


BIAS = (
    "What a thrust-axis estimator (one that takes the specific force for (T/m) e3) would read "
    "as tilt: the angle between the measured specific force and body z, over t > 3 s of the "
    "paper's controller's seed-0 run, against the onboard estimator's tilt-estimate error "
    '(docs/estimation.md, "Drag is not tilt"):'
)


def write_md(s: dict[str, Any], path: Path, command: str) -> None:
    made = f'Written by `{command}` (docs/vehicles.md, "With air").'
    L = ["# Air results per vehicle", "", made, INTRO.format(n=s["seeds"] - 1), ""]
    for v, d in s["vehicles"].items():
        L += [f"## {v}", "", "Position error max / RMS [mm], completed, passes:", ""]
        L += _head("scenario")
        for kind, cells in d["scenarios"].items():
            row = [f"`{v}_{kind}`"]
            for c in CONTROLLERS:
                x = cells[c]
                err = f"{_mm(x['position_error_max_m'])} / {_mm(x['position_error_rms_m'])}"
                row.append(f"{err}, {x['completed']:.0%}, {x['passed']:.0%}")
            L.append("| " + " | ".join(row) + " |")
        L += ["", "The same with `plant.aerodynamics=off`, max / RMS [mm]:", ""]
        L += _head("scenario")
        for kind in OFF_KINDS:
            row = [f"`{v}_{kind}`"]
            for c in CONTROLLERS:
                o = d["scenarios"][kind][c]["off"]
                err = f"{_mm(o['position_error_max_m'])} / {_mm(o['position_error_rms_m'])}"
                ok = o["termination"] in ("completed", "touched_down")
                row.append(err if ok else f"{err} ({o['termination']})")
            L.append("| " + " | ".join(row) + " |")
        L += ["", STEADY.format(w=s["wind_m_s"]), ""]
        L += ["| controller | tilt [rad] | closed form | offset x [mm] | closed form |"]
        L += ["|---|---|---|---|---|"]
        for c, x in d["steady_hover"].items():
            tilt = f"{x['tilt_rad']:.7f} | {x['tilt_closed_form_rad']:.7f}"
            off = f"{1e3 * x['offset_x_m']:.5g} | {1e3 * x['offset_closed_form_m']:.5g}"
            L.append(f"| {c} | {tilt} | {off} |")
        L += ["", LEVEL, ""]
        L += ["| controller | speed [m/s] | tilt [rad] | closed form | V^2/R [m/s^2] |"]
        L += ["|---|---|---|---|---|"]
        for c, x in d["level_flight"].items():
            tilt = f"{x['tilt_rad']:.6f} | {x['tilt_closed_form_rad']:.6f}"
            acc = x["reference_acceleration_max_m_s2"]
            L.append(f"| {c} | {x['speed_m_s']:.4f} | {tilt} | {acc:.1e} |")
        L += ["", "The onboard estimator, tilt-estimate error max [rad], air on / off:", ""]
        L += _head("scenario")
        for kind, cells in d["scenarios"].items():
            row = [f"`{v}_{kind}`"]
            for c in CONTROLLERS:
                on = cells[c]["tilt_estimate_error_max_rad"]
                off = cells[c].get("off", {}).get("tilt_estimate_error_max_rad")
                row.append(f"{on:.2g} / {'-' if off is None else f'{off:.2g}'}")
            L.append("| " + " | ".join(row) + " |")
        L += ["", BIAS, ""]
        L += ["| scenario | airspeed max [m/s] | aero force xy max [N] | thrust-axis tilt bias "
              "mean, max [rad] | tilt-estimate error max [rad] |"]  # fmt: skip
        L += ["|---|---|---|---|---|"]
        for kind, cells in d["scenarios"].items():
            x = cells["paper"]
            mean, top = x["thrust_axis_tilt_bias_mean_rad"], x["thrust_axis_tilt_bias_max_rad"]
            b = f"{mean:.3f}, {top:.3f}"
            L.append(f"| `{v}_{kind}` | {x['airspeed_max_m_s']:.2f} | "
                     f"{x['aero_force_xy_max_n']:.3g} | {b} | "
                     f"{x['tilt_estimate_error_max_rad']:.2g} |")  # fmt: skip
        L.append("")
    path.write_text("\n".join(L))


def plot(s: dict[str, Any], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(s["vehicles"]), figsize=(13, 3.8), sharey=True)
    width = 0.8 / len(CONTROLLERS)
    for ax, (v, d) in zip(axes, s["vehicles"].items(), strict=True):
        for j, c in enumerate(CONTROLLERS):
            vals = [d["scenarios"][k][c]["position_error_max_m"] or np.nan for k in KINDS]
            ax.bar(np.arange(len(KINDS)) + (j - 1.5) * width, vals, width, label=c)
        ax.set_yscale("log")
        ax.set_xticks(range(len(KINDS)), [k.replace("_air", "") for k in KINDS], rotation=30)
        ax.set_title(v)
        ax.grid(axis="y", alpha=0.3)
    axes[0].set_ylabel("position error max [m] (Dryden: median)")
    axes[-1].legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)


def main(argv: Sequence[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--seeds", type=int, default=10, help="seeds of the Dryden scenarios")
    p.add_argument("--jobs", type=int, default=1)
    p.add_argument("--out", type=Path, default=OUT)
    a = p.parse_args(argv)
    jobs = _jobs(a.seeds)
    print(f"{len(jobs)} runs", file=sys.stderr, flush=True)
    if a.jobs > 1:
        with ProcessPoolExecutor(a.jobs) as ex:
            results = list(ex.map(_one, jobs, chunksize=4))
    else:
        results = [_one(j) for j in jobs]
    s = summarise(results, a.seeds)
    a.out.mkdir(parents=True, exist_ok=True)
    (a.out / "results.json").write_text(json.dumps(s, indent=1) + "\n")
    cmd = "python docs/make_air_results.py" + ("" if a.seeds == 10 else f" --seeds {a.seeds}")
    write_md(s, a.out / "results.md", cmd)
    plot(s, a.out / "position_error.png")
    print(f"wrote {a.out}/results.md, results.json, position_error.png", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
