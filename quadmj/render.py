"""Pictures of a running episode for the learning environments: a chase camera, out of process.

:class:`FrameRenderer` is what ``QuadmjEnv(render_mode="rgb_array" | "human")`` uses. Nothing is
started or loaded until the first frame is asked for; then one helper process
(``python -m quadmj.render``) is started, receives the compiled model once, and for every frame
the vehicle's ``qpos`` and the camera pose. It creates its ``mujoco.Renderer`` (or, for
``"human"``, ``mujoco.viewer.launch_passive``) at its first frame.

Why a separate process. The OpenGL backend of a headless Linux machine is EGL on Mesa's llvmpipe,
which maps Mesa's own LLVM (``libLLVM-*.so``) into the process. PyTorch's triton, imported later
(``torch._dynamo`` imports it; SB3's PPO gets there), bundles another LLVM and crashes
while loading (a segmentation fault in ``libtriton``'s initialisers; the class of MuJoCo issue
644). In the helper process the OpenGL libraries never enter the caller's process, whatever it
imports before or after, and the backend can be chosen for that process alone: the caller's
``MUJOCO_GL`` if set, else ``egl`` on a Linux machine without a display (no ``DISPLAY`` nor
``WAYLAND_DISPLAY``), else MuJoCo's default (GLFW, or CGL on macOS). The caller's
``os.environ`` is never changed. The cost: about a second to start the helper at the first frame,
and one pipe round trip per frame (the image, ``height * width * 3`` bytes).

The chase camera (:func:`chase_camera`) looks at the vehicle's centre of mass from behind its
heading and above, at a fixed distance: it follows position and yaw.
"""

from __future__ import annotations

import contextlib
import math
import os
import pickle
import platform
import struct
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import IO, Any

import numpy as np

__all__ = [
    "RENDER_MODES",
    "CameraPose",
    "FrameRenderer",
    "chase_camera",
    "display_available",
    "helper_environment",
]

RENDER_MODES: tuple[str, ...] = ("human", "rgb_array")
"""The render modes of the learning environments (besides ``None``)."""

CHASE_DISTANCE_PER_ARM = 7.5
"""Camera distance from the centre of mass per metre of arm length (rotor hub to CoM): 1.6 m
for the paper's airframe (arm 0.2125 m), 0.35 m for a Crazyflie."""

CHASE_ELEVATION = -20.0
"""Camera elevation [deg] (negative: above the vehicle, looking down)."""


@dataclass(frozen=True)
class CameraPose:
    """A MuJoCo free camera (``mjvCamera`` of type ``mjCAMERA_FREE``)."""

    lookat: tuple[float, float, float]
    distance: float
    azimuth: float  # [deg]
    elevation: float  # [deg]


def chase_camera(
    position: tuple[float, float, float] | np.ndarray,
    yaw: float,
    arm: float,
    elevation: float = CHASE_ELEVATION,
) -> CameraPose:
    """The chase camera for a vehicle at ``position`` [m] with heading ``yaw`` [rad] and arm
    length ``arm`` [m] (its distance scales with the vehicle's size).

    MuJoCo's free camera looks along (cos el cos az, cos el sin az, sin el) at ``lookat`` from
    ``distance`` away, so azimuth = yaw puts the camera behind the vehicle, looking along its
    heading.
    """
    p = (float(position[0]), float(position[1]), float(position[2]))
    distance = CHASE_DISTANCE_PER_ARM * float(arm)
    return CameraPose(p, distance, math.degrees(yaw), float(elevation))


def display_available() -> bool:
    """Whether a window can be opened: always on Windows/macOS; on Linux with X11 or Wayland."""
    if platform.system() != "Linux":
        return True
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def helper_environment(mode: str, environ: dict[str, str] | None = None) -> dict[str, str]:
    """The environment of the helper process: the caller's, plus the GL backend it should use.

    ``MUJOCO_GL`` as the caller set it; unset, ``egl`` for ``"rgb_array"`` on Linux without a
    display (headless rendering), else left to MuJoCo (GLFW; CGL on macOS). The package that holds
    quadmj goes first on ``PYTHONPATH`` so that the helper imports this very copy.
    """
    env = dict(os.environ if environ is None else environ)
    headless = not (env.get("DISPLAY") or env.get("WAYLAND_DISPLAY"))
    linux = platform.system() == "Linux"
    if not env.get("MUJOCO_GL") and mode == "rgb_array" and linux and headless:
        env["MUJOCO_GL"] = "egl"
    root = str(Path(__file__).resolve().parent.parent)
    old = env.get("PYTHONPATH")
    env["PYTHONPATH"] = root if not old else root + os.pathsep + old
    return env


# -- the pipe protocol: 8-byte little-endian length, then a pickle --------------------------------


def _send(stream: IO[bytes], message: Any) -> None:
    data = pickle.dumps(message, protocol=pickle.HIGHEST_PROTOCOL)
    stream.write(struct.pack("<Q", len(data)))
    stream.write(data)
    stream.flush()


def _receive(stream: IO[bytes]) -> Any:
    head = stream.read(8)
    if len(head) < 8:
        raise EOFError
    (n,) = struct.unpack("<Q", head)
    data = stream.read(n)
    if len(data) < n:
        raise EOFError
    return pickle.loads(data)


