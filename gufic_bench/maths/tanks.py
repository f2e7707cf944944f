"""Energy tanks of GUFIC and UFIC (paper eq. 8-12).

A tank stores T = ½x² (x its state); the same functions serve the force-tracking port (V^b, F_f)
and the impedance port (V_d, −(F_f' + F_e)): the paper's switching variables α, β, the two
``*_port`` functions with the port-specific logic (γ, the scaling of the command, the tank's
energy rate Ṫ = x ẋ), and one explicit step of the state. Compiled with the laws
(:mod:`gufic_bench.maths.jit`); :class:`EnergyTank` wraps them for Python callers.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from gufic_bench.base.schema import Reader
from gufic_bench.maths.jit import jit


class Logged(Protocol):
    """What :func:`tank_failure` reads of a run's log (a :class:`~gufic_bench.seam.runlog.RunLog`)."""

    channels: Mapping[str, np.ndarray]


@dataclass(frozen=True)
class TankSpec:
    """Energy tank (paper eq. 8-9, 11-12): initial energy, lower bound, smoothing margin δ, upper
    bound (J)."""

    initial: float
    lower: float
    margin: float
    upper: float

    def make(self, integration: str = "state") -> EnergyTank:
        return EnergyTank(self.initial, self.lower, self.margin, self.upper, integration)


def read_tank(r: Reader) -> TankSpec:
    """A ``[...tank]`` table: ``initial, lower, margin, upper`` (J)."""
    spec = TankSpec(
        initial=r.number("initial", positive=True),
        lower=r.number("lower", positive=True),
        margin=r.number("margin", positive=True),
        upper=r.number("upper", positive=True),
    )
    if not spec.lower + spec.margin <= spec.upper:
        raise r.fail("upper", "upper >= lower + margin", spec.upper)
    if not spec.lower < spec.initial <= spec.upper:
        raise r.fail("initial", "lower < initial <= upper", spec.initial)
    r.done()
    return spec


def tank_failure(log: Logged, tanks: tuple[tuple[str, str, TankSpec], ...]) -> str | None:
    """The failure check of a controller with tanks: (label, channel, spec) per tank; the
    first tank whose logged minimum fell below its lower bound, as a reason."""
    for label, channel, spec in tanks:
        x = log.channels[channel]
        tmin = float(np.min(x)) if np.isfinite(x).any() else math.nan
        if tmin < spec.lower:
            return f"{label} tank fell to {tmin:.4g} J, below its lower bound {spec.lower} J"
    return None


@jit
def alpha(T: float, lower: float, margin: float) -> float:
    """α: 1 above T_l + δ, ½(1 − cos(π(T − T_l)/δ)) inside the margin, 0 below T_l."""
    if T >= lower + margin:
        return 1.0
    if T >= lower:
        return 0.5 * (1.0 - math.cos(math.pi * (T - lower) / margin))
    return 0.0


@jit
def alpha_slope(T: float, lower: float, margin: float) -> float:
    """dα/dT: (π/2δ) sin(π(T − T_l)/δ) inside the margin, 0 outside."""
    if lower <= T < lower + margin:
        return 0.5 * math.pi / margin * math.sin(math.pi * (T - lower) / margin)
    return 0.0


@jit
def beta(T: float, upper: float) -> float:
    """β: 1 while T ≤ T^u (the tank may fill), else 0."""
    return 1.0 if T <= upper else 0.0


@jit
def force_port(
    T: float, lower: float, margin: float, upper: float, power: float
) -> tuple[float, float, float, float, float]:
    """Force-tracking tank (paper eq. 9-10) at energy T for the port power P = (V^b)ᵀF_f:
    (scale, Ṫ_f, γ_f, α_f, β_f) with γ_f = 1 when P < 0 (the force command dissipates: it fills
    the tank), else 0; F_f' = (γ_f + α_f(1 − γ_f)) F_f; Ṫ_f = x ẋ = −β_f γ_f P + α_f(γ_f − 1) P."""
    g = 1.0 if power < 0.0 else 0.0
    a, b = alpha(T, lower, margin), beta(T, upper)
    return g + a * (1.0 - g), -b * g * power + a * (g - 1.0) * power, g, a, b


@jit
def impedance_port(
    T: float, lower: float, margin: float, upper: float, power: float, dissipation: float
) -> tuple[float, float, float, float, float]:
    """Impedance tank (paper eq. 12-13) at energy T for P = V_dᵀ(F_f' + F_e) and the damping
    power D = e_V'ᵀK_d e_V' ≥ 0: (scale, Ṫ_i, γ_i, α_i, β_i) with γ_i = 1 when P > 0,
    scale γ_i + α_i(1 − γ_i) and Ṫ_i = β_i(γ_i P + D) + α_i(1 − γ_i) P."""
    g = 1.0 if power > 0.0 else 0.0
    a, b = alpha(T, lower, margin), beta(T, upper)
    return g + a * (1.0 - g), b * (g * power + dissipation) + a * (1.0 - g) * power, g, a, b


@jit
def step_state(x: float, rate: float, dt: float, by_energy: bool) -> float:
    """The tank state after one step at energy rate Ṫ: explicit Euler on x (published; the
    paper's eq. 9 and 12 are written for ẋ = Ṫ/x), or on the energy T = ½x²."""
    if by_energy:
        return math.sqrt(max(2.0 * (0.5 * x * x + rate * dt), 1e-300))
    return x + (rate / x) * dt


class EnergyTank:
    """Energy tank T = ½x² with bounds T_l (lower), T_l + δ (smoothing margin) and T^u (upper),
    for Python callers (the compiled laws keep x in their state array and call the functions
    above)."""

    def __init__(
        self, initial: float, lower: float, margin: float, upper: float, integration: str = "state"
    ) -> None:
        if not 0 < lower < lower + margin <= upper or not 0 < initial:
            raise ValueError("tank needs 0 < lower < lower + margin <= upper and initial > 0")
        if integration not in ("state", "energy"):
            raise ValueError("integration must be 'state' or 'energy'")
        self.lower, self.margin, self.upper = lower, margin, upper
        self.integration = integration
        self.x = math.sqrt(2.0 * initial)

    @property
    def energy(self) -> float:
        """T = ½x²."""
        return 0.5 * self.x * self.x

    def alpha(self) -> float:
        return alpha(self.energy, self.lower, self.margin)

    def alpha_slope(self) -> float:
        return alpha_slope(self.energy, self.lower, self.margin)

    def beta(self) -> float:
        return beta(self.energy, self.upper)

    def integrate(self, energy_rate: float, dt: float) -> None:
        """Advance one step given Ṫ (:func:`step_state`)."""
        self.x = step_state(self.x, energy_rate, dt, self.integration == "energy")
