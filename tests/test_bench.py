"""Speed, measured by pytest-benchmark (figures: ``pytest tests/test_bench.py --benchmark-enable``;
the default run executes each benchmark once, as a test that it works). The full closed-loop
figures come from ``python -m gufic_bench bench``."""

from __future__ import annotations

import dataclasses
import math
import re

import numpy as np
import pytest
from gufic_bench.backends.mujoco.backend import MujocoBackend

from gufic_bench.commands.bench import format_ratios, format_rows, fused_timing, measure
from gufic_bench.config.ik import solve_ik, start_pose
from gufic_bench.config.scenario import load_scenario
from gufic_bench.controllers import make_controller
from gufic_bench.seam.backend import load_backend


@pytest.fixture(scope="module")
def loop():
    """A MuJoCo plane_circle scene at its start pose, and a state 2 s into a GUFIC run."""
    sc = load_scenario("plane_circle")
    b = MujocoBackend(sc.scene)
    p0, R0 = start_pose(sc.task)
    q0, _ = solve_ik(b.kinematics, p0, R0, np.array(sc.task.start.q_guess), b.joint_limits)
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
    assert 0 < r.engine_in_loop_us < r.adapter_us  # the engine's share of the adapter step
    assert "closed loop" in format_rows(rows)
    from gufic_bench.maths import jit

    assert math.isnan(r.fused_us)  # a line has no compiled trajectory kernel: not fused
    if jit.COMPILED:  # a circle on MuJoCo runs fused: its loop's cost and the engine's share
        sc = dataclasses.replace(load_scenario("plane_circle"), duration=0.5)
        f_us, f_engine = fused_timing(sc, "mujoco", "gufic")
        assert 0 < f_engine < f_us
    text = format_ratios(rows)
    assert "mujoco gufic: bare/closed" in text and "[≤ 2.0:" in text


@pytest.mark.parametrize("name", ["mujoco", "pybullet", "drake"])
def test_engine_clock_times_only_the_engine(name):
    """Off by default; once on it accumulates the engine's stepping time, and the steps are the
    same as without it."""
    sc = load_scenario("plane_circle")
    cls = load_backend(name)
    a, b = cls(sc.scene), cls(sc.scene)
    try:
        assert math.isnan(a.engine_seconds)
        b.enable_engine_clock()
        q0 = np.array([0.1, 0.3, -1.8, 0.2, -1.2, 0.5])
        sa, sb = a.reset(q0), b.reset(q0)
        for _ in range(20):
            sa, sb = a.step(sa.bias), b.step(sb.bias)
        np.testing.assert_array_equal(sa.q, sb.q)
        assert 0.0 < b.engine_seconds < 1.0
    finally:
        a.close()
        b.close()


@pytest.mark.slow
def test_a_filled_numba_cache_takes_compiling_off_the_second_run():
    """With the cache filled, a fresh interpreter compiles nothing: every law is loaded from
    the cache (what is asserted is what numba did, not how long it took on this machine); the
    first run's compiling is booked to the laws and to the fused loop."""
    from gufic_bench.commands.compile_time import measure_compile_time
    from gufic_bench.maths import jit

    ct = measure_compile_time("plane_circle", "mujoco", "gufic")
    if not jit.COMPILED:  # NUMBA_DISABLE_JIT=1 or no numba: nothing compiles, nothing to time
        assert ct is None
        return
    assert ct is not None and ct.compiled[0] > 0 and ct.compiled[1] == 0, ct
    assert ct.compile_s > 0.0, ct
    assert ct.split["the laws"] > 0 and ct.split["the fused loop, record and checks"] > 0, ct


def test_the_bench_table_aligns_every_column_with_its_header():
    from gufic_bench.commands.bench import BenchRow

    rows = [BenchRow("drake/hydroelastic_sap", "a_long_plugin_name", 5432.1, 5000.0, 18.25,
                     40.0, 30.0, 25.0),
            BenchRow("mujoco", "gic", 12000.0, 11000.0, 17.7, 39.4, 13.4, 11.9)]  # fmt: skip
    head, _, *lines = format_rows(rows).splitlines()
    ends = [m.end() for m in re.finditer(r"\S+(?: \S+)*(?=\s{2,}|$)", head)]
    for line in lines:
        cells = [m.end() for m in re.finditer(r"\S+", line)]
        # every number ends where its header ends (right-aligned), names start where theirs do
        assert set(ends[2:]) <= set(cells), (head, line)
        assert line.index(line.split()[1]) == head.index("controller")


def test_a_compiled_plugin_row_is_judged_against_gic_in_the_same_run():
    """bench prints each row's closed-loop cost per step against GIC's row of the same engine,
    with the 1.2x target for a CompiledController (docs/compiled.md's pfc) and none otherwise."""
    from gufic_bench.commands.bench import BenchRow

    def row(c, sps):
        return BenchRow("mujoco", c, sps, sps, 5.0, 20.0, 10.0, 14.0)

    text = format_ratios([row("gic", 50_000.0), row("pfc", 40_000.0), row("gufic", 20_000.0)])
    lines = text.splitlines()
    pfc = lines[lines.index(next(ln for ln in lines if "mujoco pfc:" in ln)) + 1]
    assert pfc.strip() == "against gic in this run: 1.25x its closed-loop cost per step " \
        "[≤ 1.2 for a CompiledController: missed]"  # fmt: skip
    gufic = [ln for ln in lines if "against gic" in ln and "2.50x" in ln]
    assert gufic and "CompiledController" not in gufic[0]
    assert sum("against gic" in ln for ln in lines) == 2  # not for gic itself
