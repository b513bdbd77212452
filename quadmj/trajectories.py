"""Reference trajectories: the desired flat output (position and yaw) with analytic derivatives.

A scenario's ``reference:`` section picks one trajectory type and, optionally, a yaw law::

    reference:
      type: circle                 # a key of TRAJECTORY_TYPES
      params: {radius: 1.0, period: 8.0, ramp: 2.0}
      yaw: {mode: heading}         # optional, see "Yaw block" below

``params`` may be omitted when every parameter of the type has a default. All positions in
``params`` are **relative to the origin** handed to :func:`build_trajectory` (the scenario passes
the vehicle's initial position unless it says otherwise), so ``[0, 0, 0]`` means "where the
vehicle starts". World frame W, z up, SI units (m, s, rad).

Every trajectory is a :class:`Trajectory`: ``sample(t)`` returns a :class:`~quadmj.types.Reference`
whose velocity, acceleration and jerk are the exact time derivatives of its position (no finite
differences anywhere), and ``step_times`` lists the instants at which the reference starts a step,
arrives at a waypoint or steps in yaw (sorted, unique), for settling-time metrics.
``sample`` is the hot path (once per physics step): scalar ``math`` only, constants precomputed.

Trajectory types (each class documents its params, units and defaults):

=================  =========================================================================
``paper``          :class:`Paper`: the seed paper's exponential 1 m descent with its yaw steps
``hover``          :class:`Hover`: a constant setpoint
``min_jerk_step``  :class:`MinJerkStep`: quintic minimum-jerk move between two points
``circle``         :class:`Circle`: horizontal circle through the origin, optional smooth start
``figure8``        :class:`Figure8`: horizontal lemniscate of Gerono through the origin
``helix``          :class:`Helix`: circle with a steady climb
``waypoints``      :class:`Waypoints`: piecewise polynomial through waypoints at given times
=================  =========================================================================

Yaw block (optional; default ``{mode: constant, value: 0}``, except type ``paper``, whose default
is the paper's yaw profile ``{mode: steps, value: 0, steps: [[20, pi/4], [30, 0]]}``; an explicit
yaw block replaces the default entirely):

``mode: constant``
  ``value``: yaw [rad], default 0.
``mode: steps``
  ``value``: yaw before the first step [rad], default 0. ``steps``: required list of
  ``[time, yaw]`` pairs ([s], [rad]) with strictly increasing times; from ``time`` on (inclusive)
  the yaw is ``yaw``. ``yaw_rate`` is 0 (a step is not differentiable). The step times are added to
  ``step_times``.
``mode: heading``
  yaw follows the direction of the horizontal reference velocity: ``atan2(vy, vx) + offset``,
  wrapped to [-pi, pi], with the analytic rate ``(vx ay - vy ax) / (vx^2 + vy^2)``.
  ``offset``: [rad], default 0. ``value``: yaw held until the reference first moves [rad],
  default 0. While the horizontal reference speed is below 1e-6 m/s the last yaw is held (rate 0).
  This is the one stateful yaw law: "last" means the previous ``sample`` call, so build a fresh
  trajectory per episode and sample it in time order.
"""

from __future__ import annotations

import math
from bisect import bisect_right
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np

from quadmj._checks import (
    _check_keys,
    _choice,
    _expected,
    _fmt,
    _join,
    _list,
    _mapping,
    _missing,
    _number,
    _to_float,
    _to_vec3,
    _vec3,
)
from quadmj.errors import ConfigError
from quadmj.types import Reference, Vec3

__all__ = [
    "TRAJECTORY_TYPES",
    "YAW_MODES",
    "Circle",
    "ConstantYaw",
    "Figure8",
    "HeadingYaw",
    "Helix",
    "Hover",
    "MinJerkStep",
    "Paper",
    "StepYaw",
    "Trajectory",
    "Waypoints",
    "build_trajectory",
]

PathSample = tuple[Vec3, Vec3, Vec3, Vec3]
"""Position, velocity, acceleration and jerk at one instant."""

_ZERO: Vec3 = (0.0, 0.0, 0.0)
_TWO_PI = 2.0 * math.pi
_HEADING_MIN_SPEED_SQ = 1e-12  # (1e-6 m/s)^2
_new_tuple = tuple.__new__
PAPER_YAW_STEPS: tuple[tuple[float, float], ...] = ((20.0, 0.7853981633974483), (30.0, 0.0))
"""The paper's yaw reference: psi_d = pi/4 for 20 <= t < 30, else 0."""


def _add(a: Vec3, b: Vec3) -> Vec3:
    return (a[0] + b[0], a[1] + b[1], a[2] + b[2])


