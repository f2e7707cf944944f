"""The F/T low-pass filter (docs/model-reference.md, "Gains, tanks and filter").

A second-order low-pass, ÿ + 2ζω ẏ + ω² y = ω² u, applied to each of the six wrench components
and discretised exactly for a zero-order-hold input at dt: x_{k+1} = Φ x_k + Γ u_k with
x = (y, ẏ), Φ = e^{A dt}, Γ = ∫₀^dt e^{As} ds B. Critically damped (ζ = 1, the published
filter) in closed form,

    Φ = e^{−ωh} [[1 + ωh, h], [−ω²h, 1 − ωh]],   Γ = (1 − e^{−ωh}(1 + ωh), ω²h e^{−ωh}),

any other ζ through the matrix exponential of the augmented system [[A, B], [0, 0]].

The controller reads (y, ẏ) from before this step's update: one step of delay, and ẏ is the
force derivative it uses.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from gufic_bench.maths.jit import jit


@dataclass(frozen=True)
class FilterSpec:
    """A second-order low-pass: natural frequency ω_n (rad/s) and damping ratio ζ."""

    natural_frequency: float
    damping_ratio: float = 1.0

    @classmethod
    def from_cutoff(cls, cutoff_hz: float, damping_ratio: float) -> FilterSpec:
        """The filter of damping ratio ζ whose gain is −3 dB at ``cutoff_hz``."""
        return cls(2.0 * math.pi * cutoff_hz / _cutoff_ratio(damping_ratio), damping_ratio)

    @property
    def cutoff_hz(self) -> float:
        """The −3 dB frequency (Hz): |H(jΩ)|² = ½ at Ω = ω_n r, r² = 1 − 2ζ² + √((1 − 2ζ²)² + 1)."""
        return self.natural_frequency * _cutoff_ratio(self.damping_ratio) / (2.0 * math.pi)


def _cutoff_ratio(zeta: float) -> float:
    a = 1.0 - 2.0 * zeta * zeta
    return math.sqrt(a + math.sqrt(a * a + 1.0))


#: The paper's F/T filter (Sec. IV: "a 2nd-order low-pass filter with a cutoff frequency of
#: 5 Hz"), read as the Butterworth design: ζ = 1/√2, −3 dB at 5 Hz, so ω_n = 2π·5 rad/s.
PAPER_FILTER = FilterSpec.from_cutoff(5.0, 1.0 / math.sqrt(2.0))


def zoh(spec: FilterSpec, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """(Φ, Γ) of the exact zero-order-hold discretisation at ``dt``."""
    w, z, h = spec.natural_frequency, spec.damping_ratio, dt
    if z == 1.0:
        e = math.exp(-w * h)
        phi = np.array(((e * (1.0 + w * h), e * h), (-e * w * w * h, e * (1.0 - w * h))))
        gamma = np.array(((1.0 - e * (1.0 + w * h),), (w * w * h * e,)))
        return phi, gamma
    from scipy.linalg import expm

    aug = np.zeros((3, 3))
    aug[:2, :2] = ((0.0, 1.0), (-w * w, -2.0 * z * w))
    aug[1, 2] = w * w
    E = expm(aug * h)
    return E[:2, :2].copy(), E[:2, 2:].copy()


class WrenchFilter:
    """A second-order low-pass on a 6-vector, exact ZOH discretisation."""

    def __init__(self, spec: FilterSpec | float, dt: float, n: int = 6) -> None:
        if not isinstance(spec, FilterSpec):
            spec = FilterSpec(float(spec))
        if spec.natural_frequency <= 0 or spec.damping_ratio <= 0 or dt <= 0:
            raise ValueError("natural_frequency, damping_ratio and dt must be positive")
        self.spec = spec
        self.phi, self.gamma = zoh(spec, dt)
        #: The filtered wrench and its time derivative (new arrays each step: views handed
        #: out before stay valid).
        self.y, self.yd = np.zeros(n), np.zeros(n)

    def reset(self, y0: np.ndarray | None = None) -> None:
        """Zero the state (or start at rest at ``y0``)."""
        self.y = np.zeros_like(self.y) if y0 is None else np.array(y0, dtype=float)
        self.yd = np.zeros_like(self.yd)

    def update(self, u: np.ndarray) -> None:
        """Advance one step with input ``u`` held over the step."""
        self.y, self.yd = zoh_step(self.phi, self.gamma, self.y, self.yd, u)


@jit
def zoh_step(
    phi: np.ndarray, gamma: np.ndarray, y: np.ndarray, yd: np.ndarray, u: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """(y, ẏ)_{k+1} = Φ (y, ẏ)_k + Γ u_k per component, as new arrays."""
    y1, yd1 = np.empty_like(y), np.empty_like(yd)
    for j in range(y.shape[0]):
        y1[j] = phi[0, 0] * y[j] + phi[0, 1] * yd[j] + gamma[0, 0] * u[j]
        yd1[j] = phi[1, 0] * y[j] + phi[1, 1] * yd[j] + gamma[1, 0] * u[j]
    return y1, yd1


@jit
def zoh_batch(
    phi: np.ndarray,
    gamma: np.ndarray,
    y: np.ndarray,
    yd: np.ndarray,
    u: np.ndarray,
    ids: np.ndarray,
) -> None:
    """:func:`zoh_step` in place for each world i in ``ids`` of stacked filters (Φ (N, 2, 2),
    Γ (N, 2, 1), y, ẏ, u (N, 6))."""
    for i in ids:
        P, G = phi[i], gamma[i]
        for j in range(y.shape[1]):
            a, b = y[i, j], yd[i, j]
            y[i, j] = P[0, 0] * a + P[0, 1] * b + G[0, 0] * u[i, j]
            yd[i, j] = P[1, 0] * a + P[1, 1] * b + G[1, 0] * u[i, j]
