"""The MuJoCo adapter gives the core the quantities of the seam (gufic_bench/seam/backend.py), with
the same robot as Pinocchio, and an F/T reading with the documented sign."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from gufic_bench.backends.mujoco import scene as mujoco_scene
from gufic_bench.backends.mujoco.backend import MujocoBackend
from gufic_bench.backends.robot_model import load_robot

from gufic_bench.base.errors import ScenarioError
from gufic_bench.base.paths import ROBOT_DIR, SCENARIO_DIR
from gufic_bench.config.ik import solve_ik
from gufic_bench.config.scenario import load_scenario
from gufic_bench.maths.se3 import log_so3
from tests.reference_maths import e_G

pin = pytest.importorskip("pinocchio", reason="pin (Pinocchio) is part of the test extra")

ROBOT = load_robot(ROBOT_DIR / "indy7")
FINGER_MASS = 0.02  # kg, both fingers: what the adapter's F/T sensor carries besides contact
R_DOWN = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])  # tool z points down


@pytest.fixture(scope="module")
def backend() -> MujocoBackend:
    return MujocoBackend(load_scenario("plane_circle").scene)


@pytest.fixture(scope="module")
def pin_model():
    model = pin.buildModelFromUrdf(str(ROBOT.urdf_path))
    model.armature = np.array(ROBOT.armature)
    return model, model.createData(), model.getFrameId(ROBOT.tcp_link)


def random_states(n: int, seed: int = 0):
    rng = np.random.default_rng(seed)
    for _ in range(n):
        yield rng.uniform(-3.0, 3.0, 6), rng.uniform(-2.0, 2.0, 6)


def rel(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.linalg.norm(a - b) / max(np.linalg.norm(b), 1e-300))


def test_mujoco_imports_armature_and_damping(backend):
    assert backend.model.dof_armature.tolist() == list(ROBOT.armature)
    assert backend.model.dof_damping.tolist() == [1.0] * 6  # URDF <dynamics damping="1">


def test_mass_matrix_bias_and_jacobian_match_pinocchio(backend, pin_model):
    """M(q) with armature, C(q,q̇)q̇ + g(q), TCP pose and body Jacobian: MuJoCo == Pinocchio."""
    model, data, tcp = pin_model
    for q, qd in random_states(50):
        backend.data.qpos[:], backend.data.qvel[:] = q, qd
        import mujoco

        mujoco.mj_forward(backend.model, backend.data)
        s = backend._snapshot()
        M = pin.crba(model, data, q)
        M = np.triu(M) + np.triu(M, 1).T
        h = pin.nonLinearEffects(model, data, q, qd)
        pin.framesForwardKinematics(model, data, q)
        J = pin.computeFrameJacobian(model, data, q, tcp, pin.ReferenceFrame.LOCAL)
        pose = data.oMf[tcp]
        assert rel(s.M, M) < 1e-9
        assert rel(s.bias, h) < 1e-9
        assert rel(s.J_b, J) < 1e-9
        assert rel(s.p, pose.translation) < 1e-9
        assert rel(s.R, pose.rotation) < 1e-9


def test_body_jacobian_is_the_body_twist(backend):
    """J_b q̇ = (Rᵀṗ, (RᵀṘ)^∨), checked by central differences of the TCP pose."""
    h = 1e-6
    for q, qd in random_states(10, seed=1):
        _, R, J = backend.kinematics(q)
        p1, R1, _ = backend.kinematics(q + h * qd)
        p0, R0, _ = backend.kinematics(q - h * qd)
        v = R.T @ (p1 - p0) / (2 * h)
        w = (log_so3(R.T @ R1) - log_so3(R.T @ R0)) / (2 * h)
        assert np.allclose(J @ qd, np.concatenate((v, w)), atol=1e-6)


def hold_and_press(
    scenario_file: Path, force: float, steps: int = 2000
) -> tuple[np.ndarray, float, np.ndarray]:
    """Hold the tool 1 mm above the plane with a task-space PD in x, y and rotation, push along
    the tool z axis with ``force`` (N); return the mean raw F/T reading over the last 0.5 s and
    the share of those steps in contact, and the mean contact-only wrench."""
    b = MujocoBackend(load_scenario(scenario_file).scene)
    p0 = np.array([0.5, 0.0, 0.125 + 0.0035 + 0.001])  # fingertips 3.5 mm past the TCP
    q, _ = solve_ik(
        b.kinematics,
        p0,
        R_DOWN,
        np.array(load_scenario(scenario_file).task.start.q_guess),
        b.joint_limits,
    )
    s = b.reset(q)
    K = np.array([500.0, 500.0, 0.0, 50.0, 50.0, 50.0])
    D = np.array([50.0, 50.0, 0.0, 5.0, 5.0, 5.0])
    F = np.array([0.0, 0.0, force, 0.0, 0.0, 0.0])
    readings, contact, truth = [], [], []
    for _ in range(steps):
        W = F - K * e_G(s.R, s.p, R_DOWN, p0) - D * (s.J_b @ s.qd)
        s = b.step(s.bias + s.J_b.T @ W)
        readings.append(s.wrench)
        contact.append(s.in_contact)
        truth.append(s.contact_wrench)
    last = slice(-500, None)
    return (
        np.mean(readings[last], axis=0),
        float(np.mean(contact[last])),
        np.mean(truth[last], axis=0),
    )


def steady_contact_scenario(tmp_path: Path) -> Path:
    """plane_circle with zero contact margin: the published 2 mm margins make MuJoCo's box-box
    contact chatter (README, "What the benchmark found"), which is no way to read a sensor."""
    text = (SCENARIO_DIR / "plane_circle.toml").read_text()
    path = tmp_path / "press.toml"
    path.write_text(text + "\n[contact.mujoco.models.published]\ntool_margin = 0.0\n")
    return path


@pytest.mark.parametrize("force", [5.0, 10.0, 20.0])
def test_sensor_reads_the_pressing_force_with_a_positive_sign(tmp_path, force):
    """Pressing the tool down with F reads +F along the tool z axis (into the surface), less
    the weight of the fingers that hang below the sensor."""
    mean, contact, truth = hold_and_press(steady_contact_scenario(tmp_path), force)
    assert contact > 0.95
    assert mean[2] == pytest.approx(force - FINGER_MASS * 9.81, rel=5e-3)
    # the contact-only wrench is the pressing force itself; the sensor differs by the fingers
    assert truth[2] == pytest.approx(force, rel=5e-3)
    assert np.allclose(truth[:2], mean[:2], atol=1e-3) and np.allclose(
        truth[3:], mean[3:], atol=1e-3
    )
    assert np.hypot(mean[0], mean[1]) <= 0.3 * mean[2]  # inside the friction cone (μ = 0.3)


def test_sensor_in_free_space_reads_the_finger_weight(backend):
    """No contact: the reading is the fingers' weight as the arm holds them, −m g along the
    downward tool z (the sensor reports what the tool exerts on the world through its tip)."""
    guess = np.array([0.0, 0.0, -1.57, 0.0, -1.57, 1.57])
    q, _ = solve_ik(
        backend.kinematics, np.array([0.5, 0.0, 0.3]), R_DOWN, guess, backend.joint_limits
    )
    s = backend.reset(q)
    for _ in range(5):
        s = backend.step(s.bias)
    assert not s.in_contact
    assert s.wrench[2] == pytest.approx(-FINGER_MASS * 9.81, rel=1e-3)


@pytest.mark.parametrize(
    ("override", "key"),
    [
        ('solver = "simplex"', "contact.mujoco.models.published.solver"),
        ("tool_solref = [0.001, -1.0]", "contact.mujoco.models.published.tool_solref"),
        ("tool_condim = 2", "contact.mujoco.models.published.tool_condim"),
        ("warmstart = true", "contact.mujoco.models.published.warmstart"),
    ],
)
def test_contact_model_errors_name_file_and_key(tmp_path, override, key):
    """A scenario's override of a library model is validated and named by the scenario file."""
    text = (SCENARIO_DIR / "plane_circle.toml").read_text()
    path = tmp_path / "bad.toml"
    path.write_text(text + f"\n[contact.mujoco.models.published]\n{override}\n")
    with pytest.raises(ScenarioError) as err:
        mujoco_scene.contact_model(load_scenario(path).scene, None)
    assert str(path) in str(err.value) and f"key '{key}'" in str(err.value)


