"""quadmj: a MuJoCo quadrotor benchmark for velocity-free tracking control."""

from __future__ import annotations

import os

# dm_control reads MUJOCO_GL when it is first imported and otherwise warns about a missing display.
# quadmj never opens a window, so default to a headless backend unless the user chose one.
os.environ.setdefault("MUJOCO_GL", "egl")

__version__ = "0.1.0"

__all__ = ["__version__"]
