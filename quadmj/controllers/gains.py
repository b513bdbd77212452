"""Default gains per vehicle: each built-in controller's printed gains, time-scaled to an airframe.

The printed gains (``HierarchicalBLF.GAINS``: the seed paper's; ``_Lee.GAINS``) were designed for
the paper's vehicle, ``assets/quadrotor.xml``: 1.169 kg, "+", thrust-to-weight 4.92, ideal motors.
For any other vehicle the defaults are the same design **slowed down in time** by the factors
below, each computed from the vehicle's nominal model (:class:`VehicleParams`: the unmodified
vehicle file, never the model-mismatch overrides of a scenario) and compared with the same
quantity of the paper's vehicle. A time scaling s of a loop multiplies every rate [1/s] by s, every
stiffness [1/s^2] by s^2 and every torque gain by (I / I_paper) s^k: the closed loop is the
paper's, with all its poles multiplied by s, so its damping, phase margins and the separations
between the loops are the paper's. Each factor is ``min(1, bounds...)``: a vehicle is never made
faster than the printed design (which already sits at the 1 ms sampling and noise limits,
CONTROL_SPEC 5.2 and 7), and for the paper's vehicle every bound is a ratio of a number to itself
(exactly 1.0) or infinite (ideal motors), so the printed gains come back bit for bit.

Bounds (docs/vehicles.md, "Controllers on each vehicle", derives and tabulates them):

* **motor lag** tau_m: a loop that acts on the rotors directly (the rate loops, the vertical
  loop) with fastest closed-loop mode w keeps ``w tau_m <= MOTOR_LAG_BOUND`` = 2 sqrt(3): a
  first-order loop w/s behind a first-order lag 1/(tau_m s + 1) then keeps a phase margin of at
  least 30 deg (crossover at sqrt(3)/tau_m). The bound is ``MOTOR_LAG_BOUND / (w tau_m)``; the
  outer loops follow their inner loop's scale, so their separation stays the paper's.
* **angular authority** alpha_i = tau_max_i / I_i, the largest angular acceleration about body
  axis i at the hover collective within the rotor limits (from the vehicle's own mixing matrix):
  ``sqrt(alpha_i / alpha_i_paper)``, so that the attitude error at which the torque command
  saturates (stiffness I w^2 against tau_max) is no smaller than in the paper's design.
* **thrust headroom** a_up = T_max/m - g, a_down = g - T_min/m (vertical only):
  ``sqrt(a / a_paper)``, so that the vertical error at which the thrust saturates is no smaller
  than in the paper's design.

Three factors result: ``roll_pitch`` (the roll/pitch attitude chain and the x/y position loop,
which lives inside it), ``yaw`` and ``vertical`` (the z position loop acts through the
collective thrust, not through the attitude, so it is bounded by the motor lag and the thrust
headroom only). The tilt limit of the paper's guard keeps a third of the thrust in reserve
(``cos(tilt_max) >= TILT_THRUST_SHARE / (T/W)``), and the bounded-level x/y levels scale with
``tan(tilt_max)``. A scenario's explicit ``controller.gains`` always win over these defaults.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from quadmj.controllers.base import VehicleParams

MOTOR_LAG_BOUND: float = 2.0 * math.sqrt(3.0)
"""Largest w tau_m of a loop acting on the rotors: 30 deg phase margin behind the motor lag."""

TILT_THRUST_SHARE: float = 1.5
"""Holding altitude at the tilt limit may take at most 1/1.5 of the largest collective thrust."""

TILT_MIN: float = 0.05
"""Floor of the derived tilt limit [rad] (a vehicle with T/W <= 1.5 can barely hover)."""


@dataclass(frozen=True, slots=True)
class Authority:
    """What a vehicle can do, at the hover collective within its rotor limits.

    Attributes:
      thrust_to_weight: largest collective thrust over weight.
      climb: a_up = T_max/m - g, the largest upward acceleration [m/s^2].
      descent: a_down = g - T_min/m, the largest downward acceleration [m/s^2].
      angular: largest angular acceleration about body x, y, z at the hover collective with the
        other torques zero [rad/s^2].
      motor_time_constant: the vehicle's first-order motor lag [s] (0: ideal motors).
    """

    thrust_to_weight: float
    climb: float
    descent: float
    angular: tuple[float, float, float]
    motor_time_constant: float


def authority(vehicle: VehicleParams) -> Authority:
    """The vehicle's :class:`Authority`, from its own mixing matrix (any layout): the angular
    authority is :func:`quadmj.allocation.torque_limits` at hover over the inertia (for the
    paper's "+": l T / 2 about x and y, (c/k) T about z, CONTROL_SPEC 2.1)."""
    from quadmj.allocation import torque_limits  # allocation imports this package's base

    weight = vehicle.mass * vehicle.gravity
    tau = torque_limits(vehicle)
    n = len(vehicle.rotor_positions)
    return Authority(
        thrust_to_weight=n * vehicle.force_max / weight,
        climb=n * vehicle.force_max / vehicle.mass - vehicle.gravity,
        descent=vehicle.gravity - n * vehicle.force_min / vehicle.mass,
        angular=(
            tau[0] / vehicle.inertia[0],
            tau[1] / vehicle.inertia[1],
            tau[2] / vehicle.inertia[2],
        ),
        motor_time_constant=vehicle.motor_time_constant,
    )


@dataclass(frozen=True, slots=True)
class TimeScales:
    """The time-scale factors of one controller on one vehicle (1.0: the printed design).

    Attributes:
      roll_pitch: the roll/pitch attitude chain and the x/y position loop.
      yaw: the yaw loop.
      vertical: the z position loop.
      tilt_max: the guard's tilt limit [rad] (the printed value, or less on a low T/W).
      bounds: every bound that entered, name -> value (for the documentation table).
    """

    roll_pitch: float
    yaw: float
    vertical: float
    tilt_max: float
    bounds: Mapping[str, float]


def motor_bound(w: float, tau_m: float) -> float:
    """``MOTOR_LAG_BOUND / (w tau_m)``: the largest time scale of a loop with fastest closed-loop
    mode w [rad/s] acting through a motor lag tau_m [s] (infinite for ideal motors)."""
    return math.inf if tau_m <= 0.0 else MOTOR_LAG_BOUND / (w * tau_m)


def time_scales(
    vehicle: VehicleParams,
    reference: VehicleParams,
    rate_modes: tuple[float, float],
    vertical_mode: float,
    tilt_max: float,
) -> TimeScales:
    """The three time-scale factors (module docstring).

    Args:
      vehicle: the nominal model of the vehicle to fly.
      reference: the vehicle the printed gains were designed for (the paper's:
        :func:`quadmj.vehicle_models.reference_vehicle`).
      rate_modes: the fastest closed-loop mode [rad/s] of the printed design's roll/pitch and yaw
        rate loops on the reference vehicle.
      vertical_mode: the fastest closed-loop mode [rad/s] of its vertical loop.
      tilt_max: the printed tilt limit [rad] (the Lee baselines have none: pass the paper's).
    """
    a, r = authority(vehicle), authority(reference)
    tau = a.motor_time_constant
    bounds = {
        "authority_roll_pitch": math.sqrt(
            min(a.angular[0] / r.angular[0], a.angular[1] / r.angular[1])
        ),
        "authority_yaw": math.sqrt(a.angular[2] / r.angular[2]),
        "motor_roll_pitch": motor_bound(rate_modes[0], tau),
        "motor_yaw": motor_bound(rate_modes[1], tau),
        "motor_vertical": motor_bound(vertical_mode, tau),
        "thrust_vertical": math.sqrt(min(a.climb / r.climb, a.descent / r.descent)),
    }
    share = min(1.0, TILT_THRUST_SHARE / a.thrust_to_weight)
    tilt = max(TILT_MIN, min(tilt_max, math.acos(share)))
    return TimeScales(
        roll_pitch=min(1.0, bounds["authority_roll_pitch"], bounds["motor_roll_pitch"]),
        yaw=min(1.0, bounds["authority_yaw"], bounds["motor_yaw"]),
        vertical=min(1.0, bounds["thrust_vertical"], bounds["motor_vertical"]),
        tilt_max=tilt,
        bounds=bounds,
    )


def _fastest_mode(coefficients: Sequence[float]) -> float:
    """The largest |root| of a polynomial (highest power first): a loop's fastest mode [rad/s]."""
    return float(np.max(np.abs(np.roots(np.asarray(coefficients, dtype=float)))))


def _ratio(value: float, reference: float) -> float:
    return value / reference


# ------------------------------------------------------------------------------------------------
# hierarchical_blf
# ------------------------------------------------------------------------------------------------


def blf_scales(
    vehicle: VehicleParams, printed: Mapping[str, Any], reference: VehicleParams
) -> TimeScales:
    """The time scales of ``hierarchical_blf`` on ``vehicle``.

    Fastest modes of the printed design on the reference vehicle: the rate loops are first order,
    pole K_e/I (7/0.024 = 292 rad/s roll/pitch, 7/0.032 = 219 rad/s yaw); the vertical loop is
    the cubic s^3 + A s^2 + (kp + kd B) s + kp A of CONTROL_SPEC 4.4 (|poles| 19.2 rad/s).
    """
    ref = reference
    ke, inertia = printed["K_e"], ref.inertia
    rate = (max(ke[0] / inertia[0], ke[1] / inertia[1]), ke[2] / inertia[2])
    a, b, kp, kd = printed["A"][2], printed["B"][2], printed["kp"][2], printed["kd"][2]
    vertical = _fastest_mode((1.0, a, kp + kd * b, kp * a))
    return time_scales(vehicle, ref, rate, vertical, printed["tilt_max"])


def blf_gains(
    vehicle: VehicleParams, printed: Mapping[str, Any], reference: VehicleParams
) -> dict[str, Any]:
    """``hierarchical_blf``'s defaults for ``vehicle``: the printed gains ``printed``, scaled.

    Returns only the gains that depend on the vehicle (the others are dimensionless: damping
    ratios, barrier widths, the U_z floor as a fraction of g, the switches).
    """
    ref = reference
    s = blf_scales(vehicle, printed, ref)
    rp, yw, vt = s.roll_pitch, s.yaw, s.vertical
    axes = (rp, rp, vt)  # x, y, z of the position loop
    i, i0 = vehicle.inertia, ref.inertia
    ke = printed["K_e"]
    tilt_ratio = _ratio(math.tan(s.tilt_max), math.tan(printed["tilt_max"]))
    return {
        "A": tuple(x * f for x, f in zip(printed["A"], axes, strict=True)),
        "B": tuple(x * f for x, f in zip(printed["B"], axes, strict=True)),
        "kp": tuple(x * f * f for x, f in zip(printed["kp"], axes, strict=True)),
        "kd": tuple(x * f for x, f in zip(printed["kd"], axes, strict=True)),
        "k_phi": printed["k_phi"] * rp,
        "k_theta": printed["k_theta"] * rp,
        "k_psi": printed["k_psi"] * yw,
        "K_e": (
            ke[0] * _ratio(i[0], i0[0]) * rp,
            ke[1] * _ratio(i[1], i0[1]) * rp,
            ke[2] * _ratio(i[2], i0[2]) * yw,
        ),
        # V1's weight [N m]: the rotational energy scale I w^2 of the time-scaled design
        "blf_weight": printed["blf_weight"] * _ratio(i[0] + i[1], i0[0] + i0[1]) * rp * rp,
        "w_cf": printed["w_cf"] * rp,
        "w_dd": printed["w_dd"] * rp,
        "w_a": printed["w_a"] * rp,
        "w_psi": printed["w_psi"] * yw,
        "tilt_max": s.tilt_max,
        "Lp": printed["Lp"] * tilt_ratio,
        "Ld": printed["Ld"] * tilt_ratio,
    }


# ------------------------------------------------------------------------------------------------
# Lee et al. baselines
# ------------------------------------------------------------------------------------------------


def lee_scales(
    vehicle: VehicleParams, printed: Mapping[str, Any], reference: VehicleParams
) -> TimeScales:
    """The time scales of the Lee baselines on ``vehicle``.

    Fastest modes of the printed design on the reference vehicle: the attitude loops
    J s^2 + kW s + kR (roll/pitch 14.1 rad/s, yaw 6.8 rad/s) and the vertical loop
    s^2 + kv s + kx (4 rad/s). The Lee law has no tilt limit: the paper's tilt limit enters
    only the (unused) tilt entry of the result.
    """
    ref = reference
    kr, kw, j = printed["kR"], printed["kW"], ref.inertia
    roll_pitch = max(_fastest_mode((j[k], kw[k], kr[k])) for k in (0, 1))
    yaw = _fastest_mode((j[2], kw[2], kr[2]))
    vertical = _fastest_mode((1.0, printed["kv"][2], printed["kx"][2]))
    return time_scales(vehicle, ref, (roll_pitch, yaw), vertical, 0.5)


def lee_gains(
    vehicle: VehicleParams, printed: Mapping[str, Any], reference: VehicleParams
) -> dict[str, Any]:
    """The Lee baselines' defaults for ``vehicle``: the printed gains ``printed``, scaled (the
    velocity low-pass of ``lee_estimated`` too, when ``printed`` has one)."""
    ref = reference
    s = lee_scales(vehicle, printed, ref)
    rp, yw, vt = s.roll_pitch, s.yaw, s.vertical
    axes, att = (rp, rp, vt), (rp, rp, yw)
    j, j0 = vehicle.inertia, ref.inertia
    out: dict[str, Any] = {
        "kx": tuple(x * f * f for x, f in zip(printed["kx"], axes, strict=True)),
        "kv": tuple(x * f for x, f in zip(printed["kv"], axes, strict=True)),
        "kR": tuple(printed["kR"][k] * _ratio(j[k], j0[k]) * att[k] * att[k] for k in range(3)),
        "kW": tuple(printed["kW"][k] * _ratio(j[k], j0[k]) * att[k] for k in range(3)),
    }
    if "velocity_cutoff_hz" in printed:
        out["velocity_cutoff_hz"] = printed["velocity_cutoff_hz"] * min(rp, vt)
    return out
