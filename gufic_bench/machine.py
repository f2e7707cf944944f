"""How fast this machine is at the moment, for records of wall-clock figures."""

from __future__ import annotations

import timeit

import numpy as np


def machine_reference() -> str:
    """Two fixed micro-benchmarks, printed beside the figures: on a shared machine the host's
    speed drifts (here by up to 2x within an hour), and these let a reader scale the figures."""
    A = np.eye(3)
    matmul = min(timeit.repeat(lambda: A @ A, number=5000, repeat=5)) / 5000 * 1e6
    loop = min(timeit.repeat(lambda: sum(range(100)), number=5000, repeat=5)) / 5000 * 1e6
    return f"3x3 numpy matmul {matmul:.2f} µs, Python sum(range(100)) {loop:.2f} µs"
