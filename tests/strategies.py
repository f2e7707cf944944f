"""Hypothesis strategies for SE(3) tests."""

from __future__ import annotations

import numpy as np
from hypothesis import strategies as st

from gufic_bench.maths.se3 import exp_so3

finite = st.floats(-1.0, 1.0, allow_nan=False, allow_infinity=False)
vec3 = st.tuples(finite, finite, finite).map(np.array)
twist = st.tuples(*([finite] * 6)).map(np.array)


@st.composite
def rotation(draw, max_angle: float = 3.0) -> np.ndarray:
    axis = draw(vec3)
    n = np.linalg.norm(axis)
    if n < 1e-3:
        return np.eye(3)
    angle = draw(st.floats(-max_angle, max_angle))
    return exp_so3(axis / n * angle)


@st.composite
def pose(draw) -> tuple[np.ndarray, np.ndarray]:
    return draw(rotation()), draw(vec3)


@st.composite
def spd3(draw) -> np.ndarray:
    """A symmetric positive definite 3x3 matrix (rotated diagonal)."""
    R = draw(rotation())
    d = draw(st.tuples(*[st.floats(0.1, 10.0)] * 3))
    return R @ np.diag(d) @ R.T
