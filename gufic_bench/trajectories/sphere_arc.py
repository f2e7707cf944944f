"""An arc about a centre in the world y-z plane: θ(t) = θ0 + θ̇t, p_d = c + r(0, sin θ, cos θ),
R_d = R0·R_y(−θ) (paper Scenario 2: over a sphere; also across a cylinder whose axis is the
world x axis). With R0's y axis along the world x axis the tool stays normal to the surface."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from gufic_bench.base.schema import Reader
from gufic_bench.maths.se3 import rot_y
from gufic_bench.trajectories.base import DesiredState, Trajectory, body_twists, tool_orientation


@dataclass(frozen=True, eq=False)
class SphereArcTrajectory(Trajectory):
    kind = "sphere_arc"

    center: np.ndarray
    radius: float
    theta0: float
    theta_rate: float
    R0: np.ndarray

    @classmethod
    def read(cls, r: Reader) -> SphereArcTrajectory:
        return cls(
            center=np.array(r.vector("center", 3)),
            radius=r.number("radius", positive=True),
            theta0=math.radians(r.number("theta0_deg")),
            theta_rate=math.radians(r.number("theta_rate_deg_per_s")),
            R0=tool_orientation(r),
        )

    @classmethod
    def example(cls) -> SphereArcTrajectory:
        return cls(
            np.array([0.4, 0.0, -0.1]),
            0.304,
            -math.pi / 4,
            math.pi / 20,
            np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]]),
        )

    def __call__(self, t: float) -> DesiredState:
        th, thd, r = self.theta0 + self.theta_rate * t, self.theta_rate, self.radius
        c, s = math.cos(th), math.sin(th)
        c0, c1, c2 = self.center.tolist()
        p = np.array((c0, c1 + r * s, c2 + r * c))
        pd = np.array((0.0, r * thd * c, -r * thd * s))
        pdd = np.array((0.0, -r * thd * thd * s, -r * thd * thd * c))
        R = self.R0.dot(rot_y(-th))
        # R_d = R0 R_y(−θ)  =>  R_dᵀṘ_d = (−θ̇ e_y)^, constant
        V, dV = np.empty(6), np.empty(6)
        body_twists(R, pd, pdd, np.array((0.0, -thd, 0.0)), V, dV)
        return DesiredState(p, R, V, dV)
