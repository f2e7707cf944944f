"""Unified force-impedance control (UFIC), the Cartesian predecessor GUFIC claims to improve on.

Sources: S. Haddadin and E. Shahriari, "Unified force-impedance control", The International
Journal of Robotics Research 43(13), 2024 (doi 10.1177/02783649241249194), which builds on
C. Schindlbeck and S. Haddadin, "Unified passivity-based Cartesian force/impedance control for
rigid and flexible joint robots via task-energy tanks", ICRA 2015 (doi 10.1109/ICRA.2015.7139036),
and GUFIC's own account of UFIC (Seo et al., IFAC 2026, Sec. I and III). docs/ufic.md lists
which detail comes from which source and every choice made where none could be recovered.

The law, one step (world frame W, the TCP's pose g = (p, R), V^b = J_b q̇):

1. the nominal desired motion x_d(t) in W: ṗ_d = R_d v_d^b, ω_d = R_d ω_d^b, and its
   acceleration p̈_d = R_d(v̇_d^b + ω_d^b × v_d^b), ω̇_d = R_d ω̇_d^b;
2. pose error against the *modified* trajectory x_d' = (p_d', R_d'), as two independent vectors
   in W: e_p = p − p_d', e_o = log(R R_d'ᵀ)^∨; velocity error ė = (ṗ − ṗ_d', ω − ω_d');
3. force PID, direction shaping and force tank: GUFIC's (the same code,
   :mod:`gufic_bench.controllers.force_loop`), the shaping fed with the pose error to x_d' in the
   TCP frame (UFIC's contact-loss stabilisation compares the pose with the impedance set-point);
4. impedance tank on the port (ẋ_d, −(F_f' + F_e)) with the nominal ẋ_d; the modified velocity
   ẋ_d' = k ẋ_d, k = γ_i + α_i(1 − γ_i), and acceleration ẍ_d' = k ẍ_d (k̇ ẋ_d dropped: k jumps
   when γ_i switches, so its derivative is not available to a causal controller);
5. Cartesian impedance F_W = Λ ẍ_d' − K e − D ė with K = diag(K_p, K_R), D = diag(K_d) in W
   (or in the frame of R_d', option ``stiffness_frame``), τ = J_bᵀ(M̃ a + F_f' + F_W^b) + C q̇ + g
   with a and F_W^b the W quantities in the TCP frame (Λ ẍ_d' = M̃ a for the world Jacobian);
6. x_d' integrated: p_d' ← p_d' + dt ṗ_d', R_d' ← exp(dt ω̂_d') R_d', from x_d'(0) = x_d(0);
7. tanks stepped as GUFIC's.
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
from gufic_bench.controllers import ufic_law as law
from gufic_bench.controllers.base import Channel, PresetOptions, read_options
from gufic_bench.controllers.compiled import CompiledController, Field
from gufic_bench.controllers.force_loop import FORCE_LOOP_PARAMETERS, TANK_STATE
from gufic_bench.maths.filters import PAPER_FILTER
from gufic_bench.maths.linalg import NULL_DAMPING
from gufic_bench.maths.passivity import kinetic_error_energy, reference_power
from gufic_bench.maths.se3 import log_so3_rows
from gufic_bench.maths.tanks import TankSpec, read_tank, tank_failure
from gufic_bench.seam.backend import RobotState


@dataclass(frozen=True)
class UFICOptions:
    """The force-loop options GUFIC has too (gufic_bench.controllers.gufic_options), and where
    the Cartesian stiffness lives."""

    p_on_measurement: bool = True
    integral_gate_width_n: float = 5.0
    integral_clamp: float = 50.0
    direction_shaping: bool = True
    shaping_translation_m: float = 0.03
    shaping_rotation: float = 0.05
    dissipation_cap_w: float = 10.0
    dissipation_replacement_w: float = 0.1
    tank_integration: str = "state"
    #: "world": K and D act on the error vectors in the robot base frame, as a Cartesian law
    #: does; "desired": K is expressed in the frame of R_d' (R_d' K R_d'ᵀ), as GUFIC's is.
    stiffness_frame: str = "world"


CHOICES = {"tank_integration": ("state", "energy"), "stiffness_frame": ("world", "desired")}
#: "published": the force loop as GUFIC's published preset runs it; "paper": the PID on the
#: error with neither gate nor clamp, no dissipation cap, the contact-loss shaping that is
#: part of UFIC itself, and GUFIC's paper's F/T filter (the same sensor for all three laws).
PRESETS = {
    "published": UFICOptions(),
    "paper": UFICOptions(
        p_on_measurement=False, integral_gate_width_n=0.0, integral_clamp=0.0, dissipation_cap_w=0.0
    ),
}


@dataclass(frozen=True)
class UFICConfig:
    """K_p, K_R (diagonals), K_d (6-diagonal), the force PID and the two tanks."""

    K_p: tuple[float, float, float]
    K_R: tuple[float, float, float]
    K_d: tuple[float, ...]
    force_kp: float
    force_kd: float
    force_ki: float
    force_tank: TankSpec
    impedance_tank: TankSpec
    options: Mapping[str, Any] = field(default_factory=lambda: MappingProxyType({}))


class UFIC(PresetOptions, CompiledController):
    """UFIC with Cartesian (world-frame) errors and an integrated modified trajectory."""

    name = "ufic"
    presets = tuple(PRESETS)
    option_presets = MappingProxyType(PRESETS)
    claims_passivity = True
    null_damping = NULL_DAMPING  # D_null of a redundant arm (gufic_bench.maths.linalg.task_torque)
    channels = (
        Channel(
            "p_set",
            (3,),
            "m",
            "the modified trajectory x_d' (position)",
            ("pset_x", "pset_y", "pset_z"),
        ),
        Channel("R_set", (3, 3), "", "the modified trajectory x_d' (rotation, row-major)"),
        Channel(
            "V_ref", (6,), "m/s, rad/s", "ẋ_d' in the TCP frame, the twist the damping acts on"
        ),
        Channel("tank_f", (), "J", "force tank energy", kind="tank"),
        Channel("tank_i", (), "J", "impedance tank energy", kind="tank"),
        Channel("D_law", (), "W", "the power the law's energy account dissipates (audit)"),
    )
    preset_filters = MappingProxyType({"paper": PAPER_FILTER})
    #: The step's parameters (gufic_bench.controllers.ufic_law.step), from the gains and the
    #: options by :meth:`parameter_values`.
    parameters = (
        Field("K", 6, description="(K_p, K_R), the Cartesian stiffness"),
        Field("D", 6, description="K_d, the Cartesian damping"),
        *FORCE_LOOP_PARAMETERS,
        Field("by_energy"), Field("desired_frame"),
        Field("D_null", description="null-space damping of a redundant arm"),
    )  # fmt: skip
    #: The law's state: the tank states, the PID integral, the modified trajectory x_d'.
    state = TANK_STATE
    step = law.step

    @classmethod
    def read_config(cls, r: Reader) -> UFICConfig:
        return UFICConfig(
            K_p=r.vector("K_p", 3, positive=True),  # type: ignore[arg-type]
            K_R=r.vector("K_R", 3, positive=True),  # type: ignore[arg-type]
            K_d=r.vector("K_d", 6, positive=True),
            force_kp=r.number("force_kp", nonneg=True),
            force_kd=r.number("force_kd", nonneg=True),
            force_ki=r.number("force_ki", nonneg=True),
            force_tank=read_tank(r.table("force_tank")),
            impedance_tank=read_tank(r.table("impedance_tank")),
            options=MappingProxyType(read_options(r.table("options", {}), UFICOptions(), CHOICES)),
        )

    def __init__(
        self, task: Task, config: UFICConfig, dt: float, preset: str | None = None
    ) -> None:
        self.gains = g = config
        self.resolve_options(config, preset)
        self.K = np.array([*g.K_p, *g.K_R])
        super().__init__(task, config, dt, preset)
        self.bounds = {
            "tank_f": (g.force_tank.lower, g.force_tank.upper),
            "tank_i": (g.impedance_tank.lower, g.impedance_tank.upper),
        }

    def parameter_values(self) -> dict[str, Any]:
        """The step's parameters from the gains, the options and the null-space damping;
        switches are 1.0 or 0.0."""
        g, o = self.gains, self.options
        return {
            "K": self.K, "D": g.K_d,
            "force_kp": g.force_kp, "force_kd": g.force_kd, "force_ki": g.force_ki,
            "force_tank": (g.force_tank.lower, g.force_tank.margin, g.force_tank.upper),
            "impedance_tank": (g.impedance_tank.lower, g.impedance_tank.margin,
                               g.impedance_tank.upper),
            "gate_width": o.integral_gate_width_n, "clamp": o.integral_clamp,
            "shaping_p": o.shaping_translation_m, "shaping_R": o.shaping_rotation,
            "cap": o.dissipation_cap_w, "cap_replacement": o.dissipation_replacement_w,
            "p_on_measurement": float(o.p_on_measurement), "shaping": float(o.direction_shaping),
            "by_energy": float(o.tank_integration == "energy"),
            "desired_frame": float(o.stiffness_frame == "desired"),
            "D_null": self.null_damping,
        }  # fmt: skip

    def initial_state(self, state: RobotState) -> dict[str, Any]:
        """Full tanks at their initial energy (x = √(2T)), no integral, x_d'(0) = x_d(0)."""
        g = self.gains
        des = self.trajectory(state.t)
        return {"x_f": math.sqrt(2.0 * g.force_tank.initial),
                "x_i": math.sqrt(2.0 * g.impedance_tank.initial),
                "integral": 0.0, "g_p": des.p, "g_R": des.R}  # fmt: skip

    def failure(self, log) -> str | None:
        """A tank below its lower bound fails the run."""
        g = self.gains
        return tank_failure(
            log, (("force", "tank_f", g.force_tank), ("impedance", "tank_i", g.impedance_tank))
        )

    def storage(self, log) -> np.ndarray:
        """½ėᵀΛė + ½e_pᵀK_p e_p + ½e_oᵀK_R e_o + T_f + T_i (world-frame stiffness; the
        rotational term is the potential of −K_R e_o for an isotropic K_R)."""
        c = log.channels
        e_p = log.p - c["p_set"]
        e_o = log_so3_rows(log.R @ np.swapaxes(c["R_set"], 1, 2))  # R R_d'ᵀ of each step
        if self.options.stiffness_frame == "desired":
            e_p = np.einsum("nji,nj->ni", c["R_set"], e_p)
            e_o = np.einsum("nji,nj->ni", c["R_set"], e_o)
        P = 0.5 * (e_p**2) @ self.K[:3] + 0.5 * (e_o**2) @ self.K[3:]
        return (
            kinetic_error_energy(log.J, log.M, log.V - c["V_ref"]) + P + c["tank_f"] + c["tank_i"]
        )

    def unmetered_power(self, log) -> dict[str, np.ndarray]:
        """The reference's work against the true wrench beyond the filtered reading its impedance tank meters, and
        against the engine's damping (gufic_bench.maths.passivity.reference_power)."""
        return reference_power(log, log.f_m)

    def booked_power(self, log) -> np.ndarray:
        """D_law per step, as GUFIC's (gufic_bench/controllers/gufic.py)."""
        return log.channels["D_law"]
