"""Array forms of the laws the batched loop runs over many vehicles at once (quadmj.batch).

Each class here is the twin of one scalar law and follows it line by line: the scalar form
stays the single runs' path and the reference; tests/test_batch.py holds the two equal on
recorded runs (bit for bit: the arithmetic is numpy's elementwise IEEE operations in the scalar
code's order, and every transcendental function is :mod:`math`'s, mapped over the batch, since
numpy's own ``tanh``/``atan2``/``asin``... differ from them in the last bit on some CPUs; numpy's
``cos`` and ``sin`` are used where they give math's bits on this machine, :func:`cos_sin`).

* :class:`ArraySensors` - :class:`quadmj.sensors.SensorLayer` (noise, bias walk, rate, latency),
  each vehicle drawing from its own generator, seeded as ``simulate.episode_streams`` seeds it;
* :class:`ArrayEstimator` - :class:`quadmj.estimation.AttitudeEstimator` (``update``);
* :class:`ArrayHierarchicalBLF` - ``HierarchicalBLF.update`` (quadmj.controllers.hierarchical_blf);
* :func:`allocate_saturated_rows` - :func:`quadmj.allocation.allocate`'s priority branch for the
  paper's layout (other layouts, and non-finite rows, go through their scalar allocators row by
  row).

Leading axis B (the vehicles) everywhere; a vehicle's state starts from its scalar object right
after ``Controller.start`` (the resets have one form: the scalar one).
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from quadmj.allocation import allocate
from quadmj.sensors import _is_ideal, steps_per

_PI = math.pi
_TWO_PI = 2.0 * math.pi


def mapped(fn: Callable[..., float], *xs: np.ndarray) -> np.ndarray:
    """``fn`` of each element (1-D arrays of one length), with the scalar function itself."""
    return np.fromiter(map(fn, *(x.tolist() for x in xs)), float, xs[0].shape[0])


def _same_bits(a: np.ndarray, b: np.ndarray) -> bool:
    nan = np.isnan(a)
    return bool(np.array_equal(nan, np.isnan(b)) and np.array_equal(
        a[~nan].view(np.int64), b[~nan].view(np.int64)
    ))  # fmt: skip


@functools.cache
def numpy_trig_is_math() -> bool:
    """True when numpy's float64 ``cos`` and ``sin`` give :mod:`math`'s bits here, checked once
    on 60 000 arguments (signed zeros, subnormals, multiples of pi/4 and their neighbours, and
    uniform draws up to 1e6 rad). numpy hands these two to the C library, as ``math`` does, on
    the builds measured (its own vectorised loops serve ``tanh``, ``exp``, ``arctan2`` and
    ``arcsin``, which differ); a build whose ``cos`` or ``sin`` differs anywhere on the probe
    keeps ``math``'s functions mapped over the batch."""
    rng = np.random.default_rng(20261220)
    k = np.arange(-4000, 4001) * (math.pi / 4.0)
    probe = np.concatenate([
        [0.0, -0.0, 5e-324, -5e-324, 2.2e-308, 1e-300, 1e-10, 1e-5, math.nan, 1e10, 1e300],
        k, np.nextafter(k, np.inf), np.nextafter(k, -np.inf),
        rng.uniform(-4.0, 4.0, 20000), rng.uniform(-1e6, 1e6, 10000),
        rng.normal(0.0, 1e-3, 6000),
    ])  # fmt: skip
    return _same_bits(np.cos(probe), mapped(math.cos, probe)) and _same_bits(
        np.sin(probe), mapped(math.sin, probe)
    )


def _numpy_trig(x: np.ndarray) -> bool:
    """Whether numpy's ``cos``/``sin`` serve ``x`` (:func:`numpy_trig_is_math`); an infinite
    argument raises ``ValueError`` as ``math`` does (a NaN gives NaN in both)."""
    if not numpy_trig_is_math():
        return False
    if np.isinf(x).any():
        raise ValueError("math domain error")
    return True


