"""Controllers: the public contract, the registry, the paper's controller and baselines."""

from quadmj.controllers.base import Controller, VehicleParams
from quadmj.controllers.registry import available, get

__all__ = ["Controller", "VehicleParams", "available", "get"]
