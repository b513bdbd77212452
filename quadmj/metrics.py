"""Metrics: pure functions over a recorded :class:`~quadmj.episode.Episode`.

Every metric name carries its SI unit. Vector metrics end in ``_xyz`` (x, y, z) or ``_rpy``
(roll, pitch, yaw). A threshold passes when the value is at most the limit, except for the names
in :data:`LOWER_BOUND_METRICS`, which must be at least the limit. See docs/metrics.md.
"""

from __future__ import annotations

import math
from collections import Counter
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from quadmj.episode import Episode
from quadmj.rotations import TWO_PI, wrap_angle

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
    "uses_attitude_oracle": (
        "true when the controller flew on the true attitude (oracle channel 'attitude', an"
        " ablation) instead of the onboard estimate"
    ),
    "uses_estimated_velocity": (
        "true when the controller's velocity is an estimate (the onboard estimator's, or finite"
        " differences of the position): no oracle, but not velocity-free either"
    ),
    "attitude_estimate_error_max_rad_rpy": (
        "per-axis max |wrap(estimated - true Euler angle)| of the onboard estimate [rad]"
    ),
    "attitude_estimate_error_rms_rad_rpy": "per-axis RMS of the same error [rad]",
    "tilt_estimate_error_max_rad": (
        "max angle between the estimated and the true vertical seen from the body (heading-free"
        " tilt error of the estimate) [rad]"
    ),
    "tilt_estimate_error_rms_rad": "RMS of the same angle [rad]",
    "gyro_bias_estimate_error_rms_rad_s_xyz": (
        "per-axis RMS of the gyro-bias estimate minus the true gyro bias, body axes [rad/s]"
    ),
    "gyro_bias_estimate_error_final_rad_s_xyz": "the same error at the last sample [rad/s]",
    "yaw_drift_rate_rad_s": (
        "|slope| of a least-squares line through the (unwrapped) yaw error of the estimate over"
        " the run [rad/s]: the heading drift, e.g. from a z-gyro bias (yaw is not observable)"
    ),
}

KNOWN_METRICS: frozenset[str] = frozenset(METRIC_DOCS)
LOWER_BOUND_METRICS: frozenset[str] = frozenset({"barrier_margin_min", "realtime_factor"})
# Metrics that depend on the machine, not the physics: never compared bit for bit.
TIMING_METRICS: frozenset[str] = frozenset(
    {"controller_step_us_mean", "controller_step_us_p99", "realtime_factor"}
)


def _f(x: Any) -> float | None:
    x = float(x)
    return x if math.isfinite(x) else None


class ExactSum:
    """The correctly rounded sum of float64 values, added in any number of pieces.

    The sum does not depend on how the values are split or ordered, so a metric summed chunk by
    chunk during a run (:class:`OnlineMetrics`) equals the same metric summed over the whole
    array (:func:`compute_metrics`) bit for bit; a plain ``np.sum`` would not (its pairwise tree
    depends on the array length). Each finite value is an integer multiple of 2**-1126
    (``mantissa * 2**(exponent - 53)``), so the running total is a Python integer; non-finite
    values follow IEEE rules (NaN, or +inf and -inf together, give NaN).
    """

    __slots__ = ("_nan", "_neg_inf", "_pos_inf", "_total")
    _BIAS = 1126  # 1073 (smallest frexp exponent) + 53 mantissa bits

    def __init__(self) -> None:
        self._total = 0
        self._nan = self._pos_inf = self._neg_inf = False

    def add(self, values: np.ndarray) -> ExactSum:
        x = np.asarray(values, dtype=np.float64).reshape(-1)
        finite = np.isfinite(x)
        if not finite.all():
            bad = x[~finite]
            self._nan |= bool(np.isnan(bad).any())
            self._pos_inf |= bool((bad == np.inf).any())
            self._neg_inf |= bool((bad == -np.inf).any())
            x = x[finite]
        x = x[x != 0.0]
        if x.size == 0:
            return self
        frac, exp = np.frexp(x)
        mant = (frac * 2.0**53).astype(np.int64)  # exact: |mant| < 2**53
        hi, lo = mant >> 26, mant & ((1 << 26) - 1)  # mant = hi * 2**26 + lo, arithmetic shift
        # values grouped by exponent: bin k holds the exponent e0 + k (bincount, no sort)
        exp = exp.astype(np.int64)
        e0 = int(exp.min())
        group = exp - e0
        shift0 = e0 + self._BIAS - 53
        for start in range(0, x.size, 1 << 24):  # float64 sums of < 2**24 parts stay exact
            sl = slice(start, start + (1 << 24))
            his = np.bincount(group[sl], weights=hi[sl])
            los = np.bincount(group[sl], weights=lo[sl])
            used = np.nonzero((his != 0.0) | (los != 0.0))[0]
            parts = zip(used.tolist(), his[used].tolist(), los[used].tolist(), strict=True)
            for k, h, lo_ in parts:
                self._total += ((int(h) << 26) + int(lo_)) << (shift0 + k)
        return self

    def value(self) -> float:
        if self._nan or (self._pos_inf and self._neg_inf):
            return math.nan
        if self._pos_inf:
            return math.inf
        if self._neg_inf:
            return -math.inf
        try:
            return self._total / (1 << self._BIAS)  # int / int: correctly rounded
        except OverflowError:
            return math.inf if self._total > 0 else -math.inf


