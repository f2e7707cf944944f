"""Trajectory derivatives and the velocity field's derivative against finite differences."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from gufic_bench import se3
from gufic_bench.fields import force_field, translated_twist, velocity_field
from gufic_bench.trajectories import (
    CircleTrajectory,
    DesiredState,
    LineTrajectory,
    SphereArcTrajectory,
)
from tests.strategies import pose, twist

R0 = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])
TRAJECTORIES = {
    "circle": CircleTrajectory(np.array([0.5, 0.0, 0.125]), 0.1, 1.0, R0),
    "sphere_arc": SphereArcTrajectory(
        np.array([0.4, 0.0, -0.1]), 0.304, -np.pi / 4, np.pi / 20, R0
    ),
    "line": LineTrajectory(np.array([0.5, 0.0, 0.125]), np.array([0.0, 0.05, 0.0]), R0),
}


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


def test_paper_trajectories_start_where_reference_facts_say():
    s = TRAJECTORIES["sphere_arc"](0.0)
    th = -np.pi / 4
    assert np.allclose(s.p, [0.4, 0.304 * np.sin(th), -0.1 + 0.304 * np.cos(th)])
    assert np.allclose(s.R, R0 @ se3.rot_y(-th))
    c = TRAJECTORIES["circle"](np.pi / 2)
    assert np.allclose(c.p, [0.5, 0.1, 0.125]) and np.allclose(c.R, R0)


def _flow(R, p, V, s):
    return se3.compose(R, p, *se3.exp_se3(s * V))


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
    assert np.allclose(eG, se3.e_G(R, p, des.R, des.p))
    Vs, _ = translated_twist(R, p, V, des)
    assert np.allclose(Vd, Vs - zeta * eG)


@settings(max_examples=40, deadline=None)
@given(pose(), twist, st.sampled_from(list(TRAJECTORIES)), st.floats(0.0, 8.0))
def test_translated_twist_derivative(g, V, name, t):
    R, p = g
    traj, h = TRAJECTORIES[name], 1e-6

    def at(s):
        R1, p1 = _flow(R, p, V, s)
        return translated_twist(R1, p1, V, traj(t + s))[0]

    Vs, dVs = translated_twist(R, p, V, traj(t))
    assert np.allclose(Vs, se3.Ad(*se3.relative(R, p, traj(t).R, traj(t).p)) @ traj(t).V)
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
    rate = (se3.psi(R1, p1, des.R, des.p) - se3.psi(R2, p2, des.R, des.p)) / (2 * h)
    assert np.isclose(rate, -2.0 * eG @ eG, rtol=1e-5, atol=1e-8)
    Vp, _, _ = velocity_field(R, p, np.zeros(6), des, 2.0, sign=-1.0)
    assert np.allclose(Vp, 2.0 * eG)  # as printed: +ζ∇Ψ


@given(pose(), pose(), twist)
def test_force_field_transport_is_dual_adjoint(g, gd, F):
    R, p = g
    des = DesiredState(gd[1], gd[0], np.zeros(6), np.zeros(6))
    R_ed, p_ed = se3.relative(R, p, des.R, des.p)
    expected = se3.Ad(*se3.inverse(R_ed, p_ed)).T @ F
    assert np.allclose(force_field(R, p, des, F, transport=True), expected)
    assert force_field(R, p, des, F, transport=False) is F
    # power is preserved: V_d*ᵀ F_d* = V_dᵀ F_d for the transported pair
    Vb = np.array([0.1, -0.2, 0.3, 0.4, 0.0, -0.1])
    Vs = se3.Ad(R_ed, p_ed) @ Vb
    assert np.isclose(Vs @ expected, Vb @ F)
