"""Geometric unified force-impedance control (paper Sec. III, eq. 7-20): the plug-in.

The law itself, one compiled step, is :mod:`gufic_bench.controllers.gufic_law` (its docstring
lists the steps and the options each one reads); this module reads the gains and options of a
scenario, packs them into the step's parameter array, holds the law's state, and states what the
audit needs (storage, booked dissipation, unmetered power).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any

import numpy as np

from gufic_bench.base.schema import Reader
from gufic_bench.config.task import Task
from gufic_bench.controllers import gufic_law as law
from gufic_bench.controllers.base import Channel, PresetOptions, read_options
from gufic_bench.controllers.compiled import CompiledController, Field
from gufic_bench.controllers.force_loop import FORCE_LOOP_PARAMETERS, TANK_STATE
from gufic_bench.controllers.gufic_options import CHOICES, PRESETS, GUFICOptions
from gufic_bench.maths.filters import PAPER_FILTER
from gufic_bench.maths.linalg import NULL_DAMPING
from gufic_bench.maths.passivity import impedance_storage, reference_power
from gufic_bench.maths.tanks import TankSpec, read_tank, tank_failure
from gufic_bench.seam.backend import RobotState


@dataclass(frozen=True)
class GUFICConfig:
    """GUFIC gains: impedance part (K_p, K_R diagonals, K_d 6-diagonal), velocity-field gain ζ,
    force PID and the two tanks; ``options`` overrides the preset's options for this scenario."""

    K_p: tuple[float, float, float]
    K_R: tuple[float, float, float]
    K_d: tuple[float, ...]
    zeta: float
    force_kp: float
    force_kd: float
    force_ki: float
    force_tank: TankSpec
    impedance_tank: TankSpec
    options: Mapping[str, Any] = field(default_factory=lambda: MappingProxyType({}))


