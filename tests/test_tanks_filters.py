"""Tank logic at each branch, and the F/T filter's step response."""

from __future__ import annotations

import math

import numpy as np
import pytest

from gufic_bench.maths import tanks
from gufic_bench.maths.filters import WrenchFilter
from gufic_bench.maths.tanks import EnergyTank


def tank(T: float, lower=0.5, margin=1.0, upper=20.0, integration="state") -> EnergyTank:
    return EnergyTank(T, lower, margin, upper, integration)


class Flow:
    """A port's result by name: (scale, energy_rate, gamma, alpha, beta)."""

    def __init__(self, values):
        self.scale, self.energy_rate, self.gamma, self.alpha, self.beta = values


def force_port(t: EnergyTank, power: float) -> Flow:
    return Flow(tanks.force_port(t.energy, t.lower, t.margin, t.upper, power))


def impedance_port(t: EnergyTank, power: float, dissipation: float) -> Flow:
    return Flow(tanks.impedance_port(t.energy, t.lower, t.margin, t.upper, power, dissipation))


@pytest.mark.parametrize(
    ("T", "alpha"),
    [(10.0, 1.0), (1.5, 1.0), (1.0, 0.5), (0.75, 0.5 * (1 - math.cos(math.pi / 4))), (0.5, 0.0)],
)
def test_alpha_branches(T, alpha):
    assert tank(T).alpha() == pytest.approx(alpha, abs=1e-12)


def test_alpha_below_lower_bound_is_zero():
    t = tank(1.0)
    t.x = math.sqrt(2 * 0.3)
    assert t.alpha() == 0.0


def test_beta_branches():
    assert tank(19.99).beta() == 1.0
    t = tank(20.0)
    t.x = math.sqrt(2 * 20.5)
    assert t.beta() == 0.0


def test_force_port_dissipating_fills_tank_at_full_command():
    flow = force_port(tank(5.0), power=-3.0)  # (V^b)ᵀF_f < 0: γ_f = 1
    assert (flow.gamma, flow.scale) == (1.0, 1.0)
    assert flow.energy_rate == pytest.approx(3.0)


def test_force_port_full_tank_stops_filling():
    t = tank(20.0)
    t.x = math.sqrt(2 * 21.0)
    flow = force_port(t, power=-3.0)
    assert flow.beta == 0.0 and flow.energy_rate == 0.0 and flow.scale == 1.0


def test_force_port_injecting_drains_and_scales_near_empty():
    full = force_port(tank(5.0), power=2.0)  # γ_f = 0, α = 1: full command, tank pays
    assert (full.gamma, full.scale, full.energy_rate) == (0.0, 1.0, -2.0)
    low = force_port(tank(1.0), power=2.0)  # inside the margin: α = ½
    assert low.scale == pytest.approx(0.5) and low.energy_rate == pytest.approx(-1.0)
    t = tank(1.0)
    t.x = math.sqrt(2 * 0.4)  # below the lower bound: no more injection
    empty = force_port(t, power=2.0)
    assert empty.scale == 0.0 and empty.energy_rate == 0.0


def test_impedance_port_branches():
    # γ_i = 1 (power > 0): full field, tank gains power + damping
    f = impedance_port(tank(5.0), power=2.0, dissipation=0.5)
    assert (f.gamma, f.scale, f.energy_rate) == (1.0, 1.0, 2.5)
    # γ_i = 0: tank pays −power scaled by α, still gains damping
    f = impedance_port(tank(1.0), power=-2.0, dissipation=0.5)
    assert f.scale == pytest.approx(0.5) and f.energy_rate == pytest.approx(0.5 - 1.0)
    # overflow: β = 0 blocks filling but not draining
    t = tank(20.0)
    t.x = math.sqrt(2 * 21.0)
    f = impedance_port(t, power=-2.0, dissipation=0.5)
    assert f.energy_rate == pytest.approx(-2.0)


