"""A straight line in any direction: p_d = p0 + v t, R_d = R0 (v = 0 regulates to a fixed pose)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gufic_bench.base.schema import Reader
from gufic_bench.trajectories.base import DesiredState, Trajectory, tool_orientation


@dataclass(frozen=True, eq=False)
class LineTrajectory(Trajectory):
    kind = "line"

    p0: np.ndarray
    velocity: np.ndarray
    R0: np.ndarray

    @classmethod
    def read(cls, r: Reader) -> LineTrajectory:
        return cls(
            p0=np.array(r.vector("p0", 3)),
            velocity=np.array(r.vector("velocity", 3)),
            R0=tool_orientation(r),
        )

    @classmethod
    def example(cls) -> LineTrajectory:
        return cls(
            np.array([0.5, 0.0, 0.125]),
            np.array([0.01, 0.05, -0.02]),
            np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]]),
        )

    def __call__(self, t: float) -> DesiredState:
        p = self.p0 + self.velocity * t
        V = np.concatenate((self.R0.T @ self.velocity, np.zeros(3)))
        return DesiredState(p, self.R0, V, np.zeros(6))
