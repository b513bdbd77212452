"""External disturbances: a force and a torque on the vehicle, both in the world frame W.

A scenario's ``disturbances:`` section lists force profiles [N] and torque profiles [N m]; each
list is summed::

    disturbances:
      force:
        - {type: step, value: [0.5, 0, 0], time: 5, end: 10}
        - {type: turbulence, sigma: [1, 1, 0.5], length_scale: [20, 20, 10], airspeed: 5}
      torque:
        - {type: gust, amplitude: [0, 0, 0.01], frequency: 0.5}

Both lists are optional; an empty or missing section means no disturbance (``is_zero``).

A third list, ``wind``, is moving air: the same profile types give the air's velocity in W
[m/s] (``turbulence``: ``mean_wind`` plus the Dryden velocity, without ``drag_coefficient``).
It reaches the vehicle only through its air model (quadmj.aero, ``plant.aerodynamics``); a
vehicle without one is untouched by it (the run's result then carries a warning).
A profile's window is ``start <= t < end`` unless stated otherwise; outside it the profile
contributes zero. Profile types (each class documents its params, units and defaults):

====================  ======================================================================
``constant``          :class:`Constant`: a constant vector
``step``              :class:`Step`: a vector switched on at ``time`` (and off at ``end``)
``gust``              :class:`Gust`: a sinusoid with optional offset, in a window
``one_minus_cosine``  :class:`OneMinusCosine`: the discrete "1 - cos" gust of a given length
``turbulence``        :class:`Turbulence`: Dryden turbulence through linear drag (force only)
====================  ======================================================================

:meth:`Disturbances.sample` must be called **exactly once per physics step, in order**
``t = 0, dt, 2 dt, ...``: ``turbulence`` is a stateful random process advanced by one step per
call (it checks the time and raises ``RuntimeError`` when a call is skipped or repeated). All
randomness comes from the ``rng`` given to :func:`build_disturbances` (give it a generator of its
own: turbulence draws its normals from it in blocks, ahead of use).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator, Mapping, Sequence
from typing import Any

import numpy as np

from quadmj._checks import (
    _check_keys,
    _expected,
    _fmt,
    _mapping,
    _missing,
    _number,
    _to_float,
    _vec3,
)
from quadmj.errors import ConfigError
from quadmj.types import Vec3

__all__ = [
    "DISTURBANCE_TYPES",
    "Constant",
    "Disturbances",
    "Gust",
    "OneMinusCosine",
    "Step",
    "Turbulence",
    "build_disturbances",
]

_ZERO: Vec3 = (0.0, 0.0, 0.0)
_TWO_PI = 2.0 * math.pi
_SQRT3 = math.sqrt(3.0)
_INF = math.inf


def _window(p: Mapping[str, Any], prefix: str) -> tuple[float, float]:
    start = _number(p, "start", prefix, 0.0)
    end = _number(p, "end", prefix, _INF)
    if not end > start:
        raise ConfigError(
            f"{prefix}.end", f"expected a number greater than start ({start:g}), got {end:g}"
        )
    return start, end


class Constant:
    """``constant``: the same vector at all times.

    Params:
      value: [N] (force) or [N m] (torque), 3-vector, required.
    """

    KEYS = ("type", "value")

    def __init__(self, value: Vec3):
        self._value = value

    @classmethod
    def from_params(cls, p: Mapping[str, Any], prefix: str, dt: float, rng: Any) -> Constant:
        _check_keys(p, cls.KEYS, prefix)
        return cls(_vec3(p, "value", prefix))

    def evaluate(self, t: float) -> Vec3:
        return self._value

    def describe(self) -> str:
        return f"constant {self._value}"


class Step:
    """``step``: ``value`` for ``time <= t < end``, zero otherwise.

    Params:
      value: [N] or [N m], 3-vector, required.
      time: onset [s], required.
      end: switch-off time [s], > time, default: never (omit the key).
    """

    KEYS = ("type", "value", "time", "end")

    def __init__(self, value: Vec3, time: float, end: float = _INF):
        self._value = value
        self._start = time
        self._end = end

    @classmethod
    def from_params(cls, p: Mapping[str, Any], prefix: str, dt: float, rng: Any) -> Step:
        _check_keys(p, cls.KEYS, prefix)
        time = _number(p, "time", prefix)
        end = _number(p, "end", prefix, _INF)
        if not end > time:
            raise ConfigError(
                f"{prefix}.end", f"expected a number greater than time ({time:g}), got {end:g}"
            )
        return cls(_vec3(p, "value", prefix), time, end)

    def evaluate(self, t: float) -> Vec3:
        if self._start <= t < self._end:
            return self._value
        return _ZERO

    def describe(self) -> str:
        return f"step {self._value} on [{self._start:g}, {self._end:g})"


class Gust:
    """``gust``: ``offset + amplitude * sin(2 pi frequency (t - start) + phase)`` in the window.

    The sine's phase is measured from ``start``, so with ``phase: 0`` and no offset the gust starts
    from zero. Componentwise product with ``amplitude``.

    Params:
      amplitude: [N] or [N m], 3-vector, required.
      frequency: [Hz], > 0, required.
      phase: [rad], default 0.
      offset: constant part during the window [N] or [N m], 3-vector, default [0, 0, 0].
      start: [s], default 0.
      end: [s], > start, default: never (omit the key).
    """

    KEYS = ("type", "amplitude", "frequency", "phase", "offset", "start", "end")

    def __init__(
        self,
        amplitude: Vec3,
        frequency: float,
        phase: float = 0.0,
        offset: Vec3 = _ZERO,
        start: float = 0.0,
        end: float = _INF,
    ):
        self._amp = amplitude
        self._omega = _TWO_PI * frequency
        self._phase = phase
        self._offset = offset
        self._start = start
        self._end = end

    @classmethod
    def from_params(cls, p: Mapping[str, Any], prefix: str, dt: float, rng: Any) -> Gust:
        _check_keys(p, cls.KEYS, prefix)
        start, end = _window(p, prefix)
        return cls(
            _vec3(p, "amplitude", prefix),
            _number(p, "frequency", prefix, check="positive"),
            _number(p, "phase", prefix, 0.0),
            _vec3(p, "offset", prefix, _ZERO),
            start,
            end,
        )

    def evaluate(self, t: float) -> Vec3:
        if not self._start <= t < self._end:
            return _ZERO
        s = math.sin(self._omega * (t - self._start) + self._phase)
        ax, ay, az = self._amp
        ox, oy, oz = self._offset
        return (ox + ax * s, oy + ay * s, oz + az * s)

    def describe(self) -> str:
        return (
            f"gust {self._amp} at {self._omega / _TWO_PI:g} Hz on [{self._start:g}, {self._end:g})"
        )


class OneMinusCosine:
    """``one_minus_cosine``: discrete gust ``amplitude/2 (1 - cos(2 pi (t - start) / duration))``.

    Nonzero only for ``start <= t <= start + duration``; rises smoothly from zero to ``amplitude``
    at mid-gust and back (value and slope continuous).

    Params:
      amplitude: peak [N] or [N m], 3-vector, required.
      start: [s], default 0.
      duration: gust length [s], > 0, required.
    """

    KEYS = ("type", "amplitude", "start", "duration")

    def __init__(self, amplitude: Vec3, start: float, duration: float):
        self._half = (0.5 * amplitude[0], 0.5 * amplitude[1], 0.5 * amplitude[2])
        self._start = start
        self._end = start + duration
        self._k = _TWO_PI / duration

    @classmethod
    def from_params(cls, p: Mapping[str, Any], prefix: str, dt: float, rng: Any) -> OneMinusCosine:
        _check_keys(p, cls.KEYS, prefix)
        return cls(
            _vec3(p, "amplitude", prefix),
            _number(p, "start", prefix, 0.0),
            _number(p, "duration", prefix, check="positive"),
        )

    def evaluate(self, t: float) -> Vec3:
        if not self._start <= t <= self._end:
            return _ZERO
        c = 1.0 - math.cos(self._k * (t - self._start))
        hx, hy, hz = self._half
        return (hx * c, hy * c, hz * c)

    def describe(self) -> str:
        a = tuple(2.0 * h for h in self._half)
        return f"1-cos gust {a} on [{self._start:g}, {self._end:g}]"


def _e_n(x: float) -> tuple[float, float, float]:
    """``E_n(x) = int_0^1 u^n exp(-x u) du`` for n = 0, 1, 2 (x >= 0), without cancellation."""
    if x < 1.0:  # power series: sum_k (-x)^k / (k! (n + k + 1))
        out = [0.0, 0.0, 0.0]
        term = 1.0
        for k in range(40):
            for n in range(3):
                out[n] += term / (n + k + 1)
            term *= -x / (k + 1)
            if abs(term) < 1e-18:
                break
        return out[0], out[1], out[2]
    e = math.exp(-x)
    return (
        -math.expm1(-x) / x,
        (1.0 - e * (1.0 + x)) / x**2,
        (2.0 - e * (2.0 + x * (2.0 + x))) / x**3,
    )


class Turbulence:
    """``turbulence``: Dryden (MIL-F-8785C) turbulence velocity, applied through linear drag.

    The wind velocity ``mean_wind + (u, v, w)`` becomes the force ``drag_coefficient * wind``
    (componentwise; the vehicle's own velocity is not part of this model). The turbulence
    components along world x, y, z have the Dryden spectra, frozen-field form with ``airspeed``
    V, each normalised to RMS ``sigma``:

    * x (longitudinal): ``H_u(s) ~ 1 / (1 + (L_u/V) s)``, autocorrelation
      ``sigma_u^2 exp(-V tau / L_u)``;
    * y, z (lateral, vertical): ``H(s) ~ (1 + sqrt(3) (L/V) s) / (1 + (L/V) s)^2``,
      autocorrelation ``sigma^2 (1 - V tau / (2 L)) exp(-V tau / L)``.

    (i.e. the mean relative wind is taken along world x.) The shaping filters are discretised
    exactly at the step ``dt`` (the sampled sequence has exactly the continuous process's
    statistics; no dependence on dt beyond sampling) and start in their stationary distribution,
    so the process is stationary from t = 0. Five standard normals are consumed per step (plus five
    at construction), whatever the window: the turbulence seen inside ``[start, end)`` does not
    depend on the window. Force only (not valid under ``torque``).

    Params:
      sigma: RMS turbulence intensities along x, y, z [m/s], 3-vector, >= 0, required.
      length_scale: turbulence scale lengths L_u, L_v, L_w [m], 3-vector, > 0, required.
      airspeed: mean speed of the air relative to the vehicle V [m/s], > 0, required.
      mean_wind: steady wind added to the turbulence [m/s], 3-vector, default [0, 0, 0].
      drag_coefficient: linear drag [N s/m], number or 3-vector (x, y, z), >= 0, default 0.5.
      start: [s], default 0.
      end: [s], > start, default: never (omit the key).
    """

    KEYS = (
        "type",
        "sigma",
        "length_scale",
        "airspeed",
        "mean_wind",
        "drag_coefficient",
        "start",
        "end",
    )
    BLOCK = 4096  # rows of 5 normals drawn from the generator at a time

    def __init__(
        self,
        sigma: Vec3,
        length_scale: Vec3,
        airspeed: float,
        dt: float,
        rng: np.random.Generator,
        mean_wind: Vec3 = _ZERO,
        drag: Vec3 = (0.5, 0.5, 0.5),
        start: float = 0.0,
        end: float = _INF,
    ):
        if not dt > 0.0:
            raise ValueError(f"dt must be positive, got {dt}")
        self._dt = dt
        self._rng = rng
        self._start = start
        self._end = end
        self._sigma = sigma
        self._drag = drag
        self._mean_force = (drag[0] * mean_wind[0], drag[1] * mean_wind[1], drag[2] * mean_wind[2])
        # x: exact OU step, state = u itself.
        a_u = airspeed / length_scale[0]
        phi = math.exp(-a_u * dt)
        self._phi_u = phi
        self._q_u = sigma[0] * math.sqrt(-math.expm1(-2.0 * a_u * dt))
        # y, z: x1' = -a x1 + x2, x2' = -a x2 + white (unit intensity);
        # out = g (a (1 - sqrt 3) x1 + sqrt 3 x2), g = sigma sqrt(a) -> variance sigma^2.
        self._lat: list[tuple[float, ...]] = []
        for axis in (1, 2):
            a = airspeed / length_scale[axis]
            e = math.exp(-a * dt)
            e0, e1, e2 = _e_n(2.0 * a * dt)
            q11, q12, q22 = dt**3 * e2, dt**2 * e1, dt * e0  # int_0^dt e^(-2a s) [s^2, s; s, 1] ds
            l11 = math.sqrt(q11)
            l21 = q12 / l11
            l22 = math.sqrt(max(q22 - l21 * l21, 0.0))
            g = sigma[axis] * math.sqrt(a)
            self._lat.append((e, e * dt, l11, l21, l22, g * a * (1.0 - _SQRT3), g * _SQRT3))
        # Stationary initial state: u ~ N(0, sigma_u^2); lateral P = [[2/b^3, 1/b^2], [., 1/b]].
        n = rng.standard_normal(5).tolist()
        u0 = sigma[0] * n[0]
        states = []
        for axis, (i, j) in zip((1, 2), ((1, 2), (3, 4)), strict=True):
            b = 2.0 * airspeed / length_scale[axis]
            p11 = math.sqrt(2.0 / b**3)
            x1 = p11 * n[i]
            x2 = (1.0 / b**2) / p11 * n[i] + math.sqrt(0.5 / b) * n[j]
            states.append((x1, x2))
        self.evaluate, self.velocity = self._stepper(u0, *states[0], *states[1])

    @classmethod
    def from_params(
        cls, p: Mapping[str, Any], prefix: str, dt: float, rng: np.random.Generator
    ) -> Turbulence:
        _check_keys(p, cls.KEYS, prefix)
        start, end = _window(p, prefix)
        raw_drag = p.get("drag_coefficient")
        key = f"{prefix}.drag_coefficient"
        if raw_drag is None:
            drag = (0.5, 0.5, 0.5)
        elif isinstance(raw_drag, Sequence) and not isinstance(raw_drag, str):
            drag = _vec3(p, "drag_coefficient", prefix, check="non-negative")
        else:
            c = _to_float(raw_drag, key, "non-negative")
            drag = (c, c, c)
        return cls(
            _vec3(p, "sigma", prefix, check="non-negative"),
            _vec3(p, "length_scale", prefix, check="positive"),
            _number(p, "airspeed", prefix, check="positive"),
            dt,
            rng,
            _vec3(p, "mean_wind", prefix, _ZERO),
            drag,
            start,
            end,
        )

    def _stepper(
        self, u: float, y1: float, y2: float, z1: float, z2: float
    ) -> tuple[Callable[[float], Vec3], Callable[[], Vec3]]:
        """``evaluate`` and ``velocity`` over the filter state ``u, y1, y2, z1, z2`` (and the step
        count and noise block), held as closure cells rather than attributes: the per-step
        arithmetic is the same in the same order, for half the cost of ``self`` lookups."""
        dt, rng, block, start, end = self._dt, self._rng, self.BLOCK, self._start, self._end
        phi_u, q_u = self._phi_u, self._q_u
        ey, ey_dt, ly11, ly21, ly22, cy1, cy2 = self._lat[0]
        ez, ez_dt, lz11, lz21, lz22, cz1, cz2 = self._lat[1]
        cx, cy, cz = self._drag
        mx, my, mz = self._mean_force
        half_dt = 0.5 * dt
        k = 0
        # the noise of the coming steps, five normals a row: BLOCK rows drawn at a time, as one
        # flat list (rows in the order drawn; cheaper to build than a list of rows)
        rows: Iterator[tuple[float, ...]] = iter(())
        left = 0

        def evaluate(t: float) -> Vec3:
            nonlocal k, rows, left, u, y1, y2, z1, z2
            if abs(t - k * dt) > half_dt:
                raise RuntimeError(
                    f"turbulence sampled at t={t!r}, expected step {k} (t={k * dt!r}): "
                    "Disturbances.sample must be called once per physics step, in order"
                )
            # Output of step k from the current state, then advance the state to step k + 1.
            u_k = u
            vel_y = cy1 * y1 + cy2 * y2
            vel_z = cz1 * z1 + cz2 * z2
            if not left:
                flat = iter(rng.standard_normal(5 * block).tolist())
                rows = zip(flat, flat, flat, flat, flat, strict=True)
                left = block
            n0, n1, n2, n3, n4 = next(rows)
            left -= 1
            k += 1
            u = phi_u * u + q_u * n0
            y1, y2 = ey * y1 + ey_dt * y2 + ly11 * n1, ey * y2 + ly21 * n1 + ly22 * n2
            z1, z2 = ez * z1 + ez_dt * z2 + lz11 * n3, ez * z2 + lz21 * n3 + lz22 * n4
            if not start <= t < end:
                return _ZERO
            return (mx + cx * u_k, my + cy * vel_y, mz + cz * vel_z)

        def velocity() -> Vec3:
            """The turbulence velocity (u, v, w) of the current step [m/s] (without mean wind)."""
            return (u, cy1 * y1 + cy2 * y2, cz1 * z1 + cz2 * z2)

        return evaluate, velocity

    def describe(self) -> str:
        return f"Dryden turbulence sigma={self._sigma} on [{self._start:g}, {self._end:g})"


DISTURBANCE_TYPES: dict[str, Any] = {  # classes with a from_params constructor
    "constant": Constant,
    "step": Step,
    "gust": Gust,
    "one_minus_cosine": OneMinusCosine,
    "turbulence": Turbulence,
}
"""Profile type name -> class; each class's docstring documents its params."""

_FORCE_ONLY = ("turbulence",)


def _total(fns: tuple[Callable[[float], Vec3], ...], t: float) -> Vec3:
    x = y = z = 0.0
    for f in fns:
        a, b, c = f(t)
        x += a
        y += b
        z += c
    return (x, y, z)


class Disturbances:
    """The summed force and torque profiles of a scenario.

    Attributes:
      force_profiles: the force profile objects, in scenario order.
      torque_profiles: the torque profile objects, in scenario order.
      is_zero: True when there are no profiles at all (``sample`` then always returns zeros).
    """

    __slots__ = (
        "_force",
        "_torque",
        "_wind",
        "force_profiles",
        "is_zero",
        "torque_profiles",
        "wind_profiles",
    )

    def __init__(
        self,
        force_profiles: Sequence[Any] = (),
        torque_profiles: Sequence[Any] = (),
        wind_profiles: Sequence[Any] = (),
    ):
        self.force_profiles = tuple(force_profiles)
        self.torque_profiles = tuple(torque_profiles)
        self.wind_profiles = tuple(wind_profiles)
        self._force = tuple(p.evaluate for p in self.force_profiles)
        self._torque = tuple(p.evaluate for p in self.torque_profiles)
        self._wind = tuple(p.evaluate for p in self.wind_profiles)
        self.is_zero = not (self._force or self._torque)

    @property
    def has_wind(self) -> bool:
        """True when the scenario lists wind profiles (``disturbances.wind``)."""
        return bool(self._wind)

    def sample_wind(self, t: float) -> Vec3:
        """The air's velocity in W at time ``t`` [m/s] (the summed ``wind`` profiles); call
        once per step, in order, as :meth:`sample`."""
        ws = self._wind
        return ws[0](t) if len(ws) == 1 else _total(ws, t) if ws else _ZERO

    def sample(self, t: float) -> tuple[Vec3, Vec3]:
        """Force [N] and torque [N m] in W at time ``t``; call once per step, in order."""
        fs = self._force
        ts = self._torque
        force = fs[0](t) if len(fs) == 1 else _total(fs, t) if fs else _ZERO
        torque = ts[0](t) if len(ts) == 1 else _total(ts, t) if ts else _ZERO
        return force, torque

    def describe(self) -> str:
        """One line for logs, e.g. ``force: step (0.5, 0.0, 0.0) on [5, 10); torque: none``."""
        if self.is_zero and not self.wind_profiles:
            return "no disturbances"
        parts = []
        groups = [("force", self.force_profiles), ("torque", self.torque_profiles)]
        if self.wind_profiles:
            groups.append(("wind", self.wind_profiles))
        for name, profiles in groups:
            text = ", ".join(p.describe() for p in profiles) or "none"
            parts.append(f"{name}: {text}")
        return "; ".join(parts)


def build_disturbances(
    cfg: Mapping[str, Any] | None, dt: float, rng: np.random.Generator
) -> Disturbances:
    """Build the disturbances described by a scenario's ``disturbances:`` mapping.

    Args:
      cfg: ``{force: [profile, ...], torque: [profile, ...], wind: [profile, ...]}`` (each
        optional) or None. ``wind`` profiles are the air's velocity in W [m/s] (any type;
        ``turbulence`` then gives ``mean_wind`` + the Dryden velocity, without
        ``drag_coefficient``); it acts only through the vehicle's air model (quadmj.aero).
      dt: physics step [s], > 0; ``sample`` is then called at t = 0, dt, 2 dt, ...
      rng: the source of all randomness (turbulence); consumed at construction and while sampling.

    Returns:
      The disturbances.

    Raises:
      ConfigError: with a key path relative to ``cfg`` (e.g. ``force[1].frequency``).
      ValueError: if ``dt`` is not positive.
    """
    if not (isinstance(dt, int | float) and dt > 0.0 and math.isfinite(dt)):
        raise ValueError(f"dt must be a positive number, got {dt!r}")
    cfg = _mapping(cfg, "")
    _check_keys(cfg, ("force", "torque", "wind"), "")
    # wind last: adding wind does not change the force turbulence drawn from the same rng
    lists: dict[str, list[Any]] = {"force": [], "torque": [], "wind": []}
    valid = ", ".join(DISTURBANCE_TYPES)
    for name, out in lists.items():
        raw = cfg.get(name)
        if raw is None:
            continue
        if not isinstance(raw, Sequence) or isinstance(raw, str):
            raise ConfigError(name, f"expected a list of profiles, got {_fmt(raw)}")
        for i, item in enumerate(raw):
            prefix = f"{name}[{i}]"
            if not isinstance(item, Mapping):
                raise ConfigError(prefix, f"expected a mapping with a 'type', got {_fmt(item)}")
            kind = item.get("type")
            if kind is None:
                raise _missing(f"{prefix}.type", f"one of {valid}")
            if not isinstance(kind, str) or kind not in DISTURBANCE_TYPES:
                raise _expected(f"{prefix}.type", f"one of {valid}", kind)
            if name == "torque" and kind in _FORCE_ONLY:
                raise ConfigError(f"{prefix}.type", f"{kind} is only valid under 'force'")
            if name == "wind" and kind == "turbulence":
                out.append(_wind_turbulence(item, prefix, dt, rng))
                continue
            out.append(DISTURBANCE_TYPES[kind].from_params(item, prefix, dt, rng))
    return Disturbances(lists["force"], lists["torque"], lists["wind"])


def _wind_turbulence(
    p: Mapping[str, Any], prefix: str, dt: float, rng: np.random.Generator
) -> Turbulence:
    """Dryden turbulence under ``wind``: the air's velocity itself, ``mean_wind + (u, v, w)``
    [m/s] (no ``drag_coefficient``: the air reaches the vehicle through quadmj.aero)."""
    if "drag_coefficient" in p:
        raise ConfigError(
            f"{prefix}.drag_coefficient",
            "wind is a velocity [m/s]: it acts through plant.aerodynamics, not a linear drag",
        )
    return Turbulence.from_params({**p, "drag_coefficient": 1.0}, prefix, dt, rng)
