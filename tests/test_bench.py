"""Speed, measured by pytest-benchmark (figures: ``pytest tests/test_bench.py --benchmark-enable``;
the default run executes each benchmark once, as a test that it works). The full closed-loop
figures come from ``python -m gufic_bench bench``."""

from __future__ import annotations

import numpy as np
import pytest

from backends.mujoco_backend import MujocoBackend
from gufic_bench.bench import format_rows, measure
from gufic_bench.controllers import make_controller
from gufic_bench.ik import solve_ik, start_pose
from gufic_bench.scenario import load_scenario


@pytest.fixture(scope="module")
def loop():
    """A MuJoCo plane_circle scene at its start pose, and a state 2 s into a GUFIC run."""
    sc = load_scenario("plane_circle")
    b = MujocoBackend(sc)
    p0, R0 = start_pose(sc)
    q0, _ = solve_ik(b.kinematics, p0, R0, np.array(sc.start.q_guess), b.joint_limits)
    s = b.reset(q0)
    ctrl = make_controller("gufic", sc)
    ctrl.reset(s)
    for _ in range(2000):
        s = b.step(ctrl(s))
    return sc, b, s


@pytest.mark.parametrize("name", ["gufic", "gic"])
def test_controller_step(benchmark, loop, name):
    sc, _, s = loop
    ctrl = make_controller(name, sc)
    ctrl.reset(s)
    tau = benchmark(ctrl, s)
    assert tau.shape == (6,) and np.all(np.isfinite(tau))


def test_mujoco_adapter_step(benchmark, loop):
    _, b, s = loop
    out = benchmark(b.step, s.bias)
    assert np.all(np.isfinite(out.q))


def test_bench_command_measures_every_figure():
    rows = measure(load_scenario("plane_line"), ["mujoco"], ["gufic"], repeat=1, quiet=True)
    (r,) = rows
    assert r.closed_loop_steps_per_s > 0 and r.controller_us > 0 and r.engine_us > 0
    assert "closed loop" in format_rows(rows)
