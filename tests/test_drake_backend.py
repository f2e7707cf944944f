"""The Drake adapter: the seam's quantities (gufic_bench/seam/backend.py) with the same robot as
Pinocchio, the F/T sign on a static press, the contact flag and wrench, the passive torque the
plant applied, and the fitted contact models."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("pydrake")
pytest.importorskip("pinocchio")

from gufic_bench.backends import contact_fit, equivalence
from gufic_bench.backends.drake.backend import DrakeBackend
from gufic_bench.backends.drake.scene import read_contact_model
from gufic_bench.backends.pinocchio_model import PinocchioModel

from gufic_bench.base.errors import ScenarioError
from gufic_bench.base.paths import SCENARIO_DIR
from gufic_bench.config.ik import solve_ik
from gufic_bench.config.scenario import load_scenario

FINGER_WEIGHT = 0.02 * 9.81  # N: what the sensor carries besides the contact
Q_GUESS = np.array([0.0, 0.0, -1.5707963267948966, 0.0, -1.5707963267948966, 1.5707963267948966])
MODELS = ("point_tamsi", "point_sap", "hydroelastic", "hydroelastic_sap")


@pytest.fixture(scope="module")
def scene():
    return load_scenario("plane_circle").scene


def test_snapshot_matches_pinocchio(scene):
    b = DrakeBackend(scene)
    pm = PinocchioModel(b.robot, scene.gravity)
    lo, hi = b.joint_limits
    rng = np.random.default_rng(3)
    for _ in range(30):
        q, qd = rng.uniform(lo, hi), rng.uniform(-2.0, 2.0, 6)
        b.plant.SetPositions(b.ctx, q)
        b.plant.SetVelocities(b.ctx, qd)
        s = b._snapshot()
        for name, a, ref in zip(
            equivalence.QUANTITIES, (s.p, s.R, s.J_b, s.M, s.bias), pm.compute(q, qd), strict=True
        ):
            assert equivalence._rel(a, ref) < 1e-9, name


@pytest.mark.parametrize("model", ["point_tamsi", "hydroelastic"])
def test_static_press_reads_the_force_with_a_positive_sign(scene, model):
    """10 N down reads +10 N along the tool z less the fingers' weight; the contact-only
    wrench is the press itself; in contact on every step of the steady press."""
    p = contact_fit.press(DrakeBackend(scene, model), scene, 10.0)
    assert p.touching == 1.0
    assert p.reading == pytest.approx(10.0 - FINGER_WEIGHT, abs=0.1)
    assert p.force == pytest.approx(10.0, abs=0.1)


def test_free_space_reads_the_finger_weight(scene):
    b = DrakeBackend(scene)
    R_down = contact_fit.R_DOWN
    q, _ = solve_ik(b.kinematics, np.array([0.5, 0.0, 0.3]), R_down, Q_GUESS, b.joint_limits)
    s = b.reset(q)
    for _ in range(5):
        s = b.step(s.bias)
    assert not s.in_contact and not s.contact_wrench.any()
    assert s.wrench[2] == pytest.approx(-FINGER_WEIGHT, rel=1e-3)


@pytest.mark.parametrize("model", ["point_sap", "hydroelastic_sap"])
def test_contact_wrench_is_the_sum_over_the_contact_results(scene, model):
    """The snapshot's contact wrench (from the step's momentum balance) equals the explicit sum
    over Drake's contact results of the same solve, to SAP's convergence (TAMSI's reported
    forces are off the velocity update it applies by up to 1.4 N with the fitted, very stiff
    point model: docs/engines.md)."""
    b = DrakeBackend(scene, model)
    p0 = np.array([0.5, 0.0, 0.125 + 0.0035 - 1e-5])  # the pads (3.5 mm past the TCP) 10 µm in
    q, _ = solve_ik(b.kinematics, p0, contact_fit.R_DOWN, Q_GUESS, b.joint_limits)
    s = b.reset(q)
    W = np.array([0.3, -0.2, 10.0, 0.01, 0.02, 0.005])
    compared = 0
    for k in range(300):
        tau = s.bias + s.J_b.T @ W + 0.5 * np.sin(0.05 * k)
        x = b.plant.GetPositionsAndVelocities(b.ctx).copy()
        s = b.step(tau)
        if s.in_contact and k > 50:
            x1 = b.plant.GetPositionsAndVelocities(b.ctx).copy()
            b.plant.SetPositionsAndVelocities(b.ctx, x)
            b._set_torque(tau)
            ref = b.contact_results_wrench()
            b.plant.SetPositionsAndVelocities(b.ctx, x1)
            np.testing.assert_allclose(s.contact_wrench, ref, atol=1e-3)
            compared += 1
    assert compared > 200


@pytest.mark.parametrize("model", ["point_tamsi", "point_sap"])
def test_passive_torque_is_what_the_plant_applied(scene, model):
    """M(q_k)(q̇_{k+1} − q̇_k)/dt + bias(x_k) = τ + passive in free motion: −Dq̇_k with TAMSI,
    −Dq̇_{k+1} with SAP."""
    b = DrakeBackend(scene, model)
    s = b.reset(np.array([0.1, 0.3, -1.8, 0.2, -1.2, 0.5]))
    for k in range(30):
        tau = s.bias + 3.0 * np.sin(0.1 * k + np.arange(6))
        s1 = b.step(tau)
        lhs = s.M @ (s1.qd - s.qd) / scene.dt + s.bias
        np.testing.assert_allclose(lhs, tau + s1.passive_torque, atol=1e-8)
        s = s1


def test_a_press_measures_the_same_penetration_in_the_tcp_and_in_the_contact_data():
    """Drake's point and hydroelastic contact: the TCP's travel into the plate is the pads'
    penetration that Drake's contact results report (to 5%: the deepest point of a pad that
    tilts by microradians under the press)."""
    for model in ("point_sap", "hydroelastic_sap"):
        p = contact_fit.measure("drake", model, None, 10.0)
        assert p.force == pytest.approx(10.0, rel=0.01)
        assert p.deepest == pytest.approx(p.penetration, rel=0.05)


def test_every_library_model_builds(scene):
    assert set(MODELS) <= set(scene.contact_models("drake").models)
    for model in MODELS:
        b = DrakeBackend(scene, model)
        assert b.contact.friction == 0.3
        assert b.start_clearance(np.array([0.1, 0.3, -1.8, 0.2, -1.2, 0.5]))[0] > 0.0


@pytest.mark.parametrize(
    ("override", "key"),
    [
        ('solver = "pgs"', "contact.drake.models.point_tamsi.solver"),
        ("point_stiffness = -1.0", "contact.drake.models.point_tamsi.point_stiffness"),
        ("relaxation_time = 0.001", "contact.drake.models.point_tamsi.relaxation_time"),
    ],
)
def test_contact_model_errors_name_file_and_key(tmp_path, override, key):
    text = (SCENARIO_DIR / "plane_circle.toml").read_text()
    path = tmp_path / "bad.toml"
    path.write_text(text + f"\n[contact.drake.models.point_tamsi]\n{override}\n")
    with pytest.raises(ScenarioError) as err:
        read_contact_model(load_scenario(path).scene, None)
    assert str(path) in str(err.value) and f"key '{key}'" in str(err.value)
