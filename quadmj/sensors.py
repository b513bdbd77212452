"""The sensor layer: turns MuJoCo's exact sensor readings into what a controller may see.

MuJoCo stores but never applies a sensor's ``noise`` attribute, so quadmj applies its own model,
per sensor (position, accelerometer, gyro: the three a controller may read), all from one
``numpy.random.Generator``:

* **sample rate** ``rate`` [Hz] with zero-order hold: a new sample is taken at physics steps
  0, n, 2n, ... with n = 1/(rate dt); between samples the last one is held. ``None``: every step.
* **white noise** ``noise_std`` per axis, drawn at each sample (units of the sensor).
* **bias**: starts at ``bias_initial_std`` * N(0, 1) per axis and walks by
  ``bias_walk_std * sqrt(T_s)`` * N(0, 1) at every sample (T_s the sample period), i.e. a random
  walk of density ``bias_walk_std`` [units/sqrt(s)].
* **latency** ``latency`` [s]: the controller sees at step i the (held) sample of step i - L,
  L = latency/dt. Before L steps have passed it sees the first sample.

* **vibration** (accelerometer and gyro, ``vibration: {amplitude, harmonic2}``): each rotor i
  adds, on each body axis j, ``a_j sin(phi_i + theta_ij) + b_j sin(2 phi_i + theta'_ij)`` to
  the true reading before it is sampled (so it is held, delayed and noised like the rest), with
  ``phi_i`` the rotor's angle, integrated from the rotor speeds step by step
  (``phi_i += w_i dt``, ``w_i = sqrt(f_i / k)`` of the thrust held over the step: the speed
  varies, so not ``w_i t``), ``a``, ``b`` the 1P and 2P amplitudes per rotor and ``theta`` random
  phases. See docs/estimation.md ("Rotor vibration").

Order of random draws (this is what makes runs reproducible): the normals come from one generator
in blocks of 8192. At construction each noisy sensor with an initial bias takes 3, in the fixed
order position, accelerometer, gyro; then every sample of a noisy sensor takes 6
(3 noise, 3 bias walk), sensors in the same order within a step. A sensor whose settings are all
zero draws nothing and costs nothing; vibration alone draws no normals. The vibration phases come
from a generator of their own (``vibration_rng``: in a run, the third child of
``SeedSequence(seed)``, after the sensors' and the disturbances'), 48 uniform draws in
``[0, 2 pi)`` at construction, in the order sensor (accelerometer, gyro), harmonic (1P, 2P),
rotor (1..4), axis (x, y, z), whether each is on or not: switching vibration on changes no other
draw, and the accelerometer's phases do not depend on the gyro's settings.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Callable, Sequence
from functools import partial
from operator import itemgetter
from typing import Protocol

import numpy as np

from quadmj.plant import SensorLayout
from quadmj.types import Measurement


class SensorSettings(Protocol):
    """One sensor's settings (the scenario's ``sensors.<name>`` section, see quadmj.scenario)."""

    # Read-only members (properties), so that the frozen SensorConfig satisfies the protocol.
    @property
    def noise_std(self) -> float: ...
    @property
    def bias_walk_std(self) -> float: ...
    @property
    def bias_initial_std(self) -> float: ...
    @property
    def rate(self) -> float | None: ...
    @property
    def latency(self) -> float: ...

    # optional: ``vibration`` (amplitude, harmonic2: 3-vectors), read with getattr (None: none)


ROTORS = 4
"""The rotors whose vibration the IMU sees (one speed each from ``rotor_speeds``)."""

VIBRATION_DRAWS = 2 * 2 * ROTORS * 3
"""Uniform phases drawn at construction: sensor x harmonic x rotor x axis (module docstring)."""


_new_tuple = tuple.__new__


def steps_per(period: float, dt: float, what: str) -> int:
    """An interval as a whole number of physics steps.

    Raises:
      ValueError: if ``period`` is not a non-negative integer multiple of ``dt`` (1e-9 relative).
    """
    n = round(period / dt)
    if n < 0 or abs(n * dt - period) > 1e-9 * max(period, dt):
        raise ValueError(
            f"{what} {period!r} s is not an integer multiple of the time step {dt!r} s"
        )
    return int(n)


def _normals(rng: np.random.Generator, block: int = 8192):
    """An endless, deterministic stream of standard normals, drawn from ``rng`` in blocks."""
    while True:
        yield from rng.standard_normal(block).tolist()


class _Vibration:
    """The rotors' angles, integrated step by step, and the vibration they cause at each sensor.

    ``a sin(phi + theta) = (a cos theta) sin phi + (a sin theta) cos phi``: the amplitudes and
    phases are folded into four coefficients per rotor and axis once, so a step costs one sine
    and one cosine per rotor (2P by the double-angle formulas) and 4 products per rotor and axis.
    """

    __slots__ = ("coefficients", "dt", "i", "phi", "speeds", "trig", "trig_i")

    def __init__(
        self,
        amplitudes: Sequence[tuple[Sequence[float], Sequence[float]] | None],
        dt: float,
        rng: np.random.Generator,
        speeds: Callable[[], Sequence[float]],
    ):
        theta = rng.uniform(0.0, 2.0 * math.pi, VIBRATION_DRAWS).reshape(2, 2, ROTORS, 3)
        self.coefficients: list[tuple[tuple[float, ...], ...] | None] = []
        for k, amp in enumerate(amplitudes):  # per sensor: rows (axis) of 4 * ROTORS floats
            if amp is None:
                self.coefficients.append(None)
                continue
            a1, a2 = amp
            rows = []
            for j in range(3):
                row: list[float] = []
                for i in range(ROTORS):
                    t1, t2 = float(theta[k, 0, i, j]), float(theta[k, 1, i, j])
                    row += (
                        a1[j] * math.cos(t1),
                        a1[j] * math.sin(t1),
                        a2[j] * math.cos(t2),
                        a2[j] * math.sin(t2),
                    )
                rows.append(tuple(row))
            self.coefficients.append(tuple(rows))
        self.dt = dt
        self.speeds = speeds
        self.phi = [0.0] * ROTORS
        self.i = 0
        self.trig: tuple[float, ...] = ()
        self.trig_i = -1

    def advance(self, i: int) -> None:
        """Integrates the rotor angles to step ``i`` with the speeds held over the steps since
        the last call (the run calls this every step, before the step's controls are set)."""
        n = i - self.i
        if n:
            h = n * self.dt
            phi = self.phi
            for r, w in enumerate(self.speeds()):
                phi[r] += w * h
            self.i = i

    def at(self, k: int) -> tuple[float, float, float]:
        """Sensor ``k``'s (0 accelerometer, 1 gyro) vibration at the current step."""
        if self.trig_i != self.i:  # sin, cos of phi and 2 phi, per rotor, once per step
            trig: list[float] = []
            for p in self.phi:
                s, c = math.sin(p), math.cos(p)
                trig += (s, c, 2.0 * s * c, c * c - s * s)
            self.trig = tuple(trig)
            self.trig_i = self.i
        tr = self.trig
        rows = self.coefficients[k]
        assert rows is not None
        x, y, z = (sum(a * b for a, b in zip(row, tr, strict=True)) for row in rows)
        return (x, y, z)


class _Channel:
    """One sensor: sampling, vibration, noise, bias and latency for a 3-vector."""

    __slots__ = (
        "bias",
        "delay",
        "draws",
        "held",
        "n",
        "noise",
        "normals",
        "period",
        "sampled_bias",
        "vibration",
        "walk",
    )

    def __init__(
        self,
        s: SensorSettings,
        dt: float,
        normals,
        name: str,
        vibration: Callable[[], tuple[float, float, float]] | None = None,
    ):
        # a sensor whose only setting is vibration draws no normals (the other sensors' draws
        # stay as they were without it)
        self.draws = not _is_ideal(s, with_vibration=False)
        self.vibration = vibration
        self.n = 1 if s.rate is None else steps_per(1.0 / s.rate, dt, f"sensor {name}: 1/rate")
        if self.n < 1:
            raise ValueError(f"sensor {name}: rate {s.rate} Hz is faster than the physics step")
        self.period = self.n * dt
        lat = steps_per(s.latency, dt, f"sensor {name}: latency")
        self.delay: deque | None = deque(maxlen=lat + 1) if lat > 0 else None
        self.noise = s.noise_std
        self.walk = s.bias_walk_std * math.sqrt(self.period)
        self.normals = normals
        b0 = s.bias_initial_std
        self.bias = [b0 * next(normals) for _ in range(3)] if b0 > 0 else [0.0, 0.0, 0.0]
        self.held: tuple[float, ...] | None = None
        self.sampled_bias: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def sample(self, true: Sequence[float]) -> tuple[float, ...]:
        v = self.vibration
        if v is not None:  # the rotors shake the sensor itself: before noise, hold and delay
            vx, vy, vz = v()
            true = (true[0] + vx, true[1] + vy, true[2] + vz)
            if not self.draws:
                return true
        nx = self.normals
        sn = self.noise
        b = self.bias
        self.sampled_bias = (b[0], b[1], b[2])
        out = (
            true[0] + (b[0] + sn * next(nx)),
            true[1] + (b[1] + sn * next(nx)),
            true[2] + (b[2] + sn * next(nx)),
        )
        w = self.walk
        b[0] += w * next(nx)
        b[1] += w * next(nx)
        b[2] += w * next(nx)
        return out

    def read(self, i: int, true: Sequence[float]) -> tuple[float, ...]:
        if i % self.n == 0 or self.held is None:
            self.held = self.sample(true)
        out = self.held
        d = self.delay
        if d is not None:
            if not d:
                d.extend([out] * ((d.maxlen or 1) - 1))
            d.append(out)
            out = d[0]
        return out


def _is_ideal(s: SensorSettings, with_vibration: bool = True) -> bool:
    return (
        s.noise_std == 0.0
        and s.bias_walk_std == 0.0
        and s.bias_initial_std == 0.0
        and s.rate is None
        and s.latency == 0.0
        and not (with_vibration and _vibration_amplitudes(s) is not None)
    )


def _vibration_amplitudes(s: SensorSettings | None) -> tuple[Sequence[float], ...] | None:
    """(1P, 2P) amplitudes of a sensor's ``vibration``; None when it has none (or all zero)."""
    v = getattr(s, "vibration", None)
    if v is None or not (any(v.amplitude) or any(v.harmonic2)):
        return None
    return (v.amplitude, v.harmonic2)


class SensorLayer:
    """Builds a :class:`~quadmj.types.Measurement` from ``data.sensordata`` every physics step.

    Args:
      layout: where the three sensors sit in ``sensordata`` (from the plant).
      settings: per-sensor settings, an object with attributes position, accelerometer and gyro
        (the scenario's ``sensors`` section); ``None`` for ideal sensors.
      dt: physics time step [s].
      rng: the scenario's generator for the noise and biases.
      rotor_speeds: returns the four rotor speeds [rad/s] held over the step just taken (e.g.
        :meth:`quadmj.plant.Plant.rotor_speeds`); needed when a sensor has ``vibration``.
      vibration_rng: the generator of the vibration phases (module docstring); needed when a
        sensor has ``vibration``.
    """

    def __init__(
        self,
        layout: SensorLayout,
        settings,
        dt: float,
        rng: np.random.Generator,
        rotor_speeds: Callable[[], Sequence[float]] | None = None,
        vibration_rng: np.random.Generator | None = None,
    ):
        normals = _normals(rng)
        names = ("position", "accelerometer", "gyro")
        sets = [None if settings is None else getattr(settings, name) for name in names]
        amps = [_vibration_amplitudes(s) for s in sets[1:]]
        vib = None
        if amps[0] is not None or amps[1] is not None:
            if rotor_speeds is None or vibration_rng is None:
                raise ValueError("sensor vibration needs rotor_speeds and vibration_rng")
            vib = _Vibration(amps, dt, vibration_rng, rotor_speeds)  # type: ignore[arg-type]
        self._vibration = vib
        chans: list[_Channel | None] = []
        for k, (name, s) in enumerate(zip(names, sets, strict=True)):
            # no settings: ideal sensors, as the scenario's defaults are
            if s is None or _is_ideal(s):
                chans.append(None)
                continue
            shake = None
            if vib is not None and k and amps[k - 1] is not None:
                shake = partial(vib.at, k - 1)
            chans.append(_Channel(s, dt, normals, name, shake))
        self._chans = tuple(chans)
        self.ideal = all(c is None for c in chans)
        # One getter per sensor, resolved once: raw sensordata list -> that sensor's tuple.
        self._get = tuple(
            itemgetter(*range(a, a + n))
            for a, n in (layout.position, layout.accelerometer, layout.gyro)
        )

    def measure(self, i: int, t: float, sensordata: np.ndarray) -> Measurement:
        """The measurement at physics step ``i`` (time ``t``), from the exact ``sensordata``."""
        raw = sensordata.tolist()
        gp, ga, gg = self._get
        p, acc, gyr = gp(raw), ga(raw), gg(raw)
        if not self.ideal:
            if self._vibration is not None:
                self._vibration.advance(i)
            cp, ca, cg = self._chans
            if cp is not None:
                p = cp.read(i, p)
            if ca is not None:
                acc = ca.read(i, acc)
            if cg is not None:
                gyr = cg.read(i, gyr)
        # tuple.__new__ is what Measurement(...) calls, without its Python-level frame (every step)
        return _new_tuple(Measurement, (t, p, acc, gyr))  # type: ignore[return-value]

    @property
    def gyro_bias(self) -> tuple[float, float, float]:
        """The true gyro bias in the latest gyro sample [rad/s] (ground truth for the recording;
        with latency, the controller sees it a few steps later)."""
        c = self._chans[2]
        return (0.0, 0.0, 0.0) if c is None else c.sampled_bias

    def gyro_bias_getter(self):
        """A cheap callable returning :attr:`gyro_bias` (resolved once, for the run loop)."""
        c = self._chans[2]
        if c is None:
            zero = (0.0, 0.0, 0.0)
            return lambda: zero
        return lambda: c.sampled_bias
