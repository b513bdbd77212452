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

Order of random draws (this is what makes runs reproducible): the normals come from one generator
in blocks of 8192. At construction each noisy sensor with an initial bias takes 3, in the fixed
order position, accelerometer, gyro; then every sample of a noisy sensor takes 6
(3 noise, 3 bias walk), sensors in the same order within a step. A sensor whose settings are all
zero draws nothing and costs nothing.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Sequence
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


class _Channel:
    """One sensor: sampling, noise, bias and latency for a 3-vector."""

    __slots__ = (
        "bias",
        "delay",
        "held",
        "n",
        "noise",
        "normals",
        "period",
        "sampled_bias",
        "walk",
    )

    def __init__(self, s: SensorSettings, dt: float, normals, name: str):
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


def _is_ideal(s: SensorSettings) -> bool:
    return (
        s.noise_std == 0.0
        and s.bias_walk_std == 0.0
        and s.bias_initial_std == 0.0
        and s.rate is None
        and s.latency == 0.0
    )


class SensorLayer:
    """Builds a :class:`~quadmj.types.Measurement` from ``data.sensordata`` every physics step.

    Args:
      layout: where the three sensors sit in ``sensordata`` (from the plant).
      settings: per-sensor settings, an object with attributes position, accelerometer and gyro
        (the scenario's ``sensors`` section); ``None`` for ideal sensors.
      dt: physics time step [s].
      rng: the scenario's generator; the only source of randomness here.
    """

    def __init__(self, layout: SensorLayout, settings, dt: float, rng: np.random.Generator):
        normals = _normals(rng)
        names = ("position", "accelerometer", "gyro")
        chans: list[_Channel | None] = []
        for name in names:  # no settings: ideal sensors, as the scenario's defaults are
            s = None if settings is None else getattr(settings, name)
            chans.append(None if s is None or _is_ideal(s) else _Channel(s, dt, normals, name))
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
