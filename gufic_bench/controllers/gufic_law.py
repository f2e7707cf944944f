"""One step of the GUFIC law (paper Sec. III, eq. 7-20), compiled (:mod:`gufic_bench.maths.jit`).

For the snapshot (g, V^b = J_b q̇, M, bias) and the filtered wrench f_m (what the tool exerts on
the surface, TCP frame; the environment's wrench on the robot is F_e = −f_m):

1. velocity field V_d(t, g) and V̇_d from the nominal g_d(t) (eq. 14, :mod:`gufic_bench.maths.fields`);
2. force PID F_f = F_d − k_p e_f − k_d ḟ_m − k_i ∫e_f, e_f = f_m − F_d (eq. 7; options
   p_on_measurement, integral_gate_width_n, integral_clamp);
3. direction shaping F_f ← ρ ⊙ F_f (option direction_shaping);
4. force tank: F_f' = (γ_f + α_f(1 − γ_f)) F_f (eq. 9-10);
5. impedance tank: V_d' = k V_d, k = γ_i + α_i(1 − γ_i), e_V' = V^b − V_d' (eq. 12-13; option
   dissipation_cap_w), and V̇_d' = k V̇_d (+ k̇ V_d, option scale_rate);
6. F_i' = M̃V̇_d' + [C̃V_d' + G̃] − f_G(g, g_d') − K_d e_V' (eq. 18; option torque_bias),
   τ = J_bᵀ(F_f' + F_i');
7. set-point g_d' ← g_d' exp(dt (Ad_{g_ed'⁻¹} V_d')^), g_ed' = g⁻¹g_d' (eq. 16);
8. tanks stepped with Ṫ from steps 4-5 (option tank_integration); the PID integral.

The gains and options come in one float array (``P_*`` indices, built by
:func:`gufic_bench.controllers.gufic.GUFIC`), the law's state in another (``S_*``): tank states,
the PID integral, the set-point; the step returns τ and writes V_d' and the law's booked
dissipation into ``out`` (``O_*``).
"""

from __future__ import annotations

import numpy as np

from gufic_bench.controllers.force_loop import direction_shaping, force_pid
from gufic_bench.maths.fields import transported_wrench, velocity_field
from gufic_bench.maths.jit import jit
from gufic_bench.maths.linalg import dot, matvec, task_factor, task_solve, task_torque
from gufic_bench.maths.se3 import Ad_inv_relative, exp_se3, f_G, mul, mvec
from gufic_bench.maths.tanks import alpha_slope, force_port, impedance_port, step_state

