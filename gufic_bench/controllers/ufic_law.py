"""One step of UFIC (gufic_bench/controllers/ufic.py has the law's sources and steps), compiled
(:mod:`gufic_bench.maths.jit`).

The step is a :class:`~gufic_bench.controllers.compiled.CompiledController` step
(docs/compiled.md): after ``x``, the declared parameters, the law's state (tank states, the PID
integral, the modified trajectory x_d' = (g_p, g_R)) and the channels it writes (x_d', ẋ_d' in
the TCP frame, the tanks' energies and the law's booked dissipation), in
:class:`gufic_bench.controllers.ufic.UFIC`'s declaration order.
"""

from __future__ import annotations

import numpy as np

from gufic_bench.controllers.force_loop import direction_shaping, end_of_step, force_pid
from gufic_bench.maths.jit import jit
from gufic_bench.maths.linalg import dot, matvec, task_factor, task_torque
from gufic_bench.maths.se3 import cross, exp_so3, log_so3, mul, mvec, tvec
from gufic_bench.maths.tanks import force_port, impedance_port


@jit
def _world(R: np.ndarray, x: np.ndarray) -> np.ndarray:
    """A TCP-frame 6-vector (linear, angular) in the world frame."""
    out = np.empty(6)
    out[:3] = mvec(R, x[:3])
    out[3:] = mvec(R, x[3:])
    return out


@jit
def _body(R: np.ndarray, x: np.ndarray) -> np.ndarray:
    """A world-frame 6-vector (linear, angular) in the TCP frame."""
    out = np.empty(6)
    out[:3] = tvec(R, x[:3])
    out[3:] = tvec(R, x[3:])
    return out


@jit
def step(
    x, K, D, force_kp, force_kd, force_ki, force_tank, impedance_tank, gate_width, clamp,
    shaping_p, shaping_R, cap, cap_replacement, p_on_measurement, shaping, by_energy,
    desired_frame, D_null,
    x_f, x_i, integral, g_p, g_R,
    p_set, R_set, V_ref, tank_f, tank_i, D_law,
):  # fmt: skip
    """τ for one snapshot (steps 1-7 of gufic_bench.controllers.ufic); updates the state in
    place and writes the channels."""
    R, p, J, qd, M, f, dt = x.R, x.p, x.J, x.qd, x.M, x.f_m, x.dt
    R_d, V_db, dV_db = x.R_d, x.V_d, x.dV_d
    V = matvec(J, qd)
    LU, order, Jbar, Lam = task_factor(J, M)  # J_b, factorised once for every solve of the step
    p_sp = g_p.copy()
    R_sp = g_R.copy()

    # 1. nominal desired motion in the world frame: ẋ_d and ẍ_d = R_d(v̇ + ω × v, ω̇)
    xd = _world(R_d, V_db)
    xdd = np.empty(6)
    xdd[:3] = mvec(R_d, dV_db[:3] + cross(V_db[3:], V_db[:3]))
    xdd[3:] = mvec(R_d, dV_db[3:])

    # 2. Cartesian errors to the modified trajectory
    e = np.empty(6)
    e[:3] = p - p_sp
    e[3:] = log_so3(mul(R, R_sp.T.copy()))

    # 3. force PID, direction shaping, force tank (GUFIC's force loop)
    F_d = x.F_d.copy()
    Ff, new_integral = force_pid(
        f, x.fdot, F_d, integral, force_kp, force_kd, force_ki, p_on_measurement > 0.5,
        gate_width, clamp, dt,
    )  # fmt: skip
    if shaping > 0.5:
        Ff = direction_shaping(_body(R, e), F_d, shaping_p, shaping_R) * Ff
    xf, xi = x_f[0], x_i[0]
    scale_f, rate_f, _, _, _ = force_port(
        0.5 * xf * xf, force_tank[0], force_tank[1], force_tank[2], dot(V, Ff)
    )
    Ff = scale_f * Ff

    # 4. impedance tank on (ẋ_d, −(F_f' + F_e)) and the modified velocity and acceleration
    xd_b = _body(R, xd)  # the nominal ẋ_d in the TCP frame: power is frame-free
    k, rate_i, _, _, beta_i = impedance_port(
        0.5 * xi * xi, impedance_tank[0], impedance_tank[1], impedance_tank[2], dot(xd_b, Ff - f),
        0.0,
    )  # fmt: skip
    xd1, xdd1 = k * xd, k * xdd
    V_ref[:] = _body(R, xd1)
    edot = _world(R, V) - xd1
    if desired_frame > 0.5:  # K in the frame of R_d': R_d' K R_d'ᵀ e
        Ke = np.empty(6)
        Ke[:3] = mvec(R_sp, K[:3] * tvec(R_sp, e[:3]))
        Ke[3:] = mvec(R_sp, K[3:] * tvec(R_sp, e[3:]))
    else:
        Ke = K * e
    De = D * edot
    damping = dot(edot, De)
    diss = damping
    if cap > 0.0 and diss > cap:
        diss = cap_replacement
    rate_i += beta_i * diss
    # the law's own account (audit): D = ėᵀDė − V^bᵀF_f' + ẋ_d'ᵀ(F_f' + F̄_e) − Ṫ_f − Ṫ_i
    D_law[0] = damping - dot(V, Ff) + dot(V_ref, Ff - f) - rate_f - rate_i

    # 5. Cartesian impedance and the force command, to joint torques
    F = Ff + _body(R, -Ke - De)
    # τ = J_bᵀ(M̃ ẍ_d'^b + F) + bias (+ the null-space damping of a redundant arm)
    tau = task_torque(J, M, LU, order, Jbar, Lam, _body(R, xdd1), F, qd, D_null) + x.bias

    # 6. integrate the modified trajectory x_d'
    g_p[:] = p_sp + dt * xd1[:3]
    g_R[:, :] = mul(exp_so3(dt * xd1[3:]), R_sp)

    # 7. tanks and the integral
    end_of_step(x_f, x_i, rate_f, rate_i, dt, by_energy, integral, new_integral, g_p, g_R,
                p_set, R_set, tank_f, tank_i)  # fmt: skip
    return tau