# ---------------------------------------------------------------------------------------------
# Position paths. Each has evaluate(t) -> (p, v, a, j), step_times and from_params().
# ---------------------------------------------------------------------------------------------


class Paper:
    """``paper``: the seed paper's reference, exactly as printed.

    ``x_d = y_d = 0``, ``z_d = -depth (1 - exp(-t / time_constant))`` relative to the origin: with
    z up, the paper's literal formula is a smooth 1 m **descent**. Derivatives:
    ``v_z = -(depth/tau) e^(-t/tau)``, ``a_z = (depth/tau^2) e^(-t/tau)``,
    ``j_z = -(depth/tau^3) e^(-t/tau)``. The formula is used for every ``t`` (the reference has
    ``v_z = -depth/tau`` already at t = 0, as in the paper). Default yaw: the paper's steps,
    pi/4 for 20 <= t < 30 s, else 0. ``step_times``: 0 (the descent starts) plus yaw steps.

    Params:
      depth: final descent [m], default 1.0 (negative climbs).
      time_constant: tau [s], > 0, default 10.0.
    """

    KEYS = ("depth", "time_constant")

    def __init__(self, origin: Vec3, depth: float = 1.0, time_constant: float = 10.0):
        self._x, self._y, self._z0 = origin
        self._depth = depth
        self._inv_tau = 1.0 / time_constant
        self._k1 = depth / time_constant
        self._k2 = depth / time_constant**2
        self._k3 = depth / time_constant**3
        self.step_times: tuple[float, ...] = (0.0,)

    @classmethod
    def from_params(cls, params: Mapping[str, Any], origin: Vec3, prefix: str) -> Paper:
        _check_keys(params, cls.KEYS, prefix)
        return cls(
            origin,
            _number(params, "depth", prefix, 1.0),
            _number(params, "time_constant", prefix, 10.0, "positive"),
        )

    def evaluate(self, t: float) -> PathSample:
        e = math.exp(-t * self._inv_tau)
        x, y = self._x, self._y
        return (
            (x, y, self._z0 - self._depth * (1.0 - e)),
            (0.0, 0.0, -self._k1 * e),
            (0.0, 0.0, self._k2 * e),
            (0.0, 0.0, -self._k3 * e),
        )


class Hover:
    """``hover``: a constant position setpoint (all derivatives zero).

    ``step_times``: 0 (a setpoint away from the start is a step at t = 0).

    Params:
      position: setpoint relative to the origin [m], 3-vector, default [0, 0, 0].
    """

    KEYS = ("position",)

    def __init__(self, position: Vec3):
        self._out: PathSample = (position, _ZERO, _ZERO, _ZERO)
        self.step_times: tuple[float, ...] = (0.0,)

    @classmethod
    def from_params(cls, params: Mapping[str, Any], origin: Vec3, prefix: str) -> Hover:
        _check_keys(params, cls.KEYS, prefix)
        return cls(_add(origin, _vec3(params, "position", prefix, _ZERO)))

    def evaluate(self, t: float) -> PathSample:
        return self._out


class MinJerkStep:
    """``min_jerk_step``: rest-to-rest minimum-jerk move from ``start`` to ``end``.

    ``p(t) = start + (end - start) s(u)``, ``u = (t - t0) / duration`` clipped to [0, 1],
    ``s(u) = 10u^3 - 15u^4 + 6u^5``: zero velocity and acceleration at both ends, peak speed
    ``1.875 |end - start| / duration`` at mid-move. Constant before ``t0`` and after
    ``t0 + duration``. ``step_times``: ``(t0,)``.

    Params:
      start: initial point relative to the origin [m], 3-vector, default [0, 0, 0].
      end: final point relative to the origin [m], 3-vector, required.
      t0: start time of the move [s], >= 0, default 0.
      duration: length of the move [s], > 0, required.
    """

    KEYS = ("start", "end", "t0", "duration")

    def __init__(self, start: Vec3, end: Vec3, t0: float, duration: float):
        self._start = start
        self._end = end
        self._d = (end[0] - start[0], end[1] - start[1], end[2] - start[2])
        self._t0 = t0
        self._t1 = t0 + duration
        self._k1 = 1.0 / duration
        self._k2 = self._k1**2
        self._k3 = self._k1**3
        self._before: PathSample = (start, _ZERO, _ZERO, _ZERO)
        self._after: PathSample = (end, _ZERO, _ZERO, _ZERO)
        self.step_times: tuple[float, ...] = (t0,)

    @classmethod
    def from_params(cls, params: Mapping[str, Any], origin: Vec3, prefix: str) -> MinJerkStep:
        _check_keys(params, cls.KEYS, prefix)
        return cls(
            _add(origin, _vec3(params, "start", prefix, _ZERO)),
            _add(origin, _vec3(params, "end", prefix)),
            _number(params, "t0", prefix, 0.0, "non-negative"),
            _number(params, "duration", prefix, check="positive"),
        )

    def evaluate(self, t: float) -> PathSample:
        if t < self._t0:
            return self._before
        if t >= self._t1:
            return self._after
        u = (t - self._t0) * self._k1
        u2 = u * u
        s0 = u2 * u * (10.0 + u * (-15.0 + 6.0 * u))
        s1 = u2 * (30.0 + u * (-60.0 + 30.0 * u)) * self._k1
        s2 = u * (60.0 + u * (-180.0 + 120.0 * u)) * self._k2
        s3 = (60.0 + u * (-360.0 + 360.0 * u)) * self._k3
        dx, dy, dz = self._d
        x0, y0, z0 = self._start
        return (
            (x0 + dx * s0, y0 + dy * s0, z0 + dz * s0),
            (dx * s1, dy * s1, dz * s1),
            (dx * s2, dy * s2, dz * s2),
            (dx * s3, dy * s3, dz * s3),
        )


