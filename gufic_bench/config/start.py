"""The start of a run: the scenario's start pose, moved by an ensemble member's perturbation,
and the joint configuration that reaches it (inverse kinematics, :mod:`gufic_bench.config.ik`).

Member k of an ensemble starts from the cell's start pose moved by a seeded micro-perturbation
(docs/design.md, "Ensembles"): a position offset drawn N(0, σ_p²) per world axis and a rotation
exp(δθ^) R with δθ drawn N(0, σ_R²) per axis, σ_p = 1 µm and σ_R = 1e-5 rad, from the seed
(ENSEMBLE_SEED, k).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gufic_bench.base.errors import BenchError
from gufic_bench.config.ik import Kinematics, solve_ik, start_pose
from gufic_bench.config.task import scene_guess
from gufic_bench.maths.se3 import exp_so3

#: Standard deviations of a member's start perturbation, per world axis.
POSITION_STD_M = 1e-6
ROTATION_STD_RAD = 1e-5
#: The seed every member's perturbation is drawn from, with the member's index.
ENSEMBLE_SEED = 20261217


@dataclass(frozen=True)
class StartConfiguration:
    """The joint configuration ``q0`` a run starts from, the IK residual it was solved to, and
    the start pose (``p0``, ``R0``) it reaches."""

    q0: np.ndarray
    ik_residual: float
    p0: np.ndarray
    R0: np.ndarray


def perturbation(member: int) -> tuple[np.ndarray, np.ndarray]:
    """(δp in m, δθ in rad) of member ``member``: world-frame position and rotation vector."""
    rng = np.random.default_rng([ENSEMBLE_SEED, member])
    return rng.normal(0.0, POSITION_STD_M, 3), rng.normal(0.0, ROTATION_STD_RAD, 3)


def perturb(p: np.ndarray, R: np.ndarray, member: int | None) -> tuple[np.ndarray, np.ndarray]:
    """The start pose (p, R) of member ``member`` (None: the cell's own start, unchanged)."""
    if member is None:
        return p, R
    dp, dtheta = perturbation(member)
    return p + dp, exp_so3(dtheta) @ R


def start_configuration(
    sc, kinematics: Kinematics, limits: tuple[np.ndarray, np.ndarray], member: int | None = None
) -> StartConfiguration:
    """The start of scenario ``sc`` (of ensemble member ``member``) for a robot with these
    forward kinematics and joint limits; a start out of reach is a :class:`BenchError` naming
    the scenario file and its ``start`` key."""
    p0, R0 = perturb(*start_pose(sc.task), member)
    q_guess = scene_guess(sc.task.start, sc.scene, len(limits[0]))
    try:
        q0, residual = solve_ik(kinematics, p0, R0, q_guess, limits)
    except BenchError as exc:
        raise BenchError(f"{sc.file}: key 'start': {exc}") from exc
    return StartConfiguration(q0, residual, p0, R0)
