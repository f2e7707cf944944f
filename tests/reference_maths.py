"""Matrix forms of the paper's SE(3) maths, written the plain way, for the tests only.

The package computes these quantities in closed, scalar forms on the control loop's hot path
(gufic_bench/maths/se3.py, gufic_bench/maths/fields.py); the tests check those against the definitions
below, and the paper's identities (Ad homomorphism, left invariance of f_G, Ṗ = f_Gᵀe_V) on these.
"""

from __future__ import annotations

import numpy as np

from gufic_bench.maths.se3 import cross, vee_skew


def hat3(w: np.ndarray) -> np.ndarray:
    """ŵ, the skew matrix with ŵ x = w × x."""
    x, y, z = w.tolist()
    return np.array(((0.0, -z, y), (z, 0.0, -x), (-y, x, 0.0)))


def vee3(W: np.ndarray) -> np.ndarray:
    """(W)^∨ of a skew matrix: the inverse of :func:`hat3` (uses the lower triangle)."""
    return np.array((W[2, 1], W[0, 2], W[1, 0]))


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


def velocity_field(R, p, V, des, zeta, sign=1.0):
    """(V_d, V̇_d, e_G) of the package's velocity field (paper eq. 14) for a DesiredState."""
    from gufic_bench.maths.fields import velocity_field as field

    c = np.ascontiguousarray
    return field(c(R, dtype=float), c(p, dtype=float), c(V, dtype=float), c(des.R, dtype=float),
                 c(des.p, dtype=float), c(des.V, dtype=float), c(des.dV, dtype=float),
                 sign * zeta)  # fmt: skip


def translated_twist(R, p, V, des):
    """V_d* = Ad_{g⁻¹g_d} V_d^b and its time derivative along (V, V̇_d^b) (GIC, paper eq. 2-3),
    in plain numpy: d/dt V_d* = Ad_{g_ed} V̇_d^b − ad_V V_d*."""
    Rt = R.T
    R_ed = Rt @ des.R
    p_ed = Rt @ (des.p - p)
    w_s = R_ed @ des.V[3:]
    v_s = R_ed @ des.V[:3] + np.cross(p_ed, w_s)
    dw = R_ed @ des.dV[3:]
    dv = R_ed @ des.dV[:3] + np.cross(p_ed, dw)
    v, w = V[:3], V[3:]
    dv_s = dv - np.cross(w, v_s) - np.cross(v, w_s)
    dw_s = dw - np.cross(w, w_s)
    return np.concatenate((v_s, w_s)), np.concatenate((dv_s, dw_s))


# --- Pinocchio queries the package does not need ------------------------------------------


def mass_matrix(model, q, armature: bool = True) -> np.ndarray:
    """M(q) of a backends.pinocchio_model.PinocchioModel, with or without the armature."""
    M = model.compute(q, np.zeros(model.nv))[3]
    if not armature:
        M[np.diag_indices(model.nv)] -= model.armature
    return M


def bias(model, q, qd) -> np.ndarray:
    """C(q, q̇)q̇ + g(q) of a PinocchioModel."""
    return model.compute(q, qd)[4]


def pinocchio_model(robot_dir, gravity=(0.0, 0.0, -9.81)):
    """The PinocchioModel of ``robot_dir/robot.toml``."""
    from gufic_bench.backends.pinocchio_model import PinocchioModel
    from gufic_bench.backends.robot_model import load_robot

    return PinocchioModel(load_robot(robot_dir), gravity)


def as_matrix(g) -> np.ndarray:
    """The 4x4 matrix of a gufic_bench.maths.lie.SE3."""
    out = np.eye(4)
    out[:3, :3], out[:3, 3] = g.R, g.p
    return out
