"""quadmj: a MuJoCo quadrotor benchmark for velocity-free tracking control.

Importing quadmj (or quadmj.gym) changes no environment variable and loads no OpenGL library:
``MUJOCO_GL`` is the user's to set (docs/rl.md). quadmj itself never renders in the caller's
process; the learning environments' ``render()`` runs in a helper process (quadmj.render).
"""

from __future__ import annotations

__version__ = "0.1.0"

__all__ = ["__version__"]
