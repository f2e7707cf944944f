"""Trajectory derivatives and the velocity field's derivative against finite differences.

The trajectory tests are a contract every registered trajectory kind runs on its ``example()``
(a third-party kind is tested for free); the paper's two trajectories are checked by value."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from gufic_bench.base.registry import TRAJECTORIES as REGISTRY
from gufic_bench.maths import se3
from gufic_bench.maths.fields import transported_wrench
from gufic_bench.trajectories import DesiredState
from gufic_bench.trajectories.circle import CircleTrajectory
from gufic_bench.trajectories.sphere_arc import SphereArcTrajectory
from tests import reference_maths as rm
from tests.reference_maths import velocity_field
from tests.strategies import pose, twist

R0 = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])
#: Every registered kind's example, plus the paper's circle (the world-plane fast path).
TRAJECTORIES = {name: REGISTRY.load(name).example() for name in REGISTRY.names()}
TRAJECTORIES["paper_circle"] = CircleTrajectory(np.array([0.5, 0.0, 0.125]), 0.1, 1.0, R0)


@pytest.mark.parametrize("name", TRAJECTORIES)
@pytest.mark.parametrize("t", [0.0, 1.3, 7.9])
def test_trajectory_twist_matches_finite_differences(name, t):
    """V_d^b = (g_d⁻¹ ġ_d)^∨ and V̇_d^b, both by central differences."""
    traj, h = TRAJECTORIES[name], 1e-5
    d0, dp, dm = traj(t), traj(t + h), traj(t - h)
    R_rel, p_rel = se3.relative(dm.R, dm.p, dp.R, dp.p)
    V_fd = se3.log_se3(R_rel, p_rel) / (2 * h)
    assert np.allclose(d0.V, V_fd, atol=1e-8)
    assert np.allclose(d0.dV, (dp.V - dm.V) / (2 * h), atol=1e-7)


def test_paper_trajectories_start_where_the_paper_says():
    s = SphereArcTrajectory(np.array([0.4, 0.0, -0.1]), 0.304, -np.pi / 4, np.pi / 20, R0)(0.0)
    th = -np.pi / 4
    assert np.allclose(s.p, [0.4, 0.304 * np.sin(th), -0.1 + 0.304 * np.cos(th)])
    assert np.allclose(s.R, R0 @ se3.rot_y(-th))
    c = TRAJECTORIES["paper_circle"](np.pi / 2)
    assert np.allclose(c.p, [0.5, 0.1, 0.125]) and np.allclose(c.R, R0)


@pytest.mark.parametrize("deg", [30.0, -137.0])
def test_a_circle_turned_about_z_is_the_circle_with_a_phase(deg):
    """Turning the task by a about the world z axis: centre R_z c, phase a, R0 → R_z R0. The
    turned circle is the original one turned, to rounding (what the invariance test relies on)."""
    Rz = se3.rotation_zyx_deg(deg, 0.0, 0.0)
    c = np.array([0.5, 0.0, 0.125])
    base = CircleTrajectory(c, 0.1, 1.0, R0)
    turned = CircleTrajectory(Rz @ c, 0.1, 1.0, Rz @ R0, phase=np.radians(deg))
    for t in (0.0, 1.1, 4.7):
        a, b = base(t), turned(t)
        assert np.allclose(Rz @ a.p, b.p, atol=1e-15) and np.allclose(Rz @ a.R, b.R, atol=1e-15)
        assert np.allclose(a.V, b.V, atol=1e-15) and np.allclose(a.dV, b.dV, atol=1e-15)


def test_every_kind_is_a_trajectory_with_a_rotation():
    for name, traj in TRAJECTORIES.items():
        d = traj(0.3)
        assert d.p.shape == (3,) and d.V.shape == (6,) and d.dV.shape == (6,), name
        assert np.allclose(d.R.T @ d.R, np.eye(3)) and np.isclose(np.linalg.det(d.R), 1.0), name


def _flow(R, p, V, s):
    return rm.compose(R, p, *se3.exp_se3(s * V))


@settings(max_examples=60, deadline=None)
@given(pose(), twist, st.sampled_from(list(TRAJECTORIES)), st.floats(0.0, 8.0), st.floats(0, 6))
def test_velocity_field_derivative_matches_finite_differences(g, V, name, t, zeta):
    """d/dt V_d(t, g(t)) along ġ = gV̂ (V constant) equals the closed form of fields.py."""
    R, p = g
    traj, h = TRAJECTORIES[name], 1e-6

    def field_at(s):
        R1, p1 = _flow(R, p, V, s)
        return velocity_field(R1, p1, V, traj(t + s), zeta)[0]

    fd = (field_at(h) - field_at(-h)) / (2 * h)
    Vd, dVd, eG = velocity_field(R, p, V, traj(t), zeta)
    assert np.allclose(dVd, fd, atol=1e-6, rtol=1e-6)
    des = traj(t)
    assert np.allclose(eG, rm.e_G(R, p, des.R, des.p))
    Vs, _ = rm.translated_twist(R, p, V, des)
    assert np.allclose(Vd, Vs - zeta * eG)


@settings(max_examples=40, deadline=None)
@given(pose(), twist, st.sampled_from(list(TRAJECTORIES)), st.floats(0.0, 8.0))
def test_translated_twist_derivative(g, V, name, t):
    R, p = g
    traj, h = TRAJECTORIES[name], 1e-6

    def at(s):
        R1, p1 = _flow(R, p, V, s)
        return rm.translated_twist(R1, p1, V, traj(t + s))[0]

    Vs, dVs = rm.translated_twist(R, p, V, traj(t))
    assert np.allclose(Vs, rm.Ad(*se3.relative(R, p, traj(t).R, traj(t).p)) @ traj(t).V)
    assert np.allclose(dVs, (at(h) - at(-h)) / (2 * h), atol=1e-6, rtol=1e-6)


@given(pose())
def test_velocity_field_descends_psi_for_a_fixed_target(g):
    """With V_d^b = 0, following V = V_d makes Ψ decrease at rate −ζ‖e_G‖² (descent sign)."""
    R, p = g
    des = DesiredState(np.array([0.3, 0.1, 0.2]), np.eye(3), np.zeros(6), np.zeros(6))
    Vd, _, eG = velocity_field(R, p, np.zeros(6), des, 2.0)
    h = 1e-6
    R1, p1 = _flow(R, p, Vd, h)
    R2, p2 = _flow(R, p, Vd, -h)
    rate = (rm.psi(R1, p1, des.R, des.p) - rm.psi(R2, p2, des.R, des.p)) / (2 * h)
    assert np.isclose(rate, -2.0 * eG @ eG, rtol=1e-5, atol=1e-8)
    Vp, _, _ = velocity_field(R, p, np.zeros(6), des, 2.0, sign=-1.0)
    assert np.allclose(Vp, 2.0 * eG)  # as printed: +ζ∇Ψ


@given(pose(), pose(), twist)
def test_force_field_transport_is_dual_adjoint(g, gd, F):
    R, p = g
    des = DesiredState(gd[1], gd[0], np.zeros(6), np.zeros(6))
    R_ed, p_ed = se3.relative(R, p, des.R, des.p)
    expected = rm.Ad(*rm.inverse(R_ed, p_ed)).T @ F
    assert np.allclose(transported_wrench(R, p, des.R, des.p, F), expected)
    # power is preserved: V_d*ᵀ F_d* = V_dᵀ F_d for the transported pair
    Vb = np.array([0.1, -0.2, 0.3, 0.4, 0.0, -0.1])
    Vs = rm.Ad(R_ed, p_ed) @ Vb
    assert np.isclose(Vs @ expected, Vb @ F)
