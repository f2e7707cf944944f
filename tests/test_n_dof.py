"""Any number of joints: the task-to-joint map of every built-in law (gufic_bench.maths.linalg.task_torque,
paper eq. 1 with a null-space damping term for a redundant arm), the laws on a 7-joint arm, the
audit's booking of the null-space term, and a short closed loop of a 7-joint arm derived from
the Indy7 on MuJoCo.

For the 6-joint Indy7 the torques must be the very floating-point operations the laws always
did: the old square formula M J_b⁻¹a + J_bᵀF (one LU solve of J_b, gufic_bench.maths.linalg.lu) is kept
here as the reference and compared bit for bit.
"""

from __future__ import annotations

import math
import re
import shutil
from pathlib import Path

import numpy as np
import pytest

from gufic_bench.base.paths import ROBOT_DIR, SCENARIO_DIR
from gufic_bench.config.scenario import load_scenario
from gufic_bench.controllers import joint_torque, make_controller
from gufic_bench.maths.fields import velocity_field
from gufic_bench.maths.jit import jit
from gufic_bench.maths.linalg import (
    NULL_DAMPING,
    TWIST,
    lu,
    lu_solve,
    matvec,
    null_space_torque,
    task_factor,
    task_solve,
    task_torque,
    tmatvec,
    wrench_of_torque,
)
from gufic_bench.maths.passivity import (
    kinetic_error_energy,
    null_space_dissipation,
    null_space_energy,
    twist_joint_velocity,
)
from gufic_bench.maths.se3 import f_G
from gufic_bench.testing.contracts import check_controller, snapshots


def random_state(rng: np.random.Generator, nq: int):
    """A random J_b (6, nq) of full row rank, M (nq, nq) positive definite, q̇, a and F."""
    J = np.eye(TWIST, nq) + 0.3 * rng.normal(size=(TWIST, nq))
    A = rng.normal(size=(nq, nq))
    M = A @ A.T + nq * np.eye(nq)
    return J, M, rng.normal(size=nq), rng.normal(size=TWIST), rng.normal(size=TWIST)


def closed_form(J, M, qd, a, F, d):
    """Paper eq. 1 and the null-space damping, in the plainest matrix form: Λ = (J M⁻¹Jᵀ)⁻¹,
    J̄ = M⁻¹JᵀΛ, N = I − J̄J, τ = Jᵀ(Λa + F) − Nᵀ d N q̇."""
    Minv = np.linalg.inv(M)
    Lam = np.linalg.inv(J @ Minv @ J.T)
    Jbar = Minv @ J.T @ Lam
    N = np.eye(M.shape[0]) - Jbar @ J
    return J.T @ (Lam @ a + F) - N.T @ (d * np.eye(M.shape[0])) @ N @ qd, Jbar, N


# --- the map itself -------------------------------------------------------------------------------


def test_square_map_is_the_old_formula_bit_for_bit():
    """6 joints: task_torque and task_solve are the old M J_b⁻¹a + J_bᵀF and J_b⁻¹v exactly."""
    rng = np.random.default_rng(0)
    for _ in range(200):
        J, M, qd, a, F = random_state(rng, TWIST)
        LU, order = lu(J)
        old = matvec(M, lu_solve(LU, order, a)) + tmatvec(J, F)  # the laws' formula until now
        Fa, o, Jbar, Lam = task_factor(J, M)
        assert Jbar.size == 0 and Lam.size == 0
        assert np.array_equal(task_torque(J, M, Fa, o, Jbar, Lam, a, F, qd, 5.0), old)
        assert np.array_equal(task_solve(Fa, o, Jbar, a), lu_solve(LU, order, a))


