"""A circle: p_d = c + r·P·(cos φ(t), sin φ(t), 0), φ(t) = ωt + φ0, R_d = R0 (paper Scenario 1).

``phase_deg`` is φ0; the plane of the circle is the x-y plane of the frame P
(``plane_rotation_zyx_deg`` or ``plane_R``; default: the world's x-y plane). So a task turned
by an angle a about the world z axis is the same circle with φ0 + a, exactly.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from gufic_bench.base.schema import Reader
from gufic_bench.maths.jit import jit
from gufic_bench.maths.se3 import rotation_zyx_deg
from gufic_bench.trajectories.base import (
    DesiredState,
    Trajectory,
    body_twists,
    read_orientation,
    tool_orientation,
)


@dataclass(frozen=True, eq=False)
class CircleTrajectory(Trajectory):
    kind = "circle"

    center: np.ndarray
    radius: float
    omega: float
    R0: np.ndarray
    phase: float = 0.0
    #: Rotation of the circle's plane (None: the world x-y plane).
    plane: np.ndarray | None = None

    @classmethod
    def read(cls, r: Reader) -> CircleTrajectory:
        return cls(
            center=np.array(r.vector("center", 3)),
            radius=r.number("radius", positive=True),
            omega=r.number("omega"),
            R0=tool_orientation(r),
            phase=math.radians(r.number("phase_deg", 0.0)),
            plane=read_orientation(r, "plane_R", "plane_rotation_zyx_deg"),
        )

    @classmethod
    def example(cls) -> CircleTrajectory:
        """A circle in a tilted plane, started at a phase: every term of the general form."""
        return cls(np.array([0.5, 0.0, 0.125]), 0.1, 1.0, np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]]), phase=0.7,
                   plane=rotation_zyx_deg(20.0, -15.0, 10.0))  # fmt: skip

    def __call__(self, t: float) -> DesiredState:
        p, V, dV = np.empty(3), np.empty(6), np.empty(6)
        plane = _NO_PLANE if self.plane is None else self.plane
        circle_at(self.center, self.radius, self.omega, self.phase, plane, self.plane is not None,
                  self.R0, t, p, V, dV)  # fmt: skip
        return DesiredState(p, self.R0, V, dV)

    @classmethod
    def batch(cls, trajectories):
        """Circles at once: their parameters stacked, :func:`circle_at` looped compiled."""
        _, args = cls.batch_kernel(trajectories)

        def fill(t, ids, R, p, V, dV) -> None:
            circles_fill(args, t, ids, R, p, V, dV)

        return fill

    @classmethod
    def batch_kernel(cls, trajectories):
        """(:func:`circles_fill`, the circles' parameters stacked)."""
        T = list(trajectories)
        center = np.array([c.center for c in T], dtype=float)
        r, om, phase = (np.array([getattr(c, k) for c in T], dtype=float)
                        for k in ("radius", "omega", "phase"))  # fmt: skip
        plane = np.array([_NO_PLANE if c.plane is None else c.plane for c in T], dtype=float)
        has_plane = np.array([c.plane is not None for c in T])
        R0 = np.array([c.R0 for c in T], dtype=float)
        return circles_fill, (center, r, om, phase, plane, has_plane, R0)


_NO_PLANE = np.eye(3)
_ZERO3 = np.zeros(3)


@jit
def circle_at(center, r, om, phase, plane, has_plane, R0, t, p, V, dV) -> None:
    """p_d(t), V_d^b(t), V̇_d^b(t) of one circle into ``p``, ``V``, ``dV`` (R_d = R0)."""
    a = om * t + phase
    c, s = math.cos(a), math.sin(a)
    pd, pdd = np.empty(3), np.empty(3)
    if not has_plane:
        p[0], p[1], p[2] = center[0] + r * c, center[1] + r * s, center[2]
        pd[0], pd[1], pd[2] = -r * om * s, r * om * c, 0.0
        pdd[0], pdd[1], pdd[2] = -r * om * om * c, -r * om * om * s, 0.0
    else:
        x, y = r * c, r * s
        xd, yd = -r * om * s, r * om * c
        xdd, ydd = -r * om * om * c, -r * om * om * s
        for i in range(3):
            P0, P1, P2 = plane[i, 0], plane[i, 1], plane[i, 2]
            p[i] = center[i] + (P0 * x + P1 * y + P2 * 0.0)
            pd[i] = P0 * xd + P1 * yd + P2 * 0.0
            pdd[i] = P0 * xdd + P1 * ydd + P2 * 0.0
    body_twists(R0, pd, pdd, _ZERO3, V, dV)


@jit
def circles_at(center, r, om, phase, plane, has_plane, R0, t, ids, R, p, V, dV) -> None:
    """:func:`circle_at` for each circle i in ``ids`` at t[i], into row i (R[i] = R0[i])."""
    for i in ids:
        R[i] = R0[i]
        circle_at(center[i], r[i], om[i], phase[i], plane[i], has_plane[i], R0[i], t[i], p[i],
                  V[i], dV[i])  # fmt: skip


@jit
def circles_fill(args, t, ids, R, p, V, dV) -> None:
    """:func:`circles_at` with the stacked parameters in one tuple (Trajectory.batch_kernel)."""
    center, r, om, phase, plane, has_plane, R0 = args
    circles_at(center, r, om, phase, plane, has_plane, R0, t, ids, R, p, V, dV)