class _Phase:
    """Phase angle phi(t) with derivatives for the periodic paths.

    Without a ramp, ``phi = Omega t`` (Omega = 2 pi / period) for every t. With ``ramp = T > 0``
    the angular speed follows the minimum-jerk blend ``phi' = Omega s(t / T)`` for 0 <= t <= T
    (``s(u) = 10u^3 - 15u^4 + 6u^5``), so the path starts at rest; phi = 0 before t = 0 and
    ``phi = Omega (t - T / 2)`` after the ramp. phi', phi'' and phi''' are continuous everywhere,
    so the path's velocity, acceleration and jerk are too.
    """

    _REST = (0.0, 0.0, 0.0, 0.0)

    def __init__(self, period: float, ramp: float):
        self.omega = _TWO_PI / period
        # Without a ramp, the first branch of __call__ is always taken (phi = Omega t).
        self._ramp = ramp if ramp > 0.0 else -math.inf
        self._lag = 0.5 * ramp
        if ramp > 0.0:
            self._inv_ramp = 1.0 / ramp
            self._c0 = self.omega * ramp
            self._c2 = self.omega / ramp
            self._c3 = self.omega / ramp**2

    def __call__(self, t: float) -> tuple[float, float, float, float]:
        w = self.omega
        if t >= self._ramp:
            return (w * (t - self._lag), w, 0.0, 0.0)
        if t <= 0.0:
            return self._REST
        u = t * self._inv_ramp
        u2 = u * u
        return (
            self._c0 * u2 * u2 * (2.5 + u * (-3.0 + u)),
            w * u2 * u * (10.0 + u * (-15.0 + 6.0 * u)),
            self._c2 * u2 * (30.0 + u * (-60.0 + 30.0 * u)),
            self._c3 * u * (60.0 + u * (-180.0 + 120.0 * u)),
        )


def _periodic_params(
    params: Mapping[str, Any], prefix: str, size_key: str
) -> tuple[float, float, float]:
    return (
        _number(params, size_key, prefix, check="positive"),
        _number(params, "period", prefix, check="positive"),
        _number(params, "ramp", prefix, 0.0, "non-negative"),
    )