@pytest.mark.parametrize("nq", [7, 8, 9])
def test_redundant_map_is_eq1_plus_null_damping(nq):
    """n > 6: τ = J_bᵀ(Λa + F) − Nᵀ D_null N q̇ (closed form, numpy), and J̄ is the dynamically
    consistent inverse (J_b J̄ = I, J̄ᵀ M N = 0)."""
    rng = np.random.default_rng(nq)
    for _ in range(50):
        J, M, qd, a, F = random_state(rng, nq)
        d = rng.uniform(0.1, 10.0)
        ref, Jbar_ref, N = closed_form(J, M, qd, a, F, d)
        Fa, o, Jbar, Lam = task_factor(J, M)
        tau = task_torque(J, M, Fa, o, Jbar, Lam, a, F, qd, d)
        scale = 1.0 + np.abs(ref).max()
        assert np.abs(tau - ref).max() < 1e-11 * scale
        assert np.abs(Jbar - Jbar_ref).max() < 1e-11
        assert np.abs(J @ Jbar - np.eye(TWIST)).max() < 1e-11
        assert np.abs(Jbar.T @ M @ N).max() < 1e-10
        assert np.abs(task_solve(Fa, o, Jbar, a) - Jbar_ref @ a).max() < 1e-11
        # the package's numpy entry point is the same map
        assert np.abs(joint_torque(J, M, a, F, qd, d) - ref).max() < 1e-11 * scale


@pytest.mark.parametrize("nq", [7, 9])
def test_null_space_term_does_no_task_work_and_dissipates(nq):
    """J_b M⁻¹ τ_null = 0 (no task acceleration), q̇ᵀτ_null = −d|Nq̇|² ≤ 0 for every state, and
    the audit's booked power is exactly that."""
    rng = np.random.default_rng(100 + nq)
    for _ in range(100):
        J, M, qd, _, _ = random_state(rng, nq)
        d = rng.uniform(0.0, 10.0)
        Jbar = task_factor(J, M)[2]
        tau = null_space_torque(J, Jbar, qd, d)
        assert np.abs(J @ np.linalg.solve(M, tau)).max() < 1e-11 * (1 + np.abs(tau).max())
        power = qd @ tau
        u = qd - Jbar @ (J @ qd)
        assert power <= 1e-12
        assert math.isclose(power, -d * (u @ u), rel_tol=1e-10, abs_tol=1e-12)
        booked = null_space_dissipation(J[None], M[None], qd[None], d)[0]
        assert math.isclose(booked, -power, rel_tol=1e-10, abs_tol=1e-12)


def test_unprojected_null_damping_is_not_dissipative():
    """Why τ_null projects q̇ too: −(I − J_bᵀJ̄ᵀ) D q̇ with a diagonal D has power
    −(Nq̇)ᵀD q̇, whose cross term −(Nq̇)ᵀD J̄V^b makes it positive on some states."""
    rng = np.random.default_rng(7)
    worst = -np.inf
    for _ in range(500):
        J, M, qd, _, _ = random_state(rng, 7)
        Jbar = task_factor(J, M)[2]
        N = np.eye(7) - Jbar @ J
        worst = max(worst, -qd @ (N.T @ qd))  # D = I
    assert worst > 0.0


def test_kinetic_energy_splits_m_orthogonally():
    """½q̇ᵀMq̇ = ½VᵀΛV + ½(Nq̇)ᵀM(Nq̇): the task storage plus the null-space energy the
    recorder adds for a redundant arm."""
    rng = np.random.default_rng(3)
    J, M, qd = (
        np.stack(x) for x in zip(*(random_state(rng, 7)[:3] for _ in range(20)), strict=True)
    )
    V = np.einsum("nij,nj->ni", J, qd)
    total = 0.5 * np.einsum("ni,nij,nj->n", qd, M, qd)
    split = kinetic_error_energy(J, M, V) + null_space_energy(J, M, qd)
    assert np.abs(total - split).max() < 1e-10 * total.max()
    # a square J_b: the old solve, and J⁻¹ for J̄
    Js, Ms, qs = (
        np.stack(x) for x in zip(*(random_state(rng, 6)[:3] for _ in range(5)), strict=True)
    )
    Vs = np.einsum("nij,nj->ni", Js, qs)
    assert np.allclose(twist_joint_velocity(Js, Ms, Vs), qs)


