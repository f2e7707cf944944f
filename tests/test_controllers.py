"""The control laws against the independent oracle (tests/oracle.py): the paper's equations in the
plainest matrix form, sharing no code with the package but the snapshot type.

Along random states (random joint state, invertible body Jacobian, inertia, Coriolis matrix, J̇_b
and contact-like wrenches; 300 steps with the internal states carried along) and along a closed
loop on MuJoCo, the package's torques, set-points, integrals and tank energies equal the
oracle's to 1e-12 (relative to the torque's size), for the ``paper`` and ``published`` presets,
with tanks that start full (β_f = 0 is reached), nominal, or inside the margin (α < 1), so that
both tank switches, the shaping's ρ = 0 and the exact eq. 18 are all exercised.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from gufic_bench.config.scenario import load_scenario
from gufic_bench.controllers import make_controller
from gufic_bench.testing.contracts import snapshots
from tests.oracle import PAPER, PUBLISHED, OracleGIC, OracleGUFIC, homogeneous

#: The paper's F/T filter as printed (Sec. IV): 2nd order, 5 Hz cutoff, read as Butterworth.
PAPER_FILTER = (2 * math.pi * 5.0, 1 / math.sqrt(2))
TANKS = {  # (initial, lower, margin, upper) per start
    "nominal": None,
    "full": (20.0, 0.5, 1.0, 20.0),  # at the upper bound: β = 0 once it fills
    "low": (1.0, 0.5, 1.0, 20.0),  # inside the margin: α < 1
}


def _tank(spec):
    return (spec.initial, spec.lower, spec.margin, spec.upper)


def oracle_for(sc, g, preset):
    gains = {"K_p": g.K_p, "K_R": g.K_R, "K_d": g.K_d, "zeta": g.zeta, "force_kp": g.force_kp,
             "force_kd": g.force_kd, "force_ki": g.force_ki, "force_tank": _tank(g.force_tank),
             "impedance_tank": _tank(g.impedance_tank)}  # fmt: skip
    filt = PAPER_FILTER if preset == "paper" else (sc.task.filter.natural_frequency, 1.0)
    opts = PAPER if preset == "paper" else PUBLISHED
    return OracleGUFIC(gains, sc.task.desired_wrench, filt, sc.dt, opts)


def with_tanks(g, tanks):
    if tanks is None:
        return g
    from gufic_bench.maths.tanks import TankSpec

    spec = TankSpec(*tanks)
    return replace(g, force_tank=spec, impedance_tank=spec)


def desired(sc, t):
    d = sc.task.trajectory(t)
    return homogeneous(d.R, d.p), d.V, d.dV


def compare(ctrl, oracle, s, sc):
    tau = ctrl(s)
    tau_o = oracle(s, *desired(sc, s.t))
    scale = max(1.0, np.abs(tau_o).max())
    assert np.abs(tau - tau_o).max() <= 1e-12 * scale, (tau, tau_o)
    assert np.abs(ctrl.p_set - oracle.g_set[:3, 3]).max() <= 1e-12
    assert np.abs(ctrl.R_set - oracle.g_set[:3, :3]).max() <= 1e-12
    assert np.abs(ctrl.packed("integral") - oracle.I).max() <= 1e-12
    assert ctrl.tank_f == pytest.approx(oracle.tf.T, rel=1e-12)
    assert ctrl.tank_i == pytest.approx(oracle.ti.T, rel=1e-12)


@pytest.mark.parametrize("scenario_name", ["plane_circle", "sphere_line"])
@pytest.mark.parametrize("preset", ["paper", "published"])
@pytest.mark.parametrize("tanks", list(TANKS))
def test_gufic_equals_the_oracle_along_random_states(scenario_name, preset, tanks):
    sc = load_scenario(scenario_name)
    g = with_tanks(sc.controller_config("gufic"), TANKS[tanks])
    ctrl = make_controller("gufic", replace(sc, controllers={**sc.controllers, "gufic": g}), preset)
    oracle = oracle_for(sc, g, preset)
    states = list(snapshots(sc, 300, seed=7))
    ctrl.reset(states[0])
    oracle.reset(states[0], desired(sc, 0.0)[0])
    for s in states:
        compare(ctrl, oracle, s, sc)
    expected = {"gamma_f=0", "gamma_f=1", "gamma_i=0", "gamma_i=1"}
    expected |= {"full": {"beta_f=0"}, "low": {"alpha_f<1", "alpha_i<1"}, "nominal": set()}[tanks]
    if preset == "published":
        expected.add("rho=0")
    assert expected <= oracle.seen, expected - oracle.seen


@pytest.mark.parametrize("preset", ["paper", "published"])
def test_gic_equals_the_oracle_along_random_states(preset):
    sc = load_scenario("sphere_line")
    ctrl = make_controller("gic", sc, preset)
    g = sc.controller_config("gic")
    oracle = OracleGIC({"K_p": g.K_p, "K_R": g.K_R, "K_d": g.K_d},
                       "exact" if preset == "paper" else "bias")  # fmt: skip
    for s in snapshots(sc, 50, seed=3):
        tau, tau_o = ctrl(s), oracle(s, *desired(sc, s.t))
        assert np.abs(tau - tau_o).max() <= 1e-12 * max(1.0, np.abs(tau_o).max())


@pytest.mark.parametrize("preset", ["paper", "published"])
def test_gufic_equals_the_oracle_along_a_closed_loop(preset):
    """1 s of plane_circle on MuJoCo (start, approach, first contact), the snapshot's C and J̇_b
    from Pinocchio: each step the oracle, carried along with the same snapshots, gives the same
    torque."""
    from gufic_bench.backends.mujoco.backend import MujocoBackend

    from gufic_bench.config.start import start_configuration

    sc = load_scenario("plane_circle")
    g = sc.controller_config("gufic")
    ctrl = make_controller("gufic", sc, preset)
    oracle = oracle_for(sc, g, preset)
    backend = MujocoBackend(sc.scene)
    backend.enable_coriolis()
    q0 = start_configuration(sc, backend.kinematics, backend.joint_limits).q0
    s = backend.reset(q0)
    ctrl.reset(s)
    oracle.reset(s, desired(sc, 0.0)[0])
    contact = False
    for _ in range(1000):
        tau = ctrl(s)
        tau_o = oracle(s, *desired(sc, s.t))
        assert np.abs(tau - tau_o).max() <= 1e-12 * max(1.0, np.abs(tau_o).max())
        s = backend.step(tau)
        contact |= s.in_contact
    assert contact
