"""What importing quadmj does to a process: no environment variable changed, no OpenGL library
loaded, dm_control only with quadmj.env (and then without its GLFW warning). Each check runs in a
fresh interpreter whose environment has no MUJOCO_GL (the test session itself sets one)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parent.parent

pytestmark = pytest.mark.skipif(
    not Path("/proc/self/maps").exists(), reason="reads the loaded libraries from /proc/self/maps"
)

# the libraries of an OpenGL implementation (GLVND, Mesa, OSMesa, EGL; Mesa's llvmpipe LLVM)
GL_MARKERS = ("libEGL", "libGL", "libOpenGL", "libOSMesa", "swrast_dri", "libgallium", "libLLVM")

PROBE = """
import json, os, sys
{pre}
before = dict(os.environ)
{body}
maps = open("/proc/self/maps").read()
libs = sorted({{line.split()[-1] for line in maps.splitlines() if "/" in line.split()[-1]}})
print(json.dumps({{
    "changed": sorted(k for k in {{*before, *os.environ}} if before.get(k) != os.environ.get(k)),
    "mujoco_gl": os.environ.get("MUJOCO_GL"),
    "libs": libs,
    "modules": sorted(m for m in sys.modules if m.split(".")[0] in ("dm_control", "OpenGL")),
}}))
"""


def _probe(body: str, pre: str = "", **env_changes: str | None) -> tuple[dict, str]:
    """Runs ``body`` in a fresh interpreter; ``pre`` runs before the environment is snapshot."""
    env = {k: v for k, v in os.environ.items() if k not in ("MUJOCO_GL", "PYOPENGL_PLATFORM")}
    env.pop("DISPLAY", None)
    env.pop("WAYLAND_DISPLAY", None)
    for k, v in env_changes.items():
        if v is not None:
            env[k] = v
    out = subprocess.run(
        [sys.executable, "-c", PROBE.format(pre=pre, body=body)],
        capture_output=True,
        text=True,
        env=env,
        cwd=REPO,
        timeout=300,
    )
    assert out.returncode == 0, out.stderr
    return json.loads(out.stdout.strip().splitlines()[-1]), out.stderr


def _gl_libs(report: dict) -> list[str]:
    return [p for p in report["libs"] if any(m in Path(p).name for m in GL_MARKERS)]


GYM_BODY = """
import quadmj, quadmj.gym
import gymnasium as gym
for mode in (None, "rgb_array"):
    env = gym.make("quadmj/HoverYaw-v0", overrides=["duration=0.01"], render_mode=mode)
    env.reset(seed=1)
    for _ in range(5):
        env.step(env.action_space.sample())
vec = gym.make_vec("quadmj/HoverYaw-v0", num_envs=2, vectorization_mode="vector_entry_point")
vec.reset(seed=0)
vec.step(vec.action_space.sample())
{extra}
"""


def test_the_probe_sees_an_opengl_library_when_one_is_loaded():
    # the control: with MUJOCO_GL=egl, `import mujoco` itself loads EGL (MuJoCo's choice, the
    # user's setting); if this machine has no EGL the negative tests below prove nothing
    try:
        report, _ = _probe("import mujoco", MUJOCO_GL="egl")
    except AssertionError as exc:
        pytest.skip(f"no EGL on this machine: {exc}")
    assert _gl_libs(report), report["libs"]
    assert report["modules"], "PyOpenGL not imported"


# gymnasium's own __init__ sets PYGAME_HIDE_SUPPORT_PROMPT=hide: imported before the snapshot
GYMNASIUM = "import gymnasium"


def test_import_quadmj_and_its_simulation_change_no_variable():
    body = "import quadmj, quadmj.task, quadmj.simulate, quadmj.render, quadmj.run"
    report, _ = _probe(body)
    assert report["changed"] == [] and report["mujoco_gl"] is None, report["changed"]
    assert _gl_libs(report) == [] and report["modules"] == []


def test_import_quadmj_and_quadmj_gym_change_no_variable_and_load_no_opengl():
    report, stderr = _probe(GYM_BODY.format(extra=""), pre=GYMNASIUM)
    assert report["changed"] == [] and report["mujoco_gl"] is None, report["changed"]
    assert _gl_libs(report) == [], _gl_libs(report)
    assert report["modules"] == [], report["modules"]  # neither dm_control nor PyOpenGL
    assert "GLFW" not in stderr and "DISPLAY" not in stderr, stderr


def test_rendering_keeps_opengl_out_of_the_calling_process():
    body = GYM_BODY.format(
        extra="""
env = gym.make("quadmj/HoverYaw-v0", overrides=["duration=0.01"], render_mode="rgb_array")
env.reset(seed=1)
img = env.render()
assert img.shape == (480, 640, 3) and img.dtype.name == "uint8" and img.std() > 0
env.close()
"""
    )
    report, _ = _probe(body, pre=GYMNASIUM)
    assert report["changed"] == [] and report["mujoco_gl"] is None
    assert _gl_libs(report) == [], _gl_libs(report)
    assert report["modules"] == []


def test_a_users_mujoco_gl_is_kept():
    report, _ = _probe("import quadmj, quadmj.gym, quadmj.env", GYMNASIUM, MUJOCO_GL="disable")
    assert report["changed"] == [] and report["mujoco_gl"] == "disable"


def test_quadmj_env_imports_dm_control_quietly_without_touching_the_environment():
    body = """
import quadmj.env
from quadmj.env import controller_policy, make_env
env = make_env("hover_yaw", ["duration=0.01"])
policy = controller_policy(env)
ts = env.reset()
while not ts.last():
    ts = env.step(policy(ts))
"""
    report, stderr = _probe(body)
    assert report["changed"] == [] and report["mujoco_gl"] is None, report["changed"]
    assert any(m == "dm_control" for m in report["modules"])
    assert _gl_libs(report) == [], _gl_libs(report)
    # dm_control without MUJOCO_GL and without a display: glfw's "DISPLAY ... missing" warning
    assert "GLFW" not in stderr and "DISPLAY" not in stderr, stderr


def test_without_the_filter_dm_control_would_warn():
    # the control of the test above: the warning exists and is what quadmj.env suppresses
    _, stderr = _probe("import dm_control.mujoco")
    if "glfw" not in stderr.lower():
        pytest.skip("dm_control did not warn here (a display, or no glfw)")
    assert "DISPLAY" in stderr
