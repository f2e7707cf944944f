"""SE(3) maths of the paper (Sec. II) on plain numpy arrays.

A pose is g = (p, R) with p ∈ R³ and R ∈ SO(3); a twist or wrench is a 6-vector with the
linear (v or force) part first, the angular (ω or moment) part second, as in the paper.
Functions take and return arrays: the control loop calls them a thousand times per simulated
second, so closed forms (Rodrigues, explicit blocks) are used throughout.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

_EYE3 = np.eye(3)


def hat3(w: np.ndarray) -> np.ndarray:
    """ŵ, the skew matrix with ŵ x = w × x."""
    x, y, z = w.tolist()
    return np.array(((0.0, -z, y), (z, 0.0, -x), (-y, x, 0.0)))


def cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a × b for 3-vectors (np.cross costs ~15 µs a call; this ~0.6 µs)."""
    a0, a1, a2 = a.tolist()
    b0, b1, b2 = b.tolist()
    return np.array((a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0))


def vee3(W: np.ndarray) -> np.ndarray:
    """(W)^∨ of a skew matrix: the inverse of :func:`hat3` (uses the lower triangle)."""
    return np.array((W[2, 1], W[0, 2], W[1, 0]))


def vee_skew(A: np.ndarray) -> np.ndarray:
    """(A − Aᵀ)^∨ for any 3x3 A, in one step (used for the rotational part of e_G and f_G)."""
    a = A.ravel().tolist()
    return np.array((a[7] - a[5], a[2] - a[6], a[3] - a[1]))


def hat6(V: np.ndarray) -> np.ndarray:
    """V̂ ∈ se(3) as a 4x4 matrix, V = (v, ω)."""
    out = np.zeros((4, 4))
    out[:3, :3] = hat3(V[3:])
    out[:3, 3] = V[:3]
    return out


def vee6(X: np.ndarray) -> np.ndarray:
    """(X)^∨ of a 4x4 element of se(3)."""
    return np.concatenate((X[:3, 3], vee3(X[:3, :3])))


def Ad(R: np.ndarray, p: np.ndarray) -> np.ndarray:
    """Ad_g = [[R, p̂R], [0, R]] (paper eq. 3), mapping twists: (gV̂g⁻¹)^∨ = Ad_g V."""
    out = np.zeros((6, 6))
    out[:3, :3] = R
    out[3:, 3:] = R
    out[:3, 3:] = hat3(p) @ R
    return out


def Ad_apply(R: np.ndarray, p: np.ndarray, V: np.ndarray) -> np.ndarray:
    """Ad_g V without forming the 6x6 matrix: (R v + p × R ω, R ω)."""
    Rw = R @ V[3:]
    return np.concatenate((R @ V[:3] + cross(p, Rw), Rw))


def Ad_inv_apply(R: np.ndarray, p: np.ndarray, V: np.ndarray) -> np.ndarray:
    """Ad_{g⁻¹} V = (Rᵀ(v − p × ω), Rᵀω) without inverting g."""
    v, w = V[:3], V[3:]
    return np.concatenate((R.T @ (v - cross(p, w)), R.T @ w))


def ad(V: np.ndarray) -> np.ndarray:
    """ad_V = [[ω̂, v̂], [0, ω̂]], so ad_V W = [V, W] (the Lie bracket of se(3))."""
    out = np.zeros((6, 6))
    W = hat3(V[3:])
    out[:3, :3] = W
    out[3:, 3:] = W
    out[:3, 3:] = hat3(V[:3])
    return out


def ad_apply(V: np.ndarray, W: np.ndarray) -> np.ndarray:
    """ad_V W = (ω × w_v + v × w_ω, ω × w_ω) for V = (v, ω), W = (w_v, w_ω)."""
    v, w = V[:3], V[3:]
    return np.concatenate((cross(w, W[:3]) + cross(v, W[3:]), cross(w, W[3:])))


