"""Velocity field V_d(t, g), its time derivative, and the force field F_d(t, g) (paper Sec. III-D).

With g_ed = g⁻¹g_d and the nominal desired body twist V_d^b(t):

    V_d*(t, g) = Ad_{g_ed} V_d^b                                     (paper eq. 3, 14)
    V_d(t, g)  = V_d* − s ζ e_G(g, g_d),   s = +1 (descent, published) (eq. 14 with ∇₁Ψ = ê_G)

and, along the actual motion ġ = g V̂ (V = V^b = J_b q̇) and ġ_d = g_d V̂_d^b,

    d/dt V_d* = Ad_{g_ed} V̇_d^b − ad_V V_d*
    d/dt e_p  = −ω × e_p + v − R_edv_d^b              (e_p = Rᵀ(p − p_d), R_ed = RᵀR_d)
    d/dt e_R  = (tr(Q) I − Qᵀ) ω − (tr(Q) I − Q) ω_d^b  (e_R = (Q − Qᵀ)^∨, Q = R_dᵀR)

The derivative is exact (tests compare it with finite differences and with the oracle's matrix
form); the published code's term for d/dt e_p differs (docs/model-reference.md) and is not
reproduced. Compiled with the laws (:mod:`gufic_bench.maths.jit`).
"""

from __future__ import annotations

import numpy as np

from gufic_bench.maths.jit import jit
from gufic_bench.maths.se3 import (
    add3,
    cross,
    cross3,
    mvec,
    mvec3,
    put3,
    scale3,
    sub3,
    tmul,
    tvec,
    tvec3,
    vec3,
    vee_skew3,
)


@jit
def velocity_field(
    R: np.ndarray,
    p: np.ndarray,
    V: np.ndarray,
    R_d: np.ndarray,
    p_d: np.ndarray,
    V_db: np.ndarray,
    dV_db: np.ndarray,
    k: float,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(V_d, V̇_d, e_G) of the velocity field (paper eq. 14) with gain k = s ζ: descent for
    k > 0; k = 0 gives V_d* = Ad_{g_ed}V_d^b and its derivative (GIC's reference)."""
    Q = tmul(R_d, R)  # R_dᵀR; R_ed = Qᵀ
    e_p = tvec3(R, sub3(p, p_d))
    v, w = vec3(V, 0), vec3(V, 3)
    # V_d* = (R_ed v_d − e_p × w_s, w_s), w_s = R_ed ω_d   (p_ed = −e_p)
    a = tvec3(Q, vec3(V_db, 0))
    w_s = tvec3(Q, vec3(V_db, 3))
    v_s = sub3(a, cross3(e_p, w_s))
    # d/dt V_d* = Ad_{g_ed}V̇_d^b − ad_V V_d* = (b − e_p × c − ω × v_s − v × w_s, c − ω × w_s)
    b = tvec3(Q, vec3(dV_db, 0))
    c = tvec3(Q, vec3(dV_db, 3))
    dv_s = sub3(sub3(sub3(b, cross3(e_p, c)), cross3(w, v_s)), cross3(v, w_s))
    dw_s = sub3(c, cross3(w, w_s))
    # e_R = (Q − Qᵀ)^∨ and its rate (tr Q)(ω − ω_d) − Qᵀω + Qω_d
    e_R = vee_skew3(Q)
    tr = Q[0, 0] + Q[1, 1] + Q[2, 2]
    w_d = vec3(V_db, 3)
    de_R = add3(sub3(scale3(tr, sub3(w, w_d)), tvec3(Q, w)), mvec3(Q, w_d))
    # e_p's rate v − ω × e_p − R_ed v_d
    de_p = sub3(sub3(v, cross3(w, e_p)), a)
    # (3-vectors as tuples: no temporary array, maths.se3)
    Vd = np.empty(6)
    dVd = np.empty(6)
    eG = np.empty(6)
    put3(Vd, 0, sub3(v_s, scale3(k, e_p)))
    put3(Vd, 3, sub3(w_s, scale3(k, e_R)))
    put3(dVd, 0, sub3(dv_s, scale3(k, de_p)))
    put3(dVd, 3, sub3(dw_s, scale3(k, de_R)))
    put3(eG, 0, e_p)
    put3(eG, 3, e_R)
    return Vd, dVd, eG


@jit
def transported_wrench(R: np.ndarray, p: np.ndarray, R_d: np.ndarray, p_d: np.ndarray,
                       F_d: np.ndarray) -> np.ndarray:  # fmt: skip
    """F_d* = Ad_{g_ed⁻¹}ᵀ F_d (paper eq. 15): a wrench specified at g_d, moved to g. With
    g_ed = (R_ed, p_ed): (R_ed f, R_ed m + p_ed × R_ed f)."""
    R_ed = tmul(R, R_d)
    p_ed = tvec(R, p_d - p)
    f = mvec(R_ed, F_d[:3])
    out = np.empty(6)
    out[:3] = f
    out[3:] = mvec(R_ed, F_d[3:]) + cross(p_ed, f)
    return out
