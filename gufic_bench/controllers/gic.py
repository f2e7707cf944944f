"""Geometric impedance control, the baseline (paper eq. 2).

Presets: ``published`` realises C̃V_d* + G̃ with the joint-space bias at the actual velocity
(C(q, q̇)q̇ + g(q), no J̇ term), as the published implementation does; ``paper`` is eq. 2 as
printed, C̃ = J_b⁻ᵀ(C − M J_b⁻¹J̇_b)J_b⁻¹ and G̃ = J_b⁻ᵀg, with the paper's F/T filter (which
GIC's law does not read, but its force figures do).
"""

from __future__ import annotations

from dataclasses import dataclass
from types import MappingProxyType

import numpy as np

from gufic_bench.base.schema import Reader
from gufic_bench.config.task import Task
from gufic_bench.controllers.base import Channel, Controller, zero_coriolis
from gufic_bench.maths.fields import velocity_field
from gufic_bench.maths.filters import PAPER_FILTER
from gufic_bench.maths.jit import jit
from gufic_bench.maths.linalg import NULL_DAMPING, matvec, task_factor, task_solve, task_torque
from gufic_bench.maths.passivity import impedance_storage, reference_power
from gufic_bench.maths.se3 import f_G
from gufic_bench.seam.backend import RobotState


@dataclass(frozen=True)
class GICConfig:
    """GIC gains (paper eq. 2-4): K_p, K_R (diagonals), K_d (6-diagonal)."""

    K_p: tuple[float, float, float]
    K_R: tuple[float, float, float]
    K_d: tuple[float, ...]


class GIC(Controller):
    """τ = J_bᵀ(M̃ V̇_d* + C̃V_d* + G̃ − K_d e_V − f_G(g, g_d)), V_d* = Ad_{g⁻¹g_d} V_d^b,
    e_V = V^b − V_d*, with the nominal g_d(t) (C̃V_d* + G̃ by preset, module docstring)."""

    name = "gic"
    presets = ("published", "paper")
    claims_passivity = True
    null_damping = NULL_DAMPING  # D_null of a redundant arm (gufic_bench.maths.linalg.task_torque)
    left_invariant = True
    channels = (Channel("V_ref", (6,), "m/s, rad/s", "V_d*, the twist the damping acts on"),)
    preset_filters = MappingProxyType({"paper": PAPER_FILTER})

    @classmethod
    def read_config(cls, r: Reader) -> GICConfig:
        return GICConfig(
            K_p=r.vector("K_p", 3, positive=True),  # type: ignore[arg-type]
            K_R=r.vector("K_R", 3, positive=True),  # type: ignore[arg-type]
            K_d=r.vector("K_d", 6, positive=True),
        )

    def __init__(self, task: Task, config: GICConfig, dt: float, preset: str | None = None) -> None:
        super().__init__(task, config, dt, preset)
        self.gains = config
        self.K_d = np.array(config.K_d)
        self.V_ref = np.zeros(6)
        self.needs_coriolis = self.preset == "paper"
        self.params = np.array(
            [*config.K_p, *config.K_R, *config.K_d, float(self.needs_coriolis), self.null_damping]
        )

    def control(self, s: RobotState) -> np.ndarray:
        des = self.des
        C, J_dot = (s.C, s.J_b_dot) if self.needs_coriolis else zero_coriolis(s.J_b.shape)
        V_ref = np.empty(6)
        tau = step(s.R, s.p, s.J_b, s.qd, s.M, s.bias, C, J_dot, des.R, des.p, des.V, des.dV,
                   self.params, V_ref)  # fmt: skip
        self.V_ref = V_ref
        return tau

    def law_arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return self.params, np.zeros(0), np.zeros(6)

    @classmethod
    def batch_values(cls, S: np.ndarray, O: np.ndarray) -> tuple[np.ndarray, ...]:
        return (O,)

    def unmetered_power(self, log) -> dict[str, np.ndarray]:
        """The reference's work against the true wrench beyond GIC meters no wrench, and
        against the engine's damping (gufic_bench.maths.passivity.reference_power)."""
        return reference_power(log, None)

    def booked_power(self, log) -> np.ndarray:
        """e_VᵀK_d e_V, the damping: GIC has no tank, so the power its moving reference exchanges
        with the environment, −V_d*ᵀF_e, stays in the balance (GIC is passive for a fixed
        set-point only, paper Sec. III-A)."""
        e = log.V - log.channels["V_ref"]
        return np.einsum("ni,i,ni->n", e, self.K_d, e)

    def storage(self, log) -> np.ndarray:
        """S = ½e_VᵀM̃e_V + P(g, g_d) with the nominal g_d(t)."""
        g = self.gains
        return impedance_storage(
            log, log.channels["V_ref"], log.Rd, log.pd, np.array(g.K_p), np.array(g.K_R)
        )


@jit
def step(
    R: np.ndarray,
    p: np.ndarray,
    J: np.ndarray,
    qd: np.ndarray,
    M: np.ndarray,
    bias: np.ndarray,
    C: np.ndarray,
    J_dot: np.ndarray,
    R_d: np.ndarray,
    p_d: np.ndarray,
    V_db: np.ndarray,
    dV_db: np.ndarray,
    P: np.ndarray,
    V_ref: np.ndarray,
) -> np.ndarray:
    """One step of eq. 2, compiled: F = −K_d e_V − f_G(g, g_d), τ = J_bᵀ(M̃ V̇_d* + F) + the bias
    term (P = (K_p, K_R, K_d, exact, D_null)); V_d* goes to ``V_ref``."""
    V = matvec(J, qd)
    LU, order, Jbar, Lam = task_factor(J, M)  # J_b, factorised once for every solve of the step
    Vs, dVs, _ = velocity_field(R, p, V, R_d, p_d, V_db, dV_db, 0.0)
    V_ref[:] = Vs
    F = -P[6:12] * (V - Vs) - f_G(R, p, R_d, p_d, P[0:3], P[3:6])
    # (a redundant arm: J̄ for J⁻¹, plus the null-space damping P[13], linalg.task_torque)
    if P[12] > 0.5:  # eq. 2 exactly: M J⁻¹(V̇_d* − J̇ J⁻¹V_d*) − C J⁻¹e_V + bias
        a = dVs - matvec(J_dot, task_solve(LU, order, Jbar, Vs))
        return (
            task_torque(J, M, LU, order, Jbar, Lam, a, F, qd, P[13])
            + bias
            - matvec(C, task_solve(LU, order, Jbar, V - Vs))
        )
    return task_torque(J, M, LU, order, Jbar, Lam, dVs, F, qd, P[13]) + bias


@jit
def batch_step(t, R, p, J, qd, M, bias, R_d, p_d, V_d, dV_d, f_m, fdot, P, S, O, ids, tau):
    """:func:`step` for each world i in ``ids``, every argument stacked over the worlds
    (gufic_bench.controllers.base.Controller.batch_kernel; the time ``t`` is not read); V_d* goes to ``O[i]``."""
    # no Coriolis matrix in a batch: presets that need it run alone
    nq = J.shape[2]
    zero_C, zero_Jdot = np.zeros((nq, nq)), np.zeros((J.shape[1], nq))
    for i in ids:
        tau[i] = step(R[i], p[i], J[i], qd[i], M[i], bias[i], zero_C, zero_Jdot, R_d[i], p_d[i], V_d[i],
                      dV_d[i], P[i], O[i])  # fmt: skip


GIC.batch_kernel = batch_step
