"""The Lie-group identities the paper uses, as tests."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.linalg import expm

from gufic_bench.maths import se3
from gufic_bench.maths.lie import SE3
from tests import reference_maths as rm
from tests.strategies import pose, rotation, spd3, twist, vec3


def as_matrix(R, p):
    g = np.eye(4)
    g[:3, :3], g[:3, 3] = R, p
    return g


@given(vec3)
def test_hat_vee_inverse(w):
    W = rm.hat3(w)
    assert np.allclose(W, -W.T)
    assert np.allclose(rm.vee3(W), w)
    assert np.allclose(W @ np.array([0.3, -0.2, 0.5]), np.cross(w, [0.3, -0.2, 0.5]))


@given(twist)
def test_hat6_vee6_inverse(V):
    assert np.allclose(rm.vee6(rm.hat6(V)), V)


@given(twist)
def test_exp_se3_matches_matrix_exponential(V):
    R, p = se3.exp_se3(V)
    assert np.allclose(as_matrix(R, p), expm(rm.hat6(V)), atol=1e-12)


@given(st.tuples(*[st.floats(-3.1, 3.1)] * 6).map(np.array))
def test_log_exp_inverse(V):
    if np.linalg.norm(V[3:]) >= np.pi - 1e-6:
        return
    R, p = se3.exp_se3(V)
    assert np.allclose(se3.log_se3(R, p), V, atol=1e-9)


@given(pose())
def test_exp_log_inverse(g):
    R, p = g
    R2, p2 = se3.exp_se3(se3.log_se3(R, p))
    assert np.allclose(R2, R, atol=1e-10) and np.allclose(p2, p, atol=1e-10)


def test_log_so3_near_pi():
    for axis in (np.array([1.0, 0, 0]), np.array([1.0, 2.0, -0.5]) / np.sqrt(5.25)):
        for th in (np.pi - 1e-9, np.pi - 1e-4, np.pi - 0.05):
            R = se3.exp_so3(axis * th)
            assert np.allclose(se3.exp_so3(se3.log_so3(R)), R, atol=1e-9)


@given(pose(), twist)
def test_Ad_conjugation(g, V):
    """(g V̂ g⁻¹)^∨ = Ad_g V (paper, Murray et al. Ch. 2.4)."""
    R, p = g
    G = as_matrix(R, p)
    assert np.allclose(rm.vee6(G @ rm.hat6(V) @ np.linalg.inv(G)), rm.Ad(R, p) @ V)
    assert np.allclose(rm.Ad_apply(R, p, V), rm.Ad(R, p) @ V)
    Ri, pi = rm.inverse(R, p)
    assert np.allclose(rm.Ad_inv_apply(R, p, V), rm.Ad(Ri, pi) @ V)


@given(pose(), pose())
def test_Ad_homomorphism(g1, g2):
    """Ad_{g1 g2} = Ad_{g1} Ad_{g2}, Ad_{g⁻¹} = Ad_g⁻¹."""
    R, p = rm.compose(*g1, *g2)
    assert np.allclose(rm.Ad(R, p), rm.Ad(*g1) @ rm.Ad(*g2))
    assert np.allclose(rm.Ad(*rm.inverse(*g1)), np.linalg.inv(rm.Ad(*g1)))


@given(twist, twist)
def test_ad_is_the_lie_bracket(V, W):
    X, Y = rm.hat6(V), rm.hat6(W)
    assert np.allclose(rm.vee6(X @ Y - Y @ X), rm.ad(V) @ W)
    assert np.allclose(rm.ad_apply(V, W), rm.ad(V) @ W)


@given(pose(), pose(), pose(), spd3(), spd3())
def test_f_G_left_invariant(g, gd, gl, Kp, KR):
    """f_G(g, g_d) = f_G(g_l g, g_l g_d) (paper Sec. III-E), and likewise e_G and P."""
    R, p = g
    Rd, pd = gd
    Rl, pl = gl
    R1, p1 = rm.compose(Rl, pl, R, p)
    Rd1, pd1 = rm.compose(Rl, pl, Rd, pd)
    assert np.allclose(rm.f_G(R, p, Rd, pd, Kp, KR), rm.f_G(R1, p1, Rd1, pd1, Kp, KR))
    assert np.allclose(rm.e_G(R, p, Rd, pd), rm.e_G(R1, p1, Rd1, pd1))
    assert np.isclose(rm.potential(R, p, Rd, pd, Kp, KR), rm.potential(R1, p1, Rd1, pd1, Kp, KR))


@settings(max_examples=50)
@given(pose(), pose(), twist, twist, spd3(), spd3())
def test_potential_rate_is_fG_dot_eV(g, gd, V, Vd, Kp, KR):
    """Ṗ = f_Gᵀ e_V with e_V = V − Ad_{g⁻¹g_d} V_d^b, both poses moving (paper, Sec. III-A)."""
    R, p = g
    Rd, pd = gd
    h = 1e-6

    def P_at(s):
        R1, p1 = rm.compose(R, p, *se3.exp_se3(s * V))
        R2, p2 = rm.compose(Rd, pd, *se3.exp_se3(s * Vd))
        return rm.potential(R1, p1, R2, p2, Kp, KR)

    dP = (P_at(h) - P_at(-h)) / (2 * h)
    Rd_ed, pd_ed = se3.relative(R, p, Rd, pd)
    eV = V - rm.Ad(Rd_ed, pd_ed) @ Vd
    assert np.isclose(dP, rm.f_G(R, p, Rd, pd, Kp, KR) @ eV, rtol=1e-5, atol=1e-6)


@given(pose(), pose(), twist)
def test_psi_gradient_is_eG(g, gd, V):
    """∇₁Ψ(g, g_d) = ê_G: dΨ/ds along g exp(sV̂) equals e_Gᵀ V."""
    R, p = g
    Rd, pd = gd
    h = 1e-6

    def psi_at(s):
        R1, p1 = rm.compose(R, p, *se3.exp_se3(s * V))
        return rm.psi(R1, p1, Rd, pd)

    d = (psi_at(h) - psi_at(-h)) / (2 * h)
    assert np.isclose(d, rm.e_G(R, p, Rd, pd) @ V, rtol=1e-5, atol=1e-6)


@given(rotation(), rotation())
def test_psi_is_half_frobenius(R, Rd):
    p, pd = np.array([0.1, -0.2, 0.3]), np.array([0.0, 0.4, -0.1])
    G = np.linalg.inv(as_matrix(Rd, pd)) @ as_matrix(R, p)
    assert np.isclose(rm.psi(R, p, Rd, pd), 0.5 * np.linalg.norm(np.eye(4) - G) ** 2)


@given(
    pose(),
    pose(),
    st.tuples(*[st.floats(0.1, 3000.0)] * 3),
    st.tuples(*[st.floats(0.1, 3000.0)] * 3),
)
def test_f_G_matches_the_matrix_form(g, gd, kp, kr):
    """The control loop's f_G (diagonal gains, closed form) equals the matrix form of eq. 4."""
    (R, p), (Rd, pd) = g, gd
    ref = rm.f_G(R, p, Rd, pd, np.diag(kp), np.diag(kr))
    assert np.allclose(
        se3.f_G(R, p, Rd, pd, np.array(kp), np.array(kr)), ref, rtol=1e-12, atol=1e-9
    )


