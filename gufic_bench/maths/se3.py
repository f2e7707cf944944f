"""SE(3) maths of the paper (Sec. II) on plain numpy arrays and floats, for the control loop.

A pose is g = (p, R) with p ∈ R³ and R ∈ SO(3); a twist or wrench is a 6-vector with the
linear (v or force) part first, the angular (ω or moment) part second, as in the paper.
The control loop calls these a thousand times per simulated second: closed forms (Rodrigues,
explicit blocks) on small arrays, compiled with the laws (:mod:`gufic_bench.maths.jit`; plain Python
without numba). Outside the loop, :class:`gufic_bench.maths.lie.SE3` reads like the maths; the tests
hold both against the matrix definitions (tests/reference_maths.py).
"""

from __future__ import annotations

import math

import numpy as np

from gufic_bench.maths.jit import jit


@jit
def cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a × b for 3-vectors."""
    out = np.empty(3)
    out[0] = a[1] * b[2] - a[2] * b[1]
    out[1] = a[2] * b[0] - a[0] * b[2]
    out[2] = a[0] * b[1] - a[1] * b[0]
    return out


# --- 3-vectors as tuples of floats (compiled code: no array allocated for a temporary) -------
# Each computes exactly what its array twin above or below computes, element by element in
# the same order, so a law written with either gets the same bits; a law's step uses these
# for its many small temporaries, since numba allocates every temporary array on the heap
# (docs/speed.md, "Allocations").


@jit
def vec3(x: np.ndarray, o: int = 0) -> tuple[float, float, float]:
    """(x[o], x[o + 1], x[o + 2])."""
    return x[o], x[o + 1], x[o + 2]


@jit
def add3(a, b) -> tuple[float, float, float]:
    """a + b."""
    return a[0] + b[0], a[1] + b[1], a[2] + b[2]


@jit
def sub3(a, b) -> tuple[float, float, float]:
    """a − b."""
    return a[0] - b[0], a[1] - b[1], a[2] - b[2]


@jit
def scale3(k: float, a) -> tuple[float, float, float]:
    """k a."""
    return k * a[0], k * a[1], k * a[2]


@jit
def cross3(a, b) -> tuple[float, float, float]:
    """a × b (:func:`cross`)."""
    return a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]


@jit
def mvec3(A: np.ndarray, x) -> tuple[float, float, float]:
    """Ax for a 3x3 A (:func:`mvec`)."""
    return (A[0, 0] * x[0] + A[0, 1] * x[1] + A[0, 2] * x[2],
            A[1, 0] * x[0] + A[1, 1] * x[1] + A[1, 2] * x[2],
            A[2, 0] * x[0] + A[2, 1] * x[1] + A[2, 2] * x[2])  # fmt: skip


@jit
def tvec3(A: np.ndarray, x) -> tuple[float, float, float]:
    """Aᵀx for a 3x3 A (:func:`tvec`)."""
    return (A[0, 0] * x[0] + A[1, 0] * x[1] + A[2, 0] * x[2],
            A[0, 1] * x[0] + A[1, 1] * x[1] + A[2, 1] * x[2],
            A[0, 2] * x[0] + A[1, 2] * x[1] + A[2, 2] * x[2])  # fmt: skip


@jit
def vee_skew3(A: np.ndarray) -> tuple[float, float, float]:
    """(A − Aᵀ)^∨ (:func:`vee_skew`)."""
    return A[2, 1] - A[1, 2], A[0, 2] - A[2, 0], A[1, 0] - A[0, 1]


@jit
def put3(out: np.ndarray, o: int, a) -> None:
    """out[o : o + 3] = a."""
    out[o], out[o + 1], out[o + 2] = a[0], a[1], a[2]


@jit
def vee_skew(A: np.ndarray) -> np.ndarray:
    """(A − Aᵀ)^∨ for any 3x3 A, in one step (the rotational part of e_G and f_G)."""
    out = np.empty(3)
    out[0] = A[2, 1] - A[1, 2]
    out[1] = A[0, 2] - A[2, 0]
    out[2] = A[1, 0] - A[0, 1]
    return out


@jit
def tmul(A: np.ndarray, B: np.ndarray) -> np.ndarray:
    """AᵀB for 3x3 matrices."""
    out = np.empty((3, 3))
    for i in range(3):
        for j in range(3):
            out[i, j] = A[0, i] * B[0, j] + A[1, i] * B[1, j] + A[2, i] * B[2, j]
    return out


@jit
def mul(A: np.ndarray, B: np.ndarray) -> np.ndarray:
    """AB for 3x3 matrices."""
    out = np.empty((3, 3))
    for i in range(3):
        for j in range(3):
            out[i, j] = A[i, 0] * B[0, j] + A[i, 1] * B[1, j] + A[i, 2] * B[2, j]
    return out


@jit
def mvec(A: np.ndarray, x: np.ndarray) -> np.ndarray:
    """Ax for a 3x3 A."""
    out = np.empty(3)
    for i in range(3):
        out[i] = A[i, 0] * x[0] + A[i, 1] * x[1] + A[i, 2] * x[2]
    return out


@jit
def tvec(A: np.ndarray, x: np.ndarray) -> np.ndarray:
    """Aᵀx for a 3x3 A."""
    out = np.empty(3)
    for i in range(3):
        out[i] = A[0, i] * x[0] + A[1, i] * x[1] + A[2, i] * x[2]
    return out


def relative(
    R: np.ndarray, p: np.ndarray, R_d: np.ndarray, p_d: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """g_ed = g⁻¹ g_d = (Rᵀ R_d, Rᵀ(p_d − p)) (paper eq. 3)."""
    Rt = R.T
    return Rt @ R_d, Rt @ (p_d - p)


@jit
def _rodrigues_coeffs(th2: float) -> tuple[float, float, float]:
    """(sin θ/θ, (1 − cos θ)/θ², (θ − sin θ)/θ³) with series near θ = 0."""
    if th2 < 1e-8:
        return 1.0 - th2 / 6.0, 0.5 - th2 / 24.0, 1.0 / 6.0 - th2 / 120.0
    th = math.sqrt(th2)
    s, c = math.sin(th), math.cos(th)
    return s / th, (1.0 - c) / th2, (th - s) / (th2 * th)


@jit
def _so3_from(x: float, y: float, z: float, a: float, b: float) -> np.ndarray:
    """I + a ŵ + b ŵ² for w = (x, y, z), written out (ŵ² = wwᵀ − |w|²I)."""
    xx, yy, zz, xy, xz, yz = x * x, y * y, z * z, x * y, x * z, y * z
    out = np.empty((3, 3))
    out[0, 0], out[0, 1], out[0, 2] = 1.0 - b * (yy + zz), b * xy - a * z, b * xz + a * y
    out[1, 0], out[1, 1], out[1, 2] = b * xy + a * z, 1.0 - b * (xx + zz), b * yz - a * x
    out[2, 0], out[2, 1], out[2, 2] = b * xz - a * y, b * yz + a * x, 1.0 - b * (xx + yy)
    return out


@jit
def exp_so3(w: np.ndarray) -> np.ndarray:
    """Rodrigues' formula: exp(ŵ) = I + (sin θ/θ) ŵ + ((1 − cos θ)/θ²) ŵ², θ = |w|."""
    x, y, z = w[0], w[1], w[2]
    a, b, _ = _rodrigues_coeffs(x * x + y * y + z * z)
    return _so3_from(x, y, z, a, b)


