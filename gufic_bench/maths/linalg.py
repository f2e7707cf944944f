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


def wrench_of_torque(J: np.ndarray, tau: np.ndarray) -> np.ndarray:
    """W with J_bᵀW = τ (a joint torque that a wrench at the TCP produces): J_b⁻ᵀτ through
    :func:`solve6` for a square J_b; for more joints than twist coordinates the least-squares
    W = (J_b J_bᵀ)⁻¹J_b τ, exact when τ is such a wrench's torque (the adapters' contact torque,
    every contact on the tool)."""
    if J.shape[0] == J.shape[1]:
        return solve6(J.T, tau)
    return solve6(J.dot(J.T), J.dot(tau))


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


# --- the task-to-joint map (paper eq. 1), for any number of joints -------------------------------

#: The dimension of a twist or a wrench (se(3)): the rows of J_b.
TWIST = 6

#: The default gain D_null (N·m·s/rad, the same on every joint) of the null-space damping of a
#: redundant arm (:func:`task_torque`): the Indy7's joint damping in its URDF (1 N·m·s/rad per
#: joint), the order of the friction a real arm's joints already have. The term does no work on
#: the task (J_b M⁻¹ τ_null = 0), so the paper's task-space law is the same whatever its value;
#: it only keeps the self-motion of the null space from drifting undamped.
NULL_DAMPING = 1.0


@jit
def task_factor(
    J: np.ndarray, M: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Factor the snapshot's task-to-joint map once for every solve of a step: ``(F, order, Jbar,
    Lam)``.

    * square J_b (as many joints as twist coordinates): ``F, order = lu(J_b)`` and empty ``Jbar``,
      ``Lam`` — the laws' arithmetic as it always was;
    * otherwise (a redundant arm): Λ = M̃ = (J_b M⁻¹ J_bᵀ)⁻¹ (paper eq. 1) and Khatib's
      dynamically consistent generalized inverse J̄ = M⁻¹J_bᵀΛ (O. Khatib, IEEE J. Robotics and
      Automation 3(1), 1987), through LU solves with M and J_b M⁻¹ J_bᵀ; ``F, order`` then
      factor J_b M⁻¹ J_bᵀ.
    """
    m, n = J.shape
    if m == n:
        F, order = lu(J)
        return F, order, F[:0], F[:0]  # no J̄, Λ: empty views, not two allocations (docs/speed.md)
    FM, oM = lu(M)
    X = np.empty((n, m))  # M⁻¹J_bᵀ, column by column
    for c in range(m):
        X[:, c] = lu_solve(FM, oM, J[c, :].copy())
    A = np.empty((m, m))  # J_b M⁻¹ J_bᵀ
    for i in range(m):
        for c in range(m):
            s = 0.0
            for j in range(n):
                s += J[i, j] * X[j, c]
            A[i, c] = s
    F, order = lu(A)
    Lam = np.empty((m, m))
    e = np.zeros(m)
    for c in range(m):
        e[:] = 0.0
        e[c] = 1.0
        Lam[:, c] = lu_solve(F, order, e)
    Jbar = np.empty((n, m))
    for j in range(n):
        for c in range(m):
            s = 0.0
            for i in range(m):
                s += X[j, i] * Lam[i, c]
            Jbar[j, c] = s
    return F, order, Jbar, Lam


@jit
def task_solve(F: np.ndarray, order: np.ndarray, Jbar: np.ndarray, v: np.ndarray) -> np.ndarray:
    """The joint velocity of a twist ``v``: J_b⁻¹v for a square J_b (the LU solve), J̄v for a
    redundant arm (:func:`task_factor`)."""
    if Jbar.shape[0] == 0:
        return lu_solve(F, order, v)
    return matvec(Jbar, v)


@jit
def null_space_velocity(J: np.ndarray, Jbar: np.ndarray, qd: np.ndarray) -> np.ndarray:
    """N q̇ = (I − J̄ J_b) q̇, the part of q̇ that moves no twist (J_b N q̇ = 0), M-orthogonal to
    the task's J̄ V^b."""
    return qd - matvec(Jbar, matvec(J, qd))


@jit
def null_space_torque(J: np.ndarray, Jbar: np.ndarray, qd: np.ndarray, d_null: float) -> np.ndarray:
    """τ_null = −Nᵀ D_null N q̇ with N = I − J̄ J_b and D_null = d_null·I: joint damping of the
    self-motion, projected into the dynamically consistent null space (Khatib 1987).

    Nᵀ = I − J_bᵀJ̄ᵀ, so J_b M⁻¹ τ_null = 0 (J_b M⁻¹ Nᵀ = J_b M⁻¹ − Λ⁻¹ΛJ_b M⁻¹ = 0): no task
    acceleration. Its power q̇ᵀτ_null = −d_null |N q̇|² ≤ 0. (The unprojected velocity,
    −Nᵀ D q̇, would do the same on the task but its power −(Nq̇)ᵀD q̇ has the indefinite cross term
    −(Nq̇)ᵀD J̄ V^b for a diagonal D: the second N makes the term dissipative for every state.)
    """
    w = d_null * null_space_velocity(J, Jbar, qd)
    return tmatvec(J, tmatvec(Jbar, w)) - w


@jit
def task_torque(
    J: np.ndarray,
    M: np.ndarray,
    F: np.ndarray,
    order: np.ndarray,
    Jbar: np.ndarray,
    Lam: np.ndarray,
    a: np.ndarray,
    W: np.ndarray,
    qd: np.ndarray,
    d_null: float,
) -> np.ndarray:
    """The joint torque of a task-space acceleration ``a`` and wrench ``W`` (TCP frame):
    τ = J_bᵀ(M̃ a + W) + τ_null, M̃ = (J_b M⁻¹ J_bᵀ)⁻¹ (paper eq. 1), from :func:`task_factor`.

    * square J_b: J_bᵀM̃ = M J_b⁻¹, so τ = M J_b⁻¹a + J_bᵀW, computed exactly as the laws always
      did (one LU solve, a product with M, plus J_bᵀW), and no null space;
    * redundant arm: τ = J_bᵀ(Λa + W) + τ_null with τ_null of :func:`null_space_torque` (gain
      ``d_null``).
    """
    if Jbar.shape[0] == 0:
        return matvec(M, lu_solve(F, order, a)) + tmatvec(J, W)
    return tmatvec(J, matvec(Lam, a) + W) + null_space_torque(J, Jbar, qd, d_null)
