"""Contracts every registered robot meets (gufic_bench.config.robot.robot_names: built-in and
installed), as the testing kit's contracts run over every controller:

- the rigid-body terms the laws see — M(q), the bias C(q, q̇)q̇ + g(q) and the body Jacobian J_b
  — equal across MuJoCo, Drake and Pinocchio (which the PyBullet backend's snapshot is) to 1e-12
  relative at random states, and PyBullet's own M and bias to 1e-12 (its own J_b and TCP pose
  from ``getLinkState`` carry ~1e-7 and are held to equivalence's 1e-6);
- a static 10 N press (backends/contact_fit.py, each engine's ``matched`` contact) reads +10 N
  less the tool's weight along the tool z on every engine;
- every built-in scenario's start is reachable (IK converges within the joint limits);
- a 0.3 s closed loop of each built-in law on plane_circle ends ok on every engine.

An engine that is not installed is skipped with its reason; a robot never is.
"""

from __future__ import annotations

import numpy as np
import pytest

from gufic_bench.base.paths import scenario_files
from gufic_bench.base.schema import read_toml
from gufic_bench.config.robot import load_robot, robot_folder, robot_names, tool_mass
from gufic_bench.config.scenario import load_scenario, parse_scenario, resolve_scenario_path

ROBOTS = robot_names()
ENGINES = ("mujoco", "pybullet", "drake")
#: What each engine needs (the skip's stated reason).
NEEDS = {"mujoco": "mujoco", "pybullet": "pybullet", "drake": "pydrake"}
TOL_TERMS = 1e-12
#: The press reads the contact force less the tool's weight to this (N): a settled press.
TOL_PRESS = 0.1


def engine(name: str) -> None:
    pytest.importorskip(NEEDS[name], reason=f"the {name} engine is not installed")
    if name != "mujoco":
        pytest.importorskip("pinocchio", reason=f"the {name} backend needs pin (Pinocchio)")


def scene(robot: str, scenario: str = "plane_circle"):
    return load_scenario(scenario, robot).scene


def short(robot: str, seconds: float, scenario: str = "plane_circle"):
    path = resolve_scenario_path(scenario)
    data = read_toml(path, "scenario file")
    data["duration"] = seconds
    return parse_scenario(data, str(path), robot)


def _rel(a, b) -> float:
    scale = float(np.abs(b).max())
    return float(np.abs(a - b).max()) / (scale if scale > 0 else 1.0)


@pytest.mark.parametrize("robot", ROBOTS)
def test_robot_description_is_valid(robot):
    r = load_robot(robot_folder(robot))
    assert r.nq == len(r.armature) >= 6
    assert r.q_reference is None or len(r.q_reference) == r.nq


@pytest.mark.parametrize("robot", ROBOTS)
def test_rigid_body_terms_equal_across_engines(robot):
    """M, bias and J_b of the MuJoCo and Drake snapshots, and PyBullet's own M and bias,
    against Pinocchio at 20 random states."""
    for e in ENGINES:
        engine(e)
    from gufic_bench.backends.drake.backend import DrakeBackend
    from gufic_bench.backends.equivalence import _mujoco_terms, _pybullet_terms
    from gufic_bench.backends.mujoco.backend import MujocoBackend
    from gufic_bench.backends.pinocchio_model import PinocchioModel
    from gufic_bench.backends.pybullet.backend import PybulletBackend

    sc = scene(robot)
    mb, pb, db = MujocoBackend(sc), PybulletBackend(sc), DrakeBackend(sc)
    try:
        pm = PinocchioModel(mb.robot, sc.gravity)
        lo, hi = mb.joint_limits
        A = np.diag(pm.armature)
        rng = np.random.default_rng(0)
        worst: dict[str, float] = {}
        for _ in range(20):
            q, qd = rng.uniform(lo, hi), rng.uniform(-2.0, 2.0, len(lo))
            _, _, J, M, bias = pm.compute(q, qd)
            db.plant.SetPositions(db.ctx, q)
            db.plant.SetVelocities(db.ctx, qd)
            s = db._snapshot()
            mj = _mujoco_terms(mb, q, qd)
            bp = _pybullet_terms(pb, q, qd)
            for key, val in {
                "mujoco J_b": _rel(mj[2], J), "mujoco M": _rel(mj[3], M),
                "mujoco bias": _rel(mj[4], bias),
                "drake J_b": _rel(s.J_b, J), "drake M": _rel(s.M, M), "drake bias": _rel(s.bias, bias),
                "pybullet M": _rel(bp[3], M - A), "pybullet bias": _rel(bp[4], bias),
                "pybullet own J_b": _rel(bp[2], J) * 1e-6,  # held to 1e-6: scaled to the 1e-12 bar
            }.items():  # fmt: skip
                worst[key] = max(worst.get(key, 0.0), val)
    finally:
        pb.close()
    bad = {k: v for k, v in worst.items() if not v <= TOL_TERMS}
    assert not bad, bad


@pytest.mark.parametrize("backend", ENGINES)
@pytest.mark.parametrize("robot", ROBOTS)
def test_static_press_sensor_sign(robot, backend):
    """Pressing 10 N down onto the plane, the F/T sensor reads +10 N less the tool's weight
    along the tool z: the wrench the tool exerts on the surface, in the TCP frame."""
    engine(backend)
    from gufic_bench.backends.contact_fit import press

    from gufic_bench.seam.backend import load_backend

    sc = scene(robot)
    be = load_backend(backend)(sc, "matched")  # one physical contact, fitted on every engine
    try:
        pressed = press(be, sc, 10.0)
    finally:
        getattr(be, "close", lambda: None)()
    expected = 10.0 - tool_mass(load_robot(sc.robot_dir)) * abs(sc.gravity[2])
    assert pressed.reading > 0
    assert abs(pressed.reading - expected) < TOL_PRESS, (pressed.reading, expected)


@pytest.mark.parametrize("robot", ROBOTS)
def test_every_builtin_scene_start_is_reachable(robot):
    """IK reaches every built-in scenario's start pose within the joint limits."""
    engine("mujoco")
    from gufic_bench.backends.mujoco.backend import MujocoBackend

    from gufic_bench.run.runner import _start_configuration

    for path in scenario_files():
        sc = load_scenario(path, robot)
        mb = MujocoBackend(sc.scene)
        q0, residual, _, _ = _start_configuration(sc, mb)
        lo, hi = mb.joint_limits
        assert residual < 1e-9, (path.name, residual)
        assert np.all(q0 >= lo) and np.all(q0 <= hi), path.name


@pytest.mark.parametrize("backend", ENGINES)
@pytest.mark.parametrize("robot", ROBOTS)
def test_short_closed_loop_ok(robot, backend):
    """0.3 s of each built-in law on plane_circle ends ok."""
    engine(backend)
    from gufic_bench.run.runner import run
    from gufic_bench.run.spec import RunSpec

    sc = short(robot, 0.3)
    for controller in ("gufic", "gic", "ufic"):
        res = run(RunSpec(scenario=sc, controller=controller, backend=backend))
        assert res.status == "ok", (controller, res.reason)
        assert len(res.config["start"]["q0"]) == load_robot(sc.scene.robot_dir).nq