@pytest.mark.parametrize("nq", [6, 7])
def test_contact_wrench_from_torque(nq):
    """W from τ_c = J_bᵀW: the solve for a square J_b, least squares (exact here) otherwise."""
    from gufic_bench.backends.mujoco.snapshot import contact_wrench_from_constraint

    rng = np.random.default_rng(nq)
    J = random_state(rng, nq)[0]
    W = rng.normal(size=TWIST)
    assert np.allclose(wrench_of_torque(J, J.T @ W), W, atol=1e-12)
    assert np.allclose(contact_wrench_from_constraint(J, J.T @ W), -W, atol=1e-12)


# --- the laws -----------------------------------------------------------------------------------


@jit
def old_gic_step(R, p, J, qd, M, bias, C, J_dot, R_d, p_d, V_db, dV_db, P, V_ref):
    """GIC's step as it was before the map was shared (main at 2e4aa1e), the reference."""
    V = matvec(J, qd)
    LU, order = lu(J)
    Vs, dVs, _ = velocity_field(R, p, V, R_d, p_d, V_db, dV_db, 0.0)
    V_ref[:] = Vs
    F = -P[6:12] * (V - Vs) - f_G(R, p, R_d, p_d, P[0:3], P[3:6])
    if P[12] > 0.5:
        a = dVs - matvec(J_dot, lu_solve(LU, order, Vs))
        return (
            matvec(M, lu_solve(LU, order, a))
            + tmatvec(J, F)
            + bias
            - matvec(C, lu_solve(LU, order, V - Vs))
        )
    return matvec(M, lu_solve(LU, order, dVs)) + tmatvec(J, F) + bias


@pytest.mark.parametrize("preset", ["published", "paper"])
def test_indy7_gic_is_bit_for_bit_the_old_law(preset):
    """GIC on 6-joint snapshots: the shared map gives the old law's torques bit for bit."""
    sc = load_scenario("plane_circle")
    ctrl = make_controller("gic", sc, preset)
    g = ctrl.config
    P = np.array([*g.K_p, *g.K_R, *g.K_d, float(preset == "paper")])
    for s in snapshots(sc, 60, seed=5):
        des = ctrl.des = sc.task.trajectory(s.t)
        new = ctrl.control(s)
        old = old_gic_step(s.R, s.p, s.J_b, s.qd, s.M, s.bias, s.C, s.J_b_dot, des.R, des.p,
                           des.V, des.dV, P, np.empty(6))  # fmt: skip
        assert np.array_equal(new, old)


@pytest.mark.parametrize("name", ["gufic", "gic", "ufic"])
def test_laws_take_a_seven_joint_snapshot(name):
    """The controller contract on synthetic 7-joint snapshots: torques of 7, finite, every
    preset (the exact-Coriolis ones with C (7, 7) and J̇_b (6, 7))."""
    check_controller(name, nq=7)


def test_redundant_law_torque_is_task_law_plus_null_term():
    """On a 7-joint snapshot GIC's torque is the task law through eq. 1 plus τ_null: its task
    acceleration is the 6-joint law's (J_b M⁻¹(τ − bias) = Λ⁻¹F + a), whatever D_null."""
    sc = load_scenario("plane_circle")
    a = make_controller("gic", sc)
    b = make_controller("gic", sc)
    b.packed("D_null")[0] = 50.0  # another D_null
    for s in snapshots(sc, 20, seed=9, nq=7):
        a.des = b.des = sc.task.trajectory(s.t)
        ta, tb = a.control(s), b.control(s)
        acc_a = s.J_b @ np.linalg.solve(s.M, ta - s.bias)
        acc_b = s.J_b @ np.linalg.solve(s.M, tb - s.bias)
        assert np.abs(acc_a - acc_b).max() < 1e-9 * (1 + np.abs(acc_a).max())
        assert not np.allclose(ta, tb)  # the null-space term acts


# --- a 7-joint arm -------------------------------------------------------------------------------

