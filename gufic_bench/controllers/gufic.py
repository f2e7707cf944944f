"""Geometric unified force-impedance control (paper Sec. III, eq. 7-20): the plug-in.

The law itself, one compiled step, is :mod:`gufic_bench.controllers.gufic_law` (its docstring
lists the steps and the options each one reads); this module reads the gains and options of a
scenario, packs them into the step's parameter array, holds the law's state, and states what the
audit needs (storage, booked dissipation, unmetered power).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any

import numpy as np

from gufic_bench.base.schema import Reader
from gufic_bench.config.task import Task
from gufic_bench.controllers import gufic_law as law
from gufic_bench.controllers.base import (
    Channel,
    Controller,
    read_options,
    setpoint_tank_channels,
    zero_coriolis,
)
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


class GUFIC(Controller):
    """GUFIC with the options of :class:`GUFICOptions` (preset ``published`` by default)."""

    name = "gufic"
    presets = tuple(PRESETS)
    claims_passivity = True
    null_damping = NULL_DAMPING  # D_null of a redundant arm (gufic_bench.maths.linalg.task_torque)
    left_invariant = True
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

    @classmethod
    def option_names(cls) -> tuple[str, ...]:
        return tuple(f.name for f in dataclasses.fields(GUFICOptions))

    def __init__(
        self, task: Task, config: GUFICConfig, dt: float, preset: str | None = None
    ) -> None:
        super().__init__(task, config, dt, preset)
        g = self.gains = config
        o = self.options = dataclasses.replace(PRESETS[self.preset], **dict(config.options))
        self.needs_coriolis = o.torque_bias == "exact_coriolis"
        self.bounds = {"tank_f": (g.force_tank.lower, g.force_tank.upper),
                       "tank_i": (g.impedance_tank.lower, g.impedance_tank.upper)}  # fmt: skip
        self.params = law_parameters(g, o, self.F_d, dt, self.null_damping)
        self.state = np.zeros(law.N_STATE)
        self.out = np.zeros(law.N_OUT)
        # the channels: views of the state and the output (gufic_bench.controllers.*_law)
        self.p_set = self.state[law.S_PSET : law.S_PSET + 3]
        self.R_set = self.state[law.S_RSET : law.S_RSET + 9].reshape(3, 3)
        self.integral = self.state[law.S_INT : law.S_INT + 6]
        self.V_ref = self.out[law.O_VREF : law.O_VREF + 6]
        self.D_law = 0.0
        self.reset_state()

    def reset_state(self) -> None:
        g, S = self.gains, self.state
        S[law.S_XF] = math.sqrt(2.0 * g.force_tank.initial)
        S[law.S_XI] = math.sqrt(2.0 * g.impedance_tank.initial)
        S[law.S_INT : law.S_INT + 6] = 0.0
        self.tank_f, self.tank_i = g.force_tank.initial, g.impedance_tank.initial

    def reset(self, state: RobotState) -> None:
        super().reset(state)
        self.reset_state()
        if self.options.setpoint_init == "initial_pose":
            p, R = state.p, state.R
        else:
            des = self.trajectory(state.t)
            p, R = des.p, des.R
        self.state[law.S_PSET : law.S_PSET + 3] = p
        self.state[law.S_RSET : law.S_RSET + 9] = np.ravel(R)

    def control(self, s: RobotState) -> np.ndarray:
        """One compiled step of the law; the channels are views of the law's state and output
        arrays, so they hold this step's values until the next step (the recorder copies them)."""
        des = self.des
        C, J_dot = (s.C, s.J_b_dot) if self.needs_coriolis else zero_coriolis(s.J_b.shape)
        tau = law.step(s.R, s.p, s.J_b, s.qd, s.M, s.bias, C, J_dot, des.R, des.p, des.V, des.dV,
                       self.f_m, self.fdot, self.params, self.state, self.out)  # fmt: skip
        x_f, x_i = self.state[law.S_XF], self.state[law.S_XI]
        self.tank_f, self.tank_i = 0.5 * x_f * x_f, 0.5 * x_i * x_i
        self.D_law = self.out[law.O_DLAW]
        return tau

    batch_kernel = law.batch_step

    def law_arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return self.params, self.state, self.out

    @classmethod
    def batch_values(cls, S: np.ndarray, O: np.ndarray) -> tuple[np.ndarray, ...]:
        return setpoint_tank_channels(S, O, law)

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

    def record(self) -> dict:
        return super().record() | {
            "options": {
                f.name: getattr(self.options, f.name) for f in dataclasses.fields(self.options)
            }
        }


def law_parameters(
    g: GUFICConfig, o: GUFICOptions, F_d: np.ndarray, dt: float, d_null: float = NULL_DAMPING
) -> np.ndarray:
    """The step's parameter array (gufic_bench.controllers.gufic_law, ``P_*``) from the gains,
    the options and the null-space damping ``d_null`` of a redundant arm."""
    P = np.zeros(law.N_PARAMS)
    P[law.P_KP : law.P_KP + 3] = g.K_p
    P[law.P_KR : law.P_KR + 3] = g.K_R
    P[law.P_KD : law.P_KD + 6] = g.K_d
    P[law.P_FIELD] = g.zeta if o.field_sign == "descent" else -g.zeta
    P[law.P_FKP], P[law.P_FKD], P[law.P_FKI] = g.force_kp, g.force_kd, g.force_ki
    for at, t in ((law.P_TF, g.force_tank), (law.P_TI, g.impedance_tank)):
        P[at : at + 3] = (t.lower, t.margin, t.upper)
    P[law.P_DT] = dt
    P[law.P_FD : law.P_FD + 6] = F_d
    P[law.P_GATE], P[law.P_CLAMP] = o.integral_gate_width_n, o.integral_clamp
    P[law.P_SHAPE_P], P[law.P_SHAPE_R] = o.shaping_translation_m, o.shaping_rotation
    P[law.P_CAP], P[law.P_CAP_REPL] = o.dissipation_cap_w, o.dissipation_replacement_w
    P[law.P_ON_MEAS] = o.p_on_measurement
    P[law.P_SHAPING] = o.direction_shaping
    P[law.P_EXACT] = o.torque_bias == "exact_coriolis"
    P[law.P_SCALE_RATE] = o.scale_rate
    P[law.P_TRANSPORT] = o.transport_desired_wrench
    P[law.P_BY_ENERGY] = o.tank_integration == "energy"
    P[law.P_DNULL] = d_null
    return P