def cos_sin(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``math.cos`` and ``math.sin`` of each element, as :func:`mapped` gives them: numpy's own
    where they give the same bits (:func:`_numpy_trig`)."""
    if _numpy_trig(x):
        return np.cos(x), np.sin(x)
    return mapped(math.cos, x), mapped(math.sin, x)


def cos(x: np.ndarray) -> np.ndarray:
    """``math.cos`` of each element (:func:`cos_sin`)."""
    return np.cos(x) if _numpy_trig(x) else mapped(math.cos, x)


# --------------------------------------------------------------------------------------------
# allocation


def _where_min(s: np.ndarray, x: np.ndarray) -> np.ndarray:
    return np.where(x < s, x, s)  # Python's min(s, x)


def _where_max(s: np.ndarray, x: Any) -> np.ndarray:
    return np.where(x > s, x, s)  # Python's max(s, x)


def _max_scale_rows(base: np.ndarray, dirn: np.ndarray, f_min, f_max) -> np.ndarray:
    """:func:`quadmj.allocation._max_scale` of each row: ``base``, ``dirn`` (4, n), a rotor a
    row of four. Each rotor's bound is computed for all four at once; the running minimum then
    takes them in the scalar law's order (``min`` keeps its first argument on a tie, and the
    sign of a zero can depend on the order), a rotor with ``dirn`` 0 offering +inf (no bound)."""
    with np.errstate(divide="ignore", invalid="ignore"):
        up = (f_max - base) / dirn
        down = (f_min - base) / dirn
    bound = np.where(dirn > 0.0, up, np.where(dirn < 0.0, down, np.inf))
    s = np.ones_like(f_min)
    for c in bound:
        s = _where_min(s, c)
    return _where_max(s, 0.0)


def allocate_saturated_rows(thrust, tau_x, tau_y, tau_z, arm, kappa, f_min, f_max) -> np.ndarray:
    """:func:`quadmj.allocation.allocate` of rows that do not fit (its priority branch: thrust,
    then roll/pitch, then yaw), (n,) arrays in, (n, 4) forces out, bit for bit the scalar law
    for finite inputs (the caller sends the others to the scalar law). The four rotors are the
    rows of (4, n) arrays, so that each operation is one numpy call for all of them."""
    a = 0.25 * thrust
    fx = tau_x / (2.0 * arm)
    fy = tau_y / (2.0 * arm)
    fz = tau_z / (4.0 * kappa)
    a = _where_min(_where_max(a, f_min), f_max)
    xy = np.stack([-fx, fy, fx, -fy])
    z = np.stack([fz, -fz, fz, -fz])
    base = a + xy
    # (the bounds' comparisons do not depend on which of two equal extremes is kept)
    fit = (base.min(axis=0) >= f_min) & (base.max(axis=0) <= f_max)
    s_z = _max_scale_rows(base, z, f_min, f_max)
    s_xy = _max_scale_rows(np.broadcast_to(a, xy.shape), xy, f_min, f_max)
    f = np.where(fit, base + s_z * z, a + s_xy * xy)
    return _where_min(_where_max(f, f_min), f_max).T


# --------------------------------------------------------------------------------------------
# sensors


def sensor_signature(settings: Any, dt: float) -> tuple:
    """What vehicles must share to be sampled together: per sensor, ideal or (samples every n
    steps, latency in steps, draws an initial bias). Noise and walk sizes may differ."""
    sig: list[tuple | None] = []
    for name in ("position", "accelerometer", "gyro"):
        s = None if settings is None else getattr(settings, name)
        if s is None or _is_ideal(s):  # no settings: ideal, as in quadmj.sensors
            sig.append(None)
            continue
        if getattr(s, "vibration", None) is not None:
            raise ValueError(f"{name}: vibration has no array form (the per-vehicle lockstep)")
        n = 1 if s.rate is None else steps_per(1.0 / s.rate, dt, name)
        sig.append((n, steps_per(s.latency, dt, name), s.bias_initial_std > 0))
    return tuple(sig)


class _Normals:
    """B streams of standard normals, each drawn from its own generator in blocks of 8192 (as
    ``quadmj.sensors._normals``); every vehicle takes the same count, so one position serves all."""

    def __init__(self, rngs: Sequence[np.random.Generator], block: int = 8192):
        self.rngs = rngs
        self.block = block
        self.buf = np.stack([r.standard_normal(block) for r in rngs])
        self.p = 0

    def take(self, k: int) -> np.ndarray:
        if self.p + k <= self.block:
            out = self.buf[:, self.p : self.p + k]
            self.p += k
            return out
        head = self.buf[:, self.p :]
        self.buf = np.stack([r.standard_normal(self.block) for r in self.rngs])
        self.p = k - head.shape[1]
        return np.concatenate([head, self.buf[:, : self.p]], axis=1)


class _ArrayChannel:
    def __init__(self, sets: Sequence[Any], dt: float, sig: tuple, normals: _Normals):
        self.n, lat, has_b0 = sig
        self.period = self.n * dt
        self.lat = lat
        self.noise = np.array([s.noise_std for s in sets])[:, None]
        self.walk = np.array([s.bias_walk_std * math.sqrt(self.period) for s in sets])[:, None]
        self.normals = normals
        if has_b0:
            b0 = np.array([s.bias_initial_std for s in sets])[:, None]
            self.bias = b0 * normals.take(3)
        else:
            self.bias = np.zeros((len(sets), 3))
        self.held: np.ndarray | None = None
        self.sampled_bias = np.zeros((len(sets), 3))
        self.hist = np.empty((lat + 1, len(sets), 3)) if lat > 0 else None

    def read(self, i: int, true: np.ndarray) -> np.ndarray:
        if i % self.n == 0 or self.held is None:
            x = self.normals.take(6)
            b = self.bias
            self.sampled_bias = b.copy()
            self.held = true + (b + self.noise * x[:, 0:3])
            self.bias = b + self.walk * x[:, 3:6]
        out = self.held
        h = self.hist
        if h is not None:
            m = self.lat + 1
            h[i % m] = out
            out = h[(i - self.lat) % m] if i >= self.lat else h[0]
        return out


class ArraySensors:
    """:class:`quadmj.sensors.SensorLayer` over B vehicles of one :func:`sensor_signature`.

    Args:
      settings: each vehicle's ``sensors`` section; seeds: each vehicle's ``scenario.seed``
        (its sensor generator is the first child of ``SeedSequence(seed)``, as in a single run).
    """

    def __init__(self, settings: Sequence[Any], seeds: Sequence[int], dt: float, sig: tuple):
        rngs = [np.random.default_rng(np.random.SeedSequence(s).spawn(2)[0]) for s in seeds]
        self.normals = _Normals(rngs)
        chans: list[_ArrayChannel | None] = []
        for k, name in enumerate(("position", "accelerometer", "gyro")):
            if sig[k] is None:
                chans.append(None)
                continue
            sets = [getattr(s, name) for s in settings]  # (not ideal: settings exist)
            chans.append(_ArrayChannel(sets, dt, sig[k], self.normals))
        self.chans = chans
        self.zero = np.zeros((len(seeds), 3))

    def measure(self, i: int, p: np.ndarray, acc: np.ndarray, gyr: np.ndarray):
        """(position, specific force, angular rate), each (B, 3), at physics step i."""
        cp, ca, cg = self.chans
        if cp is not None:
            p = cp.read(i, p)
        if ca is not None:
            acc = ca.read(i, acc)
        if cg is not None:
            gyr = cg.read(i, gyr)
        return p, acc, gyr

    @property
    def gyro_bias(self) -> np.ndarray:
        c = self.chans[2]
        return self.zero if c is None else c.sampled_bias


# --------------------------------------------------------------------------------------------
# estimator


class ArrayEstimator:
    """:meth:`quadmj.estimation.AttitudeEstimator.update` over B vehicles ticking together,
    started from the scalar estimators right after their ``reset``."""

    def __init__(self, ests: Sequence[Any]):
        def col(attr: str) -> np.ndarray:
            return np.array([getattr(e, attr) for e in ests], dtype=float)

        self.h = col("_h")
        self.g = col("_g")
        self.kv = col("_kv")
        self.hkx, self.hkp, self.hh, self.hkI = col("_hkx"), col("_hkp"), col("_hh"), col("_hkI")
        self.k1 = col("_k1")
        self.bmax2 = col("_bmax2")
        self.q = col("quaternion")
        self.b = col("_b")
        self.sig = col("_sig")
        self.w = col("_w")
        self.p = col("_p")
        self.v = col("_v")
        self.xi = col("_xi")
        self.f = col("_f")
        self.innovation = col("innovation")
        self.rate = col("rate")
        self.t = float(ests[0]._t)

    def update(self, t: float, pm: np.ndarray, f: np.ndarray, w: np.ndarray) -> None:
        if t <= self.t:
            return
        self.t = t
        h = self.h
        fx, fy, fz = f[:, 0], f[:, 1], f[:, 2]
        chk = fx + fy + fz + pm[:, 0] + pm[:, 1] + pm[:, 2]
        good = chk - chk == 0.0
        if not good.all():
            fl = self.f
            fx, fy, fz = (np.where(good, a, fl[:, k]) for k, a in enumerate((fx, fy, fz)))
        self.f = np.column_stack([fx, fy, fz])
        wx, wy, wz = w[:, 0], w[:, 1], w[:, 2]
        ox, oy, oz = self.w[:, 0], self.w[:, 1], self.w[:, 2]
        bx, by, bz = self.b[:, 0], self.b[:, 1], self.b[:, 2]
        sx, sy, sz = self.sig[:, 0], self.sig[:, 1], self.sig[:, 2]
        ux = h * (0.5 * (ox + wx) - bx + sx)
        uy = h * (0.5 * (oy + wy) - by + sy)
        uz = h * (0.5 * (oz + wz) - bz + sz)
        n2 = ux * ux + uy * uy + uz * uz
        small = n2 < 1e-10
        a = np.sqrt(n2)
        half = 0.5 * a
        cos_h, sin_h = cos_sin(half)
        with np.errstate(divide="ignore", invalid="ignore"):
            c = np.where(small, 1.0 - 0.125 * n2, cos_h)
            s = np.where(small, 0.5 - n2 / 48.0, sin_h / a)
        dx, dy, dz = s * ux, s * uy, s * uz
        qw, qx, qy, qz = self.q[:, 0], self.q[:, 1], self.q[:, 2], self.q[:, 3]
        rw = qw * c - qx * dx - qy * dy - qz * dz
        rx = qw * dx + qx * c + qy * dz - qz * dy
        ry = qw * dy - qx * dz + qy * c + qz * dx
        rz = qw * dz + qx * dy - qy * dx + qz * c
        n = 1.0 / np.sqrt(rw * rw + rx * rx + ry * ry + rz * rz)
        qw, qx, qy, qz = rw * n, rx * n, ry * n, rz * n
        self.q = np.column_stack([qw, qx, qy, qz])
        xx, yy, zz = qx * qx, qy * qy, qz * qz
        xy, xz, yz = qx * qy, qx * qz, qy * qz
        wx_, wy_, wz_ = qw * qx, qw * qy, qw * qz
        r11, r12, r13 = 1.0 - 2.0 * (yy + zz), 2.0 * (xy - wz_), 2.0 * (xz + wy_)
        r21, r22, r23 = 2.0 * (xy + wz_), 1.0 - 2.0 * (xx + zz), 2.0 * (yz - wx_)
        r31, r32, r33 = 2.0 * (xz - wy_), 2.0 * (yz + wx_), 1.0 - 2.0 * (xx + yy)
        e = self.innovation
        ex, ey, ez = e[:, 0], e[:, 1], e[:, 2]
        kv = self.kv
        hkx, hkp = self.hkx, self.hkp
        cx = h * (sy * fz - sz * fy)
        cy = h * (sz * fx - sx * fz)
        cz = h * (sx * fy - sy * fx)
        xi0 = self.xi[:, 0] + (hkx * ex - (r11 * cx + r12 * cy + r13 * cz))
        xi1 = self.xi[:, 1] + (hkx * ey - (r21 * cx + r22 * cy + r23 * cz))
        xi2 = self.xi[:, 2] + (hkx * ez - (r31 * cx + r32 * cy + r33 * cz))
        self.xi = np.column_stack([xi0, xi1, xi2])
        a0 = r11 * fx + r12 * fy + r13 * fz + xi0
        a1 = r21 * fx + r22 * fy + r23 * fz + xi1
        a2 = r31 * fx + r32 * fy + r33 * fz + xi2
        gx, gy, gz = ux - h * sx, uy - h * sy, uz - h * sz
        dx = 0.5 * (gy * fz - gz * fy)
        dy = 0.5 * (gz * fx - gx * fz)
        dz = 0.5 * (gx * fy - gy * fx)
        m0 = a0 - (r11 * dx + r12 * dy + r13 * dz)
        m1 = a1 - (r21 * dx + r22 * dy + r23 * dz)
        m2 = a2 - (r31 * dx + r32 * dy + r33 * dz) - self.g
        v0, v1, v2 = self.v[:, 0], self.v[:, 1], self.v[:, 2]
        n0 = v0 + h * (m0 + kv * ex)
        n1 = v1 + h * (m1 + kv * ey)
        n2v = v2 + h * (m2 + kv * ez)
        hh = self.hh
        p0 = self.p[:, 0] + (hh * (v0 + n0) + hkp * ex)
        p1 = self.p[:, 1] + (hh * (v1 + n1) + hkp * ey)
        p2 = self.p[:, 2] + (hh * (v2 + n2v) + hkp * ez)
        self.p = np.column_stack([p0, p1, p2])
        self.v = np.column_stack([n0, n1, n2v])
        inn = pm - self.p
        if not good.all():
            inn[~good] = 0.0
        self.innovation = inn
        d = (fx * fx + fy * fy + fz * fz) * (a0 * a0 + a1 * a1 + a2 * a2)
        ok = d > 1e-12
        with np.errstate(divide="ignore", invalid="ignore"):
            k = np.where(ok, self.k1 / np.sqrt(d), 0.0)
        gx = r11 * a0 + r21 * a1 + r31 * a2
        gy = r12 * a0 + r22 * a1 + r32 * a2
        gz = r13 * a0 + r23 * a1 + r33 * a2
        sx = np.where(ok, k * (fy * gz - fz * gy), 0.0)
        sy = np.where(ok, k * (fz * gx - fx * gz), 0.0)
        sz = np.where(ok, k * (fx * gy - fy * gx), 0.0)
        self.sig = np.column_stack([sx, sy, sz])
        hk = self.hkI
        bx = bx - hk * sx
        by = by - hk * sy
        bz = bz - hk * sz
        b2 = bx * bx + by * by + bz * bz
        over = b2 > self.bmax2
        if over.any():
            with np.errstate(divide="ignore", invalid="ignore"):
                sc = np.where(over, np.sqrt(self.bmax2 / b2), 1.0)
            bx = np.where(over, bx * sc, bx)
            by = np.where(over, by * sc, by)
            bz = np.where(over, bz * sc, bz)
        self.b = np.column_stack([bx, by, bz])
        self.w = np.column_stack([wx, wy, wz])
        self.rate = np.column_stack([wx - bx, wy - by, wz - bz])


# --------------------------------------------------------------------------------------------
# the paper's controller


def blf_signature(ctrl: Any) -> tuple | None:
    """What vehicles must share for :class:`ArrayHierarchicalBLF` (its branches); None: the
    controller has no array form here (another class, or an oracle channel enabled)."""
    from quadmj.controllers.hierarchical_blf import HierarchicalBLF

    if type(ctrl) is not HierarchicalBLF or ctrl.enabled_oracle:
        return None
    return (
        ctrl.period,
        ctrl._xy_levels,
        ctrl._guard,
        ctrl._cf2,
        ctrl._dirty,
        ctrl._yaw_filter,
        ctrl._gyro_comp,
        ctrl._plus,
    )


class ArrayHierarchicalBLF:
    """:meth:`HierarchicalBLF.update` over B vehicles (the same branches, per-vehicle gains and
    vehicle models), started from the scalar controllers right after their ``start``."""

    def __init__(self, ctrls: Sequence[Any]):
        c0 = ctrls[0]
        (
            _,
            self.xy_levels,
            self.guard,
            self.cf2,
            self.dirty,
            self.yaw_filter,
            self.gyro_comp,
            self.plus,
        ) = blf_signature(c0) or ()
        self.allocators = [c._allocate for c in ctrls]  # another layout's own (scalar) law

        def col(attr: str) -> np.ndarray:
            return np.array([getattr(c, attr) for c in ctrls], dtype=float)

        self.Bg, self.kp, self.kd = col("_B"), col("_kp"), col("_kd")
        self.hA = col("_hA")
        self.g, self.m, self.I = col("_g"), col("_m"), col("_I")
        self.uz_min, self.tan_tilt = col("_uz_min"), col("_tan_tilt")
        self.cf_zoh, self.psi_zoh = col("_cf_zoh"), col("_psi_zoh")
        self.a_alpha, self.b_alpha, self.a_dirty = col("_a_alpha"), col("_b_alpha"), col("_a_dirty")
        self.w_dd, self.w_a = col("_w_dd"), col("_w_a")
        self.k_phi, self.k_theta, self.k_psi = col("_k_phi"), col("_k_theta"), col("_k_psi")
        self.K_e = col("_K_e")
        self.kbp2, self.kbt2 = col("_kbp2"), col("_kbt2")
        self.Lp, self.Ld = col("_Lp"), col("_Ld")
        self.ir, self.ik = col("_ir"), col("_ik")
        self.alloc = col("_alloc")
        self.arm2, self.kappa4 = col("_arm2"), col("_kappa4")
        self.spins = col("_spins")
        self.w1 = col("_w1")
        # state, from the scalar reset
        self.qf = col("_qf")
        self.psi_c = col("_psi_c")
        self.phi_c = col("_phi_c")
        self.theta_c = col("_theta_c")
        self.dx = col("_dx")
        self.x_a = col("_x_a")
        self.prev_forces = col("_prev_forces")
        self.crossed = np.array([c._crossed for c in ctrls], dtype=bool)
        self.signals = np.zeros((len(ctrls), 34))

    def update(
        self,
        p: np.ndarray,
        ref_p: np.ndarray,
        acc_d: np.ndarray,
        yaw_d: np.ndarray,
        yaw_rate_d: np.ndarray,
        att: np.ndarray,
        rate: np.ndarray,
        active: np.ndarray,
    ) -> np.ndarray:
        """The rotor commands (B, 4) of one tick; ``active``: the rows to allocate (others are
        computed and ignored)."""
        th = math.tanh
        ex, ey, ez = p[:, 0] - ref_p[:, 0], p[:, 1] - ref_p[:, 1], p[:, 2] - ref_p[:, 2]
        Bg, qf = self.Bg, self.qf
        vx, vy, vz = qf[:, 0] + Bg[:, 0] * ex, qf[:, 1] + Bg[:, 1] * ey, qf[:, 2] + Bg[:, 2] * ez
        tvx, tvy, tvz = mapped(th, vx), mapped(th, vy), mapped(th, vz)
        if self.yaw_filter:
            psi_c, psi_c_dot = self.psi_c[:, 0], self.psi_c[:, 1]
        else:
            psi_c, psi_c_dot = yaw_d, yaw_rate_d
        kp, kd = self.kp, self.kd
        if self.xy_levels:
            lp, ld = self.Lp, self.Ld
            ux = (
                -lp * mapped(th, kp[:, 0] * ex / lp)
                - ld * mapped(th, kd[:, 0] * vx / ld)
                + acc_d[:, 0]
            )
            uy = (
                -lp * mapped(th, kp[:, 1] * ey / lp)
                - ld * mapped(th, kd[:, 1] * vy / ld)
                + acc_d[:, 1]
            )
        else:
            ux = -kp[:, 0] * mapped(th, ex) - kd[:, 0] * tvx + acc_d[:, 0]
            uy = -kp[:, 1] * mapped(th, ey) - kd[:, 1] * tvy + acc_d[:, 1]
        uz = -kp[:, 2] * mapped(th, ez) - kd[:, 2] * tvz + acc_d[:, 2] + self.g
        guard = np.zeros(p.shape[0], dtype=bool)
        if self.guard:
            low = uz < self.uz_min
            uz = np.where(low, self.uz_min, uz)
            guard |= low
            hxy = mapped(math.hypot, ux, uy)
            hmax = uz * self.tan_tilt
            big = hxy > hmax
            if big.any():
                with np.errstate(divide="ignore", invalid="ignore"):
                    s = hmax / hxy
                ux = np.where(big, ux * s, ux)
                uy = np.where(big, uy * s, uy)
                guard |= big
        n = np.sqrt(ux * ux + uy * uy + uz * uz)
        thrust = self.m * n
        cp, sp = cos_sin(psi_c)
        arg = np.clip((ux * sp - uy * cp) / n, -1.0, 1.0)
        phi_d, theta_d = mapped(math.asin, arg), mapped(math.atan2, ux * cp + uy * sp, uz)
        if self.cf2:
            phi_c, phi_c_dot = self.phi_c[:, 0], self.phi_c[:, 1]
            theta_c, theta_c_dot = self.theta_c[:, 0], self.theta_c[:, 1]
        else:
            w = self.w_dd
            phi_c, theta_c = phi_d, theta_d
            phi_c_dot, theta_c_dot = w * (phi_d - self.dx[:, 0]), w * (theta_d - self.dx[:, 1])
        qw, qx, qy, qz = att[:, 0], att[:, 1], att[:, 2], att[:, 3]
        r31 = np.clip(2.0 * (qx * qz - qw * qy), -1.0, 1.0)
        phi = mapped(math.atan2, 2.0 * (qy * qz + qw * qx), 1.0 - 2.0 * (qx * qx + qy * qy))
        theta = -mapped(math.asin, r31)
        psi = mapped(math.atan2, 2.0 * (qx * qy + qw * qz), 1.0 - 2.0 * (qy * qy + qz * qz))
        pr, qr, rr = rate[:, 0], rate[:, 1], rate[:, 2]
        e_phi = phi - phi_c
        e_theta = theta - theta_c
        e_psi = np.remainder(psi - psi_c + _PI, _TWO_PI) - _PI
        cf, sf = cos_sin(phi)
        ct, tt = cos(theta), mapped(math.tan, theta)
        a_p = phi_c_dot - self.k_phi * e_phi - sf * tt * qr - cf * tt * rr
        a_q = -self.k_theta * cf * e_theta + (sf / cf) * rr + theta_c_dot / cf
        a_r = (ct / cf) * (psi_c_dot - (sf / ct) * qr - self.k_psi * e_psi)
        wa = self.w_a
        xa = self.x_a
        xa0, xa1, xa2 = xa[:, 0], xa[:, 1], xa[:, 2]
        ad_p, ad_q, ad_r = wa * (a_p - xa0), wa * (a_q - xa1), wa * (a_r - xa2)
        dp, dt_ = self.kbp2 - e_phi * e_phi, self.kbt2 - e_theta * e_theta
        self.crossed = (dp <= 0.0) | (dt_ <= 0.0)
        ix, iy, iz = self.I[:, 0], self.I[:, 1], self.I[:, 2]
        oe_p, oe_q, oe_r = pr - a_p, qr - a_q, rr - a_r
        ke = self.K_e
        gx = qr * iz * rr - rr * iy * qr
        gy = rr * ix * pr - pr * iz * rr
        gz = pr * iy * qr - qr * ix * pr
        if self.gyro_comp:
            ik = self.ik
            f = np.where(self.prev_forces < 0.0, 0.0, self.prev_forces)  # 0 if f < 0 else f
            sq = np.sqrt(f * ik[:, None])
            sp_ = self.spins
            hr = self.ir * (
                sp_[:, 0] * sq[:, 0]
                + sp_[:, 1] * sq[:, 1]
                + sp_[:, 2] * sq[:, 2]
                + sp_[:, 3] * sq[:, 3]
            )
            gx = gx + hr * qr
            gy = gy - hr * pr
        with np.errstate(divide="ignore", invalid="ignore"):
            w1 = self.w1  # blf_weight: the weight of V1, multiplying beta
            tx = gx + ix * ad_p - ke[:, 0] * oe_p - w1 * e_phi / dp
            ty = gy + iy * ad_q - ke[:, 1] * oe_q - w1 * cf * e_theta / dt_
            tz = gz + iz * ad_r - ke[:, 2] * oe_r - w1 * (cf / ct) * e_psi
        sat = np.zeros(p.shape[0])
        if self.plus:  # the paper's layout: allocate's unsaturated case written out
            a = 0.25 * thrust
            fx = tx / self.arm2
            fy = ty / self.arm2
            fz = tz / self.kappa4
            al = self.alloc
            f_min, f_max = al[:, 2], al[:, 3]
            r1, r2, r3, r4 = a - fx + fz, a + fy - fz, a + fx + fz, a - fy - fz
            raw = np.column_stack([r1, r2, r3, r4])
            fits = (raw >= f_min[:, None]).all(axis=1) & (raw <= f_max[:, None]).all(axis=1)
            forces = raw.copy()
            over = ~fits & active
            if over.any():
                finite = np.isfinite(raw).all(axis=1) & np.isfinite(thrust)
                rows = np.flatnonzero(over & finite)
                if rows.size:  # the priority law's array twin (allocate_saturated_rows)
                    forces[rows] = allocate_saturated_rows(
                        thrust[rows], tx[rows], ty[rows], tz[rows],
                        al[rows, 0], al[rows, 1], al[rows, 2], al[rows, 3],
                    )  # fmt: skip
                    sat[rows] = 1.0
                for k in np.flatnonzero(over & ~finite).tolist():  # NaN/inf: the scalar law
                    out, _, saturated = allocate(
                        float(thrust[k]), float(tx[k]), float(ty[k]), float(tz[k]),
                        *al[k].tolist(),
                    )  # fmt: skip
                    forces[k] = out
                    sat[k] = float(saturated)
        else:  # another layout: each vehicle's own allocator (scalar), row by row
            forces = np.zeros((p.shape[0], 4))
            raw = np.zeros((p.shape[0], 4))
            for k in np.flatnonzero(active).tolist():
                out, unsat, saturated = self.allocators[k](
                    float(thrust[k]), float(tx[k]), float(ty[k]), float(tz[k])
                )
                forces[k] = out
                raw[k] = unsat
                sat[k] = float(saturated)
            r1, r2, r3, r4 = raw[:, 0], raw[:, 1], raw[:, 2], raw[:, 3]
        self.prev_forces = forces
        sg = self.signals
        cols = (
            ex, ey, ez, vx, vy, vz, ux, uy, uz, phi_d, theta_d, yaw_d, phi_c, theta_c, psi_c,
            e_phi, e_theta, e_psi, a_p, a_q, a_r, oe_p, oe_q, oe_r, thrust, tx, ty, tz,
            r1, r2, r3, r4, sat, guard.astype(float),
        )  # fmt: skip
        for j, cj in enumerate(cols):
            sg[:, j] = cj
        # state update
        hA = self.hA
        self.qf = qf - hA * np.column_stack([tvx, tvy, tvz])
        z = self.cf_zoh
        p11, p12, p21, p22, g1, g2 = (z[:, j] for j in range(6))
        x0, x1 = self.phi_c[:, 0], self.phi_c[:, 1]
        self.phi_c = np.column_stack(
            [p11 * x0 + p12 * x1 + g1 * phi_d, p21 * x0 + p22 * x1 + g2 * phi_d]
        )
        x0, x1 = self.theta_c[:, 0], self.theta_c[:, 1]
        self.theta_c = np.column_stack(
            [p11 * x0 + p12 * x1 + g1 * theta_d, p21 * x0 + p22 * x1 + g2 * theta_d]
        )
        z = self.psi_zoh
        p11, p12, p21, p22, g1, g2 = (z[:, j] for j in range(6))
        x0, x1 = self.psi_c[:, 0], self.psi_c[:, 1]
        yd = x0 + (np.remainder(yaw_d - x0 + _PI, _TWO_PI) - _PI)
        self.psi_c = np.column_stack([p11 * x0 + p12 * x1 + g1 * yd, p21 * x0 + p22 * x1 + g2 * yd])
        if self.dirty:
            ad_ = self.a_dirty
            dx = self.dx
            self.dx = np.column_stack(
                [ad_ * dx[:, 0] + (1 - ad_) * phi_d, ad_ * dx[:, 1] + (1 - ad_) * theta_d]
            )
        aa, ba = self.a_alpha, self.b_alpha
        self.x_a = np.column_stack([aa * xa0 + ba * a_p, aa * xa1 + ba * a_q, aa * xa2 + ba * a_r])
        return forces