class Circle:
    """``circle``: horizontal circle, counter-clockwise seen from above (+z).

    ``p = origin + center + radius (cos phi, sin phi, 0)`` with phi(0) = 0. The default centre
    ``[-radius, 0, 0]`` makes the circle pass through the origin at t = 0 heading +y. After the
    ramp the speed is ``2 pi radius / period``. ``ramp`` > 0 starts from rest: the angular speed
    rises along a minimum-jerk blend over ``ramp`` seconds (phase lags the unramped one by
    ``pi ramp / period``); derivatives stay exact and continuous up to jerk. Before t = 0 with a
    ramp the reference rests at its t = 0 point. ``step_times``: none (only yaw steps).

    Params:
      radius: [m], > 0, required.
      period: time per revolution after the ramp [s], > 0, required.
      center: circle centre relative to the origin [m], 3-vector, default [-radius, 0, 0].
      ramp: spin-up time [s], >= 0, default 0 (full speed at t = 0).
    """

    KEYS: tuple[str, ...] = ("radius", "period", "center", "ramp")

    def __init__(
        self, center: Vec3, radius: float, period: float, ramp: float = 0.0, climb: float = 0.0
    ):
        self._cx, self._cy, self._cz = center
        self._r = radius
        self._phase = _Phase(period, ramp)
        self._kz = climb / self._phase.omega  # z per radian (helix)
        self.step_times: tuple[float, ...] = ()

    @classmethod
    def from_params(cls, params: Mapping[str, Any], origin: Vec3, prefix: str) -> Circle:
        _check_keys(params, cls.KEYS, prefix)
        radius, period, ramp = _periodic_params(params, prefix, "radius")
        center = _vec3(params, "center", prefix, (-radius, 0.0, 0.0))
        return cls(_add(origin, center), radius, period, ramp)

    def evaluate(self, t: float) -> PathSample:
        ph, w, al, je = self._phase(t)
        r = self._r
        c = math.cos(ph)
        s = math.sin(ph)
        w2 = w * w
        k1 = r * (je - w2 * w)
        k2 = 3.0 * r * w * al
        kz = self._kz
        return (
            (self._cx + r * c, self._cy + r * s, self._cz + kz * ph),
            (-r * w * s, r * w * c, kz * w),
            (-r * (al * s + w2 * c), r * (al * c - w2 * s), kz * al),
            (-k1 * s - k2 * c, k1 * c - k2 * s, kz * je),
        )


class Helix(Circle):
    """``helix``: the ``circle`` (same params and defaults) plus a steady climb.

    ``z = origin_z + center_z + (climb_rate / Omega) phi``: the climb is tied to the phase, so it
    ramps up together with the angular speed and the pitch is ``climb_rate period`` per turn.
    ``step_times``: none (only yaw steps).

    Params:
      radius, period, center, ramp: as for ``circle``.
      climb_rate: vertical speed after the ramp [m/s], required (negative descends).
    """

    KEYS = ("radius", "period", "center", "ramp", "climb_rate")

    @classmethod
    def from_params(cls, params: Mapping[str, Any], origin: Vec3, prefix: str) -> Helix:
        _check_keys(params, cls.KEYS, prefix)
        radius, period, ramp = _periodic_params(params, prefix, "radius")
        center = _vec3(params, "center", prefix, (-radius, 0.0, 0.0))
        climb = _number(params, "climb_rate", prefix)
        return cls(_add(origin, center), radius, period, ramp, climb)


class Figure8:
    """``figure8``: horizontal lemniscate of Gerono, one full "8" per period.

    ``p = origin + center + (size sin phi, (size / 2) sin 2 phi, 0)`` with phi as for ``circle``
    (including the optional ``ramp``). It passes through the origin (+ ``center``) at t = 0 heading
    along (1, 1) and spans ``[-size, size]`` in x and ``[-size/2, size/2]`` in y. ``step_times``:
    none (only yaw steps).

    Params:
      size: half-width in x [m], > 0, required.
      period: time per figure eight after the ramp [s], > 0, required.
      center: crossing point relative to the origin [m], 3-vector, default [0, 0, 0].
      ramp: spin-up time [s], >= 0, default 0.
    """

    KEYS = ("size", "period", "center", "ramp")

    def __init__(self, center: Vec3, size: float, period: float, ramp: float = 0.0):
        self._cx, self._cy, self._cz = center
        self._a = size
        self._phase = _Phase(period, ramp)
        self.step_times: tuple[float, ...] = ()

    @classmethod
    def from_params(cls, params: Mapping[str, Any], origin: Vec3, prefix: str) -> Figure8:
        _check_keys(params, cls.KEYS, prefix)
        size, period, ramp = _periodic_params(params, prefix, "size")
        return cls(_add(origin, _vec3(params, "center", prefix, _ZERO)), size, period, ramp)

    def evaluate(self, t: float) -> PathSample:
        ph, w, al, je = self._phase(t)
        a = self._a
        s1 = math.sin(ph)
        c1 = math.cos(ph)
        s2 = math.sin(2.0 * ph)
        c2 = math.cos(2.0 * ph)
        # x = f(phi), y = g(phi); chain rule:
        # x' = f1 w, x'' = f2 w^2 + f1 al, x''' = f3 w^3 + 3 f2 w al + f1 je.
        f1, f2, f3 = a * c1, -a * s1, -a * c1
        g1, g2, g3 = a * c2, -2.0 * a * s2, -4.0 * a * c2
        w2 = w * w
        w3 = w2 * w
        wa3 = 3.0 * w * al
        return (
            (self._cx + a * s1, self._cy + 0.5 * a * s2, self._cz),
            (f1 * w, g1 * w, 0.0),
            (f2 * w2 + f1 * al, g2 * w2 + g1 * al, 0.0),
            (f3 * w3 + f2 * wa3 + f1 * je, g3 * w3 + g2 * wa3 + g1 * je, 0.0),
        )