# parameters: gains, tank bounds, dt, F_d, option values and switches (1.0 on, 0.0 off)
P_KP, P_KR, P_KD, P_FIELD = 0, 3, 6, 12  # K_p (3), K_R (3), K_d (6), s·ζ
P_FKP, P_FKD, P_FKI = 13, 14, 15
P_TF, P_TI = 16, 19  # (lower, margin, upper) of the force and the impedance tank
P_DT, P_FD = 22, 23  # dt, F_d (6)
P_GATE, P_CLAMP, P_SHAPE_P, P_SHAPE_R, P_CAP, P_CAP_REPL = 29, 30, 31, 32, 33, 34
P_ON_MEAS, P_SHAPING, P_EXACT, P_SCALE_RATE, P_TRANSPORT, P_BY_ENERGY = 35, 36, 37, 38, 39, 40
P_DNULL = 41  # D_null, the null-space damping of a redundant arm (gufic_bench.maths.linalg.task_torque)
N_PARAMS = 42
# state: tank states x_f, x_i, the PID integral (6), the set-point p (3) and R (9, row-major)
S_XF, S_XI, S_INT, S_PSET, S_RSET, N_STATE = 0, 1, 2, 8, 11, 20
# outputs: V_d' (6), the law's booked dissipation D_law
O_VREF, O_DLAW, N_OUT = 0, 6, 7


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
    f: np.ndarray,
    fdot: np.ndarray,
    P: np.ndarray,
    S: np.ndarray,
    out: np.ndarray,
) -> np.ndarray:
    """τ for one snapshot (module docstring, steps 1-8); updates the state ``S`` in place."""
    dt = P[P_DT]
    V = matvec(J, qd)
    LU, order, Jbar, Lam = task_factor(J, M)  # J_b, factorised once for every solve of the step
    p_set = S[S_PSET : S_PSET + 3].copy()
    R_set = S[S_RSET : S_RSET + 9].copy().reshape(3, 3)

    # 1. velocity field and its derivative (nominal g_d)
    Vd, dVd, eG = velocity_field(R, p, V, R_d, p_d, V_db, dV_db, P[P_FIELD])

    # 2. force PID on the filtered wrench
    F_d = P[P_FD : P_FD + 6].copy()
    if P[P_TRANSPORT] > 0.5:
        F_d = transported_wrench(R, p, R_d, p_d, F_d)
    Ff, integral = force_pid(
        f, fdot, F_d, S[S_INT : S_INT + 6], P[P_FKP], P[P_FKD], P[P_FKI], P[P_ON_MEAS] > 0.5,
        P[P_GATE], P[P_CLAMP], dt,
    )  # fmt: skip

    # 3. direction shaping
    if P[P_SHAPING] > 0.5:
        Ff = direction_shaping(eG, F_d, P[P_SHAPE_P], P[P_SHAPE_R]) * Ff

    # 4. force tank on the port (V^b, F_f)
    lo_f, mg_f, up_f = P[P_TF], P[P_TF + 1], P[P_TF + 2]
    x_f = S[S_XF]
    scale_f, rate_f, _, _, _ = force_port(0.5 * x_f * x_f, lo_f, mg_f, up_f, dot(V, Ff))
    Ff = scale_f * Ff

    # 5. impedance tank on the port (V_d, −(F_f' + F_e)), F_e = −f_m
    lo_i, mg_i, up_i = P[P_TI], P[P_TI + 1], P[P_TI + 2]
    x_i = S[S_XI]
    T_i = 0.5 * x_i * x_i
    k, rate_i, gamma_i, _, beta_i = impedance_port(T_i, lo_i, mg_i, up_i, dot(Vd, Ff - f), 0.0)
    Vd1 = k * Vd
    eV = V - Vd1
    KeV = P[P_KD : P_KD + 6] * eV
    damping = dot(eV, KeV)
    diss = damping
    if P[P_CAP] > 0.0 and diss > P[P_CAP]:
        diss = P[P_CAP_REPL]
    rate_i += beta_i * diss
    dVd1 = k * dVd
    if P[P_SCALE_RATE] > 0.5 and gamma_i == 0.0:  # k̇ = (1 − γ_i) α_i'(T_i) Ṫ_i
        dVd1 = dVd1 + alpha_slope(T_i, lo_i, mg_i) * rate_i * Vd
    # the law's own account (audit): D = e_V'ᵀK_d e_V' − V^bᵀF_f' + V_d'ᵀ(F_f' + F̄_e) − Ṫ_f − Ṫ_i
    out[O_DLAW] = damping - dot(V, Ff) + dot(Vd1, Ff - f) - rate_f - rate_i
    out[O_VREF : O_VREF + 6] = Vd1

    # 6. torque: τ = J_bᵀ(M̃ a + F_f' − K_d e_V' − f_G(g, g_d')) + bias, M̃a = J_b⁻ᵀ M J_b⁻¹ a
    F = Ff - KeV - f_G(R, p, R_set, p_set, P[P_KP : P_KP + 3], P[P_KR : P_KR + 3])
    # (a redundant arm: J̄ for J⁻¹, plus the null-space damping, gufic_bench.maths.linalg.task_torque)
    d_null = P[P_DNULL]
    if P[P_EXACT] > 0.5:  # eq. 18 exactly: M J⁻¹(V̇_d' − J̇ J⁻¹V_d') − C J⁻¹e_V' + bias
        a = dVd1 - matvec(J_dot, task_solve(LU, order, Jbar, Vd1))
        tau = (
            task_torque(J, M, LU, order, Jbar, Lam, a, F, qd, d_null)
            + bias
            - matvec(C, task_solve(LU, order, Jbar, eV))
        )
    else:
        tau = task_torque(J, M, LU, order, Jbar, Lam, dVd1, F, qd, d_null) + bias

    # 7. integrate the set-point g_d' ← g_d' exp(dt (Ad_{g_ed'⁻¹} V_d')^)
    dR, dp = exp_se3(dt * Ad_inv_relative(R, p, R_set, p_set, Vd1))
    S[S_PSET : S_PSET + 3] = mvec(R_set, dp) + p_set
    S[S_RSET : S_RSET + 9] = mul(R_set, dR).ravel()

    # 8. tanks and the integral
    by_energy = P[P_BY_ENERGY] > 0.5
    S[S_XF] = step_state(x_f, rate_f, dt, by_energy)
    S[S_XI] = step_state(x_i, rate_i, dt, by_energy)
    S[S_INT : S_INT + 6] = integral
    return tau


@jit
def batch_step(t, R, p, J, qd, M, bias, R_d, p_d, V_d, dV_d, f_m, fdot, P, S, O, ids, tau):
    """:func:`step` for each world i in ``ids``, every argument stacked over the worlds
    (gufic_bench.controllers.base.Controller.batch_kernel; the time ``t`` is not read)."""
    # no Coriolis matrix in a batch: presets that need it run alone
    nq = J.shape[2]
    zero_C, zero_Jdot = np.zeros((nq, nq)), np.zeros((J.shape[1], nq))
    for i in ids:
        tau[i] = step(R[i], p[i], J[i], qd[i], M[i], bias[i], zero_C, zero_Jdot, R_d[i], p_d[i], V_d[i],
                      dV_d[i], f_m[i], fdot[i], P[i], S[i], O[i])  # fmt: skip
