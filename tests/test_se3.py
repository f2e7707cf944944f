"""The Lie-group identities the paper uses, as tests."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.linalg import expm

from gufic_bench import se3
from tests.strategies import pose, rotation, spd3, twist, vec3


def as_matrix(R, p):
    g = np.eye(4)
    g[:3, :3], g[:3, 3] = R, p
    return g


@given(vec3)
def test_hat_vee_inverse(w):
    W = se3.hat3(w)
    assert np.allclose(W, -W.T)
    assert np.allclose(se3.vee3(W), w)
    assert np.allclose(W @ np.array([0.3, -0.2, 0.5]), np.cross(w, [0.3, -0.2, 0.5]))


@given(twist)
def test_hat6_vee6_inverse(V):
    assert np.allclose(se3.vee6(se3.hat6(V)), V)


@given(twist)
def test_exp_se3_matches_matrix_exponential(V):
    R, p = se3.exp_se3(V)
    assert np.allclose(as_matrix(R, p), expm(se3.hat6(V)), atol=1e-12)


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
    assert np.allclose(se3.vee6(G @ se3.hat6(V) @ np.linalg.inv(G)), se3.Ad(R, p) @ V)
    assert np.allclose(se3.Ad_apply(R, p, V), se3.Ad(R, p) @ V)
    Ri, pi = se3.inverse(R, p)
    assert np.allclose(se3.Ad_inv_apply(R, p, V), se3.Ad(Ri, pi) @ V)


@given(pose(), pose())
def test_Ad_homomorphism(g1, g2):
    """Ad_{g1 g2} = Ad_{g1} Ad_{g2}, Ad_{g⁻¹} = Ad_g⁻¹."""
    R, p = se3.compose(*g1, *g2)
    assert np.allclose(se3.Ad(R, p), se3.Ad(*g1) @ se3.Ad(*g2))
    assert np.allclose(se3.Ad(*se3.inverse(*g1)), np.linalg.inv(se3.Ad(*g1)))


@given(twist, twist)
def test_ad_is_the_lie_bracket(V, W):
    X, Y = se3.hat6(V), se3.hat6(W)
    assert np.allclose(se3.vee6(X @ Y - Y @ X), se3.ad(V) @ W)
    assert np.allclose(se3.ad_apply(V, W), se3.ad(V) @ W)


@given(pose(), pose(), pose(), spd3(), spd3())
def test_f_G_left_invariant(g, gd, gl, Kp, KR):
    """f_G(g, g_d) = f_G(g_l g, g_l g_d) (paper Sec. III-E), and likewise e_G and P."""
    R, p = g
    Rd, pd = gd
    Rl, pl = gl
    R1, p1 = se3.compose(Rl, pl, R, p)
    Rd1, pd1 = se3.compose(Rl, pl, Rd, pd)
    assert np.allclose(se3.f_G(R, p, Rd, pd, Kp, KR), se3.f_G(R1, p1, Rd1, pd1, Kp, KR))
    assert np.allclose(se3.e_G(R, p, Rd, pd), se3.e_G(R1, p1, Rd1, pd1))
    assert np.isclose(se3.potential(R, p, Rd, pd, Kp, KR), se3.potential(R1, p1, Rd1, pd1, Kp, KR))


@settings(max_examples=50)
@given(pose(), pose(), twist, twist, spd3(), spd3())
def test_potential_rate_is_fG_dot_eV(g, gd, V, Vd, Kp, KR):
    """Ṗ = f_Gᵀ e_V with e_V = V − Ad_{g⁻¹g_d} V_d^b, both poses moving (paper, Sec. III-A)."""
    R, p = g
    Rd, pd = gd
    h = 1e-6

    def P_at(s):
        R1, p1 = se3.compose(R, p, *se3.exp_se3(s * V))
        R2, p2 = se3.compose(Rd, pd, *se3.exp_se3(s * Vd))
        return se3.potential(R1, p1, R2, p2, Kp, KR)

    dP = (P_at(h) - P_at(-h)) / (2 * h)
    Rd_ed, pd_ed = se3.relative(R, p, Rd, pd)
    eV = V - se3.Ad(Rd_ed, pd_ed) @ Vd
    assert np.isclose(dP, se3.f_G(R, p, Rd, pd, Kp, KR) @ eV, rtol=1e-5, atol=1e-6)


@given(pose(), pose(), twist)
def test_psi_gradient_is_eG(g, gd, V):
    """∇₁Ψ(g, g_d) = ê_G: dΨ/ds along g exp(sV̂) equals e_Gᵀ V."""
    R, p = g
    Rd, pd = gd
    h = 1e-6

    def psi_at(s):
        R1, p1 = se3.compose(R, p, *se3.exp_se3(s * V))
        return se3.psi(R1, p1, Rd, pd)

    d = (psi_at(h) - psi_at(-h)) / (2 * h)
    assert np.isclose(d, se3.e_G(R, p, Rd, pd) @ V, rtol=1e-5, atol=1e-6)


@given(rotation(), rotation())
def test_psi_is_half_frobenius(R, Rd):
    p, pd = np.array([0.1, -0.2, 0.3]), np.array([0.0, 0.4, -0.1])
    G = np.linalg.inv(as_matrix(Rd, pd)) @ as_matrix(R, p)
    assert np.isclose(se3.psi(R, p, Rd, pd), 0.5 * np.linalg.norm(np.eye(4) - G) ** 2)


@given(
    pose(),
    pose(),
    st.tuples(*[st.floats(0.1, 3000.0)] * 3),
    st.tuples(*[st.floats(0.1, 3000.0)] * 3),
)
def test_f_G_diag_matches_f_G(g, gd, kp, kr):
    """The scalar fast path of the control loop equals the matrix form of eq. 4."""
    (R, p), (Rd, pd) = g, gd
    ref = se3.f_G(R, p, Rd, pd, np.diag(kp), np.diag(kr))
    assert np.allclose(se3.f_G_diag(R, p, Rd, pd, kp, kr), ref, rtol=1e-12, atol=1e-9)


@given(pose(), pose(), twist)
def test_Ad_inv_relative_terms_matches_Ad_inv(g, gd, V):
    """The control loop's scalar Ad_{(g⁻¹g_d)⁻¹} V equals the matrix form."""
    (R, p), (Rd, pd) = g, gd
    R_ed, p_ed = se3.relative(R, p, Rd, pd)
    q, d = se3.error_terms(R, p, Rd, pd)
    assert np.allclose(se3.Ad_inv_relative_terms(q, d, V.tolist()), se3.Ad_inv_apply(R_ed, p_ed, V))
