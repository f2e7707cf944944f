"""Desired TCP trajectories g_d(t) with exact first and second derivatives (closed forms).

Each trajectory returns, at time t, the desired pose (p_d, R_d), the desired body twist
V_d^b = (g_d⁻¹ ġ_d)^∨ = (R_dᵀṗ_d, ω_d^b) and its time derivative V̇_d^b. For a body angular
velocity ω^b that is constant (all trajectories here), V̇_d^b = (−ω^b × v^b + R_dᵀp̈_d, 0),
because d/dt(R_dᵀṗ_d) = −ω̂^b R_dᵀṗ_d + R_dᵀp̈_d.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from dataclasses import dataclass, field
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


def _body(R: np.ndarray, pd: np.ndarray, pdd: np.ndarray, w: np.ndarray) -> tuple:
    Rt = R.T
    v = Rt @ pd
    dv = np.cross(-w, v) + Rt @ pdd
    return np.concatenate((v, w)), np.concatenate((dv, np.zeros(3)))


@dataclass(frozen=True, eq=False)
class CircleTrajectory(Trajectory):
    """Paper Scenario 1: p_d = c + r(cos ωt, sin ωt, 0), R_d = R0."""

    center: np.ndarray
    radius: float
    omega: float
    R0: np.ndarray
    _w: np.ndarray = field(default_factory=lambda: np.zeros(3), repr=False)

    def __call__(self, t: float) -> DesiredState:
        r, om = self.radius, self.omega
        c, s = math.cos(om * t), math.sin(om * t)
        p = self.center + np.array((r * c, r * s, 0.0))
        pd = np.array((-r * om * s, r * om * c, 0.0))
        pdd = np.array((-r * om * om * c, -r * om * om * s, 0.0))
        V, dV = _body(self.R0, pd, pdd, self._w)
        return DesiredState(p, self.R0, V, dV)

    def to_record(self) -> dict:
        d = super().to_record()
        d.pop("_w")
        return d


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
        p = self.center + np.array((0.0, r * s, r * c))
        pd = np.array((0.0, r * thd * c, -r * thd * s))
        pdd = np.array((0.0, -r * thd * thd * s, -r * thd * thd * c))
        R = self.R0 @ rot_y(-th)
        # R_d = R0 R_y(−θ)  =>  R_dᵀṘ_d = (−θ̇ e_y)^
        w = np.array((0.0, -thd, 0.0))
        V, dV = _body(R, pd, pdd, w)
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
