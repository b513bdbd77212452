"""Rendering of quadmj.gym: the chase camera's rgb_array images (non-blank, the vehicle in view and
followed), the human mode's display check, bad render modes and sizes, metadata, and the
float32 option of the single environment."""

from __future__ import annotations

import math
import os
import shutil
import subprocess
import sys
import time
import warnings

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from quadmj.gym import QuadmjEnv, QuadmjVectorEnv
from quadmj.render import chase_camera, helper_environment

ID = "quadmj/StepX-v0"


def _nose(img: np.ndarray) -> np.ndarray:
    """Pixels of the airframe's red nose marker: the one red object of the scene (the sky, the
    floor and the rest of the vehicle are blue or grey)."""
    r, g, b = (img[..., k].astype(int) for k in range(3))
    return (r > 120) & (r > 2 * g) & (r > 2 * b)


def _near_centre(mask: np.ndarray, frac: float = 0.25) -> bool:
    h, w = mask.shape
    ys, xs = mask.nonzero()
    return abs(ys.mean() - h / 2) < frac * h and abs(xs.mean() - w / 2) < frac * w


def test_chase_camera_sits_behind_the_heading():
    pose = chase_camera((1.0, 2.0, 3.0), math.pi / 2, 0.2125)
    assert pose.lookat == (1.0, 2.0, 3.0)
    assert pose.azimuth == pytest.approx(90.0)  # looking along +y, from -y
    assert pose.elevation < 0 and pose.distance > 2 * 0.2125  # above, farther than the airframe
    assert chase_camera((0, 0, 0), 0.0, 0.05).distance == pytest.approx(
        pose.distance * 0.05 / 0.2125
    )


def test_rgb_array_shows_the_vehicle_and_follows_it():
    env = gymnasium.make(ID, overrides=["duration=2.6"], render_mode="rgb_array")
    assert env.metadata["render_modes"] == ["human", "rgb_array"]
    sc = env.unwrapped.scenario
    assert env.metadata["render_fps"] == round(1 / sc.control_period)
    obs, _ = env.reset(seed=0)
    first = env.render()
    assert first.shape == (480, 640, 3) and first.dtype == np.uint8
    assert len(np.unique(first.reshape(-1, 3), axis=0)) > 50  # not blank, not one colour
    nose = _nose(first)
    assert nose.sum() > 10 and _near_centre(nose)
    # fly most of the step (1 m along x, t = 1..3 s) with the scenario's controller: the camera
    # keeps the vehicle in view
    policy = env.unwrapped.controller_policy()
    task = env.unwrapped.task
    x0 = float(task.plant.data.qpos[task.plant.qpos_adr])
    done = False
    while not done:
        obs, _, term, trunc, _ = env.step(policy(obs))
        done = term or trunc
    x1 = float(task.plant.data.qpos[task.plant.qpos_adr])
    assert x1 - x0 > 0.5
    last = env.render()
    nose = _nose(last)
    assert nose.sum() > 10 and _near_centre(nose)
    env.close()


def test_render_size_vector_render_and_the_env_checker_with_rendering():
    env = QuadmjEnv("hover_yaw", ["duration=0.02"], render_mode="rgb_array", render_width=320,
                    render_height=240)  # fmt: skip
    env.reset(seed=3)
    assert env.render().shape == (240, 320, 3)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the infinite-bounds warning (see test_gym)
        check_env(env, skip_render_check=False)
    env.close()
    vec = QuadmjVectorEnv(2, "hover_yaw", ["duration=0.02"], render_mode="rgb_array")
    vec.reset(seed=0)
    frames = vec.render()
    assert len(frames) == 2 and all(f.shape == (480, 640, 3) for f in frames)
    vec.close()
    with pytest.raises(ValueError, match="offscreen buffer 640 x 480"):
        QuadmjEnv("hover_yaw", render_mode="rgb_array", render_width=1920, render_height=1080)


@pytest.mark.parametrize("mode", ["rgb", "ansi", "depth_array"])
def test_an_unknown_render_mode_is_a_value_error_naming_it(mode):
    with pytest.raises(ValueError, match=f"render_mode '{mode}' is not supported"):
        QuadmjEnv("hover_yaw", render_mode=mode)
    # (gymnasium.make warns first that the mode is not in metadata["render_modes"])
    with pytest.warns(UserWarning, match="render_modes"), pytest.raises(ValueError, match=mode):
        gymnasium.make(ID, render_mode=mode)