class GUFIC(PresetOptions, CompiledController):
    """GUFIC with the options of :class:`GUFICOptions` (preset ``published`` by default)."""

    name = "gufic"
    presets = tuple(PRESETS)
    option_presets = MappingProxyType(PRESETS)
    claims_passivity = True
    null_damping = NULL_DAMPING  # D_null of a redundant arm (gufic_bench.maths.linalg.task_torque)
    left_invariant = True
    #: The step's parameters (gufic_bench.controllers.gufic_law.step), from the gains and the
    #: options by :meth:`parameter_values`.
    parameters = (
        Field("K_p", 3), Field("K_R", 3), Field("K_d", 6),
        Field("field_gain", description="±ζ, the velocity field's gain (option field_sign)"),
        *FORCE_LOOP_PARAMETERS,
        Field("exact"), Field("scale_rate"),
        Field("transport"), Field("by_energy"),
        Field("D_null", description="null-space damping of a redundant arm"),
    )  # fmt: skip
    #: The law's state: the tank states, the PID integral, the integrated set-point g_d'.
    state = TANK_STATE
    channels = (
        Channel(
            "p_set",
            (3,),
            "m",
            "the integrated set-point g_d' (position)",
            ("pset_x", "pset_y", "pset_z"),
        ),
        Channel("R_set", (3, 3), "", "the integrated set-point g_d' (rotation, row-major)"),
        Channel("V_ref", (6,), "m/s, rad/s", "V_d', the twist the damping acts on"),
        Channel("tank_f", (), "J", "force tank energy", kind="tank"),
        Channel("tank_i", (), "J", "impedance tank energy", kind="tank"),
        Channel("D_law", (), "W", "the power the law's energy account dissipates (audit)"),
    )
    preset_filters = MappingProxyType({"paper": PAPER_FILTER})
    step = law.step

    @classmethod
    def read_config(cls, r: Reader) -> GUFICConfig:
        return GUFICConfig(
            K_p=r.vector("K_p", 3, positive=True),  # type: ignore[arg-type]
            K_R=r.vector("K_R", 3, positive=True),  # type: ignore[arg-type]
            K_d=r.vector("K_d", 6, positive=True),
            zeta=r.number("zeta", nonneg=True),
            force_kp=r.number("force_kp", nonneg=True),
            force_kd=r.number("force_kd", nonneg=True),
            force_ki=r.number("force_ki", nonneg=True),
            force_tank=read_tank(r.table("force_tank")),
            impedance_tank=read_tank(r.table("impedance_tank")),
            options=MappingProxyType(read_options(r.table("options", {}), GUFICOptions(), CHOICES)),
        )

    def __init__(
        self, task: Task, config: GUFICConfig, dt: float, preset: str | None = None
    ) -> None:
        self.gains = config
        self.resolve_options(config, preset)
        super().__init__(task, config, dt, preset)
        g = config
        self.bounds = {"tank_f": (g.force_tank.lower, g.force_tank.upper),
                       "tank_i": (g.impedance_tank.lower, g.impedance_tank.upper)}  # fmt: skip

    def parameter_values(self) -> dict[str, Any]:
        """The step's parameters from the gains, the options and the null-space damping."""
        return law_parameters(self.gains, self.options, self.null_damping)

    def initial_state(self, state: RobotState) -> dict[str, Any]:
        """Full tanks at their initial energy (x = √(2T)), no integral, and the set-point g_d'
        at the initial pose or the nominal g_d(0) (option setpoint_init)."""
        g = self.gains
        if self.options.setpoint_init == "initial_pose":
            p, R = state.p, state.R
        else:
            des = self.trajectory(state.t)
            p, R = des.p, des.R
        return {"x_f": math.sqrt(2.0 * g.force_tank.initial),
                "x_i": math.sqrt(2.0 * g.impedance_tank.initial),
                "integral": 0.0, "g_p": p, "g_R": R}  # fmt: skip

    def failure(self, log) -> str | None:
        """A tank below its lower bound fails the run (the law is passive only above it)."""
        g = self.gains
        return tank_failure(log, (("force", "tank_f", g.force_tank),
                                  ("impedance", "tank_i", g.impedance_tank)))  # fmt: skip

    def storage(self, log) -> np.ndarray:
        """S_tot = ½e_V'ᵀM̃e_V' + P(g, g_d') + T_f + T_i (paper eq. 19, 21)."""
        c, g = log.channels, self.gains
        tanks = np.array((c["tank_f"], c["tank_i"]), dtype=float).T
        S = impedance_storage(
            log, c["V_ref"], c["R_set"], c["p_set"], np.array(g.K_p), np.array(g.K_R)
        )
        return S + tanks.sum(axis=1)

    def unmetered_power(self, log) -> dict[str, np.ndarray]:
        """The reference's work against the true wrench beyond the filtered reading its impedance tank meters, and
        against the engine's damping (gufic_bench.maths.passivity.reference_power)."""
        return reference_power(log, log.f_m)

    def booked_power(self, log) -> np.ndarray:
        """D_law per step: e_V'ᵀK_d e_V' − V^bᵀF_f' + V_d'ᵀ(F_f' + F̄_e) − Ṫ_f − Ṫ_i, which the
        paper's proof (App. A) makes γ_f(β_f − 1)V^bᵀF_f + (1 − β_i)e_V'ᵀK_d e_V'
        + γ_i(1 − β_i)V_dᵀ(F_f' + F_e) ≥ 0, plus what the published dissipation cap withholds."""
        return log.channels["D_law"]

    @classmethod
    def reads_coriolis(cls, config: GUFICConfig, preset: str) -> bool:
        """Option torque_bias = exact_coriolis: eq. 18 exactly, with C̃ and J̇_b."""
        return cls.options_for(config, preset).torque_bias == "exact_coriolis"


def law_parameters(g: GUFICConfig, o: GUFICOptions, d_null: float = NULL_DAMPING) -> dict[str, Any]:
    """The step's parameters (gufic_bench.controllers.gufic_law.step) from the gains, the
    options and the null-space damping ``d_null`` of a redundant arm; switches are 1.0 or 0.0."""
    return {
        "K_p": g.K_p, "K_R": g.K_R, "K_d": g.K_d,
        "field_gain": g.zeta if o.field_sign == "descent" else -g.zeta,
        "force_kp": g.force_kp, "force_kd": g.force_kd, "force_ki": g.force_ki,
        "force_tank": (g.force_tank.lower, g.force_tank.margin, g.force_tank.upper),
        "impedance_tank": (g.impedance_tank.lower, g.impedance_tank.margin, g.impedance_tank.upper),
        "gate_width": o.integral_gate_width_n, "clamp": o.integral_clamp,
        "shaping_p": o.shaping_translation_m, "shaping_R": o.shaping_rotation,
        "cap": o.dissipation_cap_w, "cap_replacement": o.dissipation_replacement_w,
        "p_on_measurement": float(o.p_on_measurement), "shaping": float(o.direction_shaping),
        "exact": float(o.torque_bias == "exact_coriolis"), "scale_rate": float(o.scale_rate),
        "transport": float(o.transport_desired_wrench),
        "by_energy": float(o.tank_integration == "energy"),
        "D_null": d_null,
    }  # fmt: skip
