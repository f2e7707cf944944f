"""The passive torque every engine reports (:attr:`gufic_bench.seam.snapshot.RobotState.passive_torque`),
written once: the joint damping's −D q̇, D the diagonal of the robot's joint damping. Which q̇ an
engine's integrator damps with (q̇_{k+1} where the damping is implicit, q̇_k where explicit) is
the adapter's to say; the product is this function's, called by the serial adapters and by
MuJoCo's compiled kernels alike."""

from __future__ import annotations

import numpy as np

from gufic_bench.maths.jit import jit


@jit
def passive_torque(neg_damping: np.ndarray, qd: np.ndarray, out: np.ndarray) -> np.ndarray:
    """−D q̇ into ``out`` (returned), given ``neg_damping`` = −D (one entry per joint)."""
    for j in range(qd.shape[0]):
        out[j] = neg_damping[j] * qd[j]
    return out
