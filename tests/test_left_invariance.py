"""Left invariance of the control laws, without an engine: moving the world frame by any g_l
(the robot's pose g → g_l g and the desired trajectory g_d → g_l g_d, with the body-frame
quantities J_b, M, the bias and the wrench unchanged) must not change the torque of a law that
claims it (paper Sec. III-F). Every registered controller that claims it is held to it by the
testing kit (gufic_bench/testing/contracts.py, check_left_invariance, run by tests/test_contracts.py);
here: UFIC, whose Cartesian stiffness lives in the base frame, does not claim it and is shown not
to have it, unless its stiffness is expressed in its set-point's frame."""

from __future__ import annotations

from dataclasses import replace
from types import MappingProxyType

import numpy as np

from gufic_bench.config.scenario import load_scenario
from gufic_bench.controllers import make_controller
from gufic_bench.maths.se3 import exp_so3
from gufic_bench.testing.contracts import snapshots
from gufic_bench.trajectories import DesiredState


class Turned:
    """g_d(t) seen from a world frame moved by g_l = (R_l, p_l): (R_l p_d + p_l, R_l R_d), with
    the same body twists."""

    def __init__(self, traj, R_l, p_l) -> None:
        self.traj, self.R_l, self.p_l = traj, R_l, p_l

    def __call__(self, t: float) -> DesiredState:
        d = self.traj(t)
        return DesiredState(self.R_l @ d.p + self.p_l, self.R_l @ d.R, d.V, d.dV)


def torques(name: str, scenario, R_l=None, p_l=None, n: int = 60) -> np.ndarray:
    sc = scenario
    if R_l is not None:
        sc = replace(sc, task=replace(sc.task, trajectory=Turned(sc.task.trajectory, R_l, p_l)))
    ctrl = make_controller(name, sc)
    states = list(snapshots(scenario, n, seed=4))
    if R_l is not None:
        states = [replace(s, p=R_l @ s.p + p_l, R=R_l @ s.R) for s in states]
    ctrl.reset(states[0])
    return np.array([ctrl(s) for s in states])


def turns():
    rng = np.random.default_rng(9)
    for _ in range(3):
        yield exp_so3(rng.normal(size=3)), rng.normal(size=3)


def test_ufic_is_not_left_invariant_unless_its_stiffness_follows_the_set_point():
    sc = load_scenario("sphere_line")
    R_l, p_l = next(turns())
    world = torques("ufic", sc)
    assert not np.allclose(torques("ufic", sc, R_l, p_l), world, rtol=1e-3, atol=1e-2)
    g = sc.controller_config("ufic")
    g = replace(g, options=MappingProxyType({"stiffness_frame": "desired"}))
    sc = replace(sc, controllers=MappingProxyType({**sc.controllers, "ufic": g}))
    assert np.allclose(torques("ufic", sc, R_l, p_l), torques("ufic", sc), rtol=1e-9, atol=1e-7)
