"""The paper's controller plus an integrator on the z error (velocity-free).

A plant heavier (or lighter) than the nominal model leaves the paper's controller with a steady
height offset, e_z = -atanh(dm g / (m kp)) (about -12 mm at +20 % mass). Integrating the z
error into the reference the controller sees removes it, using nothing but the position
measurement. Registered as ``blf_integral`` through the ``quadmj.controllers`` entry point
(pyproject.toml), so a scenario names it without any change to quadmj.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any, ClassVar

from quadmj.controllers.hierarchical_blf import HierarchicalBLF


class BLFWithIntegral(HierarchicalBLF):
    """``hierarchical_blf`` with integral action on z; gain ``ki_z`` [1/s]."""

    name = "blf_integral"
    GAINS: ClassVar[Mapping[str, Any]] = {**HierarchicalBLF.GAINS, "ki_z": 1.0}

    def reset(self, meas, ref):
        self._iz = 0.0
        super().reset(meas, ref)

    def update(self, meas, ref):
        self._iz += (meas.position[2] - ref.position[2]) * self.period
        x, y, z = ref.position
        shifted = ref._replace(position=(x, y, z - self.gains["ki_z"] * self._iz))
        return super().update(meas, shifted)
