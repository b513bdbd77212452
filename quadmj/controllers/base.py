"""The controller contract.

A controller is a plain Python object. It is built from the vehicle's *nominal* model, its gains
and its tick period; it never sees ``MjModel``/``MjData``. Each tick it gets a
:class:`~quadmj.types.Measurement` (position, accelerometer, gyro: no velocity, no attitude) and a
:class:`~quadmj.types.Reference` and returns four rotor thrust commands in newtons. See
``docs/controllers.md`` for a worked plugin.

**The onboard estimator.** Every controller composes an
:class:`~quadmj.estimation.AttitudeEstimator` (``self.estimator``, built from the scenario's
``estimator:`` section). The run loop calls :meth:`Controller.start` once and
:meth:`Controller.step` every tick; these advance the estimator with the measurement and then call
the subclass's :meth:`reset` / :meth:`update`, where the laws read ``self.attitude`` (the attitude
estimate, a unit quaternion w x y z) and ``self.rate`` (the bias-corrected gyro). The estimator's
internal velocity is for controllers that declare ``velocity_source = "estimator"`` only.

**Oracle channels.** Ground truth reaches a controller only through an opt-in channel enabled by
the scenario (``controller.oracle: [...]``): ``velocity`` (the true velocity, for controllers that
list it in :attr:`Controller.oracle_channels`, which then *require* it) and ``attitude`` (any
controller: ``self.attitude`` is then the true attitude and ``self.rate`` the raw gyro, as the
paper assumes; an ablation). The enabled channels arrive through :meth:`observe_oracle` before
each tick, and every result lists them in ``oracle_channels`` (``uses_velocity`` kept).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, ClassVar

from quadmj import _checks as checks
from quadmj.errors import ConfigError
from quadmj.estimation import AttitudeEstimator, EstimatorSettings
from quadmj.types import Measurement, Oracle, Quat, Reference, Vec3

if TYPE_CHECKING:
    import numpy as np

VELOCITY_SOURCES: tuple[str, ...] = ("none", "oracle", "estimator", "finite_difference")
"""Where a controller's velocity comes from (``Controller.velocity_source``)."""


PLUS_SPINS: tuple[float, float, float, float] = (1.0, -1.0, 1.0, -1.0)
"""The paper's spin signs: rotors 1 and 3 clockwise seen from above, 2 and 4 counter-clockwise."""

_E3: Vec3 = (0.0, 0.0, 1.0)