WAYPOINT_METHODS = ("min_jerk", "min_snap", "rest_to_rest")


def _solve_waypoints(points: np.ndarray, times: np.ndarray, method: str) -> list[np.ndarray]:
    """Coefficients of each segment in local time ``s = t - t_i``, ascending powers, shape (d+1, 3).

    ``min_jerk`` (degree 5) and ``min_snap`` (degree 7) solve the unconstrained optimum of
    ``int |p^(r)|^2 dt`` (r = 3 or 4) through the waypoints at fixed times, with velocity,
    acceleration (and for min_snap jerk) zero at the two ends. Its optimality conditions are
    exactly: piecewise polynomials of degree 2r - 1, continuous up to derivative 2r - 2 at interior
    waypoints, plus the interpolation and end conditions, which make one square linear system
    (solved here in normalised segment time for conditioning). ``rest_to_rest`` is a min-jerk
    quintic per segment that stops at every waypoint.
    """
    n = len(times) - 1
    durations = np.diff(times)
    if method == "rest_to_rest":
        blend = np.array([0.0, 0.0, 0.0, 10.0, -15.0, 6.0])
        out = []
        for i in range(n):
            c = np.outer(blend, points[i + 1] - points[i])
            c[0] += points[i]
            out.append(c)
    else:
        r = 3 if method == "min_jerk" else 4
        d = 2 * r - 1
        m = d + 1
        size = m * n
        a_mat = np.zeros((size, size))
        rhs = np.zeros((size, 3))
        k = np.arange(m)

        def at_one(order: int) -> np.ndarray:  # d^order/du^order of u^k at u = 1
            row = np.ones(m)
            for q in range(order):
                row = row * (k - q)
            return row

        def at_zero(order: int) -> np.ndarray:  # ... at u = 0
            row = np.zeros(m)
            row[order] = math.factorial(order)
            return row

        eq = 0
        for i in range(n):
            a_mat[eq, i * m : (i + 1) * m] = at_zero(0)
            rhs[eq] = points[i]
            eq += 1
            a_mat[eq, i * m : (i + 1) * m] = at_one(0)
            rhs[eq] = points[i + 1]
            eq += 1
        for i in range(n - 1):  # continuity of derivatives 1 .. 2r - 2, in units of segment i
            ratio = durations[i] / durations[i + 1]
            for order in range(1, d):
                a_mat[eq, i * m : (i + 1) * m] = at_one(order)
                a_mat[eq, (i + 1) * m : (i + 2) * m] = -at_zero(order) * ratio**order
                eq += 1
        for order in range(1, r):  # rest at both ends
            a_mat[eq, 0:m] = at_zero(order)
            eq += 1
            a_mat[eq, (n - 1) * m : n * m] = at_one(order)
            eq += 1
        assert eq == size
        sol = np.linalg.solve(a_mat, rhs)
        out = [sol[i * m : (i + 1) * m] for i in range(n)]
    # u = s / T: coefficient of s^k is c_k / T^k.
    return [c / durations[i] ** np.arange(c.shape[0])[:, None] for i, c in enumerate(out)]


