"""The sensor layer: turns MuJoCo's exact sensor readings into what a controller may see.

MuJoCo stores but never applies a sensor's ``noise`` attribute, so quadmj applies its own model,
per sensor (position, accelerometer, gyro, attitude), all from one ``numpy.random.Generator``:

* **sample rate** ``rate`` [Hz] with zero-order hold: a new sample is taken at physics steps
  0, n, 2n, ... with n = 1/(rate dt); between samples the last one is held. ``None``: every step.
* **white noise** ``noise_std`` per axis, drawn at each sample (units of the sensor; for the
  attitude, radians of a small rotation applied in the body frame).
* **bias**: starts at ``bias_initial_std`` * N(0, 1) per axis and walks by
  ``bias_walk_std * sqrt(T_s)`` * N(0, 1) at every sample (T_s the sample period), i.e. a random
  walk of density ``bias_walk_std`` [units/sqrt(s)].
* **latency** ``latency`` [s]: the controller sees at step i the (held) sample of step i - L,
  L = latency/dt. Before L steps have passed it sees the first sample.

Order of random draws (this is what makes runs reproducible): the normals come from one generator
in blocks of 8192. At construction each noisy sensor with an initial bias takes 3, in the fixed
order position, accelerometer, gyro, attitude; then every sample of a noisy sensor takes 6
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
from quadmj.scenario import SensorConfig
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


IDEAL = SensorConfig()  # a perfect sensor: the scenario's defaults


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
    """One sensor: sampling, noise, bias and latency for a 3-vector (or a quaternion)."""

    __slots__ = (
        "bias",
        "delay",
        "held",
        "is_quat",
        "n",
        "noise",
        "normals",
        "period",
        "walk",
    )

    def __init__(self, s: SensorSettings, dt: float, is_quat: bool, normals, name: str):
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
        self.is_quat = is_quat
        self.held: tuple[float, ...] | None = None

    def sample(self, true: Sequence[float]) -> tuple[float, ...]:
        nx = self.normals
        sn = self.noise
        b = self.bias
        e = [b[0] + sn * next(nx), b[1] + sn * next(nx), b[2] + sn * next(nx)]
        w = self.walk
        b[0] += w * next(nx)
        b[1] += w * next(nx)
        b[2] += w * next(nx)
        if self.is_quat:
            return _perturb_quat(true, e)
        return (true[0] + e[0], true[1] + e[1], true[2] + e[2])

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


def _perturb_quat(q: Sequence[float], e: Sequence[float]) -> tuple[float, float, float, float]:
    """q (x) exp(e/2): a small rotation e [rad] in the body frame applied to q (w x y z)."""
    ex, ey, ez = e
    a = math.sqrt(ex * ex + ey * ey + ez * ez)
    if a < 1e-12:
        dw, dx, dy, dz = 1.0, 0.5 * ex, 0.5 * ey, 0.5 * ez
    else:
        s = math.sin(0.5 * a) / a
        dw, dx, dy, dz = math.cos(0.5 * a), s * ex, s * ey, s * ez
    w, x, y, z = q
    rw = w * dw - x * dx - y * dy - z * dz
    rx = w * dx + x * dw + y * dz - z * dy
    ry = w * dy - x * dz + y * dw + z * dx
    rz = w * dz + x * dy - y * dx + z * dw
    n = math.sqrt(rw * rw + rx * rx + ry * ry + rz * rz)
    if rw < 0.0:  # keep the hemisphere of w >= 0 like MuJoCo's framequat normally is
        n = -n
    return (rw / n, rx / n, ry / n, rz / n)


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
      layout: where the four sensors sit in ``sensordata`` (from the plant).
      settings: per-sensor settings, an object with attributes position, accelerometer, gyro and
        attitude (the scenario's ``sensors`` section); ``None`` for ideal sensors.
      dt: physics time step [s].
      rng: the scenario's generator; the only source of randomness here.
    """

    def __init__(self, layout: SensorLayout, settings, dt: float, rng: np.random.Generator):
        normals = _normals(rng)
        names = ("position", "accelerometer", "gyro", "attitude")
        chans: list[_Channel | None] = []
        for name in names:
            s = IDEAL if settings is None else getattr(settings, name)
            chans.append(
                None if _is_ideal(s) else _Channel(s, dt, name == "attitude", normals, name)
            )
        self._chans = tuple(chans)
        self.ideal = all(c is None for c in chans)
        # One getter per sensor, resolved once: raw sensordata list -> that sensor's tuple.
        self._get = tuple(
            itemgetter(*range(a, a + n))
            for a, n in (layout.position, layout.accelerometer, layout.gyro, layout.attitude)
        )

    def measure(self, i: int, t: float, sensordata: np.ndarray) -> Measurement:
        """The measurement at physics step ``i`` (time ``t``), from the exact ``sensordata``."""
        raw = sensordata.tolist()
        gp, ga, gg, gq = self._get
        p, acc, gyr, att = gp(raw), ga(raw), gg(raw), gq(raw)
        if not self.ideal:
            cp, ca, cg, cq = self._chans
            if cp is not None:
                p = cp.read(i, p)
            if ca is not None:
                acc = ca.read(i, acc)
            if cg is not None:
                gyr = cg.read(i, gyr)
            if cq is not None:
                att = cq.read(i, att)
        return Measurement(t, p, acc, gyr, att)  # type: ignore[arg-type]
