"""Runs in lockstep (gufic_bench/run/lockstep.py) equal the same runs done one by one: every world
of a batch sees the serial adapter's snapshot, and its run gives the serial run's metrics."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from gufic_bench.backends.pybullet.armature import press_start

from gufic_bench.config.scenario import load_scenario
from gufic_bench.run.lockstep import groups, run_lockstep
from gufic_bench.run.runner import run
from gufic_bench.run.spec import RunSpec
from gufic_bench.seam.backend import load_backend

BATCHED = [name for name in ("mujoco", "pybullet") if load_backend(name).batched]


def variant(seed: int, duration: float, name: str = "plane_circle"):
    """The scenario with its start perturbed by seed (as the predictability study does)."""
    sc = load_scenario(name)
    st = dataclasses.replace(sc.task.start, seed=seed, perturb_position_m=0.002,
                             perturb_rotation_deg=1.0)  # fmt: skip
    return dataclasses.replace(sc, duration=duration, task=dataclasses.replace(sc.task, start=st))


@pytest.mark.parametrize("backend", BATCHED)
def test_every_world_sees_the_serial_snapshot(backend):
    """Two worlds driven by the same torques as two serial adapters, pressing 15 N for 1 s:
    q, q̇, pose, J_b, M, bias, F/T wrench, contact flag and contact wrench, bit for bit."""
    sc = load_scenario("plane_regulation")
    cls = load_backend(backend)
    serial = [cls(sc.scene), cls(sc.scene)]
    q0 = press_start(serial[0], sc.scene, 0.002)  # pads 2 mm above the plane
    starts = np.array([q0, q0 + np.array([0.0, 0.0, 0.0, 0.0, 0.0, 0.02])])
    kd = np.array([100.0, 100.0, 100.0, 5.0, 5.0, 5.0])
    rng = np.random.default_rng(0)
    with cls.open_worlds(sc.scene, None, 2) as worlds:
        st = worlds.reset(starts)
        ss = [b.reset(q) for b, q in zip(serial, starts, strict=True)]
        contact = 0
        for _ in range(1000):
            for i, s in enumerate(ss):
                b = st.world(i)
                for f in ("t", "q", "qd", "p", "R", "J_b", "M", "bias", "wrench", "in_contact",
                          "contact_wrench", "passive_torque"):  # fmt: skip
                    np.testing.assert_array_equal(getattr(b, f), getattr(s, f), err_msg=f)
                contact += s.in_contact
            # press down (the tool's z is the world's −z): gravity compensation and a push
            tau = np.array([s.bias + s.J_b.T @ (np.r_[0, 0, 15.0, 0, 0, 0] - kd * (s.J_b @ s.qd))
                            + rng.normal(0, 0.05, 6) for s in ss])  # fmt: skip
            st = worlds.step(tau, np.arange(2))
            ss = [b.step(t) for b, t in zip(serial, tau, strict=True)]
        assert contact > 300, contact  # steps in contact, both worlds
    for b in serial:
        b.close()


def _assert_same_runs(serial, batched):
    for a, b in zip(serial, batched, strict=True):
        assert (a.status, a.reason, a.steps) == (b.status, b.reason, b.steps), a.spec.run_id
        for k, v in a.metrics.items():
            u = b.metrics[k]
            assert (np.isnan(v) and np.isnan(u)) or u == v, (a.spec.run_id, k, v, u)


@pytest.mark.parametrize("backend", BATCHED)
def test_one_world_equals_its_serial_run(backend):
    spec = RunSpec(variant(3, 2.0), "gufic", backend)
    _assert_same_runs([run(spec)], run_lockstep([spec]))


@pytest.mark.slow
@pytest.mark.parametrize("backend", BATCHED)
def test_a_mixed_batch_of_eight_equals_eight_serial_runs(backend):
    """Three controllers, eight start poses, one run half as long as the others."""
    names = ["gufic", "gic", "ufic", "gufic", "gic", "gufic", "ufic", "gufic"]
    specs = [RunSpec(variant(i, 1.5 if i == 3 else 3.0), c, backend)
             for i, c in enumerate(names)]  # fmt: skip
    # grouped by controller when a suite batches them; run together here, world by world
    assert groups(specs, 64) == [[0, 3, 5, 7], [1, 4], [2, 6]]
    _assert_same_runs([run(s) for s in specs], run_lockstep(specs))


@pytest.mark.slow
@pytest.mark.parametrize("backend", BATCHED)
@pytest.mark.parametrize("controller", ["gufic", "gic", "ufic"])
def test_a_compiled_batch_of_eight_equals_eight_serial_runs(backend, controller):
    """One controller, so its law runs compiled over the batch: eight start poses, one run half
    as long, one with a noisy F/T sensor."""
    specs = []
    for i in range(8):
        sc = variant(i, 1.5 if i == 3 else 3.0)
        if i == 5:
            sc = dataclasses.replace(sc, sensor=dataclasses.replace(
                sc.sensor, force_std_n=0.5, torque_std_nm=0.01, seed=7))  # fmt: skip
        specs.append(RunSpec(sc, controller, backend))
    assert groups(specs, 64) == [list(range(8))]
    _assert_same_runs([run(s) for s in specs], run_lockstep(specs))


def test_runs_are_grouped_by_scene_and_capped():
    a, b = variant(0, 1.0), variant(0, 1.0, "sphere_line")
    specs = [RunSpec(a, "gufic", "mujoco"), RunSpec(b, "gufic", "mujoco"),
             RunSpec(a, "gic", "mujoco"), RunSpec(a, "gufic", "mujoco", "elliptic"),
             RunSpec(a, "gufic", "mujoco", None, "paper"), RunSpec(a, "gufic", "mujoco"),
             RunSpec(a, "gufic", "mujoco", None, "exact"), RunSpec(a, "gic", "mujoco"),
             RunSpec(a, "gufic", "mujoco")]  # fmt: skip
    # the paper and exact presets need the Coriolis matrix, which batches do not carry: runs
    # of their own
    assert groups(specs, 64) == [[0, 5, 8], [1], [2, 7], [3], [4], [6]]
    assert groups(specs, 2) == [[0, 5], [1], [2, 7], [3], [4], [6], [8]]
    assert groups(specs, 1) == [[i] for i in range(9)]


def test_long_runs_make_smaller_batches():
    """The record of a batch stays under lockstep.MEMORY_BUDGET."""
    from gufic_bench.run.lockstep import BYTES_PER_STEP, MEMORY_BUDGET

    sc = variant(0, 1000.0)
    cap = MEMORY_BUDGET // (BYTES_PER_STEP * sc.steps)
    assert 1 <= cap < 64
    assert len(groups([RunSpec(sc, "gufic", "mujoco")] * 64, 64)[0]) == cap


def test_batches_are_spread_over_the_cores():
    from gufic_bench.run.lockstep import spread

    assert spread([[0, 1, 2, 3, 4]], 2) == [[0, 1], [2, 3, 4]]
    assert spread([[0, 1, 2, 3], [4]], 2) == [[0, 1, 2, 3], [4]]
    assert spread([[0], [1]], 4) == [[0], [1]]
    assert spread([[0, 1, 2, 3]], 4) == [[0], [1], [2], [3]]
    assert sorted(i for b in spread([list(range(9))], 3) for i in b) == list(range(9))