@jit
def log_so3(R: np.ndarray) -> np.ndarray:
    """The rotation vector w with exp(ŵ) = R, |w| ≤ π (robust near 0 and near π)."""
    c = 0.5 * (R[0, 0] + R[1, 1] + R[2, 2] - 1.0)
    c = min(1.0, max(-1.0, c))
    s = vee_skew(R)  # = 2 sin(θ) axis
    if c > 0.99:  # small angle: use the skew part, asin is well conditioned
        sn = 0.5 * math.sqrt(s[0] * s[0] + s[1] * s[1] + s[2] * s[2])
        th = math.asin(min(1.0, sn))
        k = 0.5 if th < 1e-8 else th / (2.0 * sn)
        return k * s
    th = math.acos(c)
    if c > -0.99:
        return (th / (2.0 * math.sin(th))) * s
    # near π: sin θ is small, so take the axis from the symmetric part,
    # (R + Rᵀ)/2 = cos θ I + (1 − cos θ) aaᵀ, and its sign from the skew part s = 2 sin θ a.
    B = (0.5 * (R + R.T) - c * np.eye(3)) / (1.0 - c)
    i = 0
    for j in range(1, 3):
        if B[j, j] > B[i, i]:
            i = j
    a = B[:, i] / math.sqrt(B[i, i])
    if a[0] * s[0] + a[1] * s[1] + a[2] * s[2] < 0:
        a = -a
    return math.atan2(0.5 * (a[0] * s[0] + a[1] * s[1] + a[2] * s[2]), c) * a


