"""What stops a run that is not its physics: a torque no engine may be asked to step (the
wrong type or shape, or not finite), checked every step by the serial and the lockstep runner
before the engine steps, and the safe set every run's state must stay in (no runaway joint, no
joint at its limit)."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from gufic_bench.maths.jit import jit


@jit
def finite(x: np.ndarray) -> bool:
    """Whether every entry of the vector ``x`` is finite."""
    for i in range(x.shape[0]):
        v = x[i]
        if v - v != 0.0:  # NaN and ±inf
            return False
    return True


def torque_problem(tau: Any, shape: tuple, t: float, who: str) -> str:
    """Why ``tau`` is not a torque an engine may step: the wrong type or shape, or a value that
    is not finite."""
    if not isinstance(tau, np.ndarray) or tau.shape != shape:
        got = (f"an array of shape {tau.shape}" if isinstance(tau, np.ndarray)
               else f"{type(tau).__name__} {repr(tau)[:40]}")  # fmt: skip
        return f"{who} returned {got} at t = {t:.3f} s; expected {shape[0]} joint torques"
    try:
        bad = [i + 1 for i, x in enumerate(tau.tolist()) if not math.isfinite(float(x))]
    except (TypeError, ValueError):
        return f"{who} returned an array of {tau.dtype} at t = {t:.3f} s; expected numbers"
    return f"non-finite torque at t = {t:.3f} s ({who}, joints {bad}: {tau.tolist()})"


#: A joint faster than this (rad/s) counts as a runaway: the run is stopped as diverged.
MAX_JOINT_SPEED = 20.0


@jit
def safe_set(
    q: np.ndarray, qd: np.ndarray, lo: np.ndarray, hi: np.ndarray, max_speed: float
) -> tuple[int, float]:
    """(0, the largest joint speed) inside the safe set; (1, it) when a joint is faster than
    ``max_speed`` or the state is not finite; (2, it) when a joint reached a limit."""
    speed = 0.0
    for i in range(qd.shape[0]):
        a = abs(qd[i])
        if a != a:  # not finite
            return 1, a
        speed = max(speed, a)
    if not speed < max_speed:
        return 1, speed
    for i in range(q.shape[0]):
        if not lo[i] < q[i] < hi[i]:
            return 2, speed
    return 0, speed
