"""An SE(3) value object that reads like the maths, for code outside the control loop.

``SE3(R, p)`` is the pose g = (p, R); ``g @ h`` composes, ``g.inverse()`` inverts,
``g.between(h)`` is g⁻¹h, ``SE3.exp(V)`` and ``g.log()`` map to and from the Lie algebra (twist
V = (v, ω)), ``g.apply(x)`` moves points. The control
loop uses the scalar closed forms of :mod:`gufic_bench.maths.se3` instead (numpy's per-call cost
dominates on 3-vectors); both are tested against each other.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gufic_bench.maths import se3


@dataclass(frozen=True, eq=False)
class SE3:
    R: np.ndarray
    p: np.ndarray

    @classmethod
    def exp(cls, V: np.ndarray) -> SE3:
        """exp(V̂) for a twist V = (v, ω)."""
        return cls(*se3.exp_se3(np.asarray(V, dtype=float)))

    def __matmul__(self, other: SE3) -> SE3:
        """g h = (R_g R_h, R_g p_h + p_g)."""
        return SE3(self.R @ other.R, self.R @ other.p + self.p)

    def inverse(self) -> SE3:
        """g⁻¹ = (Rᵀ, −Rᵀp)."""
        return SE3(self.R.T, -(self.R.T @ self.p))

    def between(self, other: SE3) -> SE3:
        """g⁻¹h = (RᵀR_h, Rᵀ(p_h − p)) in one step (paper eq. 3: g_ed = g⁻¹g_d)."""
        return SE3(*se3.relative(self.R, self.p, other.R, other.p))

    def log(self) -> np.ndarray:
        """The twist V with exp(V̂) = g (rotations below π)."""
        return se3.log_se3(self.R, self.p)

    def apply(self, x: np.ndarray) -> np.ndarray:
        """R x + p for a point (3,) or points (n, 3)."""
        x = np.asarray(x, dtype=float)
        return x @ self.R.T + self.p
