"""Velocity field V_d(t, g), its time derivative, and the force field F_d(t, g) (paper Sec. III-D).

With g_ed = g⁻¹g_d and the nominal desired body twist V_d^b(t):

    V_d*(t, g) = Ad_{g_ed} V_d^b                                     (paper eq. 3, 14)
    V_d(t, g)  = V_d* − s ζ e_G(g, g_d),   s = +1 (descent, published) (eq. 14 with ∇₁Ψ = ê_G)

and, along the actual motion ġ = g V̂ (V = V^b = J_b q̇) and ġ_d = g_d V̂_d^b,

    d/dt V_d* = Ad_{g_ed} V̇_d^b − ad_V V_d*
    d/dt e_p  = −ω × e_p + v − R_edv_d^b              (e_p = Rᵀ(p − p_d), R_ed = RᵀR_d)
    d/dt e_R  = (tr(Q) I − Qᵀ) ω − (tr(Q) I − Q) ω_d^b  (e_R = (Q − Qᵀ)^∨, Q = R_dᵀR)

The derivative is exact (tests compare it with finite differences); the published code's
term for d/dt e_p differs (reference-facts §5.6) and is not reproduced.
"""

from __future__ import annotations

import numpy as np

from gufic_bench.se3 import vee_skew
from gufic_bench.trajectories import DesiredState


def translated_twist(
    R: np.ndarray, p: np.ndarray, V: np.ndarray, des: DesiredState
) -> tuple[np.ndarray, np.ndarray]:
    """V_d* = Ad_{g⁻¹g_d} V_d^b and its time derivative along (V, V̇_d^b) (GIC, paper eq. 2-3)."""
    Rt = R.T
    R_ed = Rt @ des.R
    p_ed = Rt @ (des.p - p)
    w_s = R_ed @ des.V[3:]
    v_s = R_ed @ des.V[:3] + np.cross(p_ed, w_s)
    dw = R_ed @ des.dV[3:]
    dv = R_ed @ des.dV[:3] + np.cross(p_ed, dw)
    v, w = V[:3], V[3:]
    # − ad_V V_d* = −(ω × v_s + v × w_s, ω × w_s)
    dv_s = dv - np.cross(w, v_s) - np.cross(v, w_s)
    dw_s = dw - np.cross(w, w_s)
    return np.concatenate((v_s, w_s)), np.concatenate((dv_s, dw_s))


def velocity_field(
    R: np.ndarray,
    p: np.ndarray,
    V: np.ndarray,
    des: DesiredState,
    zeta: float,
    sign: float = 1.0,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(V_d, V̇_d, e_G) of the velocity field (paper eq. 14), descent for ``sign = +1``.

    ``sign = −1`` gives the field as printed in the paper (+ζ∇₁Ψ, an ascent direction).
    """
    Rt = R.T
    Q = des.R.T @ R
    R_ed = Q.T
    d = p - des.p
    e_p = Rt @ d
    e_R = vee_skew(Q)
    v_d, w_d = des.V[:3], des.V[3:]
    w_s = R_ed @ w_d
    Rv_d = R_ed @ v_d
    v_s = Rv_d - np.cross(e_p, w_s)  # p_ed = −e_p
    dw = R_ed @ des.dV[3:]
    dv = R_ed @ des.dV[:3] - np.cross(e_p, dw)
    v, w = V[:3], V[3:]
    dv_s = dv - np.cross(w, v_s) - np.cross(v, w_s)
    dw_s = dw - np.cross(w, w_s)
    tr = Q[0, 0] + Q[1, 1] + Q[2, 2]
    de_p = v - np.cross(w, e_p) - Rv_d
    de_R = tr * (w - w_d) - Q.T @ w + Q @ w_d
    k = sign * zeta
    Vd = np.concatenate((v_s - k * e_p, w_s - k * e_R))
    dVd = np.concatenate((dv_s - k * de_p, dw_s - k * de_R))
    return Vd, dVd, np.concatenate((e_p, e_R))


def force_field(
    R: np.ndarray, p: np.ndarray, des: DesiredState, F_d: np.ndarray, transport: bool
) -> np.ndarray:
    """Desired wrench in the current body frame (paper eq. 15).

    ``transport=False`` (published, §5.9): F_d is a constant body-frame wrench.
    ``transport=True``: F_d* = Ad_{g_ed⁻¹}ᵀ F_d, the wrench specified at g_d moved to g.
    """
    if not transport:
        return F_d
    # Ad_{g_ed^{-1}}^T F = (R_ed f, R_ed m + p_ed × R_ed f) with g_ed = (R_ed, p_ed)
    Rt = R.T
    R_ed = Rt @ des.R
    p_ed = Rt @ (des.p - p)
    f = R_ed @ F_d[:3]
    return np.concatenate((f, R_ed @ F_d[3:] + np.cross(p_ed, f)))
