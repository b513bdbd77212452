"""Metrics: pure functions over a recorded :class:`~quadmj.episode.Episode`.

Every metric name carries its SI unit. Vector metrics end in ``_xyz`` (x, y, z) or ``_rpy``
(roll, pitch, yaw). A threshold passes when the value is at most the limit, except for the names
in :data:`LOWER_BOUND_METRICS`, which must be at least the limit. See docs/metrics.md.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from quadmj.episode import Episode
from quadmj.rotations import wrap_angle

METRIC_DOCS: dict[str, str] = {
    "position_error_rms_m": "RMS over the run of |p - p_d| [m]",
    "position_error_max_m": "max over the run of |p - p_d| [m]",
    "position_error_rms_m_xyz": "per-axis RMS of p - p_d [m]",
    "position_error_max_m_xyz": "per-axis max of |p - p_d| [m]",
    "position_error_final_m": "|p - p_d| at the last sample [m]",
    "attitude_error_max_rad_rpy": (
        "per-axis max |true Euler - the controller's commanded attitude| [rad] (roll, pitch, yaw;"
        " against the raw yaw reference and zero roll/pitch when the controller reports none)"
    ),
    "yaw_error_max_rad": (
        "max |wrap(psi - psi_c)| against the yaw the controller tracks (its filtered reference"
        " where it has one) [rad]"
    ),
    "yaw_reference_error_max_rad": "max |wrap(psi - psi_d)| against the raw yaw reference [rad]",
    "tilt_max_rad": "max tilt angle of the body z axis from vertical [rad]",
    "settling_time_s": (
        "after each position-reference step (trajectory step times), time until |p - p_d| stays"
        " within 2 % of the step's displacement; max over steps [s] (null: no step)"
    ),
    "yaw_settling_time_s": (
        "after each yaw step, time until |wrap(psi - psi_d)| stays within 2 % of the step; max"
        " over steps [s] (null: no yaw step)"
    ),
    "barrier_margin_min": "min over the run of 1 - |e|/kb over the roll and pitch barriers [-]",
    "rotor_saturation_fraction": "fraction of physics steps with a rotor command at a limit [-]",
    "allocation_saturation_fraction": (
        "fraction of control ticks where the controller's own allocation saturated [-]"
    ),
    "guard_fraction": "fraction of control ticks where the controller's U guard acted [-]",
    "rotor_speed_max_rad_s": "max rotor speed [rad/s]",
    "rotor_speed_min_rad_s": "min rotor speed [rad/s]",
    "control_effort_rms_n": (
        "RMS over time of the rotor thrusts' deviation from hover, sqrt(mean sum_i (f_i - mg/4)^2)"
        " [N]"
    ),
    "controller_step_us_mean": "mean wall time of one controller tick [us] (machine-dependent)",
    "controller_step_us_p99": "99th percentile of the controller tick wall time [us]",
    "realtime_factor": "simulated time / wall time of the run loop [-] (machine-dependent)",
    "simulated_time_s": "simulated time until the end or the early stop [s]",
    "uses_velocity": "true when the controller read the true velocity (oracle channel)",
}

KNOWN_METRICS: frozenset[str] = frozenset(METRIC_DOCS)
LOWER_BOUND_METRICS: frozenset[str] = frozenset({"barrier_margin_min", "realtime_factor"})
# Metrics that depend on the machine, not the physics: never compared bit for bit.
TIMING_METRICS: frozenset[str] = frozenset(
    {"controller_step_us_mean", "controller_step_us_p99", "realtime_factor"}
)


def _f(x: float) -> float | None:
    x = float(x)
    return x if math.isfinite(x) else None


def _settle(t: np.ndarray, err: np.ndarray, ts: float, t_end: float, band: float) -> float:
    """Time after ts until err stays <= band up to t_end (inf if it never does)."""
    idx = np.nonzero((t >= ts) & (t < t_end))[0]
    if idx.size == 0:
        return math.nan
    outside = np.nonzero(err[idx] > band)[0]
    if outside.size == 0:
        return 0.0
    last = outside[-1]
    if last + 1 >= idx.size:
        return math.inf
    return float(t[idx[last + 1]] - ts)


def _windows(t: np.ndarray, step_times: Sequence[float]) -> list[tuple[float, int, int]]:
    """(step time, first row, last row before the next step) for steps inside the episode."""
    times = sorted(s for s in step_times if t[0] <= s <= t[-1])
    out = []
    for j, ts in enumerate(times):
        t_end = times[j + 1] if j + 1 < len(times) else t[-1] + 1.0
        i0 = int(np.searchsorted(t, ts))
        i1 = max(int(np.searchsorted(t, t_end)) - 1, i0)
        out.append((ts, i0, i1))
    return out


def settling_times(
    ep: Episode, position_steps: Sequence[float], yaw_steps: Sequence[float]
) -> tuple[float | None, float | None]:
    """(position, yaw) 2 % settling times, max over the reference's steps (None: no such step).

    A position step's size is the reference displacement from the step to the next step (or the
    end); a yaw step's size is the jump of the yaw reference across it. The settling time is the
    time after the step from which the error stays inside 2 % of that size until the next step
    (infinite, reported as null, if it never does).
    """
    t = ep.t
    if len(t) == 0:
        return None, None
    pos_out: list[float] = []
    yaw_out: list[float] = []
    pd = ep["reference/position"]
    yd = ep["reference/yaw"]
    wins = _windows(t, yaw_steps)
    for k, (ts, i0, _) in enumerate(wins):
        t_end = wins[k + 1][0] if k + 1 < len(wins) else t[-1] + 1.0
        jump = abs(float(wrap_angle(np.array(yd[i0] - yd[max(i0 - 1, 0)]))))
        if jump > 1e-9:
            err = np.abs(wrap_angle(ep["truth/euler"][:, 2] - yd))
            yaw_out.append(_settle(t, err, ts, t_end, 0.02 * jump))
    wins = _windows(t, position_steps)
    for k, (ts, i0, i1) in enumerate(wins):
        t_end = wins[k + 1][0] if k + 1 < len(wins) else t[-1] + 1.0
        disp = float(np.linalg.norm(pd[i1] - pd[i0]))
        if disp > 1e-9:
            err = np.linalg.norm(ep["error/position"], axis=1)
            pos_out.append(_settle(t, err, ts, t_end, 0.02 * disp))
    pos = max(pos_out) if pos_out else None
    yw = max(yaw_out) if yaw_out else None
    return pos, yw


def compute_metrics(
    ep: Episode,
    position_steps: Sequence[float] = (),
    yaw_steps: Sequence[float] = (),
    tick_ns: np.ndarray | None = None,
    wall_s: float | None = None,
    hover_force: float | None = None,
    uses_velocity: bool = False,
) -> dict[str, Any]:
    """All metrics of an episode (JSON-ready: floats, lists of floats, bools, None).

    Args:
      ep: the episode.
      position_steps, yaw_steps: the reference's step times (for settling times).
      tick_ns: wall time of each controller tick [ns].
      wall_s: wall time of the run loop [s].
      hover_force: m g / 4 of the plant [N] (for the control effort); default from ``ep.meta``.
      uses_velocity: whether the controller read the true velocity.
    """
    n = len(ep)
    out: dict[str, Any] = {name: None for name in METRIC_DOCS}
    out["uses_velocity"] = bool(uses_velocity)
    out["simulated_time_s"] = float(ep.meta.get("simulated_time_s", ep.t[-1] if n else 0.0))
    if tick_ns is not None and len(tick_ns):
        us = np.asarray(tick_ns, dtype=float) / 1e3
        out["controller_step_us_mean"] = float(us.mean())
        out["controller_step_us_p99"] = float(np.percentile(us, 99))
    if wall_s:
        out["realtime_factor"] = out["simulated_time_s"] / wall_s
    if n == 0:
        return out
    e = ep["error/position"]
    en = np.linalg.norm(e, axis=1)
    out["position_error_rms_m"] = _f(np.sqrt(np.mean(en**2)))
    out["position_error_max_m"] = _f(en.max())
    out["position_error_rms_m_xyz"] = [_f(x) for x in np.sqrt(np.mean(e**2, axis=0))]
    out["position_error_max_m_xyz"] = [_f(x) for x in np.abs(e).max(axis=0)]
    out["position_error_final_m"] = _f(en[-1])
    eul = ep["truth/euler"]
    yd = ep["reference/yaw"]
    if "controller/attitude_commanded" in ep:
        cmd = ep["controller/attitude_commanded"]
    else:
        cmd = np.column_stack([np.zeros(n), np.zeros(n), yd])
    att = np.abs(wrap_angle(eul - cmd))
    out["attitude_error_max_rad_rpy"] = [_f(x) for x in att.max(axis=0)]
    out["yaw_error_max_rad"] = _f(att[:, 2].max())
    out["yaw_reference_error_max_rad"] = _f(np.abs(wrap_angle(eul[:, 2] - yd)).max())
    q = ep["truth/quaternion"]
    bz = 1.0 - 2.0 * (q[:, 1] ** 2 + q[:, 2] ** 2)  # R33: cosine of the tilt
    out["tilt_max_rad"] = _f(np.arccos(np.clip(bz, -1.0, 1.0)).max())
    pos_settle, yaw_settle = settling_times(ep, position_steps, yaw_steps)
    out["settling_time_s"] = None if pos_settle is None else _f(pos_settle)
    out["yaw_settling_time_s"] = None if yaw_settle is None else _f(yaw_settle)
    if "controller/barrier_margin" in ep:
        out["barrier_margin_min"] = _f(ep["controller/barrier_margin"].min())
    out["rotor_saturation_fraction"] = float(ep["rotor/saturated"].mean())
    sub = int(ep.meta.get("control_substeps", 1))  # the controller ticked every sub rows
    if "controller/saturated" in ep:
        out["allocation_saturation_fraction"] = float(ep["controller/saturated"][::sub].mean())
    if "controller/guard" in ep:
        out["guard_fraction"] = float(ep["controller/guard"][::sub].mean())
    w = ep["rotor/speed"]
    out["rotor_speed_max_rad_s"] = _f(w.max())
    out["rotor_speed_min_rad_s"] = _f(w.min())
    hf = hover_force if hover_force is not None else ep.meta.get("hover_force_n")
    if hf is not None:
        dev = ep["rotor/force"] - hf
        out["control_effort_rms_n"] = _f(np.sqrt(np.mean(np.sum(dev**2, axis=1))))
    return out


def evaluate_thresholds(
    metrics: Mapping[str, Any], thresholds: Mapping[str, Any]
) -> list[dict[str, Any]]:
    """Checks each threshold; returns one row per threshold (metric, value, limit, passed).

    A missing (None) value fails its threshold: a metric that could not be computed (e.g. a run
    that never settled) is not a pass.
    """
    rows = []
    for name, limit in thresholds.items():
        value = metrics.get(name)
        lower = name in LOWER_BOUND_METRICS
        if isinstance(limit, list | tuple):
            ok = (
                isinstance(value, list | tuple)
                and len(value) == len(limit)
                and all(
                    v is not None and (v >= lim if lower else v <= lim)
                    for v, lim in zip(value, limit, strict=True)
                )
            )
        elif isinstance(value, bool) or value is None or isinstance(value, list | tuple):
            ok = False
        else:
            ok = value >= limit if lower else value <= limit
        rows.append(
            {
                "metric": name,
                "value": value,
                "limit": list(limit) if isinstance(limit, tuple) else limit,
                "bound": "min" if lower else "max",
                "passed": bool(ok),
            }
        )
    return rows
