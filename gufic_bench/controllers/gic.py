"""Geometric impedance control, the baseline (paper eq. 2; reference-facts §5.10)."""

from __future__ import annotations

import dataclasses

import numpy as np

from gufic_bench.backend import RobotState
from gufic_bench.controllers.base import Controller, joint_torque
from gufic_bench.fields import translated_twist
from gufic_bench.scenario import Scenario
from gufic_bench.se3 import f_G_diag


class GIC(Controller):
    """τ = J_bᵀ(M̃ V̇_d* − K_d e_V − f_G(g, g_d)) + C(q, q̇)q̇ + g(q),
    V_d* = Ad_{g⁻¹g_d} V_d^b, e_V = V^b − V_d*, with the nominal g_d(t)."""

    name = "gic"

    def __init__(self, scenario: Scenario) -> None:
        super().__init__(scenario)
        g = scenario.gic
        self.gains = g
        self.K_d = np.array(g.K_d)

    def control(self, s: RobotState) -> np.ndarray:
        g = self.gains
        des = self.des = self.trajectory(s.t)
        V = s.J_b.dot(s.qd)
        Vs, dVs = translated_twist(s.R, s.p, V, des)
        F = -self.K_d * (V - Vs) - np.array(f_G_diag(s.R, s.p, des.R, des.p, g.K_p, g.K_R))
        self.p_set, self.R_set, self.V_ref = des.p, des.R, Vs
        return joint_torque(s.J_b, s.M, dVs, F) + s.bias

    def config(self) -> dict:
        return {"controller": self.name, "gains": dataclasses.asdict(self.gains)}
