"""docs/rl.md's examples run as written: the Gymnasium vector env and rendering here, and the
Stable-Baselines3 PPO example (make_vec_env with SubprocVecEnv, check_env, training) in a fresh
interpreter wherever stable-baselines3 is installed (it is not a default test dependency: install
the extra ``quadmj[rl]``)."""

from __future__ import annotations

import importlib.util
import os
import re
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

REPO = Path(__file__).resolve().parent.parent
DOC = REPO / "docs" / "rl.md"


def _block(marker: str) -> str:
    blocks = re.findall(r"```python\n(.*?)```", DOC.read_text(), flags=re.S)
    found = [b for b in blocks if marker in b]
    assert len(found) == 1, f"docs/rl.md: expected one python block with {marker!r}"
    return found[0]


def test_the_vector_env_example_runs():
    namespace: dict = {}
    exec(compile(_block("make_vec("), "rl.md", "exec"), namespace)
    obs = namespace["obs"]
    assert obs.shape == (8, 24) and obs.dtype == np.float32
    assert namespace["episodes"] >= 8  # 1000 steps of 0.5 s episodes: each env ended, autoreset


def test_the_render_example_runs():
    namespace: dict = {}
    exec(compile(_block("env.render()"), "rl.md", "exec"), namespace)
    frame = namespace["frame"]
    assert frame.shape == (480, 640, 3) and frame.dtype == np.uint8 and frame.std() > 0


@pytest.mark.skipif(
    importlib.util.find_spec("stable_baselines3") is None,
    reason="stable-baselines3 not installed (pip install -e '.[rl]')",
)
def test_the_sb3_ppo_example_trains_with_subprocess_workers(tmp_path):
    # Run in a fresh interpreter, as a user's script: this test session has MUJOCO_GL=egl (so
    # EGL and Mesa's LLVM are loaded here) and importing torch into it would crash by design.
    code = _block("stable_baselines3")
    assert "total_timesteps=100_000" in code
    code = code.replace("total_timesteps=100_000", "total_timesteps=2048")
    code += '    print("frames", len(frames), frames[0].shape, frames[0].dtype)\n'
    # and SB3's plain default, as most users write it (it asks for render_mode="rgb_array")
    code += textwrap.indent(
        textwrap.dedent("""
        plain = make_vec_env("quadmj/HoverYaw-v0", n_envs=4, vec_env_cls=SubprocVecEnv)
        plain.reset()
        plain.step(np.stack([plain.action_space.sample() for _ in range(4)]))
        print("default", plain.num_envs, plain.observation_space.dtype, plain.render_mode)
        plain.close()
        """),
        "    ",
    )
    script = tmp_path / "train_ppo.py"
    script.write_text(code)
    env = {k: v for k, v in os.environ.items() if k not in ("MUJOCO_GL", "PYOPENGL_PLATFORM")}
    env["OMP_NUM_THREADS"] = "1"  # PyTorch on a small shared machine
    out = subprocess.run(
        [sys.executable, str(script)],
        capture_output=True,
        text=True,
        cwd=tmp_path,
        env=env,
        timeout=900,
    )
    assert out.returncode == 0, out.stderr[-3000:]
    assert "frames 4 (480, 640, 3) uint8" in out.stdout
    assert "default 4 float64 rgb_array" in out.stdout
    assert "env_checker" not in out.stderr, out.stderr  # SB3's check_env: no warning at all
    assert (tmp_path / "ppo_hover_yaw.zip").is_file()
    assert "total_timesteps" in out.stdout  # SB3's own training log (verbose=1)
