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
from gufic_bench.controllers.base import Channel
from gufic_bench.controllers.compiled import CompiledController, Field
from gufic_bench.maths.fields import velocity_field
from gufic_bench.maths.filters import PAPER_FILTER
from gufic_bench.maths.jit import jit
from gufic_bench.maths.linalg import NULL_DAMPING, matvec, task_factor, task_solve, task_torque
from gufic_bench.maths.passivity import impedance_storage, reference_power
from gufic_bench.maths.se3 import f_G


@dataclass(frozen=True)
class GICConfig:
    """GIC gains (paper eq. 2-4): K_p, K_R (diagonals), K_d (6-diagonal)."""

    K_p: tuple[float, float, float]
    K_R: tuple[float, float, float]
    K_d: tuple[float, ...]


@jit
def gic_step(x, K_p, K_R, K_d, exact, D_null, V_ref):
    """One step of eq. 2: F = −K_d e_V − f_G(g, g_d), τ = J_bᵀ(M̃ V̇_d* + F) + the bias term
    (``exact``: eq. 2 as printed, with C̃ and J̇_b); V_d* goes to ``V_ref``."""
    V = matvec(x.J, x.qd)
    LU, order, Jbar, Lam = task_factor(x.J, x.M)  # J_b, factorised once for every solve of the step
    Vs, dVs, _ = velocity_field(x.R, x.p, V, x.R_d, x.p_d, x.V_d, x.dV_d, 0.0)
    V_ref[:] = Vs
    F = -K_d * (V - Vs) - f_G(x.R, x.p, x.R_d, x.p_d, K_p, K_R)
    # (a redundant arm: J̄ for J⁻¹, plus the null-space damping D_null, linalg.task_torque)
    if exact > 0.5:  # eq. 2 exactly: M J⁻¹(V̇_d* − J̇ J⁻¹V_d*) − C J⁻¹e_V + bias
        a = dVs - matvec(x.J_dot, task_solve(LU, order, Jbar, Vs))
        return (
            task_torque(x.J, x.M, LU, order, Jbar, Lam, a, F, x.qd, D_null)
            + x.bias
            - matvec(x.C, task_solve(LU, order, Jbar, V - Vs))
        )
    return task_torque(x.J, x.M, LU, order, Jbar, Lam, dVs, F, x.qd, D_null) + x.bias


class GIC(CompiledController):
    """τ = J_bᵀ(M̃ V̇_d* + C̃V_d* + G̃ − K_d e_V − f_G(g, g_d)), V_d* = Ad_{g⁻¹g_d} V_d^b,
    e_V = V^b − V_d*, with the nominal g_d(t) (C̃V_d* + G̃ by preset, module docstring)."""

    name = "gic"
    presets = ("published", "paper")
    claims_passivity = True
    null_damping = NULL_DAMPING  # D_null of a redundant arm (gufic_bench.maths.linalg.task_torque)
    left_invariant = True
    parameters = (
        Field("K_p", 3, description="translational stiffness (diagonal)"),
        Field("K_R", 3, description="rotational stiffness (diagonal)"),
        Field("K_d", 6, description="damping (diagonal)"),
        Field("exact", description="1: eq. 2 as printed (the paper preset), 0: the published bias"),
        Field("D_null", description="null-space damping of a redundant arm"),
    )
    channels = (Channel("V_ref", (6,), "m/s, rad/s", "V_d*, the twist the damping acts on"),)
    preset_filters = MappingProxyType({"paper": PAPER_FILTER})
    step = gic_step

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

    @classmethod
    def reads_coriolis(cls, config: GICConfig, preset: str) -> bool:
        """The paper preset: eq. 2 as printed, with C̃ and J̇_b."""
        return preset == "paper"

    def parameter_values(self) -> dict[str, object]:
        c = self.config
        return {"K_p": c.K_p, "K_R": c.K_R, "K_d": c.K_d,
                "exact": float(self.preset == "paper"), "D_null": self.null_damping}  # fmt: skip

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
