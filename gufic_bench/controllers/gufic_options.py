"""Named options for the choices where the published implementation differs from, or adds to,
the paper's text (docs/model-reference.md, "Controller options"). Three presets:

* ``published`` (default) — reproduces the published setup that produced the paper's Table 1;
* ``paper`` — the equations as printed: eq. 7 without gate, clamp or shaping, eq. 18 with
  C̃ and J̇_b, V̇_d' with its k̇V_d term, the set-point from g_d(0), and the paper's F/T filter
  (:data:`gufic_bench.maths.filters.PAPER_FILTER`); the velocity field keeps its descent sign (the
  printed +ζ∇₁Ψ is an ascent);
* ``exact`` — ``published`` with the exact operational-space term C̃V_d' + G̃ of eq. 18.

Any field can also be overridden per scenario in ``[controllers.gufic.options]``.
(The list of differences with their sources is in docs/model-reference.md.)
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class GUFICOptions:
    """Options of the GUFIC law, each one difference between the published code and the paper."""

    #: the PID's proportional term acts on the measured wrench (−k_p f_m) instead of the
    #: error (−k_p e_f, paper eq. 7).
    p_on_measurement: bool = True
    #: the integrand is weighted by exp(−(‖e_f‖/w)²) with w this width (N); 0 disables.
    integral_gate_width_n: float = 5.0
    #: each component of the integral is clamped to ± this value; 0 disables.
    integral_clamp: float = 50.0
    #: element-wise direction shaping ρ ∈ [0, 1]⁶ of F_f before the tank.
    direction_shaping: bool = True
    #: translation window half-width (m) and rotation threshold (rad) of ρ.
    shaping_translation_m: float = 0.03
    shaping_rotation: float = 0.05
    #: the impedance tank's damping input e_V'ᵀK_d e_V' is replaced by
    #: ``dissipation_replacement_w`` whenever it exceeds this cap (W); 0 disables.
    dissipation_cap_w: float = 10.0
    dissipation_replacement_w: float = 0.1
    #: how C̃V_d' + G̃ is realised: "joint_bias" (published) uses C(q, q̇)q̇ + g(q) at
    #: the actual velocity, with no J̇ term; "exact_coriolis" the paper's eq. 18 exactly,
    #: C̃ = J_b⁻ᵀ(C − M J_b⁻¹J̇_b)J_b⁻¹, G̃ = J_b⁻ᵀg, i.e. τ = M J_b⁻¹(V̇_d' − J̇_b J_b⁻¹V_d')
    #: − C J_b⁻¹e_V' + bias + J_bᵀ(…): the closed loop is then passive up to discretisation
    #: (the engine must give C and J̇_b: Backend.enable_coriolis).
    torque_bias: str = "joint_bias"
    #: sign of the ζ term of the velocity field: "descent" (−ζ e_G, published) or
    #: "printed" (+ζ∇₁Ψ, as the paper prints it; an ascent, for comparison only).
    field_sign: str = "descent"
    #: the integrated set-point g_d' starts at the initial pose g(0) ("initial_pose") or
    #: at the nominal g_d(0) ("nominal").
    setpoint_init: str = "initial_pose"
    #: tank integration: explicit Euler on the state x ("state") or on the energy T.
    tank_integration: str = "state"
    #: transport F_d from g_d to g by the dual adjoint (paper eq. 15); False keeps F_d a
    #: constant body-frame wrench.
    transport_desired_wrench: bool = False
    #: V̇_d' = k V̇_d + k̇ V_d with k = γ_i + α_i(1 − γ_i) (the derivative of eq. 13); False drops
    #: k̇ V_d (published). k̇ = (1 − γ_i) (dα_i/dT_i) Ṫ_i where k is differentiable; at a switch
    #: of γ_i inside the tank's margin k jumps and the law takes the derivative elsewhere.
    scale_rate: bool = False


#: The values string options may take.
CHOICES: dict[str, tuple[str, ...]] = {
    "torque_bias": ("joint_bias", "exact_coriolis"),
    "field_sign": ("descent", "printed"),
    "setpoint_init": ("initial_pose", "nominal"),
    "tank_integration": ("state", "energy"),
}


PRESETS: dict[str, GUFICOptions] = {
    "published": GUFICOptions(),
    #: the published setup with the one term that breaks passivity made exact (eq. 18)
    "exact": GUFICOptions(torque_bias="exact_coriolis"),
    "paper": GUFICOptions(
        p_on_measurement=False,
        integral_gate_width_n=0.0,
        integral_clamp=0.0,
        direction_shaping=False,
        dissipation_cap_w=0.0,
        setpoint_init="nominal",
        torque_bias="exact_coriolis",
        scale_rate=True,
    ),
}
