"""Makes the README's pictures from real quadmj runs: ``python docs/make_figures.py``.

* ``docs/img/hover_yaw.png``: the paper scenario, in the layout of the paper's figures 3-8
  (position vs desired, position error, the filter output v against the true velocity error,
  attitude vs commanded, rotor speeds).
* ``docs/img/roll_0p2.png``: recovery from a 0.2 rad initial roll with its barrier margin.
* ``docs/img/quadrotor.png``: the MJCF vehicle rendered by MuJoCo (EGL, headless).
"""

from __future__ import annotations

import os
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import mujoco
import numpy as np

from quadmj.plant import load_model
from quadmj.scenario import load_scenario
from quadmj.simulate import run

REPO = Path(__file__).resolve().parent.parent
OUT = REPO / "docs" / "img"


def paper_figure() -> None:
    ep = run(load_scenario(REPO / "scenarios" / "hover_yaw.yaml")).episode
    t = ep.t
    fig, ax = plt.subplots(3, 2, figsize=(11, 8.5))
    z, zd = ep["truth/position"][:, 2], ep["reference/position"][:, 2]
    ax[0, 0].plot(t, z - 3.0, label="z")
    ax[0, 0].plot(t, zd - 3.0, "--", label="z_d")
    ax[0, 0].set_ylabel("z - z(0) [m]")
    ax[0, 0].set_title("position vs desired (paper fig. 3)")
    ax[0, 1].plot(t, 1e3 * ep["error/position"][:, 2])
    ax[0, 1].set_ylabel("e_z [mm]")
    ax[0, 1].set_title("position error (fig. 4)")
    ax[0, 1].set_xlim(0, 3)
    dv = ep["truth/velocity"][:, 2] - ep["reference/velocity"][:, 2]
    ax[1, 0].plot(t, ep["controller/v"][:, 2], label="filter output v_z")
    ax[1, 0].plot(t, dv, "--", label="true velocity error")
    ax[1, 0].set_xlim(0, 3)
    ax[1, 0].set_ylabel("[m/s]")
    ax[1, 0].set_title("v: a scaled, lagged velocity error (figs. 5-6)")
    eul = ep["truth/euler"]
    ax[1, 1].plot(t, eul[:, 2], label="yaw")
    ax[1, 1].plot(t, ep["controller/attitude_commanded"][:, 2], "--", label="psi_c (prefiltered)")
    ax[1, 1].plot(t, ep["reference/yaw"], ":", label="psi_d (raw step)")
    ax[1, 1].set_ylabel("[rad]")
    ax[1, 1].set_title("yaw vs commanded (figs. 7-8)")
    ax[2, 0].plot(t, ep["rotor/speed"])
    ax[2, 0].set_ylabel("rotor speed [rad/s]")
    ax[2, 0].set_title("rotor speeds (limit 1000 rad/s)")
    ax[2, 1].plot(t, 1e3 * ep["controller/attitude_error"][:, 2])
    ax[2, 1].set_ylabel("e_psi [mrad]")
    ax[2, 1].set_title("yaw error against psi_c")
    for a in ax.flat:
        a.grid(alpha=0.3)
        if a.get_legend_handles_labels()[0]:
            a.legend(fontsize=8)
    for a in ax[2]:
        a.set_xlabel("t [s]")
    fig.suptitle("hover_yaw: the paper's scenario on the MuJoCo plant (python -m quadmj.run)")
    fig.tight_layout()
    fig.savefig(OUT / "hover_yaw.png", dpi=90)


def roll_figure() -> None:
    eps = {}
    for label, ov in (
        ("paper form", []),
        ("bounded-level form", ["controller.gains.xy_levels=true"]),
    ):
        eps[label] = run(load_scenario(REPO / "scenarios" / "roll_0p2.yaml", ov)).episode
    fig, ax = plt.subplots(1, 3, figsize=(12, 3.4))
    for label, ep in eps.items():
        t = ep.t
        ax[0].plot(t, 1e3 * ep["error/position"][:, 1], label=label)
        ax[1].plot(t, ep["truth/euler"][:, 0], label=label)
        ax[2].plot(t, ep["controller/barrier_margin"][:, 0], label=label)
    ax[0].set_ylabel("e_y [mm]")
    ax[1].set_ylabel("roll [rad]")
    ax[2].set_ylabel("roll barrier margin 1 - |e|/kb")
    for a in ax:
        a.set_xlim(0, 2)
        a.set_xlabel("t [s]")
        a.grid(alpha=0.3)
        a.legend(fontsize=8)
    fig.suptitle("roll_0p2: recovery from a 0.2 rad initial roll (rotors saturate at first)")
    fig.tight_layout()
    fig.savefig(OUT / "roll_0p2.png", dpi=90)


def render() -> None:
    m = load_model()
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, m.keyframe("hover").id)
    d.qpos[3:7] = [0.98, 0.12, 0.1, 0.1]
    d.qpos[3:7] /= np.linalg.norm(d.qpos[3:7])
    mujoco.mj_forward(m, d)
    cam = mujoco.MjvCamera()
    cam.lookat[:] = d.qpos[:3]
    cam.distance, cam.azimuth, cam.elevation = 1.4, 135.0, -25.0
    with mujoco.Renderer(m, 360, 480) as r:
        r.update_scene(d, cam)
        plt.imsave(OUT / "quadrotor.png", r.render())


if __name__ == "__main__":
    OUT.mkdir(parents=True, exist_ok=True)
    paper_figure()
    roll_figure()
    render()
    print(f"wrote figures to {OUT}")
