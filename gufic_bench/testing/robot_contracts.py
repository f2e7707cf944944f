"""The contract every registered robot keeps (gufic_bench.config.robot: built-in, installed, or a
folder), as plain functions for a test file of one's own; ``gufic_bench/testing/test_contracts.py``
and ``tests/test_robot_contracts.py`` run them over every registered robot:

- :func:`check_robot_terms` — the rigid-body terms the laws see, M(q), the bias C(q, q̇)q̇ + g(q)
  and the body Jacobian J_b, equal across MuJoCo, Drake and Pinocchio (which the PyBullet
  backend's snapshot is) to 1e-12 relative at random states, and PyBullet's own M and bias to
  1e-12 (its own J_b from ``getLinkState`` carries ~1e-7: held to equivalence's 1e-6);
- :func:`check_robot_press` — a static 10 N press (backends/contact_fit.py, the engine's
  ``matched`` contact) reads +10 N less the tool's weight along the tool z;
- :func:`check_robot_starts` — every built-in scenario's start is reachable (IK converges within
  the joint limits);
- :func:`check_robot_closed_loop` — a short closed loop of each built-in law on plane_circle
  ends ok on an engine.

Each raises AssertionError saying what differs. They need the engines they name installed.
"""

from __future__ import annotations

import numpy as np

from gufic_bench.base.paths import scenario_files
from gufic_bench.base.schema import read_toml
from gufic_bench.config.robot import load_robot, resolve_robot, tool_mass
from gufic_bench.config.scenario import (
    Scenario,
    load_scenario,
    parse_scenario,
    resolve_scenario_path,
)

#: What each engine's adapter needs installed (a row's skip names it).
ENGINE_PACKAGES = {
    "mujoco": ("mujoco",),
    "pybullet": ("pybullet", "pinocchio"),
    "drake": ("pydrake", "pinocchio"),
}
#: What the press needs besides the engine: backends/contact_fit.py seeds its IK through the
#: PyBullet adapter's armature module, which imports Pinocchio.
PRESS_PACKAGES = ("pinocchio",)
TOL_TERMS = 1e-12
#: PyBullet's own J_b (its link-state pose): equivalence's tolerance.
TOL_PYBULLET_J = 1e-6
#: A settled 10 N press reads the contact force less the tool's weight to this (N).
TOL_PRESS = 0.1
#: IK residual of a reachable start.
TOL_IK = 1e-9
BUILTIN_LAWS = ("gufic", "gic", "ufic")


def robot_scenario(
    robot: str, scenario: str = "plane_circle", seconds: float | None = None
) -> Scenario:
    """Built-in ``scenario`` on ``robot`` (``--robot``), ``seconds`` long if given."""
    if seconds is None:
        return load_scenario(scenario, robot)
    path = resolve_scenario_path(scenario)
    data = read_toml(path, "scenario file")
    data["duration"] = seconds
    return parse_scenario(data, str(path), robot)


def _rel(a, b) -> float:
    scale = float(np.abs(b).max())
    return float(np.abs(a - b).max()) / (scale if scale > 0 else 1.0)


def check_robot_description(robot: str) -> None:
    """robot.toml and its URDF valid: ``robot`` a name or, as ``--robot`` takes it, a path to a
    folder (with a "/" in it)."""
    r = load_robot(resolve_robot("--robot", "robot", str(robot), None))
    assert r.nq == len(r.armature) >= 6, (r.nq, r.armature)
    assert r.q_reference is None or len(r.q_reference) == r.nq


def check_robot_terms(robot: str, n: int = 20, seed: int = 0) -> dict[str, float]:
    """The worst relative error of each term over ``n`` random states; asserts the bounds."""
    from gufic_bench.backends.drake.backend import DrakeBackend
    from gufic_bench.backends.equivalence import _mujoco_terms, _pybullet_terms
    from gufic_bench.backends.mujoco.backend import MujocoBackend
    from gufic_bench.backends.pinocchio_model import PinocchioModel
    from gufic_bench.backends.pybullet.backend import PybulletBackend

    sc = robot_scenario(robot).scene
    mb, pb, db = MujocoBackend(sc), PybulletBackend(sc), DrakeBackend(sc)
    worst: dict[str, float] = {}
    try:
        pm = PinocchioModel(mb.robot, sc.gravity)
        lo, hi = mb.joint_limits
        A = np.diag(pm.armature)
        rng = np.random.default_rng(seed)
        for _ in range(n):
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
                "pybullet own J_b": _rel(bp[2], J),
            }.items():  # fmt: skip
                worst[key] = max(worst.get(key, 0.0), val)
    finally:
        pb.close()
    tol = {k: TOL_PYBULLET_J if k == "pybullet own J_b" else TOL_TERMS for k in worst}
    bad = {k: v for k, v in worst.items() if not v <= tol[k]}
    assert not bad, f"robot {robot}: terms off Pinocchio beyond tolerance: {bad}"
    return worst


def check_robot_press(robot: str, engine: str, force: float = 10.0) -> float:
    """The F/T z reading of a static press of ``force`` on ``engine``; asserts its sign and
    value (the wrench the tool exerts on the surface, in the TCP frame)."""
    from gufic_bench.backends.contact_fit import press
    from gufic_bench.seam.backend import load_backend

    sc = robot_scenario(robot).scene
    be = load_backend(engine)(sc, "matched")  # one physical contact, fitted on every engine
    try:
        reading = press(be, sc, force).reading
    finally:
        be.close()
    expected = force - tool_mass(load_robot(sc.robot_dir)) * abs(sc.gravity[2])
    assert reading > 0 and abs(reading - expected) < TOL_PRESS, (
        f"robot {robot} on {engine}: a {force:g} N press reads {reading:.4f} N, expected "
        f"{expected:.4f} N"
    )
    return reading


def check_robot_starts(robot: str) -> None:
    """Every built-in scenario's start: IK converges within the joint limits (MuJoCo's
    kinematics)."""
    from gufic_bench.backends.mujoco.backend import MujocoBackend
    from gufic_bench.config.start import start_configuration

    for path in scenario_files():
        sc = load_scenario(path, robot)
        mb = MujocoBackend(sc.scene)
        st = start_configuration(sc, mb.kinematics, mb.joint_limits)
        q0, residual = st.q0, st.ik_residual
        lo, hi = mb.joint_limits
        assert residual < TOL_IK, f"robot {robot}, {path.name}: IK residual {residual:.2e}"
        assert np.all(q0 >= lo) and np.all(q0 <= hi), f"robot {robot}, {path.name}: q0 off limits"


def check_robot_closed_loop(robot: str, engine: str, seconds: float = 0.3) -> None:
    """``seconds`` of each built-in law on plane_circle on ``engine`` end ok."""
    from gufic_bench.run.runner import run
    from gufic_bench.run.spec import RunSpec

    sc = robot_scenario(robot, seconds=seconds)
    nq = load_robot(sc.scene.robot_dir).nq
    for controller in BUILTIN_LAWS:
        res = run(RunSpec(scenario=sc, controller=controller, backend=engine))
        assert res.status == "ok", f"robot {robot}, {controller} on {engine}: {res.reason}"
        assert len(res.config["start"]["q0"]) == nq
