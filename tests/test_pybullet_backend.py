"""PyBullet backend and its Pinocchio model: same robot as MuJoCo, same sensor, valid scenarios."""

from __future__ import annotations

import copy
import tomllib

import numpy as np
import pytest

pytest.importorskip("pybullet")
pytest.importorskip("pinocchio")

from gufic_bench.backends import equivalence
from gufic_bench.backends.mujoco.backend import MujocoBackend
from gufic_bench.backends.pinocchio_model import PinocchioModel
from gufic_bench.backends.pybullet import armature as pybullet_armature
from gufic_bench.backends.pybullet.backend import PybulletBackend
from gufic_bench.backends.pybullet.contact import read_contact_model

from gufic_bench.base.errors import ScenarioError
from gufic_bench.base.paths import scenario_files
from gufic_bench.config.ik import solve_ik
from gufic_bench.config.scenario import load_scenario, parse_scenario
from gufic_bench.maths.se3 import log_so3
from tests import reference_maths as rm

R_DOWN = pybullet_armature.R_DOWN
#: Tool subtree mass hanging below the F/T sensor (two 0.01 kg fingers).
TOOL_MASS = 0.02
#: Torsional friction coefficient of every contact model of plane_circle (m).
SPINNING_FRICTION = 0.005


@pytest.fixture(scope="module")
def scenario():
    return load_scenario("plane_circle")


@pytest.fixture(scope="module")
def pinocchio_model(scenario):
    return rm.pinocchio_model(scenario.scene.robot_dir, scenario.scene.gravity)


@pytest.fixture(scope="module")
def mujoco_backend(scenario):
    return MujocoBackend(scenario.scene)


@pytest.fixture
def pybullet_backend(scenario):
    b = PybulletBackend(scenario.scene)
    yield b
    b.close()


def _random_states(lo: np.ndarray, hi: np.ndarray, n: int, seed: int):
    rng = np.random.default_rng(seed)
    for _ in range(n):
        yield rng.uniform(lo, hi), rng.uniform(-2.0, 2.0, len(lo))


# --- same robot ----------------------------------------------------------------------------


def test_pinocchio_matches_mujoco(mujoco_backend, pinocchio_model):
    lo, hi = mujoco_backend.joint_limits
    for q, qd in _random_states(lo, hi, 50, seed=1):
        ref = pinocchio_model.compute(q, qd)
        got = equivalence._mujoco_terms(mujoco_backend, q, qd)
        for name, a, b in zip(equivalence.QUANTITIES, got, ref, strict=True):
            assert equivalence._rel(a, b) < 1e-9, name


def test_pinocchio_mass_matrix_symmetric_and_armature(pinocchio_model):
    q = np.array([0.3, -0.2, -1.4, 0.5, -1.1, 0.7])
    M = rm.mass_matrix(pinocchio_model, q)
    M0 = rm.mass_matrix(pinocchio_model, q, armature=False)
    assert np.array_equal(M, M.T)
    np.testing.assert_allclose(np.diag(M - M0), pinocchio_model.armature, rtol=0, atol=1e-12)


def test_pybullet_matches_pinocchio(pybullet_backend, pinocchio_model):
    """PyBullet's own M (no armature: it has none), bias, TCP pose and Jacobian."""
    lo, hi = pybullet_backend.joint_limits
    A = np.diag(pinocchio_model.armature)
    for q, qd in _random_states(lo, hi, 30, seed=2):
        p, R, J, M, h = pinocchio_model.compute(q, qd)
        got = equivalence._pybullet_terms(pybullet_backend, q, qd)
        for name, a, b in zip(equivalence.QUANTITIES, got, (p, R, J, M - A, h), strict=True):
            assert equivalence._rel(a, b) < 1e-6, name


