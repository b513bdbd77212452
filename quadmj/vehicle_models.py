"""The nominal vehicle models the controllers' default gains are derived from.

A controller's default gains depend on the vehicle it flies (quadmj.controllers.gains,
docs/vehicles.md): the scenario loader reads the **nominal** model of the scenario's vehicle (the
files as written, before any model-mismatch override) and the model of the vehicle the printed
gains were designed for (the paper's), both exactly as :func:`quadmj.simulate.compile_models`
reads a plant. The controllers themselves never reach MuJoCo: they receive the two
:class:`~quadmj.controllers.base.VehicleParams`.
"""

from __future__ import annotations

import functools
import os
from pathlib import Path

from quadmj.controllers.base import VehicleParams


def _stamp(path: Path | None) -> tuple[str, int, int] | None:
    if path is None:
        return None
    st = os.stat(path)
    return (str(path), st.st_mtime_ns, st.st_size)


@functools.lru_cache(maxsize=32)
def _nominal(model: tuple[str, int, int], vehicle: tuple[str, int, int] | None) -> VehicleParams:
    from quadmj.plant import load_model, vehicle_params

    return vehicle_params(load_model(model[0], None if vehicle is None else vehicle[0]))


def nominal_vehicle(model: Path, vehicle: Path | None) -> VehicleParams:
    """The nominal :class:`VehicleParams` of a scene (``plant.model``) with a vehicle
    (``plant.vehicle``) attached, or of a full scene when ``vehicle`` is None; cached per file
    path, modification time and size (a scenario loader, a sweep, reads it thousands of times).

    Raises:
      OSError, ValueError, quadmj.plant.ModelError: the files do not make a quadmj quadrotor.
    """
    stamp = _stamp(model)
    assert stamp is not None
    return _nominal(stamp, _stamp(vehicle))


def reference_vehicle() -> VehicleParams:
    """The vehicle the built-in controllers' printed gains were designed for: the paper's (the
    default scene and vehicle, ``assets/quadrotor.xml``), read as a default scenario reads it."""
    from quadmj.resources import default_scene, default_vehicle

    return nominal_vehicle(default_scene(), default_vehicle())