class FrameRenderer:
    """Frames of one compiled model through a helper process (see the module docstring).

    Args:
      model: the compiled ``mujoco.MjModel`` (sent to the helper at the first frame).
      mode: ``"rgb_array"`` (``frame`` returns an image) or ``"human"`` (a passive viewer window).
      width, height: the image size [px] (``"rgb_array"``), at most the model's offscreen buffer
        (``<visual><global offwidth offheight>``, 640 x 480 in the shipped scene).

    Raises:
      ValueError: an unknown mode, or an image larger than the offscreen buffer.
      RuntimeError: ``"human"`` without a display.
    """

    def __init__(self, model: Any, mode: str, width: int = 640, height: int = 480):
        if mode not in RENDER_MODES:
            raise ValueError(
                f"render_mode {mode!r} is not supported (one of {', '.join(RENDER_MODES)} or None)"
            )
        buf_w, buf_h = int(model.vis.global_.offwidth), int(model.vis.global_.offheight)
        if mode == "rgb_array" and not (0 < width <= buf_w and 0 < height <= buf_h):
            raise ValueError(
                f"render size {width} x {height} must be positive and at most the model's "
                f"offscreen buffer {buf_w} x {buf_h} (<visual><global offwidth/offheight>)"
            )
        if mode == "human" and not display_available():
            raise RuntimeError(
                "render_mode 'human' needs a display (DISPLAY or WAYLAND_DISPLAY is not set); "
                "use render_mode='rgb_array' on a headless machine"
            )
        self.model = model
        self.mode = mode
        self.width = int(width)
        self.height = int(height)
        self._proc: subprocess.Popen[bytes] | None = None

    def _start(self) -> subprocess.Popen[bytes]:
        proc = subprocess.Popen(
            [sys.executable, "-m", "quadmj.render"],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            env=helper_environment(self.mode),
        )
        self._proc = proc
        self._request(("init", self.model, self.mode, self.width, self.height))
        return proc

    def _request(self, message: Any) -> Any:
        proc = self._proc
        assert proc is not None and proc.stdin is not None and proc.stdout is not None
        try:
            _send(proc.stdin, message)
            status, payload = _receive(proc.stdout)
        except (EOFError, BrokenPipeError, OSError):
            code = proc.wait()
            self._proc = None
            raise RuntimeError(
                f"the render helper process ended (exit code {code}); its error is printed above"
            ) from None
        if status != "ok":
            self.close()
            raise RuntimeError(f"rendering failed in the helper process: {payload}")
        return payload

    def frame(self, qpos: np.ndarray, camera: CameraPose) -> np.ndarray | None:
        """Renders the state ``qpos`` seen from ``camera``: an ``(height, width, 3)`` uint8 image
        (``"rgb_array"``), or None after updating the viewer window (``"human"``)."""
        if self._proc is None:
            self._start()
        q = np.array(qpos, dtype=np.float64)
        pose = (camera.lookat, camera.distance, camera.azimuth, camera.elevation)
        return self._request(("frame", q, pose))

    def close(self) -> None:
        """Ends the helper process (if it was started)."""
        proc, self._proc = self._proc, None
        if proc is None:
            return
        try:
            if proc.stdin is not None:
                _send(proc.stdin, ("close", None))
                proc.stdin.close()
        except (BrokenPipeError, OSError):
            pass
        try:
            proc.wait(timeout=5)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
        if proc.stdout is not None:
            proc.stdout.close()

    def __del__(self) -> None:
        with contextlib.suppress(Exception):  # interpreter shutdown
            self.close()


# -- the helper process ------------------------------------------------------------------------


def _serve(inp: IO[bytes], out: IO[bytes]) -> None:  # pragma: no cover (runs in the helper)
    import mujoco

    model: Any = None
    data: Any = None
    mode = "rgb_array"
    size = (480, 640)
    renderer: Any = None
    viewer: Any = None
    cam = mujoco.MjvCamera()
    cam.type = mujoco.mjtCamera.mjCAMERA_FREE
    while True:
        try:
            kind, *args = _receive(inp)
        except EOFError:
            break
        if kind == "close":
            break
        try:
            if kind == "init":
                model, mode, width, height = args
                data = mujoco.MjData(model)
                size = (height, width)
                reply: Any = None
            elif kind == "frame":
                qpos, (lookat, distance, azimuth, elevation) = args
                data.qpos[:] = qpos
                mujoco.mj_forward(model, data)
                if mode == "rgb_array":
                    if renderer is None:
                        renderer = mujoco.Renderer(model, size[0], size[1])
                    cam.lookat[:] = lookat
                    cam.distance = distance
                    cam.azimuth = azimuth
                    cam.elevation = elevation
                    renderer.update_scene(data, camera=cam)
                    reply = renderer.render()
                else:
                    if viewer is None:
                        import mujoco.viewer

                        viewer = mujoco.viewer.launch_passive(model, data)
                    with viewer.lock():
                        viewer.cam.type = mujoco.mjtCamera.mjCAMERA_FREE
                        viewer.cam.lookat[:] = lookat
                        viewer.cam.distance = distance
                        viewer.cam.azimuth = azimuth
                        viewer.cam.elevation = elevation
                    viewer.sync()
                    reply = None
            else:
                raise ValueError(f"unknown request {kind!r}")
        except Exception as exc:
            _send(out, ("error", f"{type(exc).__name__}: {exc}"))
            continue
        _send(out, ("ok", reply))
    if renderer is not None:
        renderer.close()
    if viewer is not None:
        viewer.close()


def _main() -> None:  # pragma: no cover (runs in the helper)
    # The replies go through a private copy of stdout; anything a library prints goes to stderr.
    out = os.fdopen(os.dup(sys.stdout.fileno()), "wb")
    os.dup2(sys.stderr.fileno(), sys.stdout.fileno())
    _serve(sys.stdin.buffer, out)


if __name__ == "__main__":
    _main()