def test_snapshot_is_pinocchio_at_the_engine_state(pybullet_backend, pinocchio_model):
    q0 = np.array([0.1, 0.3, -1.8, 0.2, -1.2, 0.5])
    s = pybullet_backend.reset(q0)
    for _ in range(5):
        s = pybullet_backend.step(s.bias + 0.5)
    p, R, J, M, h = pinocchio_model.compute(s.q, s.qd)
    np.testing.assert_array_equal(s.p, p)
    np.testing.assert_array_equal(s.R, R)
    np.testing.assert_array_equal(s.J_b, J)
    np.testing.assert_array_equal(s.M, M)  # armature included
    np.testing.assert_array_equal(s.bias, h)
    assert s.t == pytest.approx(5 * pybullet_backend.dt)
    assert not s.in_contact


def test_free_motion_follows_armature_plant(scenario):
    """In free space the pre-shaped PyBullet step realises the armature plant exactly."""
    for integration in ("implicit", "explicit"):
        sc = _with_pybullet_model(scenario, "rigid", {"damping_integration": integration})
        b = PybulletBackend(sc.scene)
        try:
            s = b.reset(np.array([0.1, 0.3, -1.8, 0.2, -1.2, 0.5]))
            for k in range(50):
                tau = s.bias + pybullet_armature.sinusoid(k, sc.dt) * 5
                q, qd = s.q, s.qd
                s = b.step(tau)
                acc = (s.qd - qd) / sc.dt
                ref = b._plant.aba(q, qd, tau - b.D * qd)
                np.testing.assert_allclose(
                    acc, ref, rtol=0, atol=1e-8 * max(np.abs(ref).max(), 1.0)
                )
        finally:
            b.close()


def test_instances_do_not_share_a_world(scenario):
    a, b = PybulletBackend(scenario.scene), PybulletBackend(scenario.scene)
    try:
        q0 = np.array([0.1, 0.3, -1.8, 0.2, -1.2, 0.5])
        sa, sb = a.reset(q0), b.reset(q0)
        sa = a.step(sa.bias + 3.0)
        sb = b.step(sb.bias)
        assert a.client._client != b.client._client
        assert not np.allclose(sa.qd, sb.qd)
    finally:
        a.close()
        b.close()


# --- static press: sign and value of the F/T reading ---------------------------------------


def _hold_press(backend, force: float, gap: float, seconds: float = 1.5) -> np.ndarray:
    """Tool down over the plane's centre, pads ``gap`` above it; push ``force`` along tool z
    while a PD holds x, y and the orientation; mean wrench over the last 0.5 s."""
    sc = backend.scene
    p = np.array([0.5, 0.0, 0.125 + 0.0035 + gap])  # pads stick out 3.5 mm past the TCP
    q0, _ = solve_ik(
        backend.kinematics, p, R_DOWN, np.array(pybullet_armature.Q_GUESS), backend.joint_limits
    )
    s = backend.reset(q0)
    p0, R0 = s.p.copy(), s.R.copy()
    n = round(seconds / sc.dt)
    wrenches = []
    for _ in range(n):
        V = s.J_b @ s.qd
        e_p, e_r = s.R.T @ (p0 - s.p), log_so3(s.R.T @ R0)
        w = np.array(
            [2000 * e_p[0] - 100 * V[0], 2000 * e_p[1] - 100 * V[1], force - 100 * V[2],
             *(200 * e_r - 10 * V[3:])]
        )  # fmt: skip
        s = backend.step(s.bias + s.J_b.T @ w)
        wrenches.append(s.wrench)
    assert s.in_contact
    return np.mean(wrenches[-500:], axis=0)


@pytest.mark.parametrize("model", ["rigid", "compliant"])
def test_static_press_reads_plus_force(scenario, mujoco_backend, model):
    """Pressing 20 N reads ≈ (0, 0, +20 N, 0, 0, 0) at the TCP in the TCP frame, within 2%,
    like MuJoCo (which starts at its 4 mm contact margin, PyBullet at the surface)."""
    F = 20.0
    b = PybulletBackend(scenario.scene, model)
    try:
        w_pb = _hold_press(b, F, gap=0.0)
    finally:
        b.close()
    w_mj = _hold_press(mujoco_backend, F, gap=0.004)
    for w in (w_pb, w_mj):
        assert w[2] == pytest.approx(F, rel=0.02)
        # the sensor also carries the fingers' weight: F − m·g exactly in statics
        assert w[2] == pytest.approx(F - TOOL_MASS * 9.81, abs=0.01 * F)
        assert np.abs(w[[0, 1]]).max() < 0.02 * F
        assert np.abs(w[3:5]).max() < 0.02 * F * 0.05  # moments: < 2% of F x 5 cm
        # about the normal: what torsional friction holds of the PD's twist, at most μ_s·F
        assert abs(w[5]) <= SPINNING_FRICTION * F
    assert w_pb[2] == pytest.approx(w_mj[2], rel=0.02)