def tick_metrics(values_ns: np.ndarray, counts: np.ndarray) -> dict[str, float]:
    """Mean and 99th percentile of the controller tick times [us] from their histogram.

    ``values_ns`` are the distinct tick durations [ns] in increasing order and ``counts`` how
    often each occurred (``np.unique(ticks, return_counts=True)``): a run keeps this histogram
    instead of every tick, so its memory does not grow with the duration. The percentile
    interpolates linearly between order statistics (numpy's default method).
    """
    values = np.asarray(values_ns, dtype=np.int64)
    counts = np.asarray(counts, dtype=np.int64)
    n = int(counts.sum())
    total = sum(int(v) * int(c) for v, c in zip(values.tolist(), counts.tolist(), strict=True))
    cum = np.cumsum(counts)

    def order_stat(k: int) -> float:  # the k-th smallest tick (0-based) [us]
        return int(values[int(np.searchsorted(cum, k, side="right"))]) / 1e3

    h = 0.99 * (n - 1)
    lo = math.floor(h)
    a, b = order_stat(lo), order_stat(min(lo + 1, n - 1))
    return {
        "controller_step_us_mean": total / n / 1e3,
        "controller_step_us_p99": a + (b - a) * (h - lo),
    }


def _mean(values: np.ndarray) -> float:
    """Mean with a correctly rounded sum (see :class:`ExactSum`)."""
    x = np.asarray(values)
    return ExactSum().add(x).value() / x.shape[0]