@pytest.mark.parametrize("contact_model", ["published", "elliptic"])
def test_the_contact_wrench_from_the_constraint_force_is_the_contact_lists(contact_model):
    """The adapter's contact wrench, −J_b⁻ᵀ qfrc_constraint, equals the sum over MuJoCo's
    contact list of the forces and moments the pads exert about the TCP, at every step of a
    15 N press (to 1e-12 of its size); the contact sensors report the same contacts (their
    forces sum to the list's); the contact flag is "the normal force exceeds 0.1 N"."""
    from gufic_bench.backends.mujoco.scene import CONTACT_SLOT, CONTACT_SLOTS
    from gufic_bench.backends.mujoco.snapshot import contact_points
    from gufic_bench.backends.pybullet.armature import press_start

    from gufic_bench.seam.contact_summary import CONTACT_FORCE_N, FN, POINTS

    sc = load_scenario("plane_regulation")
    b = MujocoBackend(sc.scene, contact_model)
    s = b.reset(press_start(b, sc.scene, 0.002))
    kd = np.array([100.0, 100.0, 100.0, 5.0, 5.0, 5.0])
    pressed = 0
    for _ in range(1500):
        tau = s.bias + s.J_b.T @ (np.r_[0.0, 0.0, 15.0, 0.0, 0.0, 0.0] - kd * (s.J_b @ s.qd))
        b._qfrc[:] = tau  # the adapter's step, split to read the contact list of the solve
        b._step2(b.model, b.data)
        b._read_constraint_stage()
        listed = b.contact_list_wrench()
        scale = max(1.0, np.abs(listed).max())
        assert np.abs(b._contact_wrench - listed).max() <= 1e-12 * scale
        f, *_, m, matched = contact_points(
            b._sensors, b._cs_adr, b._cs_mu, CONTACT_SLOTS, CONTACT_SLOT
        )
        assert m == matched == b.data.ncon  # every contact reported, none dropped
        R = b._site_xmat.reshape(3, 3)
        assert np.abs(R.T @ f[:m].sum(axis=0) - listed[:3]).max() <= 1e-9 * scale
        b._step1(b.model, b.data)
        s = b._snapshot()
        assert s.contact[POINTS] == m
        assert s.in_contact == (s.contact[FN] > CONTACT_FORCE_N)
        pressed += s.in_contact
    assert pressed > 200, pressed
    b.close()