class Waypoints:
    """``waypoints``: a smooth piecewise polynomial through waypoints at given times.

    The reference rests at the first point before the first time and at the last point after the
    last time, and passes through every point at its time. ``method``:

    * ``min_jerk`` (default): the minimum-jerk trajectory (minimises the integral of squared jerk)
      through all waypoints at the given times: quintic pieces, continuous up to the 4th
      derivative at interior waypoints, zero velocity and acceleration at the first and last point.
    * ``min_snap``: the minimum-snap trajectory (integral of squared snap): 7th-degree pieces,
      continuous up to the 6th derivative at interior waypoints, zero velocity, acceleration and
      jerk at both ends.
    * ``rest_to_rest``: a ``min_jerk_step`` quintic per segment, stopping (zero velocity and
      acceleration) at every waypoint; jerk jumps at the waypoints.

    The first two are smooth and generally do not stop at interior waypoints; they can overshoot
    between waypoints that are unevenly spaced in time. ``step_times``: the waypoint times.

    Params:
      points: list of >= 2 waypoints relative to the origin [m], each a 3-vector (usually the first
        is [0, 0, 0], the start).
      times: arrival time of each point [s], strictly increasing, first >= 0; one per point.
      speed: alternative to ``times`` [m/s], > 0: each segment takes (straight-line length)/speed
        (the mean speed along the chord; the peak speed is higher). Consecutive points must differ.
      t0: with ``speed`` only, time of the first point [s], >= 0, default 0.
      method: ``min_jerk`` | ``min_snap`` | ``rest_to_rest``, default ``min_jerk``.
    Exactly one of ``times`` and ``speed`` is required.
    """

    KEYS = ("points", "times", "speed", "t0", "method")

    def __init__(self, points: Sequence[Vec3], times: Sequence[float], method: str = "min_jerk"):
        pts = np.asarray(points, dtype=float)
        knots = np.asarray(times, dtype=float)
        if pts.shape != (len(knots), 3) or len(knots) < 2 or np.any(np.diff(knots) <= 0):
            raise ValueError("need >= 2 points with strictly increasing times")
        if method not in WAYPOINT_METHODS:
            raise ValueError(f"unknown method {method!r}")
        self.method = method
        self.points: tuple[Vec3, ...] = tuple((float(x), float(y), float(z)) for x, y, z in pts)
        self.times: tuple[float, ...] = tuple(float(x) for x in knots)
        self.step_times = self.times
        coeffs = _solve_waypoints(pts, knots, method)
        self._coeffs = coeffs  # ascending, (d+1, 3) per segment, for derivative()
        # Descending per-axis triples for the fused Horner in evaluate().
        self._segments: tuple[tuple[tuple[float, float, float], ...], ...] = tuple(
            tuple((float(r[0]), float(r[1]), float(r[2])) for r in c[::-1]) for c in coeffs
        )
        self._knots = self.times[:-1]
        self._last = len(self._knots) - 1
        self._t_end = self.times[-1]
        self._before: PathSample = (self.points[0], _ZERO, _ZERO, _ZERO)
        self._after: PathSample = (self.points[-1], _ZERO, _ZERO, _ZERO)

    @classmethod
    def from_params(cls, params: Mapping[str, Any], origin: Vec3, prefix: str) -> Waypoints:
        _check_keys(params, cls.KEYS, prefix)
        key = _join(prefix, "points")
        if "points" not in params:
            raise ConfigError(key, "missing required key")
        raw = _list(params["points"], key, 2, "points")
        points = [_add(origin, _to_vec3(p, f"{key}[{i}]")) for i, p in enumerate(raw)]
        has_times = params.get("times") is not None
        has_speed = params.get("speed") is not None
        if has_times == has_speed:
            raise ConfigError(
                prefix, "expected exactly one of 'times' and 'speed'" + (", not both" * has_times)
            )
        if has_times:
            if "t0" in params:
                raise ConfigError(_join(prefix, "t0"), "only valid with 'speed'; use 'times'")
            key = _join(prefix, "times")
            raw_t = params["times"]
            if not isinstance(raw_t, Sequence) or isinstance(raw_t, str):
                raise ConfigError(key, f"expected a list of numbers, got {_fmt(raw_t)}")
            if len(raw_t) != len(points):
                raise ConfigError(
                    key, f"expected {len(points)} times (one per point), got {len(raw_t)}"
                )
            times = [
                _to_float(x, f"{key}[{i}]", "non-negative" if i == 0 else "")
                for i, x in enumerate(raw_t)
            ]
            for i in range(1, len(times)):
                if not times[i] > times[i - 1]:
                    raise ConfigError(
                        f"{key}[{i}]",
                        f"expected a time after {times[i - 1]:g} (strictly increasing), got "
                        f"{times[i]:g}",
                    )
        else:
            speed = _number(params, "speed", prefix, check="positive")
            times = [_number(params, "t0", prefix, 0.0, "non-negative")]
            for i in range(1, len(points)):
                length = math.dist(points[i], points[i - 1])
                if length == 0.0:
                    raise _expected(
                        f"{prefix}.points[{i}]",
                        "a point other than the previous one (with 'speed' a zero-length "
                        "segment has no duration; use 'times')",
                        raw[i],
                    )
                times.append(times[-1] + length / speed)
        method = _choice(params, "method", prefix, WAYPOINT_METHODS, "min_jerk")
        return cls(points, times, method)

    def evaluate(self, t: float) -> PathSample:
        if t >= self._t_end:
            return self._after
        i = bisect_right(self._knots, t) - 1
        if i < 0:
            return self._before
        s = t - self._knots[i]
        px = py = pz = vx = vy = vz = ax = ay = az = jx = jy = jz = 0.0
        # Horner for the polynomial and its first three derivatives at once (the derivative
        # accumulators carry p^(m)/m!).
        for cx, cy, cz in self._segments[i]:
            jx = jx * s + ax
            jy = jy * s + ay
            jz = jz * s + az
            ax = ax * s + vx
            ay = ay * s + vy
            az = az * s + vz
            vx = vx * s + px
            vy = vy * s + py
            vz = vz * s + pz
            px = px * s + cx
            py = py * s + cy
            pz = pz * s + cz
        return (
            (px, py, pz),
            (vx, vy, vz),
            (2.0 * ax, 2.0 * ay, 2.0 * az),
            (6.0 * jx, 6.0 * jy, 6.0 * jz),
        )

    def derivative(self, segment: int, s: float, order: int) -> Vec3:
        """The ``order``-th derivative of piece ``segment`` at local time ``s`` (slow; for checks).

        Evaluating piece i at ``s = times[i+1] - times[i]`` gives the left limit at waypoint i+1,
        piece i+1 at ``s = 0`` the right limit.
        """
        c = self._coeffs[segment]
        total = np.zeros(3)
        for k in range(order, c.shape[0]):
            total += c[k] * math.perm(k, order) * s ** (k - order)
        return (float(total[0]), float(total[1]), float(total[2]))