@dataclass(frozen=True, slots=True)
class VehicleParams:
    """The vehicle model a controller is told about (read back from the compiled MJCF).

    The rotor geometry is the model's own (``quadmj.plant.vehicle_params`` reads it from the
    rotor sites and the thrust actuators' gears), for any layout: "+", "X" or asymmetric.
    Rotor i pushes with f_i along its axis a_i at its hub r_i and has the spin sign s_i
    (AERO_SPEC 1, docs/vehicles.md: +1 clockwise seen from above, i.e. spinning about -a_i,
    whose drag reaction on the body is +c w^2 about +a_i; the sign of the yaw gear). The body
    wrench it produces is (the mixing matrix, :func:`quadmj.allocation.mixing`)

        force  = f_i a_i
        torque = f_i (r_i x a_i + s_i kappa a_i),     kappa = c/k

    and the rotors' angular momentum is h_r = -Ir sum_i s_i w_i a_i (CONTROL_SPEC 2.2's
    Ir(-w1 + w2 - w3 + w4) for the paper's spins (+1, -1, +1, -1)).

    Attributes:
      mass: total mass m [kg].
      inertia: principal moments (Ix, Iy, Iz) about the CoM in body axes [kg m^2].
      thrust_factor: k in f = k w^2 [N s^2].
      drag_factor: c in |tau| = c w^2 [N m s^2].
      rotor_inertia: Ir of one rotor about its spin axis [kg m^2].
      rotor_speed_min: lower rotor speed limit [rad/s].
      rotor_speed_max: upper rotor speed limit [rad/s].
      gravity: magnitude g of gravity [m/s^2] (acting along -e3).
      rotor_positions: hub r_i of rotors 1..4 relative to the CoM, body axes [m] (the rotor
        sites r1..r4).
      rotor_axes: unit thrust axis a_i of rotors 1..4, body axes (the sites' z axes; (0, 0, 1)
        for a flat vehicle).
      rotor_spins: spin sign s_i of rotors 1..4 (+1 clockwise seen from above, -1
        counter-clockwise): the sign of its reaction torque about a_i and of its yaw gear.
        The paper's: :data:`PLUS_SPINS`.
      motor_time_constant: the vehicle's first-order motor lag tau [s] (0: ideal motors).
    """

    mass: float
    inertia: tuple[float, float, float]
    thrust_factor: float
    drag_factor: float
    rotor_inertia: float
    rotor_speed_min: float
    rotor_speed_max: float
    gravity: float
    rotor_positions: tuple[Vec3, Vec3, Vec3, Vec3]
    rotor_axes: tuple[Vec3, Vec3, Vec3, Vec3] = (_E3, _E3, _E3, _E3)
    rotor_spins: tuple[float, float, float, float] = PLUS_SPINS
    motor_time_constant: float = 0.0

    @classmethod
    def plus(cls, arm: float, **params: Any) -> VehicleParams:
        """A flat "+" vehicle with the paper's rotor numbering and spins (CONTROL_SPEC 1):
        r1 = (0, -l, 0) right, r2 = (-l, 0, 0) rear, r3 = (0, l, 0) left, r4 = (l, 0, 0) front.

        Args:
          arm: the arm length l [m].
          params: the other fields (mass, inertia, thrust_factor, ...).
        """
        positions = ((0.0, -arm, 0.0), (-arm, 0.0, 0.0), (0.0, arm, 0.0), (arm, 0.0, 0.0))
        return cls(rotor_positions=positions, **params)

    @property
    def arm(self) -> float:
        """The mean distance l from the CoM to a rotor axis [m] (the paper's arm length).

        For the paper's controller, whose printed laws use l (e.g. the barrier widths): the
        allocation never uses it (it inverts the mixing matrix of :attr:`rotor_positions`).
        Exactly the arm length of a symmetric vehicle (the sum of four equal numbers is exact
        with ``math.fsum``).
        """
        dists = []
        for (x, y, z), (ax, ay, az) in zip(self.rotor_positions, self.rotor_axes, strict=True):
            # |r x a| for a unit axis a: the distance from the CoM to the rotor's axis line
            cx, cy, cz = y * az - z * ay, z * ax - x * az, x * ay - y * ax
            dists.append(math.sqrt(cx * cx + cy * cy + cz * cz))
        return math.fsum(dists) / len(dists)

    @property
    def kappa(self) -> float:
        """Drag-to-thrust ratio c/k [m]: yaw torque per newton of rotor thrust."""
        return self.drag_factor / self.thrust_factor

    @property
    def force_min(self) -> float:
        """Smallest rotor thrust k w_min^2 [N]."""
        return self.thrust_factor * self.rotor_speed_min**2

    @property
    def force_max(self) -> float:
        """Largest rotor thrust k w_max^2 [N]."""
        return self.thrust_factor * self.rotor_speed_max**2

    @property
    def hover_speed(self) -> float:
        """Rotor speed at hover sqrt(m g / 4k) [rad/s] (equal rotors: a symmetric vehicle)."""
        return math.sqrt(self.mass * self.gravity / (4.0 * self.thrust_factor))

    @property
    def thrust_to_weight(self) -> float:
        """Largest collective thrust over weight, 4 k w_max^2 / (m g)."""
        return 4.0 * self.force_max / (self.mass * self.gravity)


