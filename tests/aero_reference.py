"""An independent implementation of AERO_SPEC sections 2 and 3 and the rigid-body equations, for
the tests (and benchmarks/aero_integration.py): it imports nothing from quadmj and reads the
vehicle's numbers straight from its MJCF file with xml.etree.

State ``x = (p (W), v (W), q (w x y z, body -> world), Omega (B))``; inputs: constant rotor thrusts
``T_i = k w_i^2`` (the vacuum thrust; motors without lag), the wind (W). Equations:

    v_a = R^T (v - wind),  u_i = v_a + Omega x r_i
    F_i = (rho(z_i) T_i + k_h (u_ix^2 + u_iy^2)) e3 - w_i diag(k_d, k_d, k_z) u_i
    F_B = sum F_i - |v_a| diag(C_D) v_a
    M_B = sum (r_i x F_i + s_i c w_i^2 e3 - k_flap w_i (u_i x e3)) - Omega x (h_r e3),
          h_r = -I_r sum s_i w_i
    p' = v,  v' = R F_B / m - g e3,  q' = q (x) (0, Omega) / 2,
    Omega' = I^-1 (M_B - Omega x I Omega)
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
from scipy.integrate import solve_ivp

ASSETS = Path(__file__).resolve().parent.parent / "assets"


@dataclass(frozen=True)
class RefVehicle:
    mass: float
    inertia: np.ndarray
    k: float
    c: float
    ir: float
    hubs: np.ndarray  # (4, 3)
    spins: np.ndarray  # (4,)
    k_d: float
    k_z: float
    k_h: float
    k_flap: float
    c_d: np.ndarray
    radius: float
    g: float = 9.81

    def vacuum(self) -> RefVehicle:
        return replace(self, k_d=0.0, k_z=0.0, k_h=0.0, k_flap=0.0, c_d=np.zeros(3), radius=0.0)


def read_vehicle(name: str) -> RefVehicle:
    """The numbers of ``assets/<name>.xml``, parsed as XML (not compiled)."""
    root = ET.parse(ASSETS / f"{name}.xml").getroot()
    num = {
        n.get("name"): np.array([float(x) for x in n.get("data", "").split()])
        for n in root.iter("numeric")
    }
    inertial = next(root.iter("inertial"))
    sites = {s.get("name"): s for s in root.iter("site")}
    hubs = np.array([[float(x) for x in sites[f"r{i}"].get("pos").split()] for i in range(1, 5)])
    acts = {a.get("name"): a for a in root.iter("general")}
    spins = np.array(
        [np.sign(float(acts[f"thrust{i}"].get("gear").split()[5])) for i in range(1, 5)]
    )

    def get(name: str, default: float = 0.0) -> float:
        return float(num[name][0]) if name in num else default

    return RefVehicle(
        mass=float(inertial.get("mass")),
        inertia=np.array([float(x) for x in inertial.get("diaginertia").split()]),
        k=get("thrust_factor"),
        c=get("drag_factor"),
        ir=get("rotor_inertia"),
        hubs=hubs,
        spins=spins,
        k_d=get("rotor_drag"),
        k_z=get("induced_inflow"),
        k_h=get("translational_lift"),
        k_flap=get("flapping"),
        c_d=num.get("frame_drag", np.zeros(3)),
        radius=get("rotor_radius"),
        g=-float(root.find("option").get("gravity").split()[2]),
    )


def rot(q: np.ndarray) -> np.ndarray:
    w, x, y, z = q / np.linalg.norm(q)
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


def ge_ratio(z: float, radius: float) -> float:
    """Cheeseman & Bennett, the hub height held at >= R/2 (quadmj's documented cap)."""
    if radius == 0.0:
        return 1.0
    z = max(z, radius / 2)
    return 1.0 / (1.0 - (radius / (4.0 * z)) ** 2)


def wrench(
    veh: RefVehicle,
    p: np.ndarray,
    v: np.ndarray,
    q: np.ndarray,
    om: np.ndarray,
    thrusts: np.ndarray,
    wind: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """Total body force and moment (B), vacuum terms included."""
    r = rot(q)
    e3 = np.array([0.0, 0.0, 1.0])
    w = np.sqrt(np.maximum(thrusts, 0.0) / veh.k)
    v_a = r.T @ (v - wind)
    f = -np.linalg.norm(v_a) * veh.c_d * v_a
    m = np.zeros(3)
    drag = np.array([veh.k_d, veh.k_d, veh.k_z])
    for i in range(4):
        hub = veh.hubs[i]
        u = v_a + np.cross(om, hub)
        z_i = p[2] + (r @ hub)[2]
        lift = ge_ratio(z_i, veh.radius) * thrusts[i] + veh.k_h * (u[0] ** 2 + u[1] ** 2)
        fi = lift * e3 - w[i] * drag * u
        f = f + fi
        m = m + np.cross(hub, fi) + veh.spins[i] * veh.c * w[i] ** 2 * e3
        m = m - veh.k_flap * w[i] * np.cross(u, e3)
    h_r = -veh.ir * np.sum(veh.spins * w)
    m = m - np.cross(om, h_r * e3)
    return f, m


def rhs(veh: RefVehicle, thrusts: np.ndarray, wind: np.ndarray):
    def f(_t: float, x: np.ndarray) -> np.ndarray:
        p, v, q, om = x[0:3], x[3:6], x[6:10], x[10:13]
        fb, mb = wrench(veh, p, v, q, om, thrusts, wind)
        acc = rot(q) @ fb / veh.mass - np.array([0.0, 0.0, veh.g])
        w, a, b, c = q
        px, qy, rz = om
        qdot = 0.5 * np.array(
            [
                -a * px - b * qy - c * rz,
                w * px + b * rz - c * qy,
                w * qy + c * px - a * rz,
                w * rz + a * qy - b * px,
            ]
        )
        inertia = veh.inertia
        omdot = (mb - np.cross(om, inertia * om)) / inertia
        return np.concatenate([v, acc, qdot, omdot])

    return f


def integrate(veh: RefVehicle, x0: np.ndarray, thrusts, wind, times: np.ndarray) -> np.ndarray:
    """States at ``times`` (rows), DOP853 at rtol 1e-10, atol 1e-12."""
    sol = solve_ivp(
        rhs(veh, np.asarray(thrusts, float), np.asarray(wind, float)),
        (times[0], times[-1]),
        x0,
        method="DOP853",
        rtol=1e-10,
        atol=1e-12,
        t_eval=times,
    )
    assert sol.success, sol.message
    return sol.y.T
