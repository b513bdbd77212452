"""The controller contract.

A controller is a plain Python object. It is built from the vehicle's *nominal* model, its gains
and its tick period; it never sees ``MjModel``/``MjData``. Each tick it gets a
:class:`~quadmj.types.Measurement` (no velocity field) and a :class:`~quadmj.types.Reference` and
returns four rotor thrust commands in newtons. See ``docs/controllers.md`` for a worked plugin.

Velocity reaches a controller only through the opt-in *oracle channel*: a controller class that
lists ``"velocity"`` in :attr:`Controller.oracle_channels` gets :meth:`Controller.observe_oracle`
called before every :meth:`Controller.update` with the true velocity, and the run refuses to start
unless the scenario enables that channel (``controller.oracle: [velocity]``). Every result of such
a run is marked ``uses_velocity: true``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, ClassVar

from quadmj import _checks as checks
from quadmj.types import Measurement, Oracle, Reference


@dataclass(frozen=True, slots=True)
class VehicleParams:
    """The vehicle model a controller is told about (read back from the compiled MJCF).

    Attributes:
      mass: total mass m [kg].
      inertia: principal moments (Ix, Iy, Iz) about the CoM in body axes [kg m^2].
      arm: distance l from the CoM to each rotor axis [m].
      thrust_factor: k in f = k w^2 [N s^2].
      drag_factor: c in |tau| = c w^2 [N m s^2].
      rotor_inertia: Ir of one rotor about its spin axis [kg m^2].
      rotor_speed_min: lower rotor speed limit [rad/s].
      rotor_speed_max: upper rotor speed limit [rad/s].
      gravity: magnitude g of gravity [m/s^2] (acting along -e3).
    """

    mass: float
    inertia: tuple[float, float, float]
    arm: float
    thrust_factor: float
    drag_factor: float
    rotor_inertia: float
    rotor_speed_min: float
    rotor_speed_max: float
    gravity: float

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
        """Rotor speed at hover sqrt(m g / 4k) [rad/s]."""
        return math.sqrt(self.mass * self.gravity / (4.0 * self.thrust_factor))


class Controller:
    """Base class (and documentation) of the controller contract.

    Subclasses set :attr:`name`, :attr:`GAINS` (the default gains; the scenario may override any of
    them and nothing else) and implement :meth:`reset` and :meth:`update`.

    Class attributes:
      name: registry name used in scenarios.
      GAINS: default gains, name -> float or tuple of floats. Defines the valid gain names.
      oracle_channels: ground-truth channels the controller needs (only ``"velocity"`` exists).
      signal_names: names of the internal signals returned by :meth:`signals`, in order.
      signal_sizes: number of float components of each signal.
      has_barrier: True when the controller reports barrier margins (``barrier_margin`` signal).
    """

    name: ClassVar[str] = ""
    GAINS: ClassVar[Mapping[str, Any]] = {}
    oracle_channels: ClassVar[tuple[str, ...]] = ()
    signal_names: ClassVar[tuple[str, ...]] = ()
    signal_sizes: ClassVar[tuple[int, ...]] = ()
    has_barrier: ClassVar[bool] = False

    def __init__(self, vehicle: VehicleParams, gains: Mapping[str, Any], period: float):
        """Builds the controller.

        Args:
          vehicle: the nominal model.
          gains: gains already validated by :meth:`validate_gains` (defaults filled in).
          period: tick period h [s].
        """
        self.vehicle = vehicle
        self.gains = dict(gains)
        self.period = float(period)

    @property
    def uses_velocity(self) -> bool:
        """Whether this controller reads the true velocity (through the oracle channel)."""
        return "velocity" in self.oracle_channels

    @classmethod
    def validate_gains(cls, gains: Mapping[str, Any] | None) -> dict[str, Any]:
        """Checks user gains against :attr:`GAINS` and returns the full, resolved set.

        A gain default that is a tuple of n floats accepts a list of n numbers or one number
        (broadcast); a float default accepts one number; a bool default accepts a bool; a string
        default accepts one of the values listed in ``CHOICES[name]``. Numbers must be finite and,
        unless listed in ``SIGNED_GAINS``, positive (``NONNEGATIVE_GAINS``: >= 0).

        Raises:
          ConfigError: with the key relative to the gains mapping.
        """
        out = dict(cls.GAINS)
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

        Raises:
          InitialStateError: if the initial state violates the controller's precondition.
        """

    def observe_oracle(self, oracle: Oracle) -> None:
        """Receives ground truth; called before :meth:`update` only for oracle controllers."""
        raise NotImplementedError(f"controller '{self.name}' uses no oracle channel")

    def update(self, meas: Measurement, ref: Reference) -> tuple[float, float, float, float]:
        """One tick: returns the rotor thrust commands (f1, f2, f3, f4) [N]."""
        raise NotImplementedError

    def signals(self) -> tuple[float, ...]:
        """The internal signals of the last tick, flattened in :attr:`signal_names` order."""
        return ()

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