TRAJECTORY_TYPES: dict[str, Any] = {  # classes with a from_params constructor
    "paper": Paper,
    "hover": Hover,
    "min_jerk_step": MinJerkStep,
    "circle": Circle,
    "figure8": Figure8,
    "helix": Helix,
    "waypoints": Waypoints,
}
"""Trajectory type name -> class; each class's docstring documents its params."""


# ---------------------------------------------------------------------------------------------
# Yaw laws. Each has evaluate(t, velocity, acceleration) -> (yaw, yaw_rate) and step_times.
# ---------------------------------------------------------------------------------------------


class ConstantYaw:
    """``mode: constant``: yaw = ``value`` [rad] (default 0), rate 0."""

    KEYS = ("mode", "value")

    def __init__(self, value: float = 0.0):
        self._out = (value, 0.0)
        self.step_times: tuple[float, ...] = ()

    @classmethod
    def from_params(cls, cfg: Mapping[str, Any], prefix: str) -> ConstantYaw:
        _check_keys(cfg, cls.KEYS, prefix)
        return cls(_number(cfg, "value", prefix, 0.0))

    def evaluate(self, t: float, v: Vec3, a: Vec3) -> tuple[float, float]:
        return self._out


class StepYaw:
    """``mode: steps``: piecewise-constant yaw.

    ``value`` [rad] (default 0) before the first step; ``steps``: list of ``[time, yaw]`` pairs
    ([s], [rad]), strictly increasing times, each yaw holding from its time (inclusive) on.
    """

    KEYS = ("mode", "value", "steps")

    def __init__(self, value: float, steps: Sequence[tuple[float, float]]):
        self._times = tuple(float(s[0]) for s in steps)
        self._outs = ((value, 0.0), *((float(s[1]), 0.0) for s in steps))
        self.step_times: tuple[float, ...] = self._times

    @classmethod
    def from_params(cls, cfg: Mapping[str, Any], prefix: str) -> StepYaw:
        _check_keys(cfg, cls.KEYS, prefix)
        key = _join(prefix, "steps")
        if cfg.get("steps") is None:
            raise ConfigError(key, "missing required key")
        raw = _list(cfg["steps"], key, 1, "[time, yaw] pairs")
        steps: list[tuple[float, float]] = []
        for i, pair in enumerate(raw):
            k = f"{key}[{i}]"
            ok = isinstance(pair, Sequence) and not isinstance(pair, str) and len(pair) == 2
            if not ok:
                raise ConfigError(k, f"expected a [time, yaw] pair, got {_fmt(pair)}")
            step = (_to_float(pair[0], f"{k}[0]"), _to_float(pair[1], f"{k}[1]"))
            if steps and not step[0] > steps[-1][0]:
                raise ConfigError(
                    k,
                    f"expected a step time after {steps[-1][0]:g} (strictly increasing), got "
                    f"{step[0]:g}",
                )
            steps.append(step)
        return cls(_number(cfg, "value", prefix, 0.0), steps)

    def evaluate(self, t: float, v: Vec3, a: Vec3) -> tuple[float, float]:
        return self._outs[bisect_right(self._times, t)]