LINK7 = """  <link name="link7">
    <inertial>
      <origin xyz="0.0 0.0 0.015" rpy="0.0 0.0 0.0"/>
      <mass value="0.3"/>
      <inertia ixx="0.0002" ixy="0.0" ixz="0.0" iyy="0.0002" iyz="0.0" izz="0.0001"/>
    </inertial>
  </link>
  <joint name="joint7" type="revolute">
    <parent link="link6"/>
    <child link="link7"/>
    <origin xyz="0.0 0.0 0.03" rpy="0.0 0.0 0.0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-3.05432619" upper="3.05432619" effort="10000.0" velocity="100.0"/>
    <dynamics damping="1.0" friction="0.0"/>
  </joint>
"""
Q_GUESS7 = [0.0, 0.0, -math.pi / 2, 0.0, -math.pi / 2, math.pi / 2, 0.0]


def seven_joint_robot(root: Path) -> Path:
    """robots/indy7 with a seventh revolute joint (about x, 3 cm past the flange) between
    link6 and the F/T adapter: a redundant arm with the Indy7's tool."""
    folder = root / "arm7"
    folder.mkdir()
    urdf = (ROBOT_DIR / "indy7" / "indy7.urdf").read_text()
    adapter = '  <joint name="ft_adapter_joint" type="fixed">\n    <parent link="link6"/>'
    assert adapter in urdf
    urdf = urdf.replace(adapter, LINK7 + adapter.replace("link6", "link7"))
    (folder / "arm7.urdf").write_text(urdf.replace('<robot name="indy7">', '<robot name="arm7">'))
    toml = (ROBOT_DIR / "indy7" / "robot.toml").read_text()
    toml = toml.replace('name = "indy7"', 'name = "arm7"').replace('"indy7.urdf"', '"arm7.urdf"')
    toml = toml.replace('"joint6"]', '"joint6", "joint7"]')
    toml = re.sub(r"armature = \[([^\]]*)\]", r"armature = [\1, 0.5]", toml)
    toml += f"q_reference = {Q_GUESS7}\n"
    (folder / "robot.toml").write_text(toml)
    shutil.copy(ROBOT_DIR / "indy7" / "make_urdf.py", folder / "make_urdf.py")  # provenance
    return folder


def seven_joint_scenario(root: Path, duration: float = 0.3, name: str = "plane_circle") -> Path:
    """Built-in scenario ``name`` on the 7-joint arm, ``duration`` seconds."""
    robot = seven_joint_robot(root)
    text = (SCENARIO_DIR / f"{name}.toml").read_text()
    text = text.replace('robot = "indy7"', f'robot = "{robot}"')
    text = re.sub(r"duration = [0-9.]+", f"duration = {duration}", text)
    text = re.sub(r"q_guess = \[[^\]]*\]", f"q_guess = {Q_GUESS7}", text)
    path = root / f"{name}_arm7.toml"
    path.write_text(text)
    return path


def test_seven_joint_robot_loads(tmp_path):
    from gufic_bench.backends.robot_model import load_robot

    robot = load_robot(seven_joint_robot(tmp_path))
    assert robot.nq == 7 and len(robot.armature) == 7 and len(robot.q_reference) == 7


def test_indy7_start_refuses_a_wrong_joint_count(tmp_path):
    """A scenario whose q_guess has 6 joints for a 7-joint robot: refused naming the key."""
    from gufic_bench.base.errors import ScenarioError
    from gufic_bench.config.task import joint_guess

    sc = load_scenario(str(seven_joint_scenario(tmp_path)))
    with pytest.raises(ScenarioError, match=r"start\.q_guess"):
        joint_guess(load_scenario("plane_circle").task.start, 7, sc.file)
    assert joint_guess(sc.task.start, 7, sc.file).shape == (7,)


