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

The step is a :class:`~gufic_bench.controllers.compiled.CompiledController` step
(docs/compiled.md): after ``x`` its arguments are the declared parameters (gains, tank bounds,
option values and switches, 1.0 on and 0.0 off), the law's state (the tank states x_f, x_i, the
PID integral, the set-point g_d' = (g_p, g_R)) and the channels it writes (the set-point, V_d',
the tanks' energies and the law's booked dissipation), in :class:`gufic_bench.controllers.gufic.
GUFIC`'s declaration order.
"""

from __future__ import annotations

from gufic_bench.controllers.force_loop import direction_shaping, end_of_step, force_pid
from gufic_bench.maths.fields import transported_wrench, velocity_field
from gufic_bench.maths.jit import jit
from gufic_bench.maths.linalg import dot, matvec, task_factor, task_solve, task_torque
from gufic_bench.maths.se3 import Ad_inv_relative, exp_se3, f_G, mul, mvec
from gufic_bench.maths.tanks import alpha_slope, force_port, impedance_port


@jit
def step(
    x, K_p, K_R, K_d, field_gain, force_kp, force_kd, force_ki, force_tank, impedance_tank,
    gate_width, clamp, shaping_p, shaping_R, cap, cap_replacement, p_on_measurement, shaping,
    exact, scale_rate, transport, by_energy, D_null,
    x_f, x_i, integral, g_p, g_R,
    p_set, R_set, V_ref, tank_f, tank_i, D_law,
):  # fmt: skip
    """τ for one snapshot (module docstring, steps 1-8); updates the state in place and writes
    the channels."""
    R, p, J, qd, M, f, dt = x.R, x.p, x.J, x.qd, x.M, x.f_m, x.dt
    V = matvec(J, qd)
    LU, order, Jbar, Lam = task_factor(J, M)  # J_b, factorised once for every solve of the step
    p_sp = g_p.copy()
    R_sp = g_R.copy()

    # 1. velocity field and its derivative (nominal g_d)
    Vd, dVd, eG = velocity_field(R, p, V, x.R_d, x.p_d, x.V_d, x.dV_d, field_gain)

    # 2. force PID on the filtered wrench
    F_d = x.F_d.copy()
    if transport > 0.5:
        F_d = transported_wrench(R, p, x.R_d, x.p_d, F_d)
    Ff, new_integral = force_pid(
        f, x.fdot, F_d, integral, force_kp, force_kd, force_ki, p_on_measurement > 0.5,
        gate_width, clamp, dt,
    )  # fmt: skip

    # 3. direction shaping
    if shaping > 0.5:
        Ff = direction_shaping(eG, F_d, shaping_p, shaping_R) * Ff

    # 4. force tank on the port (V^b, F_f)
    lo_f, mg_f, up_f = force_tank[0], force_tank[1], force_tank[2]
    xf = x_f[0]
    scale_f, rate_f, _, _, _ = force_port(0.5 * xf * xf, lo_f, mg_f, up_f, dot(V, Ff))
    Ff = scale_f * Ff

    # 5. impedance tank on the port (V_d, −(F_f' + F_e)), F_e = −f_m
    lo_i, mg_i, up_i = impedance_tank[0], impedance_tank[1], impedance_tank[2]
    xi = x_i[0]
    T_i = 0.5 * xi * xi
    k, rate_i, gamma_i, _, beta_i = impedance_port(T_i, lo_i, mg_i, up_i, dot(Vd, Ff - f), 0.0)
    Vd1 = k * Vd
    eV = V - Vd1
    KeV = K_d * eV
    damping = dot(eV, KeV)
    diss = damping
    if cap > 0.0 and diss > cap:
        diss = cap_replacement
    rate_i += beta_i * diss
    dVd1 = k * dVd
    if scale_rate > 0.5 and gamma_i == 0.0:  # k̇ = (1 − γ_i) α_i'(T_i) Ṫ_i
        dVd1 = dVd1 + alpha_slope(T_i, lo_i, mg_i) * rate_i * Vd
    # the law's own account (audit): D = e_V'ᵀK_d e_V' − V^bᵀF_f' + V_d'ᵀ(F_f' + F̄_e) − Ṫ_f − Ṫ_i
    D_law[0] = damping - dot(V, Ff) + dot(Vd1, Ff - f) - rate_f - rate_i
    V_ref[:] = Vd1

    # 6. torque: τ = J_bᵀ(M̃ a + F_f' − K_d e_V' − f_G(g, g_d')) + bias, M̃a = J_b⁻ᵀ M J_b⁻¹ a
    F = Ff - KeV - f_G(R, p, R_sp, p_sp, K_p, K_R)
    # (a redundant arm: J̄ for J⁻¹, plus the null-space damping, gufic_bench.maths.linalg.task_torque)
    if exact > 0.5:  # eq. 18 exactly: M J⁻¹(V̇_d' − J̇ J⁻¹V_d') − C J⁻¹e_V' + bias
        a = dVd1 - matvec(x.J_dot, task_solve(LU, order, Jbar, Vd1))
        tau = (
            task_torque(J, M, LU, order, Jbar, Lam, a, F, qd, D_null)
            + x.bias
            - matvec(x.C, task_solve(LU, order, Jbar, eV))
        )
    else:
        tau = task_torque(J, M, LU, order, Jbar, Lam, dVd1, F, qd, D_null) + x.bias

    # 7. integrate the set-point g_d' ← g_d' exp(dt (Ad_{g_ed'⁻¹} V_d')^)
    dR, dp = exp_se3(dt * Ad_inv_relative(R, p, R_sp, p_sp, Vd1))
    g_p[:] = mvec(R_sp, dp) + p_sp
    g_R[:, :] = mul(R_sp, dR)

    # 8. tanks and the integral
    end_of_step(x_f, x_i, rate_f, rate_i, dt, by_energy, integral, new_integral, g_p, g_R,
                p_set, R_set, tank_f, tank_i)  # fmt: skip
    return tau
