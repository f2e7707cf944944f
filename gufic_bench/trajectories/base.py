"""What every trajectory kind shares: g_d(t) with exact first and second derivatives.

Each kind returns, at time t, the desired TCP pose (p_d, R_d), the desired body twist
V_d^b = (g_d⁻¹ ġ_d)^∨ = (R_dᵀṗ_d, ω_d^b) and its time derivative V̇_d^b. For a body angular
velocity ω^b that is constant (every kind here), V̇_d^b = (−ω^b × v^b + R_dᵀp̈_d, 0), because
d/dt(R_dᵀṗ_d) = −ω̂^b R_dᵀṗ_d + R_dᵀp̈_d.

A kind is one module under ``gufic_bench/trajectories/`` registered under the entry-point group
``gufic_bench.trajectories``; it reads its own keys from the ``[trajectory]`` table.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable, Sequence
from typing import Any, ClassVar, NamedTuple

import numpy as np

from gufic_bench.base.schema import Reader
from gufic_bench.maths.jit import jit
from gufic_bench.maths.se3 import rotation_zyx_deg


class DesiredState(NamedTuple):
    """g_d(t) = (p, R), V_d^b(t) and V̇_d^b(t)."""

    p: np.ndarray
    R: np.ndarray
    V: np.ndarray
    dV: np.ndarray


#: ``fill(t, ids, R, p, V, dV)`` of :meth:`Trajectory.batch`.
BatchFill = Callable[..., None]


class Trajectory(ABC):
    """A desired TCP trajectory of kind :attr:`kind`."""

    kind: ClassVar[str]

    @classmethod
    @abstractmethod
    def read(cls, r: Reader) -> Trajectory:
        """Build the trajectory from its ``[trajectory]`` table (``kind`` is already read)."""

    @abstractmethod
    def __call__(self, t: float) -> DesiredState:
        """g_d(t), V_d^b(t), V̇_d^b(t)."""

    @classmethod
    def batch(cls, trajectories: Sequence[Trajectory]) -> BatchFill:
        """g_d of many trajectories of this kind at once, for the lockstep runner: a function
        ``fill(t, ids, R, p, V, dV)`` that writes trajectory i's g_d(t[i]) into row i of the
        stacked arrays for each i in ``ids``, exactly as its ``__call__`` gives it. Default:
        each trajectory's ``__call__``; kinds with compiled maths loop over them compiled."""

        def fill(t, ids, R, p, V, dV) -> None:
            for i in ids.tolist():
                d = trajectories[i](float(t[i]))
                R[i], p[i], V[i], dV[i] = d.R, d.p, d.V, d.dV

        return fill

    @classmethod
    def batch_kernel(cls, trajectories: Sequence[Trajectory]) -> tuple[Any, tuple] | None:
        """g_d of many trajectories of this kind as a compiled function and its arguments, for
        the fused loop (gufic_bench.run.fused): ``(kernel, args)`` with ``kernel(args, t, ids, R, p,
        V, dV)`` doing what :meth:`batch`'s ``fill`` does, or None (the default: the run then
        steps through the trajectory's ``__call__``)."""
        return None

    @classmethod
    def example(cls) -> Trajectory:
        """A representative instance, for the contract test every registered kind runs
        (tests/test_trajectories_fields.py). Kinds should override it."""
        raise NotImplementedError(f"trajectory kind '{cls.kind}' gives no example()")


def read_orientation(r: Reader, matrix_key: str, angles_key: str) -> np.ndarray | None:
    """A rotation given as a matrix (``matrix_key``, rows) or as ``angles_key = [z, y, x]``
    (R = R_z·R_y·R_x, degrees), the orientation convention of every file; None if neither."""
    if r.has(matrix_key) and r.has(angles_key):
        raise r.fail(angles_key, f"one orientation key, not both {matrix_key} and {angles_key}")
    if r.has(matrix_key):
        return r.rotation(matrix_key)
    if r.has(angles_key):
        return rotation_zyx_deg(*r.vector(angles_key, 3))
    return None


def tool_orientation(r: Reader) -> np.ndarray:
    """The tool orientation R0 of a trajectory: ``R0`` (matrix) or ``rotation_zyx_deg``."""
    R = read_orientation(r, "R0", "rotation_zyx_deg")
    if R is None:
        raise r.fail("R0", "the tool orientation: R0 (a rotation matrix) or rotation_zyx_deg")
    return R


@jit
def body_twists(
    R: np.ndarray, pd: np.ndarray, pdd: np.ndarray, w: np.ndarray, V: np.ndarray, dV: np.ndarray
) -> None:
    """(V_d^b, V̇_d^b) into ``V``, ``dV`` from world-frame ṗ_d, p̈_d and a constant body rate
    ω^b = ``w``: V = (R_dᵀṗ_d, ω^b), V̇ = (R_dᵀp̈_d − ω^b × R_dᵀṗ_d, 0)."""
    v0 = R[0, 0] * pd[0] + R[1, 0] * pd[1] + R[2, 0] * pd[2]  # Rᵀṗ_d
    v1 = R[0, 1] * pd[0] + R[1, 1] * pd[1] + R[2, 1] * pd[2]
    v2 = R[0, 2] * pd[0] + R[1, 2] * pd[1] + R[2, 2] * pd[2]
    u0 = R[0, 0] * pdd[0] + R[1, 0] * pdd[1] + R[2, 0] * pdd[2]  # Rᵀp̈_d
    u1 = R[0, 1] * pdd[0] + R[1, 1] * pdd[1] + R[2, 1] * pdd[2]
    u2 = R[0, 2] * pdd[0] + R[1, 2] * pdd[1] + R[2, 2] * pdd[2]
    x, y, z = w[0], w[1], w[2]
    V[0], V[1], V[2], V[3], V[4], V[5] = v0, v1, v2, x, y, z
    dV[0] = u0 - (y * v2 - z * v1)
    dV[1] = u1 - (z * v0 - x * v2)
    dV[2] = u2 - (x * v1 - y * v0)
    dV[3], dV[4], dV[5] = 0.0, 0.0, 0.0