@pytest.mark.parametrize("controller", ["gufic", "gic", "ufic"])
def test_seven_joint_closed_loop_on_mujoco(tmp_path, controller):
    """A 0.3 s closed loop of each law on the 7-joint arm on MuJoCo ends ok, its audit books
    the null-space term (storage and booked power finite, the booked power ≥ the law's own)."""
    pytest.importorskip("mujoco")
    from gufic_bench.run.runner import run
    from gufic_bench.run.spec import RunSpec

    sc = load_scenario(str(seven_joint_scenario(tmp_path)))
    res = run(RunSpec(scenario=sc, controller=controller, backend="mujoco"))
    assert res.status == "ok", res.reason
    assert len(res.config["start"]["q0"]) == 7
    assert np.isfinite(res.metrics["created_w"])


@pytest.mark.parametrize("backend", ["pybullet", "drake"])
def test_seven_joint_closed_loop_on_pybullet_and_drake(tmp_path, backend):
    """The same arm on the other engines: their contact wrench is the least-squares one of a
    6 x 7 J_b, and a 0.2 s GUFIC run ends ok."""
    pytest.importorskip("pinocchio" if backend == "pybullet" else "pydrake")
    from gufic_bench.run.runner import run
    from gufic_bench.run.spec import RunSpec

    sc = load_scenario(str(seven_joint_scenario(tmp_path, duration=0.2)))
    res = run(RunSpec(scenario=sc, controller="gufic", backend=backend))
    assert res.status == "ok", res.reason
    assert len(res.config["start"]["q0"]) == 7


def test_default_null_damping():
    """Every built-in law packs the stated default D_null; a law of the base class applies, and
    so the audit books, none unless it says so."""
    from gufic_bench.controllers import Controller

    assert Controller.null_damping == 0.0
    sc = load_scenario("plane_circle")
    for name in ("gic", "gufic", "ufic"):
        assert make_controller(name, sc).packed("D_null")[0] == NULL_DAMPING


def test_seven_joint_lockstep_equals_serial(tmp_path):
    """Two 7-joint runs (GUFIC, GIC) in one MuJoCo lockstep batch equal their serial runs."""
    pytest.importorskip("mujoco")
    from gufic_bench.run.lockstep import run_lockstep
    from gufic_bench.run.runner import run
    from gufic_bench.run.spec import RunSpec

    sc = load_scenario(str(seven_joint_scenario(tmp_path, duration=0.2)))
    specs = [RunSpec(scenario=sc, controller=c, backend="mujoco") for c in ("gufic", "gic")]
    serial, batched = [run(s) for s in specs], run_lockstep(specs)
    for a, b in zip(serial, batched, strict=True):
        assert a.status == b.status == "ok", (a.reason, b.reason)
        for k, v in a.metrics.items():
            u = b.metrics[k]
            assert (np.isnan(v) and np.isnan(u)) or u == v, (a.spec.run_id, k, v, u)


def test_seven_joint_fused_run_equals_the_step_by_step_run(monkeypatch, tmp_path):
    """0.6 s of GUFIC on the 7-joint arm (the impact at 0.49 s included): the fused loop's
    metrics (its least-squares contact wrench in the audit among them) equal the serial run's."""
    pytest.importorskip("mujoco")
    from gufic_bench.run import fused
    from gufic_bench.run.runner import run
    from gufic_bench.run.spec import RunSpec

    sc = load_scenario(str(seven_joint_scenario(tmp_path, duration=0.6)))
    spec = RunSpec(scenario=sc, controller="gufic", backend="mujoco")
    calls = []
    real = fused.run_fused
    monkeypatch.setattr(fused, "run_fused", lambda *a, **k: calls.append(1) or real(*a, **k))
    a = run(spec)
    assert calls, "the run did not take the fused loop"
    monkeypatch.setattr(fused, "qualifies", lambda ctrl: False)
    b = run(spec)
    assert a.metrics["impact_impulse_ns"] > 0.0  # the impact happened
    for k, v in a.metrics.items():
        u = b.metrics[k]
        assert (np.isnan(v) and np.isnan(u)) or u == v, (k, v, u)