def test_human_needs_a_display(monkeypatch):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    with pytest.raises(RuntimeError, match="needs a display"):
        QuadmjEnv("hover_yaw", render_mode="human")


def test_render_without_a_mode_warns_and_returns_none():
    env = QuadmjEnv("hover_yaw", ["duration=0.01"])
    env.reset()
    with pytest.warns(UserWarning, match="render_mode"):
        assert env.render() is None


def test_helper_environment_picks_egl_only_when_headless_and_unset():
    base = {"PATH": "/bin"}
    assert helper_environment("rgb_array", base)["MUJOCO_GL"] == "egl"
    assert "MUJOCO_GL" not in helper_environment("rgb_array", {**base, "DISPLAY": ":0"})
    assert "MUJOCO_GL" not in helper_environment("human", base)
    assert helper_environment("rgb_array", {**base, "MUJOCO_GL": "osmesa"})["MUJOCO_GL"] == "osmesa"


def test_float32_observations_and_actions():
    f64 = QuadmjEnv("hover_yaw", ["duration=0.05"])
    f32 = QuadmjEnv("hover_yaw", ["duration=0.05"], dtype=np.float32, normalize_actions=True)
    assert f32.observation_space.dtype == np.float32 and f32.action_space.dtype == np.float32
    assert (f32.action_space.low == -1).all() and (f32.action_space.high == 1).all()
    o64, _ = f64.reset(seed=5)
    o32, _ = f32.reset(seed=5)
    assert o32.dtype == np.float32
    np.testing.assert_array_equal(o32, o64.astype(np.float32))
    hover = f64.task.plant.vehicle.mass * f64.task.plant.vehicle.gravity / 4
    a64 = np.full(4, hover)
    a32 = f32.normalized_from_thrust(a64).astype(np.float32)
    for _ in range(10):
        o64, _, *_ = f64.step(a64)
        o32, r32, *_ = f32.step(a32)
        # the float32 action is a rounded thrust: the trajectories agree to float32 precision
        np.testing.assert_allclose(o32, o64, rtol=1e-5, atol=1e-6)
        assert isinstance(r32, float)
    assert f32.observation_space.contains(o32)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(QuadmjEnv("hover_yaw", ["duration=0.02"], dtype=np.float32,
                            normalize_actions=True), skip_render_check=True)  # fmt: skip
    assert not [w for w in caught if "infinity" not in str(w.message)], [
        str(w.message) for w in caught
    ]
    with pytest.raises(ValueError, match="dtype"):
        QuadmjEnv("hover_yaw", dtype=np.int32)


@pytest.mark.skipif(shutil.which("Xvfb") is None, reason="needs Xvfb for a display")
def test_human_mode_opens_a_viewer_on_a_virtual_display(tmp_path):
    # a private X server, then a fresh interpreter that flies 0.2 s in human mode: the helper
    # process opens MuJoCo's passive viewer there; this process still loads no OpenGL library
    display = f":{50 + os.getpid() % 200}"
    xvfb = subprocess.Popen(
        ["Xvfb", display, "-screen", "0", "800x600x24", "-nolisten", "tcp"],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    try:
        time.sleep(1.0)
        code = """
import quadmj.gym, gymnasium as gym
env = gym.make("quadmj/StepX-v0", render_mode="human", overrides=["duration=0.2"])
obs, _ = env.reset(seed=0)
policy = env.unwrapped.controller_policy()
done = False
while not done:
    obs, _, term, trunc, _ = env.step(policy(obs))
    done = term or trunc
maps = open("/proc/self/maps").read()
print("opengl here:", any(k in maps for k in ("libGL", "libEGL", "libLLVM")))
env.close()
"""
        env = {k: v for k, v in os.environ.items() if k != "MUJOCO_GL"}
        env["DISPLAY"] = display
        out = subprocess.run(
            [sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=300
        )
        assert out.returncode == 0, out.stderr[-2000:]
        assert "opengl here: False" in out.stdout
    finally:
        xvfb.terminate()
        xvfb.wait(timeout=10)