def test_free_preshaping_loses_the_static_force(scenario):
    """The free-motion-only pre-shaping transmits a fraction of the commanded press force."""
    b = PybulletBackend(scenario.scene, "rigid", armature_preshaping="free")
    try:
        w = _hold_press(b, 20.0, gap=0.0, seconds=1.0)
    finally:
        b.close()
    assert w[2] < 0.7 * 20.0


def test_free_space_wrench_is_the_tool_weight(pybullet_backend):
    """At rest, tool down: link6 holds the fingers up, −m·g along tool z."""
    p = np.array([0.5, 0.0, 0.4])
    q, _ = solve_ik(
        pybullet_backend.kinematics,
        p,
        R_DOWN,
        np.array(pybullet_armature.Q_GUESS),
        pybullet_backend.joint_limits,
    )
    s = pybullet_backend.reset(q)
    np.testing.assert_allclose(s.wrench[:3], [0.0, 0.0, -TOOL_MASS * 9.81], atol=1e-9)
    s = pybullet_backend.step(s.bias)  # holding still: the engine's sensor reads the same
    np.testing.assert_allclose(s.wrench[:3], [0.0, 0.0, -TOOL_MASS * 9.81], atol=1e-4)
    assert not s.in_contact


def _explicit_damping(scenario):
    return _with_pybullet_model(scenario, "rigid", {"damping_integration": "explicit"})


@pytest.mark.parametrize("integration", ["explicit", "implicit"])
def test_free_motion_sensor_equals_mujocos(scenario, mujoco_backend, integration):
    """Same start, same torques, free space: the wrench link6 exerts on the tool (fingers'
    weight and inertia) reads what MuJoCo's F/T sensor reads. With explicit joint damping in
    both engines the readings agree to rounding; with MuJoCo's implicit damping its sensor
    uses the explicit acceleration M⁻¹(τ − Dq̇ − h) while the state moves with the implicit one,
    an O(dt·D/M) difference (1e-4 N here) that the PyBullet sensor, reading the motion the
    plant made, does not copy."""
    import mujoco

    sc = _explicit_damping(scenario) if integration == "explicit" else scenario
    pb = PybulletBackend(sc.scene)
    flags = mujoco_backend.model.opt.disableflags
    if integration == "explicit":
        mujoco_backend.model.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_EULERDAMP
    try:
        q0 = pybullet_armature.rollout_q0()
        a, b = pb.reset(q0), mujoco_backend.reset(q0)
        worst = 0.0
        for k in range(300):
            tau = pybullet_armature.sinusoid(k, sc.dt) * 5
            a, b = pb.step(a.bias + tau), mujoco_backend.step(b.bias + tau)
            worst = max(worst, np.abs(a.wrench - b.wrench).max())
            assert not a.in_contact
        assert worst < (1e-12 if integration == "explicit" else 1e-3)
        assert np.abs(a.wrench).max() > 0.1  # the fingers' weight and inertia were read
    finally:
        mujoco_backend.model.opt.disableflags = flags
        pb.close()


