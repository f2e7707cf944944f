"""docs/plugins.md's example controller, a task-space impedance written in numpy: the wrench
F = −K e_G − K_d e_V + F_d and τ = J_bᵀ(M̃ V̇_d* + F) + bias (paper eq. 1-2 with one stiffness
for all six axes), e_G the paper's error vector and e_V = V^b − V_d* (eq. 3-4)."""

from dataclasses import dataclass

import numpy as np

from gufic_bench.controllers import Channel, Controller, joint_torque
from gufic_bench.maths.fields import velocity_field
from gufic_bench.maths.linalg import NULL_DAMPING


@dataclass(frozen=True)
class ImpedanceConfig:
    stiffness: float  # N/m and N·m/rad, every axis
    damping: float  # N·s/m and N·m·s/rad, every axis


class Impedance(Controller):
    name = "impedance"  # the entry point's name, and [controllers.impedance] in scenarios
    presets = ("stock",)  # named variants (--preset); the first is the default
    channels = (Channel("e_pos", (3,), "m", "position error in the TCP frame"),)
    null_damping = NULL_DAMPING  # what joint_torque adds on an arm with more than six joints

    @classmethod
    def read_config(cls, r):  # r: gufic_bench.base.schema.Reader over [controllers.impedance]
        return ImpedanceConfig(
            stiffness=r.number("stiffness", 1500.0, positive=True),
            damping=r.number("damping", 300.0, positive=True),
        )

    def reset(self, state):
        super().reset(state)
        self.e_pos = np.zeros(3)

    def control(self, s):  # s: gufic_bench.seam.snapshot.RobotState; self.des = g_d(t)
        d, c = self.des, self.config
        V = s.J_b @ s.qd  # the body twist V^b (linear, angular), TCP frame
        # V_d* = Ad_{g⁻¹g_d} V_d, its rate, and e_G: the velocity field with gain 0 (eq. 14)
        V_ref, dV_ref, e = velocity_field(s.R, s.p, V, d.R, d.p, d.V, d.dV, 0.0)
        self.e_pos = e[:3]
        # F is the wrench the tool exerts on the environment (TCP frame), the sign of the
        # sensor's reading s.wrench and of F_d: +F_d presses the tool along its own axis
        F = -c.stiffness * e - c.damping * (V - V_ref) + self.F_d
        # bias = C(q, q̇)q̇ + g(q), the engine's joint-space gravity and Coriolis terms
        return joint_torque(s.J_b, s.M, dV_ref, F, s.qd, self.null_damping) + s.bias