class Controller:
    """Base class (and documentation) of the controller contract.

    Subclasses set :attr:`name`, :attr:`GAINS` (the default gains; the scenario may override any of
    them and nothing else) and implement :meth:`reset` and :meth:`update`.

    Class attributes:
      name: registry name used in scenarios.
      GAINS: default gains, name -> float or tuple of floats. Defines the valid gain names.
      oracle_channels: ground-truth channels the controller needs (the scenario must enable them).
      optional_oracle_channels: channels the scenario may enable for an ablation (``attitude``).
      velocity_source: where the law's velocity comes from, one of :data:`VELOCITY_SOURCES`
        (``none`` for the velocity-free controller; metrics report it).
      signal_names: names of the internal signals returned by :meth:`signals`, in order.
      signal_sizes: number of float components of each signal.
      has_barrier: True when the controller reports barrier margins (``barrier_margin`` signal).
      derived_signals: optional, names in :attr:`signal_names` that :meth:`signals` leaves out:
        the run computes them once per chunk of rows with :meth:`derive_signals` (for signals
        that only feed the recording and can be computed vectorised from the others, so that
        the tick does not pay for them).
      auxiliary_signals: optional, ``(name, size)`` pairs that :meth:`signals` returns *first*,
        before the declared ones: inputs of :meth:`derive_signals`, not recorded.
    """

    name: ClassVar[str] = ""
    GAINS: ClassVar[Mapping[str, Any]] = {}
    oracle_channels: ClassVar[tuple[str, ...]] = ()
    optional_oracle_channels: ClassVar[tuple[str, ...]] = ("attitude",)
    velocity_source: ClassVar[str] = "none"
    signal_names: ClassVar[tuple[str, ...]] = ()
    signal_sizes: ClassVar[tuple[int, ...]] = ()
    has_barrier: ClassVar[bool] = False
    derived_signals: ClassVar[tuple[str, ...]] = ()
    auxiliary_signals: ClassVar[tuple[tuple[str, int], ...]] = ()

    def __init__(
        self,
        vehicle: VehicleParams,
        gains: Mapping[str, Any],
        period: float,
        estimator: EstimatorSettings | None = None,
        oracle: tuple[str, ...] | None = None,
    ):
        """Builds the controller.

        Args:
          vehicle: the nominal model.
          gains: gains already validated by :meth:`validate_gains` (defaults filled in).
          period: tick period h [s].
          estimator: the onboard estimator's settings (default: :class:`EstimatorSettings`).
          oracle: the enabled oracle channels (default: exactly :attr:`oracle_channels`).
        """
        self.vehicle = vehicle
        self.gains = dict(gains)
        self.period = float(period)
        self.estimator = AttitudeEstimator(
            estimator or EstimatorSettings(), self.period, vehicle.gravity
        )
        enabled = tuple(self.oracle_channels if oracle is None else oracle)
        allowed = self.oracle_channels + self.optional_oracle_channels
        bad = [c for c in enabled if c not in allowed] + [
            c for c in self.oracle_channels if c not in enabled
        ]
        if bad:
            raise ConfigError(
                "oracle", f"controller '{self.name}' cannot run with oracle channels {enabled!r}"
            )
        self.enabled_oracle: tuple[str, ...] = enabled
        self._attitude_oracle = "attitude" in enabled
        self.oracle: Oracle | None = None
        self.attitude: Quat = (1.0, 0.0, 0.0, 0.0)
        self.rate: Vec3 = (0.0, 0.0, 0.0)

    @property
    def uses_velocity(self) -> bool:
        """Whether this controller reads the true velocity (through the oracle channel)."""
        return "velocity" in self.enabled_oracle

    def start(
        self,
        meas: Measurement,
        ref: Reference,
        alignment: Quat | None,
        oracle: Oracle | None = None,
    ) -> None:
        """The first tick: aligns the estimator, then :meth:`reset`.

        Args:
          alignment: the true initial attitude, handed over once for the estimator's ``aligned``
            alignment (as after a ground alignment); not used afterwards.
          oracle: ground truth, when any oracle channel is enabled.
        """
        if oracle is not None:
            self.observe_oracle(oracle)
        est = self.estimator
        est.reset(meas, alignment)
        if self._attitude_oracle and self.oracle is not None:
            self.attitude, self.rate = self.oracle.attitude, meas.angular_rate
        else:
            self.attitude, self.rate = est.quaternion, est.rate
        self.reset(meas, ref)

    def step(
        self, meas: Measurement, ref: Reference, oracle: Oracle | None = None
    ) -> tuple[float, float, float, float]:
        """One tick: advances the estimator with ``meas``, then :meth:`update`."""
        if oracle is not None:
            self.observe_oracle(oracle)
        est = self.estimator
        est.update(meas)
        if self._attitude_oracle:
            self.attitude, self.rate = self.oracle.attitude, meas.angular_rate  # type: ignore[union-attr]
        else:
            self.attitude, self.rate = est.quaternion, est.rate
        return self.update(meas, ref)

    @classmethod
    def default_gains(cls, vehicle: VehicleParams, reference: VehicleParams) -> dict[str, Any]:
        """The default gains for ``vehicle`` (its nominal model): :attr:`GAINS` unless a
        controller derives them per vehicle from the vehicle :attr:`GAINS` were designed for,
        ``reference`` (the built-ins do, from the paper's: quadmj.controllers.gains). Every
        gain name of :attr:`GAINS` is present; a scenario's explicit gains override these."""
        return dict(cls.GAINS)

    @classmethod
    def validate_gains(
        cls,
        gains: Mapping[str, Any] | None,
        vehicle: VehicleParams | None = None,
        reference: VehicleParams | None = None,
    ) -> dict[str, Any]:
        """Checks user gains against :attr:`GAINS` and returns the full, resolved set.

        A gain default that is a tuple of n floats accepts a list of n numbers or one number
        (broadcast); a float default accepts one number; a bool default accepts a bool; a string
        default accepts one of the values listed in ``CHOICES[name]``. Numbers must be finite and,
        unless listed in ``SIGNED_GAINS``, positive (``NONNEGATIVE_GAINS``: >= 0).

        Args:
          gains: the scenario's explicit gains (they always win).
          vehicle: the nominal model of the vehicle to fly and ``reference`` the paper's
            (:mod:`quadmj.vehicle_models`): the gains not given are :meth:`default_gains`;
            without both, :attr:`GAINS`.

        Raises:
          ConfigError: with the key relative to the gains mapping.
        """
        if vehicle is None or reference is None:
            out = dict(cls.GAINS)
        else:
            out = cls.default_gains(vehicle, reference)
        if gains is None:
            return out
        if not isinstance(gains, Mapping):
            raise checks.expected("", "a mapping of gains", gains)
        choices: Mapping[str, tuple[str, ...]] = getattr(cls, "CHOICES", {})
        nonneg: frozenset[str] = getattr(cls, "NONNEGATIVE_GAINS", frozenset())
        signed: frozenset[str] = getattr(cls, "SIGNED_GAINS", frozenset())
        checks.check_keys(
            gains, "", sorted(cls.GAINS), noun="gain", context=f"of controller '{cls.name}'"
        )
        for key, value in gains.items():
            out[key] = _check_gain(
                str(key), value, cls.GAINS[key], choices.get(key), key in nonneg, key in signed
            )
        cls.check_gains(out)
        return out

    @classmethod
    def check_gains(cls, gains: Mapping[str, Any]) -> None:
        """Cross-field checks on a full gain set; raise ConfigError(key, message). Optional."""

    def reset(self, meas: Measurement, ref: Reference) -> None:
        """Initialises the internal state from the first measurement.

        Called by :meth:`start` after the estimator's alignment: ``self.attitude`` and
        ``self.rate`` hold the first estimate.

        Raises:
          InitialStateError: if the initial state violates the controller's precondition.
        """

    def observe_oracle(self, oracle: Oracle) -> None:
        """Receives ground truth before a tick, only when an oracle channel is enabled.

        Subclasses that override it must call ``super().observe_oracle(oracle)``.
        """
        self.oracle = oracle

    def update(self, meas: Measurement, ref: Reference) -> tuple[float, float, float, float]:
        """One tick: returns the rotor thrust commands (f1, f2, f3, f4) [N].

        Called by :meth:`step` after the estimator's update: read the attitude from
        ``self.attitude`` and the body rate from ``self.rate``, not from the measurement.
        """
        raise NotImplementedError

    def signals(self) -> tuple[float, ...]:
        """The internal signals of the last tick, flattened in :attr:`signal_names` order.

        With the optional :attr:`auxiliary_signals` / :attr:`derived_signals`: the auxiliary
        ones first, then :attr:`signal_names` without the derived ones (:meth:`tick_signals`).
        """
        return ()

    @classmethod
    def tick_signals(cls) -> tuple[tuple[str, int], ...]:
        """``(name, size)`` of what :meth:`signals` returns, in order: :attr:`auxiliary_signals`,
        then :attr:`signal_names` / :attr:`signal_sizes` without :attr:`derived_signals`."""
        derived = cls.derived_signals
        return tuple(cls.auxiliary_signals) + tuple(
            (name, size)
            for name, size in zip(cls.signal_names, cls.signal_sizes, strict=True)
            if name not in derived
        )

    def derive_signals(self, signals: Mapping[str, np.ndarray]) -> Mapping[str, np.ndarray]:
        """The :attr:`derived_signals` of a chunk of rows, from the other signals (optional hook).

        Args:
          signals: every signal :meth:`signals` returned (:meth:`tick_signals`), as arrays of the
            chunk's n rows: shape (n,) for a size-1 signal, (n, size) otherwise.

        Returns:
          name -> array of the same shape convention, for each name in :attr:`derived_signals`.
          Row by row: a row's value may depend on that row's signals only (the run splits an
          episode into chunks anywhere, and may pass only the rows of controller ticks).

        An override may take a keyword ``names`` (a tuple of :attr:`derived_signals`): the run
        then passes the ones it needs (e.g. only those the online metrics read, when nothing
        records the run), and the others need not be computed.
        """
        if self.derived_signals:
            raise NotImplementedError(f"{type(self).__name__} declares derived_signals")
        return {}

    def barrier_crossed(self) -> bool:
        """True when the last tick found an error outside its barrier (controllers with one)."""
        return False


def _check_gain(
    key: str,
    value: Any,
    default: Any,
    choices: tuple[str, ...] | None,
    nonneg: bool,
    signed: bool,
) -> Any:
    """One gain, checked against the type of its default (see ``validate_gains``)."""
    limits: dict[str, Any] = {} if signed else {"lo": 0.0, "lo_open": not nonneg}
    if isinstance(default, bool):
        return checks.boolean(value, key)
    if isinstance(default, str):
        return checks.choice(value, key, choices) if choices else checks.string(value, key)
    if isinstance(default, tuple):
        return checks.vector(value, key, len(default), broadcast=True, **limits)
    if default is None:
        return checks.optional_number(value, key, **limits)
    return checks.number(value, key, **limits)
