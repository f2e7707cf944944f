"""Desired TCP trajectories g_d(t) with exact first and second derivatives (closed forms).

Each trajectory returns, at time t, the desired pose (p_d, R_d), the desired body twist
V_d^b = (g_d⁻¹ ġ_d)^∨ = (R_dᵀṗ_d, ω_d^b) and its time derivative V̇_d^b. For a body angular
velocity ω^b that is constant (all trajectories here), V̇_d^b = (−ω^b × v^b + R_dᵀp̈_d, 0),
because d/dt(R_dᵀṗ_d) = −ω̂^b R_dᵀṗ_d + R_dᵀp̈_d.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from gufic_bench.se3 import rot_y


class DesiredState(NamedTuple):
    """g_d(t) = (p, R), V_d^b(t) and V̇_d^b(t)."""

    p: np.ndarray
    R: np.ndarray
    V: np.ndarray
    dV: np.ndarray


class Trajectory(ABC):
    """A desired TCP trajectory."""

    @abstractmethod
    def __call__(self, t: float) -> DesiredState:
        """g_d(t), V_d^b(t), V̇_d^b(t)."""

    def to_record(self) -> dict:
        """Plain-data description for result manifests."""
        out = {"kind": type(self).__name__}
        for k, v in self.__dict__.items():
            out[k] = v.tolist() if isinstance(v, np.ndarray) else v
        return out


def _body(R: list[list[float]], pd: list[float], pdd: list[float], w: list[float]) -> tuple:
    """(V_d^b, V̇_d^b) from world-frame ṗ_d, p̈_d and a constant body rate ω^b = w.

    ``R`` is R_d as nested lists: scalar arithmetic beats numpy's call overhead on 3-vectors.
    """
    (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = R
    v0 = r00 * pd[0] + r10 * pd[1] + r20 * pd[2]  # Rᵀṗ_d
    v1 = r01 * pd[0] + r11 * pd[1] + r21 * pd[2]
    v2 = r02 * pd[0] + r12 * pd[1] + r22 * pd[2]
    u0 = r00 * pdd[0] + r10 * pdd[1] + r20 * pdd[2]  # Rᵀp̈_d
    u1 = r01 * pdd[0] + r11 * pdd[1] + r21 * pdd[2]
    u2 = r02 * pdd[0] + r12 * pdd[1] + r22 * pdd[2]
    x, y, z = w
    V = np.array((v0, v1, v2, x, y, z))
    dV = np.array(
        (u0 - (y * v2 - z * v1), u1 - (z * v0 - x * v2), u2 - (x * v1 - y * v0), 0.0, 0.0, 0.0)
    )
    return V, dV


@dataclass(frozen=True, eq=False)
class CircleTrajectory(Trajectory):
    """Paper Scenario 1: p_d = c + r(cos ωt, sin ωt, 0), R_d = R0."""

    center: np.ndarray
    radius: float
    omega: float
    R0: np.ndarray

    def __call__(self, t: float) -> DesiredState:
        r, om = self.radius, self.omega
        c, s = math.cos(om * t), math.sin(om * t)
        c0, c1, c2 = self.center.tolist()
        p = np.array((c0 + r * c, c1 + r * s, c2))
        pd = [-r * om * s, r * om * c, 0.0]
        pdd = [-r * om * om * c, -r * om * om * s, 0.0]
        V, dV = _body(self.R0.tolist(), pd, pdd, [0.0, 0.0, 0.0])
        return DesiredState(p, self.R0, V, dV)


@dataclass(frozen=True, eq=False)
class SphereArcTrajectory(Trajectory):
    """Paper Scenario 2: θ(t) = θ0 + θ̇ t, p_d = c + r(0, sin θ, cos θ), R_d = R0·R_y(−θ)."""

    center: np.ndarray
    radius: float
    theta0: float
    theta_rate: float
    R0: np.ndarray

    def __call__(self, t: float) -> DesiredState:
        th, thd, r = self.theta0 + self.theta_rate * t, self.theta_rate, self.radius
        c, s = math.cos(th), math.sin(th)
        c0, c1, c2 = self.center.tolist()
        p = np.array((c0, c1 + r * s, c2 + r * c))
        pd = [0.0, r * thd * c, -r * thd * s]
        pdd = [0.0, -r * thd * thd * s, -r * thd * thd * c]
        R = self.R0.dot(rot_y(-th))
        # R_d = R0 R_y(−θ)  =>  R_dᵀṘ_d = (−θ̇ e_y)^, constant
        V, dV = _body(R.tolist(), pd, pdd, [0.0, -thd, 0.0])
        return DesiredState(p, R, V, dV)


@dataclass(frozen=True, eq=False)
class LineTrajectory(Trajectory):
    """p_d = p0 + v t, R_d = R0 (v = 0 gives regulation to a fixed pose)."""

    p0: np.ndarray
    velocity: np.ndarray
    R0: np.ndarray

    def __call__(self, t: float) -> DesiredState:
        p = self.p0 + self.velocity * t
        V = np.concatenate((self.R0.T @ self.velocity, np.zeros(3)))
        return DesiredState(p, self.R0, V, np.zeros(6))
