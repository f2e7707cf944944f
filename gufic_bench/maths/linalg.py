"""Small dense linear algebra shared by the core and the engine adapters."""

from __future__ import annotations

import numpy as np
from scipy.linalg.lapack import dgesv

from gufic_bench.maths.jit import jit


def solve6(J: np.ndarray, v: np.ndarray) -> np.ndarray:
    """J⁻¹v for a square J through LAPACK's dgesv directly (numpy's wrapper costs five times
    more on 6x6)."""
    _, _, x, info = dgesv(J, v)
    if info != 0:
        raise np.linalg.LinAlgError(f"singular body Jacobian (dgesv info={info})")
    return x


# --- for the compiled laws (gufic_bench.maths.jit): small loops, no library call per product --------


@jit
def dot(a: np.ndarray, b: np.ndarray) -> float:
    """aᵀb."""
    s = 0.0
    for i in range(a.shape[0]):
        s += a[i] * b[i]
    return s


@jit
def matvec(A: np.ndarray, x: np.ndarray) -> np.ndarray:
    """Ax."""
    n, m = A.shape
    out = np.zeros(n)
    for i in range(n):
        s = 0.0
        for j in range(m):
            s += A[i, j] * x[j]
        out[i] = s
    return out


@jit
def tmatvec(A: np.ndarray, x: np.ndarray) -> np.ndarray:
    """Aᵀx."""
    n, m = A.shape
    out = np.zeros(m)
    for j in range(m):
        s = 0.0
        for i in range(n):
            s += A[i, j] * x[i]
        out[j] = s
    return out


@jit
def lu(A: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The LU factorisation of a square A with partial pivoting (as LAPACK's dgetf2): the packed
    factors and the row order."""
    n = A.shape[0]
    F = A.copy()
    order = np.arange(n)
    for k in range(n):
        piv = k
        for i in range(k + 1, n):
            if abs(F[i, k]) > abs(F[piv, k]):
                piv = i
        if F[piv, k] == 0.0:
            raise np.linalg.LinAlgError("singular body Jacobian")
        if piv != k:
            for j in range(n):
                F[k, j], F[piv, j] = F[piv, j], F[k, j]
            order[k], order[piv] = order[piv], order[k]
        for i in range(k + 1, n):
            F[i, k] /= F[k, k]
            f = F[i, k]
            for j in range(k + 1, n):
                F[i, j] -= f * F[k, j]
    return F, order


@jit
def lu_solve(F: np.ndarray, order: np.ndarray, b: np.ndarray) -> np.ndarray:
    """A⁻¹b from :func:`lu` (A)."""
    n = F.shape[0]
    x = np.empty(n)
    for i in range(n):
        s = b[order[i]]
        for j in range(i):
            s -= F[i, j] * x[j]
        x[i] = s
    for i in range(n - 1, -1, -1):
        s = x[i]
        for j in range(i + 1, n):
            s -= F[i, j] * x[j]
        x[i] = s / F[i, i]
    return x