def test_contact_wrench_is_the_contact_points_force(scenario):
    """Pressing on the plane: the contact wrench recovered from the generalized contact force
    has the force of Bullet's own contact points (normal and sliding friction, summed), and their
    moments up to the torsional and rolling friction torques that Bullet does not report."""
    b = PybulletBackend(scenario.scene, "rigid")
    try:
        _hold_press(b, 20.0, gap=0.0, seconds=0.5)
        c = b.client
        s = b.step(rm.bias(b.pin, b._q, b._qd))
        for _ in range(20):
            p, R = s.p, s.R  # x_k: where the next step's contact acts
            s = b.step(s.bias + s.J_b.T @ np.array([0.0, 0.0, 20.0, 0.0, 0.0, 0.0]))
            pts = [cp for cp in c.getContactPoints(bodyA=b.body) if cp[9] > 0.0]
            assert pts and s.in_contact
            F, T = np.zeros(3), np.zeros(3)
            for cp in pts:
                # normal force along contactNormalOnB, two friction forces along their directions
                f = -sum(cp[i] * np.array(cp[j]) for i, j in ((9, 7), (10, 11), (12, 13)))
                F += f
                T += np.cross(np.array(cp[5]) - p, f)
            np.testing.assert_allclose(s.contact_wrench[:3], R.T @ F, rtol=0, atol=1e-9 * 20)
            normal = sum(cp[9] for cp in pts)
            assert np.abs(s.contact_wrench[3:] - R.T @ T).max() <= SPINNING_FRICTION * normal
    finally:
        b.close()


def test_free_motion_has_no_contact_force(scenario):
    """In free space the recovered generalized contact force is rounding, far below the floor
    that flags a contact."""
    from gufic_bench.backends.pybullet.backend import CONTACT_TORQUE_FLOOR

    b = PybulletBackend(scenario.scene)
    try:
        s = b.reset(pybullet_armature.rollout_q0())
        for k in range(200):
            qd, M, h = s.qd, s.M - np.diag(b.A), s.bias  # Bullet's M (no armature) and h
            s = b.step(s.bias + pybullet_armature.sinusoid(k, scenario.dt) * 5)
            tau_c = M @ ((s.qd - qd) / scenario.dt) - b.sent_torque + h
            assert np.abs(tau_c).max() < 1e-3 * CONTACT_TORQUE_FLOOR
            assert not s.in_contact
            assert not s.contact_wrench.any()
    finally:
        b.close()


def test_lumped_body_is_pinocchios_robot(pybullet_backend, pinocchio_model):
    """The multibody built from Pinocchio (backends/pybullet/robot.py) has Pinocchio's M and bias
    to rounding, and the tool below the sensor is the two 0.01 kg fingers."""
    from gufic_bench.backends.pybullet.robot import subtree_inertia, tool_collision_shapes

    lo, hi = pybullet_backend.joint_limits
    A = np.diag(pinocchio_model.armature)
    for q, qd in _random_states(lo, hi, 20, seed=3):
        _, _, _, M, h = pinocchio_model.compute(q, qd)
        _, _, _, M_pb, h_pb = equivalence._pybullet_terms(pybullet_backend, q, qd)
        assert equivalence._rel(M_pb, M - A) < 1e-12
        assert equivalence._rel(h_pb, h) < 1e-12
    m = pinocchio_model.model
    tool = subtree_inertia(m, pinocchio_model.robot.sensor_body, pybullet_backend.tcp_placement)
    assert tool.mass == pytest.approx(TOOL_MASS, abs=1e-15)
    shapes = tool_collision_shapes(pinocchio_model.robot, m)
    assert [s.kind for s in shapes] == ["box", "box"]
    assert {s.joint for s in shapes} == {m.njoints - 1}


# --- contact-model validation ---------------------------------------------------------------


def _with_pybullet_model(scenario, name: str, changes: dict, drop: tuple[str, ...] = ()):
    """plane_circle with a copy of the library's PyBullet model ``name``, edited, as the
    scenario's own model ``<name>_edit`` (the default)."""
    with open(scenario.file, "rb") as f:
        data = tomllib.load(f)
    data = copy.deepcopy(data)
    table = {"kind": name, **scenario.scene.contact["pybullet"].models[name]}
    table.update(changes)
    for key in drop:
        table.pop(key)
    data["contact"]["pybullet"] = {"default": f"{name}_edit", "models": {f"{name}_edit": table}}
    return parse_scenario(data, scenario.file)