def inverse(R: np.ndarray, p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """g⁻¹ = (Rᵀ, −Rᵀp)."""
    Rt = R.T
    return Rt, -(Rt @ p)


def compose(
    R1: np.ndarray, p1: np.ndarray, R2: np.ndarray, p2: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """g1 g2 = (R1 R2, R1 p2 + p1)."""
    return R1 @ R2, R1 @ p2 + p1


def relative(
    R: np.ndarray, p: np.ndarray, R_d: np.ndarray, p_d: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """g_ed = g⁻¹ g_d = (Rᵀ R_d, Rᵀ(p_d − p)) (paper eq. 3)."""
    Rt = R.T
    return Rt @ R_d, Rt @ (p_d - p)


def _rodrigues_coeffs(th2: float) -> tuple[float, float, float]:
    """(sin θ/θ, (1 − cos θ)/θ², (θ − sin θ)/θ³) with series near θ = 0."""
    if th2 < 1e-8:
        return 1.0 - th2 / 6.0, 0.5 - th2 / 24.0, 1.0 / 6.0 - th2 / 120.0
    th = math.sqrt(th2)
    s, c = math.sin(th), math.cos(th)
    return s / th, (1.0 - c) / th2, (th - s) / (th2 * th)


def _so3_from(x: float, y: float, z: float, a: float, b: float) -> list[list[float]]:
    """I + a ŵ + b ŵ² for w = (x, y, z), written out (ŵ² = wwᵀ − |w|²I)."""
    xx, yy, zz, xy, xz, yz = x * x, y * y, z * z, x * y, x * z, y * z
    return [
        [1.0 - b * (yy + zz), b * xy - a * z, b * xz + a * y],
        [b * xy + a * z, 1.0 - b * (xx + zz), b * yz - a * x],
        [b * xz - a * y, b * yz + a * x, 1.0 - b * (xx + yy)],
    ]


def exp_so3(w: np.ndarray) -> np.ndarray:
    """Rodrigues' formula: exp(ŵ) = I + (sin θ/θ) ŵ + ((1 − cos θ)/θ²) ŵ², θ = |w|."""
    x, y, z = w.tolist()
    a, b, _ = _rodrigues_coeffs(x * x + y * y + z * z)
    return np.array(_so3_from(x, y, z, a, b))


def log_so3(R: np.ndarray) -> np.ndarray:
    """The rotation vector w with exp(ŵ) = R, |w| ≤ π (robust near 0 and near π)."""
    c = 0.5 * (R[0, 0] + R[1, 1] + R[2, 2] - 1.0)
    c = min(1.0, max(-1.0, c))
    s = vee_skew(R)  # = 2 sin(θ) axis
    if c > 0.99:  # small angle: use the skew part, asin is well conditioned
        sn = 0.5 * math.sqrt(float(s @ s))
        th = math.asin(min(1.0, sn))
        k = 0.5 if th < 1e-8 else th / (2.0 * sn)
        return k * s
    th = math.acos(c)
    if c > -0.99:
        return (th / (2.0 * math.sin(th))) * s
    # near π: sin θ is small, so take the axis from the symmetric part,
    # (R + Rᵀ)/2 = cos θ I + (1 − cos θ) aaᵀ, and its sign from the skew part s = 2 sin θ a.
    B = (0.5 * (R + R.T) - c * _EYE3) / (1.0 - c)
    i = int(np.argmax(np.diag(B)))
    a = B[:, i] / math.sqrt(B[i, i])
    if float(a @ s) < 0:
        a = -a
    return math.atan2(0.5 * float(a @ s), c) * a


def _left_jacobian_so3(w: np.ndarray) -> np.ndarray:
    """J_l(w) = I + (1−cos θ)/θ² ŵ + (θ − sin θ)/θ³ ŵ², the V matrix of exp on SE(3)."""
    x, y, z = w.tolist()
    _, b, c = _rodrigues_coeffs(x * x + y * y + z * z)
    return np.array(_so3_from(x, y, z, b, c))


def exp_se3(V: np.ndarray | Sequence[float]) -> tuple[np.ndarray, np.ndarray]:
    """exp(V̂) = (exp(ω̂), J_l(ω) v) in closed form."""
    v0, v1, v2, x, y, z = V.tolist() if isinstance(V, np.ndarray) else V
    a, b, c = _rodrigues_coeffs(x * x + y * y + z * z)
    (j00, j01, j02), (j10, j11, j12), (j20, j21, j22) = _so3_from(x, y, z, b, c)
    p = (
        j00 * v0 + j01 * v1 + j02 * v2,
        j10 * v0 + j11 * v1 + j12 * v2,
        j20 * v0 + j21 * v1 + j22 * v2,
    )
    return np.array(_so3_from(x, y, z, a, b)), np.array(p)


def log_se3(R: np.ndarray, p: np.ndarray) -> np.ndarray:
    """V with exp(V̂) = g, the inverse of :func:`exp_se3` for rotations below π."""
    w = log_so3(R)
    v = np.linalg.solve(_left_jacobian_so3(w), p)
    return np.concatenate((v, w))


def e_G(R: np.ndarray, p: np.ndarray, R_d: np.ndarray, p_d: np.ndarray) -> np.ndarray:
    """The geometrically consistent error vector (paper eq. 17):
    e_G = (Rᵀ(p − p_d), (R_dᵀR − RᵀR_d)^∨)."""
    return np.concatenate((R.T @ (p - p_d), vee_skew(R_d.T @ R)))


def f_G(
    R: np.ndarray,
    p: np.ndarray,
    R_d: np.ndarray,
    p_d: np.ndarray,
    K_p: np.ndarray,
    K_R: np.ndarray,
) -> np.ndarray:
    """The elastic wrench (paper eq. 4), K_p and K_R as 3x3 matrices:
    f_G = (RᵀR_d K_p R_dᵀ(p − p_d), (K_R R_dᵀR − RᵀR_d K_R)^∨)."""
    Q = R_d.T @ R
    KQ = K_R @ Q
    return np.concatenate((Q.T @ (K_p @ (R_d.T @ (p - p_d))), vee_skew(KQ)))


def error_terms(
    R: np.ndarray, p: np.ndarray, R_d: np.ndarray, p_d: np.ndarray
) -> tuple[list[float], list[float]]:
    """Q = R_dᵀR (row-major, 9 floats) and d = R_dᵀ(p − p_d) (3 floats): the two products from
    which e_G, f_G and Ad_{(g⁻¹g_d)⁻¹} are all built on scalars in the control loop."""
    return R_d.T.dot(R).ravel().tolist(), R_d.T.dot(p - p_d).tolist()


def f_G_terms(
    q: list[float], d: list[float], k_p: Sequence[float], k_R: Sequence[float]
) -> list[float]:
    """:func:`f_G` (paper eq. 4) from :func:`error_terms`, K_p = diag(k_p), K_R = diag(k_R):
    (Qᵀ K_p d, (K_R Q − Qᵀ K_R)^∨) as six floats."""
    u0, u1, u2 = k_p[0] * d[0], k_p[1] * d[1], k_p[2] * d[2]
    a, b, c = k_R
    return [
        q[0] * u0 + q[3] * u1 + q[6] * u2,
        q[1] * u0 + q[4] * u1 + q[7] * u2,
        q[2] * u0 + q[5] * u1 + q[8] * u2,
        c * q[7] - b * q[5],
        a * q[2] - c * q[6],
        b * q[3] - a * q[1],
    ]


def f_G_diag(
    R: np.ndarray,
    p: np.ndarray,
    R_d: np.ndarray,
    p_d: np.ndarray,
    k_p: Sequence[float],
    k_R: Sequence[float],
) -> list[float]:
    """:func:`f_G` for diagonal gains K_p = diag(k_p), K_R = diag(k_R), as six floats."""
    q, d = error_terms(R, p, R_d, p_d)
    return f_G_terms(q, d, k_p, k_R)


def Ad_inv_relative_terms(q: list[float], d: list[float], V: Sequence[float]) -> list[float]:
    """Ad_{g_ed⁻¹} V for g_ed = g⁻¹g_d, from :func:`error_terms` of (g, g_d): V expressed in the
    frame of g_d. With R_ed = Qᵀ, p_ed = −Qᵀd and Q(a × b) = Qa × Qb it is (Qv + d × Qω, Qω)."""
    v0, v1, v2, w0, w1, w2 = V
    x0 = q[0] * w0 + q[1] * w1 + q[2] * w2  # Qω
    x1 = q[3] * w0 + q[4] * w1 + q[5] * w2
    x2 = q[6] * w0 + q[7] * w1 + q[8] * w2
    return [
        q[0] * v0 + q[1] * v1 + q[2] * v2 + (d[1] * x2 - d[2] * x1),
        q[3] * v0 + q[4] * v1 + q[5] * v2 + (d[2] * x0 - d[0] * x2),
        q[6] * v0 + q[7] * v1 + q[8] * v2 + (d[0] * x1 - d[1] * x0),
        x0,
        x1,
        x2,
    ]


def potential(
    R: np.ndarray,
    p: np.ndarray,
    R_d: np.ndarray,
    p_d: np.ndarray,
    K_p: np.ndarray,
    K_R: np.ndarray,
) -> float:
    """P(g, g_d) = tr(K_R(I − R_dᵀR)) + ½(p − p_d)ᵀR_d K_p R_dᵀ(p − p_d) (paper eq. 5)."""
    e = R_d.T @ (p - p_d)
    return float(np.trace(K_R) - np.trace(K_R @ (R_d.T @ R)) + 0.5 * e @ (K_p @ e))


def psi(R: np.ndarray, p: np.ndarray, R_d: np.ndarray, p_d: np.ndarray) -> float:
    """Ψ(g, g_d) = tr(I − R_dᵀR) + ½‖p − p_d‖² (paper, velocity-field error function)."""
    d = p - p_d
    return float(3.0 - np.trace(R_d.T @ R) + 0.5 * d @ d)


def rot_x(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array(((1.0, 0.0, 0.0), (0.0, c, -s), (0.0, s, c)))


def rot_y(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array(((c, 0.0, s), (0.0, 1.0, 0.0), (-s, 0.0, c)))


def rot_z(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array(((c, -s, 0.0), (s, c, 0.0), (0.0, 0.0, 1.0)))
