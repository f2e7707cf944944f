"""An engine-free closed loop for the passivity tests: GUFIC on an ideal plant pressing a
spring-damper wall.

The plant is a 6-DOF body whose "joints" are its body twist: J_b = I, a constant inertia M, no
bias (C = 0, g = 0, J̇_b = 0), so V̇ = M⁻¹(τ + F_e) and ġ = gV̂, with kinetic energy ½VᵀMV:
the paper's plant (eq. 1) with nothing unmodelled (no damping, no armature, no contact solver).
The wall is the plane z = z_w of the world (normal +z), pushing on the TCP with
f = max(0, k δ − c ṗ_z), δ = z_w − p_z > 0 (passive: it stores ½kδ² and dissipates the rest).
Symplectic Euler: V_{k+1} = V_k + dt M⁻¹(τ_k + F_e(x_k)), g_{k+1} = g_k exp(dt V̂_{k+1}); the
snapshot k+1 carries the wall's wrench of that step, as the engines' sensors do.

The audit is computed here, from the oracle's potential and the controller's state, not by the
package's audit: S_tot = ½e'ᵀMe' + P(g, g_d') + T_f + T_i, the supplied energy
Σ ½(V_{k−1} + V_k)ᵀF_e dt, and the named sensor term Σ V_d'ᵀ(F̄_e − F_e) dt (the impedance tank
meters the filtered wrench F̄_e, the storage feels the true F_e). While both tanks stay inside
(T_l + δ, T^u) the law books no dissipation of its own (D_law = 0), so what the balance keeps
beyond the sensor term is created by the law and the time step.

``python -m tests.ideal_plant`` prints the figures for both presets at dt = 2, 1, 0.5 ms.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
from scipy.linalg import expm

from gufic_bench.config.ik import start_pose
from gufic_bench.config.scenario import load_scenario
from gufic_bench.controllers import make_controller
from gufic_bench.seam.backend import RobotState
from tests.oracle import hat6, homogeneous, potential

M = np.diag([5.0, 5.0, 5.0, 1.0, 1.0, 1.0])
WALL_Z, WALL_K, WALL_C = 0.125, 2.0e4, 50.0


@dataclass(frozen=True)
class Figures:
    created_j: float  # largest rise of S − S(0) − ∫VᵀF_e + ∫D_law over any interval
    sensor_j: float  # the sensor term over the run
    unexplained_j: float  # largest rise of the balance minus the sensor term
    contact_frac: float
    tank_min_j: float
    tank_max_j: float


def _largest_rise(x: np.ndarray) -> float:
    return float(np.max(x - np.minimum.accumulate(x)))


def run(preset: str, dt: float, duration: float = 10.0) -> Figures:
    sc = load_scenario("plane_circle")
    sc = replace(sc, scene=replace(sc.scene, dt=dt))
    ctrl = make_controller("gufic", sc, preset)
    g = sc.controller_config("gufic")
    Kp, KR = np.diag(g.K_p), np.diag(g.K_R)
    Minv = np.linalg.inv(M)
    p0, R0 = start_pose(sc.task)
    pose, V, wrench = homogeneous(R0, p0), np.zeros(6), np.zeros(6)
    zero, eye = np.zeros((6, 6)), np.eye(6)

    def snapshot(t):
        R, p = pose[:3, :3].copy(), pose[:3, 3].copy()
        return RobotState(t, np.zeros(6), V.copy(), p, R, eye, M, np.zeros(6), wrench.copy(),
                          bool(wrench[2] != 0), wrench.copy(), zero, zero, None)  # fmt: skip

    n = round(duration / dt)
    S, supplied, sensor, booked, contact = np.zeros(n), np.zeros(n), np.zeros(n), np.zeros(n), 0
    tanks = []
    s = snapshot(0.0)
    ctrl.reset(s)
    for k in range(n):
        f_m = ctrl.filter.y.copy()  # what the law reads this step
        tau = ctrl(s)
        Vref = np.array(ctrl.V_ref)
        e = s.qd - Vref
        set_pose = homogeneous(ctrl.R_set, ctrl.p_set)
        S[k] = 0.5 * e @ M @ e + potential(pose, set_pose, Kp, KR) + ctrl.tank_f + ctrl.tank_i
        tanks += [ctrl.tank_f, ctrl.tank_i]
        booked[k] = ctrl.D_law
        # the wall at x_k, then one step of the plant
        R, p = pose[:3, :3], pose[:3, 3]
        depth = WALL_Z - p[2]
        push = max(0.0, WALL_K * depth - WALL_C * (R @ V[:3])[2]) if depth > 0 else 0.0
        F_wall = np.concatenate((R.T @ np.array([0.0, 0.0, push]), np.zeros(3)))
        sensor[k] = Vref @ (-f_m - F_wall)  # V_d'ᵀ(F̄_e − F_e), F_e the force of this step
        V_new = V + dt * Minv @ (tau + F_wall)
        if k + 1 < n:
            supplied[k + 1] = supplied[k] + dt * 0.5 * (V + V_new) @ F_wall
        V = V_new
        pose = pose @ expm(hat6(dt * V))
        wrench = -F_wall
        contact += push > 0
        s = snapshot((k + 1) * dt)

    def cumulative(x):
        return np.concatenate(([0.0], np.cumsum(0.5 * (x[1:] + x[:-1])) * dt))

    balance = S - S[0] - supplied + cumulative(booked)
    sensor_cum = cumulative(sensor)
    return Figures(
        _largest_rise(balance), float(sensor_cum[-1]), _largest_rise(balance - sensor_cum),
        contact / n, float(min(tanks)), float(max(tanks)),
    )  # fmt: skip


if __name__ == "__main__":
    for preset in ("paper", "published"):
        for dt in (0.002, 0.001, 0.0005):
            print(preset, dt, run(preset, dt))
