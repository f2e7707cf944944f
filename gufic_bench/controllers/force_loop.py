"""What GUFIC and UFIC share: the force loop — the PID on the filtered wrench with the published
implementation's integral gate and clamp (paper eq. 7), and the direction shaping ρ that fades the
force command once the tool is past its target along the desired force — and the end of a step
(the tanks, the integral and the channels). Compiled with the laws
(:mod:`gufic_bench.maths.jit`).
"""

from __future__ import annotations

import math

import numpy as np

from gufic_bench.controllers.compiled import Field
from gufic_bench.maths.jit import jit
from gufic_bench.maths.tanks import step_state

#: The force loop's and the tanks' parameters of a GUFIC or UFIC step, in its argument order.
FORCE_LOOP_PARAMETERS = (
    Field("force_kp"), Field("force_kd"), Field("force_ki"),
    Field("force_tank", 3, description="(lower, margin, upper) of the force tank"),
    Field("impedance_tank", 3, description="(lower, margin, upper) of the impedance tank"),
    Field("gate_width"), Field("clamp"), Field("shaping_p"), Field("shaping_R"),
    Field("cap"), Field("cap_replacement"), Field("p_on_measurement"), Field("shaping"),
)  # fmt: skip
#: The state of a GUFIC or UFIC step: the tank states, the PID integral and the set-point the
#: law integrates (GUFIC's g_d', UFIC's x_d').
TANK_STATE = (Field("x_f"), Field("x_i"), Field("integral", 6), Field("g_p", 3),
              Field("g_R", (3, 3)))  # fmt: skip

@jit
def force_pid(
    f: np.ndarray,
    fdot: np.ndarray,
    F_d: np.ndarray,
    integral: np.ndarray,
    kp: float,
    kd: float,
    ki: float,
    p_on_measurement: bool,
    gate_width: float,
    clamp: float,
    dt: float,
) -> tuple[np.ndarray, np.ndarray]:
    """(F_f, the integral after this step) of the force PID (paper eq. 7),
    F_f = F_d − k_p (f_m or e_f) − k_d ḟ_m − k_i ∫e_f with e_f = f_m − F_d.

    ``p_on_measurement``: the proportional term on the measured wrench (as published);
    ``gate_width`` > 0: the integrand weighted by exp(−(‖e_f‖/w)²); ``clamp`` > 0: each
    component of the integral clamped to ± this.
    """
    e_f = f - F_d
    prop = f if p_on_measurement else e_f
    Ff = F_d - kp * prop - kd * fdot - ki * integral
    w = dt
    if gate_width > 0.0:
        w *= math.exp(-np.sum(e_f * e_f) / (gate_width * gate_width))
    I = integral + w * e_f
    if clamp > 0.0:
        I = np.minimum(clamp, np.maximum(-clamp, I))
    return Ff, I


@jit
def direction_shaping(e: np.ndarray, F_d: np.ndarray, width_p: float, width_r: float) -> np.ndarray:
    """ρ ∈ [0, 1]⁶ of the published implementation, from a pose error e = (e_p, e_R) in the TCP
    frame (GUFIC: e_G against the nominal g_d(t)).

    Translation: ρ_p = 1 while e_p·f_d ≤ 0 (not past the target along the desired force); else,
    per axis, ½(1 + cos(π e_p,i / w)) for |e_p,i| ≤ w and 0 beyond. Rotation, as published:
    ρ_R = 1 while e_R·m_d ≤ 0; else ½(1 + cos(π‖e_R‖/w_R)) for ‖e_R‖ ≥ w_R and 0 below.
    """
    rho = np.ones(6)
    if e[0] * F_d[0] + e[1] * F_d[1] + e[2] * F_d[2] > 0.0:
        for i in range(3):
            x = e[i]
            rho[i] = 0.5 * (1.0 + math.cos(math.pi * x / width_p)) if abs(x) <= width_p else 0.0
    if e[3] * F_d[3] + e[4] * F_d[4] + e[5] * F_d[5] > 0.0:
        n = math.sqrt(e[3] ** 2 + e[4] ** 2 + e[5] ** 2)
        r = 0.5 * (1.0 + math.cos(math.pi * n / width_r)) if n >= width_r else 0.0
        rho[3:] = r
    return rho


@jit
def end_of_step(
    x_f, x_i, rate_f, rate_i, dt, by_energy, integral, new_integral, g_p, g_R,
    p_set, R_set, tank_f, tank_i,
) -> None:  # fmt: skip
    """The end of a GUFIC or UFIC step: both tanks stepped with their rates Ṫ (explicit Euler on
    the state x, or on the energy, ``by_energy``), the PID integral kept, and the channels of the
    set-point and of the tanks' energies T = ½x² written after the update."""
    energy = by_energy > 0.5
    x_f[0] = step_state(x_f[0], rate_f, dt, energy)
    x_i[0] = step_state(x_i[0], rate_i, dt, energy)
    integral[:] = new_integral
    p_set[:] = g_p
    R_set[:, :] = g_R
    tank_f[0] = 0.5 * x_f[0] * x_f[0]
    tank_i[0] = 0.5 * x_i[0] * x_i[0]
