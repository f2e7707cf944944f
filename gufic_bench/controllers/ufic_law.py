"""One step of UFIC (gufic_bench/controllers/ufic.py has the law's sources and steps), compiled
(:mod:`gufic_bench.maths.jit`).

Parameters in one float array (``P_*``), the law's state in another (``S_*``: tank states, the
PID integral, the modified trajectory x_d' = (p_d', R_d')); the step returns τ and writes ẋ_d'
in the TCP frame and the law's booked dissipation into ``out`` (``O_*``).
"""

from __future__ import annotations

import numpy as np

from gufic_bench.controllers.force_loop import direction_shaping, force_pid
from gufic_bench.maths.jit import jit
from gufic_bench.maths.linalg import dot, matvec, task_factor, task_torque
from gufic_bench.maths.se3 import cross, exp_so3, log_so3, mul, mvec, tvec
from gufic_bench.maths.tanks import force_port, impedance_port, step_state

P_K, P_D = 0, 6  # K = (K_p, K_R) (6), D = K_d (6)
P_FKP, P_FKD, P_FKI = 12, 13, 14
P_TF, P_TI = 15, 18  # (lower, margin, upper)
P_DT, P_FD = 21, 22  # dt, F_d (6)
P_GATE, P_CLAMP, P_SHAPE_P, P_SHAPE_R, P_CAP, P_CAP_REPL = 28, 29, 30, 31, 32, 33
P_ON_MEAS, P_SHAPING, P_BY_ENERGY, P_DESIRED_FRAME = 34, 35, 36, 37
P_DNULL = 38  # D_null, the null-space damping of a redundant arm (gufic_bench.maths.linalg.task_torque)
N_PARAMS = 39
S_XF, S_XI, S_INT, S_PSET, S_RSET, N_STATE = 0, 1, 2, 8, 11, 20
O_VREF, O_DLAW, N_OUT = 0, 6, 7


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
    R: np.ndarray,
    p: np.ndarray,
    J: np.ndarray,
    qd: np.ndarray,
    M: np.ndarray,
    bias: np.ndarray,
    R_d: np.ndarray,
    V_db: np.ndarray,
    dV_db: np.ndarray,
    f: np.ndarray,
    fdot: np.ndarray,
    P: np.ndarray,
    S: np.ndarray,
    out: np.ndarray,
) -> np.ndarray:
    """τ for one snapshot (steps 1-7 of gufic_bench.controllers.ufic); updates ``S`` in place."""
    dt = P[P_DT]
    V = matvec(J, qd)
    LU, order, Jbar, Lam = task_factor(J, M)  # J_b, factorised once for every solve of the step
    p_set = S[S_PSET : S_PSET + 3].copy()
    R_set = S[S_RSET : S_RSET + 9].copy().reshape(3, 3)

    # 1. nominal desired motion in the world frame: ẋ_d and ẍ_d = R_d(v̇ + ω × v, ω̇)
    xd = _world(R_d, V_db)
    xdd = np.empty(6)
    xdd[:3] = mvec(R_d, dV_db[:3] + cross(V_db[3:], V_db[:3]))
    xdd[3:] = mvec(R_d, dV_db[3:])

    # 2. Cartesian errors to the modified trajectory
    e = np.empty(6)
    e[:3] = p - p_set
    e[3:] = log_so3(mul(R, R_set.T.copy()))

    # 3. force PID, direction shaping, force tank (GUFIC's force loop)
    F_d = P[P_FD : P_FD + 6].copy()
    Ff, integral = force_pid(
        f, fdot, F_d, S[S_INT : S_INT + 6], P[P_FKP], P[P_FKD], P[P_FKI], P[P_ON_MEAS] > 0.5,
        P[P_GATE], P[P_CLAMP], dt,
    )  # fmt: skip
    if P[P_SHAPING] > 0.5:
        Ff = direction_shaping(_body(R, e), F_d, P[P_SHAPE_P], P[P_SHAPE_R]) * Ff
    x_f, x_i = S[S_XF], S[S_XI]
    scale_f, rate_f, _, _, _ = force_port(
        0.5 * x_f * x_f, P[P_TF], P[P_TF + 1], P[P_TF + 2], dot(V, Ff)
    )
    Ff = scale_f * Ff

    # 4. impedance tank on (ẋ_d, −(F_f' + F_e)) and the modified velocity and acceleration
    xd_b = _body(R, xd)  # the nominal ẋ_d in the TCP frame: power is frame-free
    k, rate_i, _, _, beta_i = impedance_port(
        0.5 * x_i * x_i, P[P_TI], P[P_TI + 1], P[P_TI + 2], dot(xd_b, Ff - f), 0.0
    )
    xd1, xdd1 = k * xd, k * xdd
    V_ref = _body(R, xd1)
    edot = _world(R, V) - xd1
    K, D = P[P_K : P_K + 6], P[P_D : P_D + 6]
    if P[P_DESIRED_FRAME] > 0.5:  # K in the frame of R_d': R_d' K R_d'ᵀ e
        Ke = np.empty(6)
        Ke[:3] = mvec(R_set, K[:3] * tvec(R_set, e[:3]))
        Ke[3:] = mvec(R_set, K[3:] * tvec(R_set, e[3:]))
    else:
        Ke = K * e
    De = D * edot
    damping = dot(edot, De)
    diss = damping
    if P[P_CAP] > 0.0 and diss > P[P_CAP]:
        diss = P[P_CAP_REPL]
    rate_i += beta_i * diss
    # the law's own account (audit): D = ėᵀDė − V^bᵀF_f' + ẋ_d'ᵀ(F_f' + F̄_e) − Ṫ_f − Ṫ_i
    out[O_DLAW] = damping - dot(V, Ff) + dot(V_ref, Ff - f) - rate_f - rate_i
    out[O_VREF : O_VREF + 6] = V_ref

    # 5. Cartesian impedance and the force command, to joint torques
    F = Ff + _body(R, -Ke - De)
    # τ = J_bᵀ(M̃ ẍ_d'^b + F) + bias (+ the null-space damping of a redundant arm)
    tau = task_torque(J, M, LU, order, Jbar, Lam, _body(R, xdd1), F, qd, P[P_DNULL]) + bias

    # 6. integrate the modified trajectory x_d'
    S[S_PSET : S_PSET + 3] = p_set + dt * xd1[:3]
    S[S_RSET : S_RSET + 9] = mul(exp_so3(dt * xd1[3:]), R_set).ravel()

    # 7. tanks and the integral
    by_energy = P[P_BY_ENERGY] > 0.5
    S[S_XF] = step_state(x_f, rate_f, dt, by_energy)
    S[S_XI] = step_state(x_i, rate_i, dt, by_energy)
    S[S_INT : S_INT + 6] = integral
    return tau


@jit
def batch_step(t, R, p, J, qd, M, bias, R_d, p_d, V_d, dV_d, f_m, fdot, P, S, O, ids, tau):
    """:func:`step` for each world i in ``ids``, every argument stacked over the worlds
    (gufic_bench.controllers.base.Controller.batch_kernel; the time ``t`` is not read)."""
    for i in ids:
        tau[i] = step(R[i], p[i], J[i], qd[i], M[i], bias[i], R_d[i], V_d[i], dV_d[i], f_m[i],
                      fdot[i], P[i], S[i], O[i])  # fmt: skip