@jit
def log_so3_rows(Rs: np.ndarray) -> np.ndarray:
    """:func:`log_so3` of each matrix of a stack (n, 3, 3): (n, 3), the same arithmetic as n
    calls (for a run's log: a Python loop over the steps costs ~10 µs a step)."""
    out = np.empty((Rs.shape[0], 3))
    for i in range(Rs.shape[0]):
        w = log_so3(Rs[i])
        out[i, 0], out[i, 1], out[i, 2] = w[0], w[1], w[2]
    return out


def _left_jacobian_so3(w: np.ndarray) -> np.ndarray:
    """J_l(w) = I + (1−cos θ)/θ² ŵ + (θ − sin θ)/θ³ ŵ², the V matrix of exp on SE(3)."""
    x, y, z = (float(c) for c in w)
    _, b, c = _rodrigues_coeffs(x * x + y * y + z * z)
    return _so3_from(x, y, z, b, c)


@jit
def exp_se3(V: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """exp(V̂) = (exp(ω̂), J_l(ω) v) in closed form, as (R, p)."""
    x, y, z = V[3], V[4], V[5]
    a, b, c = _rodrigues_coeffs(x * x + y * y + z * z)
    return _so3_from(x, y, z, a, b), mvec(_so3_from(x, y, z, b, c), V[:3])


def log_se3(R: np.ndarray, p: np.ndarray) -> np.ndarray:
    """V with exp(V̂) = g, the inverse of :func:`exp_se3` for rotations below π."""
    w = log_so3(np.ascontiguousarray(R, dtype=float))
    v = np.linalg.solve(_left_jacobian_so3(w), p)
    return np.concatenate((v, w))


@jit
def e_G(R: np.ndarray, p: np.ndarray, R_d: np.ndarray, p_d: np.ndarray) -> np.ndarray:
    """The geometrically consistent error vector e_G(g, g_d) = (Rᵀ(p − p_d), (R_dᵀR − RᵀR_d)^∨)
    (paper eq. 14's ∇₁Ψ)."""
    out = np.empty(6)
    out[:3] = tvec(R, p - p_d)
    out[3:] = vee_skew(tmul(R_d, R))
    return out


@jit
def f_G(
    R: np.ndarray, p: np.ndarray, R_d: np.ndarray, p_d: np.ndarray, k_p: np.ndarray, k_R: np.ndarray
) -> np.ndarray:
    """The elastic wrench f_G(g, g_d) = (RᵀR_d K_p R_dᵀ(p − p_d), (K_R R_dᵀR − RᵀR_d K_R)^∨)
    (paper eq. 4) for K_p = diag(k_p), K_R = diag(k_R): with Q = R_dᵀR and d = R_dᵀ(p − p_d),
    (Qᵀ K_p d, (K_R Q − Qᵀ K_R)^∨)."""
    Q = tmul(R_d, R)
    d = tvec3(R_d, sub3(p, p_d))
    u = (k_p[0] * d[0], k_p[1] * d[1], k_p[2] * d[2])
    out = np.empty(6)
    put3(out, 0, tvec3(Q, u))
    a, b, c = k_R[0], k_R[1], k_R[2]
    out[3] = c * Q[2, 1] - b * Q[1, 2]
    out[4] = a * Q[0, 2] - c * Q[2, 0]
    out[5] = b * Q[1, 0] - a * Q[0, 1]
    return out


@jit
def Ad_inv_relative(
    R: np.ndarray, p: np.ndarray, R_d: np.ndarray, p_d: np.ndarray, V: np.ndarray
) -> np.ndarray:
    """Ad_{g_ed⁻¹} V for g_ed = g⁻¹g_d: the twist V (in the frame of g) expressed in the frame
    of g_d. With Q = R_dᵀR and d = R_dᵀ(p − p_d) it is (Qv + d × Qω, Qω)."""
    Q = tmul(R_d, R)
    d = tvec3(R_d, sub3(p, p_d))
    w = mvec3(Q, vec3(V, 3))
    out = np.empty(6)
    put3(out, 0, add3(mvec3(Q, vec3(V, 0)), cross3(d, w)))
    put3(out, 3, w)
    return out


def cos_sin_deg(deg: float) -> tuple[float, float]:
    """(cos, sin) of an angle in degrees, exact at multiples of 90° (so that a box turned by
    90° is turned by exactly 90°: cos 90° is 0, not 6e-17)."""
    q, r = divmod(deg, 90.0)
    if r == 0.0:
        return ((1.0, 0.0), (0.0, 1.0), (-1.0, 0.0), (0.0, -1.0))[int(q) % 4]
    a = math.radians(deg)
    return math.cos(a), math.sin(a)


def rotation_zyx_deg(z: float, y: float, x: float) -> np.ndarray:
    """R = R_z(z)·R_y(y)·R_x(x), angles in degrees: the orientation convention of every file
    (yaw about the parent's z, then pitch about the new y, then roll about the newest x)."""
    (cz, sz), (cy, sy), (cx, sx) = cos_sin_deg(z), cos_sin_deg(y), cos_sin_deg(x)
    Rz = np.array(((cz, -sz, 0.0), (sz, cz, 0.0), (0.0, 0.0, 1.0)))
    Ry = np.array(((cy, 0.0, sy), (0.0, 1.0, 0.0), (-sy, 0.0, cy)))
    Rx = np.array(((1.0, 0.0, 0.0), (0.0, cx, -sx), (0.0, sx, cx)))
    return Rz @ Ry @ Rx


def quat_wxyz(R: np.ndarray) -> tuple[float, float, float, float]:
    """The unit quaternion (w, x, y, z), w ≥ 0, of a rotation matrix (Shepperd's method: the
    largest of the four squared components is taken first, for accuracy). Exact for the
    identity and for half-turns about a coordinate axis."""
    m = np.asarray(R, dtype=float)
    tr = m[0, 0] + m[1, 1] + m[2, 2]
    cands = (1.0 + tr, 1.0 + m[0, 0] - m[1, 1] - m[2, 2], 1.0 - m[0, 0] + m[1, 1] - m[2, 2],
             1.0 - m[0, 0] - m[1, 1] + m[2, 2])  # fmt: skip
    i = int(np.argmax(cands))
    s = 2.0 * math.sqrt(cands[i])  # 4|q_i|
    if i == 0:
        q = (0.25 * s, (m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s, (m[1, 0] - m[0, 1]) / s)
    elif i == 1:
        q = ((m[2, 1] - m[1, 2]) / s, 0.25 * s, (m[0, 1] + m[1, 0]) / s, (m[0, 2] + m[2, 0]) / s)
    elif i == 2:
        q = ((m[0, 2] - m[2, 0]) / s, (m[0, 1] + m[1, 0]) / s, 0.25 * s, (m[1, 2] + m[2, 1]) / s)
    else:
        q = ((m[1, 0] - m[0, 1]) / s, (m[0, 2] + m[2, 0]) / s, (m[1, 2] + m[2, 1]) / s, 0.25 * s)
    w, x, y, z = (float(c) for c in q)
    if w < 0.0:
        w, x, y, z = -w, -x, -y, -z
    n = math.sqrt(w * w + x * x + y * y + z * z)
    return w / n, x / n, y / n, z / n


def rot_x(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array(((1.0, 0.0, 0.0), (0.0, c, -s), (0.0, s, c)))


def rot_y(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array(((c, 0.0, s), (0.0, 1.0, 0.0), (-s, 0.0, c)))


def rot_z(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array(((c, -s, 0.0), (s, c, 0.0), (0.0, 0.0, 1.0)))