@pytest.mark.parametrize(
    ("model", "changes", "drop", "key"),
    [
        ("rigid", {"lateral_fricton": 0.3}, (), "lateral_fricton"),  # unknown key
        ("rigid", {"contact_stiffness": 1e5}, (), "contact_stiffness"),  # compliant-only key
        ("rigid", {"lateral_friction": "0.3"}, (), "lateral_friction"),  # wrong type
        ("rigid", {"lateral_friction": -0.1}, (), "lateral_friction"),  # out of range
        ("rigid", {"contact_erp": 0.0}, (), "contact_erp"),  # out of range (0, 1]
        ("rigid", {"restitution": 1.5}, (), "restitution"),
        ("rigid", {"solver_iterations": 0}, (), "solver_iterations"),
        ("rigid", {"solver_iterations": 10.0}, (), "solver_iterations"),
        ("rigid", {"armature_preshaping": "none"}, (), "armature_preshaping"),
        ("rigid", {"damping_integration": True}, (), "damping_integration"),
        ("rigid", {}, ("contact_erp",), "contact_erp"),  # missing
        ("compliant", {"contact_stiffness": 0.0}, (), "contact_stiffness"),
        ("compliant", {"contact_damping": float("nan")}, (), "contact_damping"),
        ("compliant", {"kind": "soft"}, (), "kind"),
    ],
)
def test_contact_model_errors_name_file_and_key(scenario, model, changes, drop, key):
    sc = _with_pybullet_model(scenario, model, changes, drop)
    with pytest.raises(ScenarioError) as err:
        read_contact_model(sc.scene, None)
    assert err.value.file == scenario.file
    assert err.value.key == f"contact.pybullet.models.{model}_edit.{key}"
    assert err.value.expected
    with pytest.raises(ScenarioError):
        PybulletBackend.check_scene(sc.scene, None)


def test_unknown_contact_model_name(scenario):
    with pytest.raises(ScenarioError) as err:
        read_contact_model(scenario.scene, "soft")
    assert err.value.key == "contact.pybullet.models"


def test_every_scenario_has_valid_pybullet_models():
    for path in scenario_files():
        sc = load_scenario(path).scene
        rigid = read_contact_model(sc, None)
        compliant = read_contact_model(sc, "compliant")
        assert (rigid.kind, compliant.kind) == ("rigid", "compliant")
        for c in (rigid, compliant):  # MuJoCo's published friction
            mj = sc.contact_params("mujoco", None)[1]["tool_friction"]
            assert [c.lateral_friction, c.spinning_friction, c.rolling_friction] == mj


# --- the equivalence report -------------------------------------------------------------------


def test_equivalence_main_passes(capsys):
    assert equivalence.main(["--n", "50"]) == 0
    out = capsys.readouterr().out
    assert "FAIL" not in out
    assert "armature residual" in out


def test_tool_geometry_pybullet_cannot_build_is_refused(tmp_path):
    """A tool collision shape the multibody builder does not know names the URDF and the link."""
    import shutil

    from gufic_bench.backends.pybullet.robot import tool_collision_shapes
    from gufic_bench.backends.robot_model import load_robot

    from gufic_bench.base.paths import ROBOT_DIR

    d = tmp_path / "indy7"
    shutil.copytree(ROBOT_DIR / "indy7", d)
    urdf = d / "indy7.urdf"
    text = urdf.read_text()
    pad = '<geometry><box size="0.019000000000000003 0.0335 0.0853"/></geometry>\n    </collision>'
    assert pad in text
    urdf.write_text(
        text.replace(pad, '<geometry><mesh filename="pad.stl"/></geometry>\n    </collision>', 1)
    )
    from dataclasses import replace

    from gufic_bench.base.errors import ScenarioError

    with pytest.raises(ScenarioError, match=r"indy7\.urdf.*finger_left collision"):
        load_robot(d)  # refused before anything runs (gufic_bench/config/robot.py)
    # the adapter's own defence, for a description that skipped that check
    robot = replace(load_robot(ROBOT_DIR / "indy7"), urdf_path=urdf)
    model = PinocchioModel(robot, (0.0, 0.0, -9.81)).model
    with pytest.raises(ValueError, match=r"indy7\.urdf.*finger_left.*<mesh>"):
        tool_collision_shapes(robot, model)