def attitude_errors(series: Mapping[str, np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """Per row: |wrap(true Euler - the controller's commanded attitude)| (N, 3), and
    |wrap(true yaw - raw yaw reference)| (N,) [rad]. Without a commanded attitude the command is
    zero roll and pitch and the raw yaw reference (the array and the online metrics share this)."""
    eul = series["truth/euler"]
    yd = series["reference/yaw"]
    if "controller/attitude_commanded" in series:
        cmd = series["controller/attitude_commanded"]
    else:
        zero = np.zeros(yd.shape[0])
        cmd = np.column_stack([zero, zero, yd])
    return np.abs(wrap_angle(eul - cmd)), np.abs(wrap_angle(eul[:, 2] - yd))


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
    oracle_channels: Sequence[str] = (),
    velocity_source: str = "none",
) -> dict[str, Any]:
    """All metrics of an episode (JSON-ready: floats, lists of floats, bools, None).

    Args:
      ep: the episode.
      position_steps, yaw_steps: the reference's step times (for settling times).
      tick_ns: wall time of each controller tick [ns].
      wall_s: wall time of the run loop [s].
      hover_force: m g / 4 of the plant [N] (for the control effort); default from ``ep.meta``.
      uses_velocity: whether the controller read the true velocity.
      oracle_channels: the oracle channels the run enabled.
      velocity_source: where the controller's velocity came from (controllers.base).
    """
    n = len(ep)
    out: dict[str, Any] = {name: None for name in METRIC_DOCS}
    _flags(out, uses_velocity, oracle_channels, velocity_source)
    out["simulated_time_s"] = float(ep.meta.get("simulated_time_s", ep.t[-1] if n else 0.0))
    if tick_ns is not None and len(tick_ns):
        values, counts = np.unique(np.asarray(tick_ns, dtype=np.int64), return_counts=True)
        out.update(tick_metrics(values, counts))
    if wall_s:
        out["realtime_factor"] = out["simulated_time_s"] / wall_s
    if n == 0:
        return out
    e = ep["error/position"]
    en = np.linalg.norm(e, axis=1)
    out["position_error_rms_m"] = _f(math.sqrt(_mean(en**2)))
    out["position_error_max_m"] = _f(en.max())
    out["position_error_rms_m_xyz"] = [_f(math.sqrt(_mean(e[:, k] ** 2))) for k in range(3)]
    out["position_error_max_m_xyz"] = [_f(x) for x in np.abs(e).max(axis=0)]
    out["position_error_final_m"] = _f(en[-1])
    att, yaw_ref = attitude_errors(ep.series)
    out["attitude_error_max_rad_rpy"] = [_f(x) for x in att.max(axis=0)]
    out["yaw_error_max_rad"] = _f(att[:, 2].max())
    out["yaw_reference_error_max_rad"] = _f(yaw_ref.max())
    q = ep["truth/quaternion"]
    bz = 1.0 - 2.0 * (q[:, 1] ** 2 + q[:, 2] ** 2)  # R33: cosine of the tilt
    out["tilt_max_rad"] = _f(np.arccos(np.clip(bz, -1.0, 1.0)).max())
    pos_settle, yaw_settle = settling_times(ep, position_steps, yaw_steps)
    out["settling_time_s"] = None if pos_settle is None else _f(pos_settle)
    out["yaw_settling_time_s"] = None if yaw_settle is None else _f(yaw_settle)
    if "controller/barrier_margin" in ep:
        out["barrier_margin_min"] = _f(ep["controller/barrier_margin"].min())
    out["rotor_saturation_fraction"] = _mean(ep["rotor/saturated"])
    sub = int(ep.meta.get("control_substeps", 1))  # the controller ticked every sub rows
    if "controller/saturated" in ep:
        out["allocation_saturation_fraction"] = _mean(ep["controller/saturated"][::sub])
    if "controller/guard" in ep:
        out["guard_fraction"] = _mean(ep["controller/guard"][::sub])
    w = ep["rotor/speed"]
    out["rotor_speed_max_rad_s"] = _f(w.max())
    out["rotor_speed_min_rad_s"] = _f(w.min())
    hf = hover_force if hover_force is not None else ep.meta.get("hover_force_n")
    if hf is not None:
        dev = ep["rotor/force"] - hf
        out["control_effort_rms_n"] = _f(math.sqrt(_mean(np.sum(dev**2, axis=1))))
    if "error/attitude_estimate" in ep:
        stats = _EstimateStats()
        stats.add(ep.t, ep.series)
        out.update(stats.result())
    return out


def _flags(
    out: dict[str, Any], uses_velocity: bool, oracle_channels: Sequence[str], velocity_source: str
) -> None:
    out["uses_velocity"] = bool(uses_velocity)
    out["uses_attitude_oracle"] = "attitude" in oracle_channels
    out["uses_estimated_velocity"] = velocity_source in ("estimator", "finite_difference")


class _EstimateStats:
    """The onboard estimator's metrics, fed the whole run or chunk by chunk with identical
    results (maxima are exact, sums use :class:`ExactSum`, the yaw error is unwrapped with
    integer wrap counts carried across chunks)."""

    def __init__(self) -> None:
        self.n = 0
        self.sums: dict[str, ExactSum] = {}
        self.max: dict[str, np.ndarray] = {}
        self.final_bias: np.ndarray | None = None
        self.last_yaw: float | None = None
        self.wraps = 0

    def _sum(self, name: str, values: np.ndarray) -> None:
        self.sums.setdefault(name, ExactSum()).add(values)

    def _max(self, name: str, value: np.ndarray) -> None:
        self.max[name] = value if name not in self.max else np.maximum(self.max[name], value)

    def add(self, t: np.ndarray, series: Mapping[str, np.ndarray]) -> None:
        att = series["error/attitude_estimate"]
        tilt = series["error/tilt_estimate"]
        bias = series["error/gyro_bias_estimate"]
        m = t.shape[0]
        if m == 0:
            return
        self.n += m
        self._max("att", np.abs(att).max(axis=0))
        self._max("tilt", np.abs(tilt).max())
        for k in range(3):
            self._sum(f"att2_{k}", att[:, k] ** 2)
            self._sum(f"bias2_{k}", bias[:, k] ** 2)
        self._sum("tilt2", tilt**2)
        self.final_bias = bias[-1].copy()
        yaw = att[:, 2]
        prev = yaw[0] if self.last_yaw is None else self.last_yaw
        d = np.diff(np.concatenate([[prev], yaw]))
        wraps = self.wraps + np.cumsum(np.where(d > math.pi, -1, np.where(d < -math.pi, 1, 0)))
        y = yaw + TWO_PI * wraps
        self.wraps = int(wraps[-1])
        self.last_yaw = float(yaw[-1])
        self._sum("t", t)
        self._sum("tt", t * t)
        self._sum("y", y)
        self._sum("ty", t * y)

    def result(self) -> dict[str, Any]:
        n = self.n
        mean = {k: v.value() / n for k, v in self.sums.items()}
        st, stt = self.sums["t"].value(), self.sums["tt"].value()
        sy, sty = self.sums["y"].value(), self.sums["ty"].value()
        den = n * stt - st * st
        slope = (n * sty - st * sy) / den if n > 1 and den > 0.0 else math.nan
        assert self.final_bias is not None
        return {
            "attitude_estimate_error_max_rad_rpy": [_f(x) for x in self.max["att"]],
            "attitude_estimate_error_rms_rad_rpy": [
                _f(math.sqrt(mean[f"att2_{k}"])) for k in range(3)
            ],
            "tilt_estimate_error_max_rad": _f(self.max["tilt"]),
            "tilt_estimate_error_rms_rad": _f(math.sqrt(mean["tilt2"])),
            "gyro_bias_estimate_error_rms_rad_s_xyz": [
                _f(math.sqrt(mean[f"bias2_{k}"])) for k in range(3)
            ],
            "gyro_bias_estimate_error_final_rad_s_xyz": [_f(x) for x in self.final_bias],
            "yaw_drift_rate_rad_s": _f(abs(slope)),
        }


class _Settling:
    """Online :func:`settling_times` for one list of step times (see :class:`OnlineMetrics`).

    The rows between a step and the next (or the end) form its window. A yaw step's band is
    known when its window opens (2 % of the reference jump across it), so the window needs only
    the last row whose error exceeds it. A position step's band is 2 % of the reference
    displacement up to the window's *last* row, known only when the window closes: the window
    then keeps the rows whose error is larger than every later error of the window (a suffix-
    maximum staircase): the last row above any band is on it. The staircase is short unless the
    error decreases monotonically for long; errors <= 1e-11 (below any band of a counted step,
    2 % of > 1e-9) are not kept.
    """

    _FLOOR = 1e-11

    def __init__(self, step_times: Sequence[float], yaw: bool):
        self.steps = sorted(float(s) for s in step_times)
        self.yaw = yaw
        self.next = 0  # index into steps of the next window to open
        self.started = False
        self.out: list[float] = []
        self.win: dict[str, Any] | None = None
        self.prev_ref: Any = None  # reference of the last row seen (for a yaw jump)

    def feed(self, start: int, t: np.ndarray, err: np.ndarray, ref: np.ndarray) -> None:
        m = t.shape[0]
        if not self.started:  # steps before the first row are not steps of this episode
            self.steps = [s for s in self.steps if s >= t[0]]
            self.started = True
        pos = 0
        while True:
            b = m
            if self.next < len(self.steps):
                b = int(np.searchsorted(t, self.steps[self.next]))
            if self.win is not None and b > pos:
                self._add(start, t, err, ref, pos, b)
            if b >= m:
                break
            self._close()
            ts = self.steps[self.next]
            self.next += 1
            before = np.copy(ref[b - 1]) if b > 0 else self.prev_ref
            if before is None:  # the first row of the episode: no jump (as yd[max(i0 - 1, 0)])
                before = np.copy(ref[b])
            # copies: a chunk's arrays may be views into a buffer that the next chunk reuses
            ref0 = np.copy(ref[b])
            self.win = {"ts": ts, "i0": start + b, "ref0": ref0, "before": before, "rows": 0}
            if self.yaw:
                jump = abs(float(wrap_angle(np.array(ref0 - before))))
                self.win["band"] = 0.02 * jump if jump > 1e-9 else None
                self.win["last"] = None  # (row, time of the next row) of the last exceedance
            else:
                self.win["idx"] = np.zeros(0, dtype=np.int64)
                self.win["err"] = np.zeros(0)
                self.win["tnext"] = np.zeros(0)
            pos = b
        self.prev_ref = np.copy(ref[m - 1])

    def _add(self, start: int, t: np.ndarray, err: np.ndarray, ref: np.ndarray, a: int, b: int):
        w = self.win
        assert w is not None
        e = err[a:b]
        tt = t[a:b]
        if w["rows"] and not self.yaw and w["tnext"].size and np.isnan(w["tnext"][-1]):
            w["tnext"][-1] = tt[0]  # the staircase's last row was the last row of a chunk
        if w["rows"] and self.yaw and w["last"] is not None and w["last"][1] is None:
            w["last"] = (w["last"][0], float(tt[0]))
        w["rows"] += b - a
        w["last_row"] = start + b - 1
        w["ref_last"] = np.copy(ref[b - 1])
        tnext = np.append(tt[1:], np.nan)
        if self.yaw:
            if w["band"] is None:
                return
            out = np.nonzero(e > w["band"])[0]
            if out.size:
                k = int(out[-1])
                w["last"] = (start + a + k, None if np.isnan(tnext[k]) else float(tnext[k]))
            return
        e = np.where(np.isnan(e), -np.inf, e)
        suffix = np.maximum.accumulate(e[::-1])[::-1]
        later = np.append(suffix[1:], -np.inf)
        keep = (e > later) & (e > self._FLOOR)
        old = w["err"] > suffix[0]
        w["idx"] = np.concatenate([w["idx"][old], start + a + np.nonzero(keep)[0]])
        w["err"] = np.concatenate([w["err"][old], e[keep]])
        w["tnext"] = np.concatenate([w["tnext"][old], tnext[keep]])

    def _close(self) -> None:
        w, self.win = self.win, None
        if w is None:
            return
        ts = w["ts"]
        if self.yaw:
            if w["band"] is None:
                return
            if not w["rows"]:
                self.out.append(math.nan)
            elif w["last"] is None:
                self.out.append(0.0)
            elif w["last"][0] == w["last_row"]:
                self.out.append(math.inf)
            else:
                self.out.append(float(w["last"][1] - ts))
            return
        ref_last = w["ref_last"] if w["rows"] else w["ref0"]
        disp = float(np.linalg.norm(ref_last - w["ref0"]))
        if disp <= 1e-9:
            return
        band = 0.02 * disp
        above = np.nonzero(w["err"] > band)[0]
        if above.size == 0:
            self.out.append(0.0)
            return
        k = int(above[-1])
        if w["idx"][k] == w["last_row"]:
            self.out.append(math.inf)
        else:
            self.out.append(float(w["tnext"][k] - ts))

    def result(self) -> float | None:
        self._close()
        return max(self.out) if self.out else None


ONLINE_SERIES: frozenset[str] = frozenset(
    {
        "error/position",
        "truth/quaternion",
        "truth/euler",
        "reference/position",
        "reference/yaw",
        "controller/attitude_commanded",
        "controller/barrier_margin",
        "controller/saturated",
        "controller/guard",
        "rotor/saturated",
        "rotor/speed",
        "rotor/force",
        "error/attitude_estimate",
        "error/tilt_estimate",
        "error/gyro_bias_estimate",
    }
)
"""Every series :meth:`OnlineMetrics.add` reads (those it finds; the optional ones may be
absent). A run whose only sink is its online metrics computes no other derived series
(``quadmj.simulate``: the controller's other derived signals, e.g. the BLF's Lyapunov
functions, are left out); tests/test_streaming.py holds the metrics of such a run equal to
those of the full series."""


class OnlineMetrics:
    """:func:`compute_metrics`, fed chunk by chunk during a run (memory independent of duration).

    Gives the same dict as :func:`compute_metrics` over the concatenated chunks, bit for bit:
    maxima and minima are exact in any order, sums use :class:`ExactSum`, settling times follow
    each step's window (:class:`_Settling`) and tick times are kept as a histogram of their
    integer nanoseconds (:func:`tick_metrics`). Tested against :func:`compute_metrics`, which
    stays the reference.

    Args: as :func:`compute_metrics`; ``control_substeps``: the controller ticked at rows 0,
    ``control_substeps``, 2 ``control_substeps``, ... (``ep.meta["control_substeps"]`` there).
    """

    def __init__(
        self,
        position_steps: Sequence[float] = (),
        yaw_steps: Sequence[float] = (),
        control_substeps: int = 1,
        hover_force: float | None = None,
    ):
        self.sub = int(control_substeps)
        self.hover_force = hover_force
        self.n = 0
        self.ticks: Counter[int] = Counter()
        self._sums: dict[str, ExactSum] = {}
        self._counts: dict[str, int] = {}
        self._max: dict[str, np.ndarray] = {}
        self._min: dict[str, np.ndarray] = {}
        self._final: float | None = None
        self._yaw = _Settling(yaw_steps, yaw=True)
        self._pos = _Settling(position_steps, yaw=False)
        self._keys: frozenset[str] = frozenset()
        self._est = _EstimateStats()

    def _sum(self, name: str, values: np.ndarray) -> None:
        self._sums.setdefault(name, ExactSum()).add(values)
        self._counts[name] = self._counts.get(name, 0) + int(np.shape(values)[0])

    def _fold(self, table: dict[str, np.ndarray], name: str, value: Any, fn: Any) -> None:
        value = np.asarray(value)
        table[name] = value if name not in table else fn(np.stack([table[name], value]), axis=0)

    def add_ticks(self, ticks_ns: Sequence[int]) -> None:
        """Wall times of controller ticks [ns] (integers)."""
        self.ticks.update(ticks_ns)

    def add(self, start: int, t: np.ndarray, series: Mapping[str, np.ndarray]) -> None:
        """Rows ``start .. start + len(t) - 1`` of the episode: times and series (as in Episode)."""
        m = t.shape[0]
        if m == 0:
            return
        if not self.n:
            self._keys = frozenset(series)
        self.n += m
        e = series["error/position"]
        en = np.linalg.norm(e, axis=1)
        self._sum("en2", en**2)
        for k in range(3):
            self._sum(f"e2_{k}", e[:, k] ** 2)
        self._fold(self._max, "en", en.max(), np.max)
        self._fold(self._max, "e_xyz", np.abs(e).max(axis=0), np.max)
        self._final = en[-1]
        att, yaw_ref = attitude_errors(series)
        self._fold(self._max, "att", att.max(axis=0), np.max)
        self._fold(self._max, "yaw_ref", yaw_ref.max(), np.max)
        q = series["truth/quaternion"]
        bz = 1.0 - 2.0 * (q[:, 1] ** 2 + q[:, 2] ** 2)
        self._fold(self._max, "tilt", np.arccos(np.clip(bz, -1.0, 1.0)).max(), np.max)
        self._yaw.feed(start, t, yaw_ref, series["reference/yaw"])  # the same error, reused
        self._pos.feed(start, t, en, series["reference/position"])
        if "controller/barrier_margin" in series:
            self._fold(self._min, "margin", series["controller/barrier_margin"].min(), np.min)
        self._sum("saturated", series["rotor/saturated"])
        first_tick = (-start) % self.sub
        for key in ("controller/saturated", "controller/guard"):
            if key in series and first_tick < m:
                self._sum(key, series[key][first_tick :: self.sub])
        w = series["rotor/speed"]
        self._fold(self._max, "w", w.max(), np.max)
        self._fold(self._min, "w", w.min(), np.min)
        if self.hover_force is not None:
            dev = series["rotor/force"] - self.hover_force
            self._sum("effort", np.sum(dev**2, axis=1))
        if "error/attitude_estimate" in series:
            self._est.add(t, series)

    def _mean(self, name: str) -> float:
        return self._sums[name].value() / self._counts[name]

    def result(
        self,
        simulated_time_s: float,
        wall_s: float | None = None,
        uses_velocity: bool = False,
        oracle_channels: Sequence[str] = (),
        velocity_source: str = "none",
    ) -> dict[str, Any]:
        """The metrics dict (as :func:`compute_metrics`)."""
        out: dict[str, Any] = {name: None for name in METRIC_DOCS}
        _flags(out, uses_velocity, oracle_channels, velocity_source)
        out["simulated_time_s"] = float(simulated_time_s)
        if self.ticks:
            values = np.array(sorted(self.ticks), dtype=np.int64)
            counts = np.array([self.ticks[v] for v in values.tolist()], dtype=np.int64)
            out.update(tick_metrics(values, counts))
        if wall_s:
            out["realtime_factor"] = out["simulated_time_s"] / wall_s
        if self.n == 0:
            return out
        mx, mn = self._max, self._min
        out["position_error_rms_m"] = _f(math.sqrt(self._mean("en2")))
        out["position_error_max_m"] = _f(mx["en"])
        out["position_error_rms_m_xyz"] = [_f(math.sqrt(self._mean(f"e2_{k}"))) for k in range(3)]
        out["position_error_max_m_xyz"] = [_f(x) for x in mx["e_xyz"]]
        out["position_error_final_m"] = _f(self._final)  # type: ignore[arg-type]
        out["attitude_error_max_rad_rpy"] = [_f(x) for x in mx["att"]]
        out["yaw_error_max_rad"] = _f(mx["att"][2])
        out["yaw_reference_error_max_rad"] = _f(mx["yaw_ref"])
        out["tilt_max_rad"] = _f(mx["tilt"])
        pos_settle, yaw_settle = self._pos.result(), self._yaw.result()
        out["settling_time_s"] = None if pos_settle is None else _f(pos_settle)
        out["yaw_settling_time_s"] = None if yaw_settle is None else _f(yaw_settle)
        if "margin" in mn:
            out["barrier_margin_min"] = _f(mn["margin"])
        out["rotor_saturation_fraction"] = self._mean("saturated")
        if "controller/saturated" in self._keys:
            out["allocation_saturation_fraction"] = self._mean("controller/saturated")
        if "controller/guard" in self._keys:
            out["guard_fraction"] = self._mean("controller/guard")
        out["rotor_speed_max_rad_s"] = _f(mx["w"])
        out["rotor_speed_min_rad_s"] = _f(mn["w"])
        if self.hover_force is not None:
            out["control_effort_rms_n"] = _f(math.sqrt(self._mean("effort")))
        if self._est.n:
            out.update(self._est.result())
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
        elif isinstance(value, bool | str) or value is None or isinstance(value, list | tuple):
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
