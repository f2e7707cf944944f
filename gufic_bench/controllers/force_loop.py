"""The force loop GUFIC and UFIC share: the PID on the filtered wrench with the published
implementation's integral gate and clamp (paper eq. 7), and the direction shaping ρ that fades the
force command once the tool is past its target along the desired force. Compiled with the laws
(:mod:`gufic_bench.maths.jit`).
"""

from __future__ import annotations

import math

import numpy as np

from gufic_bench.maths.jit import jit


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