@pytest.mark.parametrize("integration", ["state", "energy"])
def test_tank_integration(integration):
    t = tank(10.0, integration=integration)
    x0 = t.x
    t.integrate(energy_rate=2.0, dt=0.01)
    if integration == "state":
        assert t.x == pytest.approx(x0 + 2.0 / x0 * 0.01)
    else:
        assert t.energy == pytest.approx(10.02)


def test_tank_rejects_inverted_bounds():
    with pytest.raises(ValueError):
        EnergyTank(10.0, lower=5.0, margin=1.0, upper=4.0)


def test_filter_step_response_is_critically_damped_second_order():
    """y(t) = 1 − e^{−ωt}(1 + ωt), ẏ = ω²t e^{−ωt}: exact at the samples (ZOH of a step)."""
    w, dt = 5.0, 0.001
    f = WrenchFilter(w, dt)
    u = np.full(6, 10.0)
    for k in range(1, 2001):
        f.update(u)
        if k in (1, 10, 200, 500, 2000):
            t = k * dt
            assert np.allclose(f.y, 10.0 * (1 - math.exp(-w * t) * (1 + w * t)), rtol=1e-10)
            assert np.allclose(f.yd, 10.0 * w * w * t * math.exp(-w * t), rtol=1e-9)
    assert np.all(np.diff(np.array([f.y[0]])) >= 0)


def test_filter_never_overshoots_and_has_unit_dc_gain():
    f = WrenchFilter(5.0, 0.001)
    ys = []
    for _ in range(5000):
        f.update(np.ones(6))
        ys.append(f.y[0])
    ys = np.array(ys)
    assert ys.max() <= 1.0 + 1e-12 and np.all(np.diff(ys) >= -1e-15)
    assert ys[-1] == pytest.approx(1.0, abs=1e-8)


def test_passivity_audit_of_a_conservative_and_an_active_system():
    """The audit on hand-made logs: a spring-mass exchange with no port power has no gap;
    energy that appears from nowhere shows up as the residual and as energy created."""
    from types import SimpleNamespace

    from gufic_bench.maths.passivity import Audit, audit, impedance_storage

    n, dt = 200, 1e-3
    eye = np.tile(np.eye(6), (n, 1, 1))
    t = np.arange(n) * dt
    qd = np.zeros((n, 6))
    qd[:, 0] = np.cos(t)  # ½v² + ½x² with x = sin t, unit mass and stiffness: constant energy
    p = np.zeros((n, 3))
    p[:, 0] = np.sin(t)
    R = np.tile(np.eye(3), (n, 1, 1))
    log = SimpleNamespace(J=eye, M=eye, V=qd, R=R, p=p)  # J_b = I: V^b = q̇
    S = impedance_storage(log, np.zeros((n, 6)), R, np.zeros((n, 3)), np.ones(3), np.ones(3))
    a = audit(dt, qd, S, np.zeros((n, 6)))
    assert np.allclose(a.storage, 0.5) and abs(a.residual) < 1e-12 and a.created < 1e-12
    z = np.zeros(n)
    pumped = Audit(np.linspace(0.0, 2.0, n), z, np.linspace(0.0, 2.0, n), z, z)
    assert pumped.residual == 2.0 and pumped.created == 2.0
    z = np.zeros(3)
    hidden = Audit(z, z, np.array([0.0, -5.0, -4.0]), z, z)
    assert hidden.residual == 0.0 and hidden.created == 1.0
    # 5 J dissipated by the engine's damping and 1 J by the law's own account, then 1 J back:
    # booked, nothing was destroyed and 1 J was created
    booked = Audit(z, z, np.array([0.0, -6.0, -5.0]), np.array([0.0, -5.0, -5.0]),
                   np.array([0.0, 1.0, 1.0]))  # fmt: skip
    assert np.allclose(booked.balance, [0.0, 0.0, 1.0]) and booked.created_booked == 1.0