@given(pose(), pose(), twist)
def test_Ad_inv_relative_matches_Ad_inv(g, gd, V):
    """The control loop's Ad_{(g⁻¹g_d)⁻¹} V equals the matrix form."""
    (R, p), (Rd, pd) = g, gd
    R_ed, p_ed = se3.relative(R, p, Rd, pd)
    assert np.allclose(se3.Ad_inv_relative(R, p, Rd, pd, V), rm.Ad_inv_apply(R_ed, p_ed, V))


# --- the value object outside the loop ---------------------------------------------------------


@given(pose(), pose())
def test_se3_value_object_group_laws(g, h):
    """g⁻¹g = e, (gh)⁻¹ = h⁻¹g⁻¹, between(g, h) = g⁻¹h, and Ad_{gh} = Ad_g Ad_h of the composed."""
    G, H = SE3(*g), SE3(*h)
    e = G.inverse() @ G
    assert np.allclose(e.R, np.eye(3), atol=1e-12) and np.allclose(e.p, 0.0, atol=1e-12)
    a, b = (G @ H).inverse(), H.inverse() @ G.inverse()
    assert np.allclose(rm.as_matrix(a), rm.as_matrix(b), atol=1e-12)
    c = G.between(H)
    assert np.allclose(rm.as_matrix(c), rm.as_matrix(G.inverse() @ H), atol=1e-12)
    GH = G @ H
    assert np.allclose(rm.Ad(GH.R, GH.p), rm.Ad(G.R, G.p) @ rm.Ad(H.R, H.p), atol=1e-10)


@given(twist)
def test_se3_value_object_exp_log_and_points(V):
    if np.linalg.norm(V[3:]) >= np.pi - 1e-6:
        return
    g = SE3.exp(V)
    assert np.allclose(g.log(), V, atol=1e-9)
    x = np.array([[0.1, -0.2, 0.3], [1.0, 2.0, 3.0]])
    assert np.allclose(g.apply(x), (rm.as_matrix(g) @ np.c_[x, np.ones(2)].T).T[:, :3])


def test_rotation_zyx_deg_is_exact_at_quarter_turns_and_matches_the_axes():
    assert np.array_equal(
        se3.rotation_zyx_deg(90.0, 0.0, 180.0), [[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]]
    )
    a, b, c = 20.0, -35.0, 110.0
    R = se3.rot_z(np.radians(a)) @ se3.rot_y(np.radians(b)) @ se3.rot_x(np.radians(c))
    assert np.allclose(se3.rotation_zyx_deg(a, b, c), R, atol=1e-15)


@given(rotation())
def test_quaternion_of_a_rotation_rebuilds_it(R):
    w, x, y, z = se3.quat_wxyz(R)
    assert w >= 0 and np.isclose(w * w + x * x + y * y + z * z, 1.0)
    axis_angle = 2 * np.arctan2(np.linalg.norm([x, y, z]), w)
    v = np.array([x, y, z])
    w_vec = axis_angle * v / np.linalg.norm(v) if np.linalg.norm(v) > 0 else np.zeros(3)
    assert np.allclose(se3.exp_so3(w_vec), R, atol=1e-9)


def test_log_so3_rows_is_log_so3_of_each_matrix():
    """The stacked form gives every row exactly what log_so3 gives its matrix (near 0 and π too)."""
    from gufic_bench.maths.se3 import exp_so3, log_so3, log_so3_rows

    rng = np.random.default_rng(5)
    w = rng.normal(size=(300, 3))
    w[:100] *= 1e-4 / np.linalg.norm(w[:100], axis=1, keepdims=True)  # small angles
    w[100:200] *= (np.pi - 1e-3) / np.linalg.norm(w[100:200], axis=1, keepdims=True)  # near π
    Rs = np.array([exp_so3(x) for x in w])
    np.testing.assert_array_equal(log_so3_rows(Rs), np.array([log_so3(R) for R in Rs]))
