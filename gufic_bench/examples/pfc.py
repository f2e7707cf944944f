"""docs/compiled.md's example controller, parallel force/position control on the compiled path:
F = −K e_G − K_d e_V + F_d + k_f(F_d − f_m) + k_i ∫(F_d − f_m) dt on the force axes (where
F_d ≠ 0; the integral runs only while the sensor reads a contact force, so the approach does
not wind it up) and τ = J_bᵀ(M̃ V̇_d* + F) + bias (paper eq. 1), with V_d* GIC's reference
twist (the velocity field with gain 0, eq. 14)."""

from gufic_bench.controllers.compiled import (
    NULL_DAMPING,
    Channel,
    CompiledController,
    Field,
    jit,
    matvec,
    task_factor,
    task_torque,
    velocity_field,
)


@jit
def pfc_step(x, K_p, K_R, K_d, k_f, k_i, integral, e_pos, F_cmd):
    V = matvec(x.J, x.qd)  # the body twist V^b = J_b q̇ (linear, angular), TCP frame
    Vs, dVs, e = velocity_field(x.R, x.p, V, x.R_d, x.p_d, x.V_d, x.dV_d, 0.0)  # V_d*, e_G
    # F is the wrench the tool exerts on the environment (TCP frame), the sign of the sensor's
    # reading f_m and of F_d: +F_d presses the tool along its own axis
    F = -K_d * (V - Vs)
    F[:3] -= K_p * e[:3]
    F[3:] -= K_R * e[3:]
    for i in range(6):
        if x.F_d[i] != 0.0:  # a force axis: the force loop on top of the soft position loop
            err = x.F_d[i] - x.f_m[i]
            if abs(x.f_m[i]) > 0.5:  # in contact, by the sensor
                integral[i] += err * x.dt  # state: written in place
            F[i] += x.F_d[i] + k_f * err + k_i * integral[i]
    e_pos[:] = e[:3]  # outputs: the declared channels
    F_cmd[:] = F
    # τ = J_bᵀ(M̃ V̇_d* + F) (= M J_b⁻¹V̇_d* + J_bᵀF on six joints; on more, plus the null-space
    # damping NULL_DAMPING), then bias = C(q, q̇)q̇ + g(q), the engine's gravity and Coriolis
    LU, order, Jbar, Lam = task_factor(x.J, x.M)
    return task_torque(x.J, x.M, LU, order, Jbar, Lam, dVs, F, x.qd, NULL_DAMPING) + x.bias


class PFC(CompiledController):
    name = "pfc"
    presets = ("stock",)
    null_damping = NULL_DAMPING  # the passivity audit books what task_torque adds
    parameters = (
        Field("K_p", 3, default=(2000.0, 2000.0, 100.0), positive=True),
        Field("K_R", 3, default=(2000.0, 2000.0, 2000.0), positive=True),
        Field("K_d", 6, default=(500.0, 500.0, 250.0, 500.0, 500.0, 500.0), positive=True),
        Field("k_f", default=1.0),
        Field("k_i", default=4.0),
    )
    state = (Field("integral", 6),)
    channels = (
        Channel("e_pos", (3,), "m", "position error in the TCP frame"),
        Channel("F_cmd", (6,), "N, N·m", "the commanded wrench"),
    )
    step = pfc_step