class HeadingYaw:
    """``mode: heading``: yaw along the horizontal reference velocity (stateful hold).

    ``yaw = atan2(vy, vx) + offset`` wrapped to [-pi, pi], ``yaw_rate = (vx ay - vy ax) /
    (vx^2 + vy^2)``; below 1e-6 m/s horizontal speed the previous call's yaw is held (rate 0),
    starting from ``value``. Params: ``offset`` [rad] default 0, ``value`` [rad] default 0.
    """

    KEYS = ("mode", "offset", "value")

    def __init__(self, offset: float = 0.0, value: float = 0.0):
        self._offset = offset
        self._held = (value, 0.0)
        self.step_times: tuple[float, ...] = ()

    @classmethod
    def from_params(cls, cfg: Mapping[str, Any], prefix: str) -> HeadingYaw:
        _check_keys(cfg, cls.KEYS, prefix)
        return cls(_number(cfg, "offset", prefix, 0.0), _number(cfg, "value", prefix, 0.0))

    def evaluate(self, t: float, v: Vec3, a: Vec3) -> tuple[float, float]:
        vx, vy = v[0], v[1]
        sq = vx * vx + vy * vy
        if sq < _HEADING_MIN_SPEED_SQ:
            return self._held
        yaw = math.remainder(math.atan2(vy, vx) + self._offset, _TWO_PI)
        self._held = (yaw, 0.0)
        return (yaw, (vx * a[1] - vy * a[0]) / sq)


YAW_MODES: dict[str, Any] = {"constant": ConstantYaw, "steps": StepYaw, "heading": HeadingYaw}
"""Yaw mode name -> class; each class's docstring documents its params."""


# ---------------------------------------------------------------------------------------------
# The trajectory and its factory.
# ---------------------------------------------------------------------------------------------


class Trajectory:
    """A position path combined with a yaw law.

    Attributes:
      kind: the trajectory type name (a key of TRAJECTORY_TYPES).
      path: the position path object (one of the TRAJECTORY_TYPES classes).
      yaw_law: the yaw law object (one of the YAW_MODES classes).
      step_times: sorted, unique times of reference steps, waypoint arrivals and yaw steps [s].
    """

    __slots__ = ("_path", "_yaw", "kind", "path", "step_times", "yaw_law")

    def __init__(self, kind: str, path: Any, yaw_law: Any):
        self.kind = kind
        self.path = path
        self.yaw_law = yaw_law
        self.step_times: tuple[float, ...] = tuple(
            sorted(set(path.step_times) | set(yaw_law.step_times))
        )
        self._path: Callable[[float], PathSample] = path.evaluate
        self._yaw: Callable[[float, Vec3, Vec3], tuple[float, float]] = yaw_law.evaluate

    def sample(self, t: float) -> Reference:
        """The reference at time ``t`` [s]."""
        p, v, a, j = self._path(t)
        yaw, rate = self._yaw(t, v, a)
        # tuple.__new__ is what Reference(...) calls, without its Python-level frame (every step)
        return _new_tuple(Reference, (p, v, a, j, yaw, rate))  # type: ignore[return-value]

    def __repr__(self) -> str:
        return (
            f"Trajectory({self.kind}, yaw={type(self.yaw_law).__name__}, "
            f"step_times={self.step_times})"
        )


def build_trajectory(cfg: Mapping[str, Any], origin: Vec3) -> Trajectory:
    """Build the trajectory described by a scenario's ``reference:`` mapping.

    Args:
      cfg: ``{type: ..., params: {...}, yaw: {...}}`` as loaded from YAML (see module docstring).
      origin: world point the relative positions in ``params`` are anchored to [m].

    Returns:
      The trajectory (fresh state; the ``heading`` yaw law remembers its last yaw).

    Raises:
      ConfigError: with a key path relative to ``cfg`` (e.g. ``params.radius``) for unknown keys,
        unknown types, missing required keys, and values of the wrong type, length or range.
    """
    cfg = _mapping(cfg, "")
    _check_keys(cfg, ("type", "params", "yaw"), "")
    valid = ", ".join(TRAJECTORY_TYPES)
    if cfg.get("type") is None:
        raise _missing("type", f"one of {valid}")
    kind = cfg["type"]
    if not isinstance(kind, str) or kind not in TRAJECTORY_TYPES:
        raise _expected("type", f"one of {valid}", kind)
    org = _to_vec3(origin, "origin")
    params = _mapping(cfg.get("params"), "params")
    path = TRAJECTORY_TYPES[kind].from_params(params, org, "params")

    if cfg.get("yaw") is None:
        yaw_law: Any = StepYaw(0.0, PAPER_YAW_STEPS) if kind == "paper" else ConstantYaw(0.0)
    else:
        ycfg = _mapping(cfg["yaw"], "yaw")
        mode = _choice(ycfg, "mode", "yaw", tuple(YAW_MODES), "constant")
        yaw_law = YAW_MODES[mode].from_params(ycfg, "yaw")
    return Trajectory(kind, path, yaw_law)
