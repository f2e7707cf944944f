"""The passivity audit and what it needs: the Coriolis matrix and J̇_b of the exact variant, the
contact-only port wrench, and the audit's verdict on the published and the exact law."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from gufic_bench.backends.mujoco.backend import MujocoBackend

from gufic_bench.base.paths import SCENARIO_DIR
from gufic_bench.commands.cli import main
from gufic_bench.config.scenario import load_scenario

pin = pytest.importorskip("pinocchio", reason="pin (Pinocchio) is part of the test extra")
from tests import reference_maths as rm  # noqa: E402


@pytest.fixture(scope="module")
def model():
    return rm.pinocchio_model(SCENARIO_DIR.parent / "robots" / "indy7")


def test_coriolis_matrix_is_christoffel_and_gives_the_bias(model):
    """C q̇ + g = bias, and Ṁ − 2C is skew-symmetric (Ṁ by central differences along q̇)."""
    rng = np.random.default_rng(0)
    h = 1e-7
    for _ in range(10):
        q, qd = rng.uniform(-2, 2, 6), rng.uniform(-1, 1, 6)
        C, _ = model.coriolis(q, qd)
        g = rm.bias(model, q, np.zeros(6))
        assert np.allclose(C @ qd + g, rm.bias(model, q, qd), atol=1e-9)
        Mdot = (rm.mass_matrix(model, q + h * qd) - rm.mass_matrix(model, q - h * qd)) / (2 * h)
        N = Mdot - 2 * C
        assert np.allclose(N, -N.T, atol=1e-5)


def test_body_jacobian_rate_matches_finite_differences(model):
    rng = np.random.default_rng(1)
    h = 1e-7
    for _ in range(10):
        q, qd = rng.uniform(-2, 2, 6), rng.uniform(-1, 1, 6)
        _, Jdot = model.coriolis(q, qd)
        J1, J0 = model.kinematics(q + h * qd)[2], model.kinematics(q - h * qd)[2]
        assert np.allclose(Jdot, (J1 - J0) / (2 * h), atol=1e-6)


def test_mujoco_snapshot_carries_C_and_Jdot_only_when_asked():
    b = MujocoBackend(load_scenario("plane_circle").scene)
    q = np.array([0.1, -0.4, -1.5, 0.2, -1.4, 1.5])
    s = b.reset(q)
    assert s.C is None and s.J_b_dot is None
    b.enable_coriolis()
    s = b.step(s.bias)
    assert s.C.shape == (6, 6) and s.J_b_dot.shape == (6, 6)


def _free_space(tmp_path: Path) -> Path:
    """plane_circle, 3 s, the surface far below and no desired force: free motion only."""
    text = (SCENARIO_DIR / "plane_circle.toml").read_text()
    for old, new in [
        ("duration = 10.0", "duration = 3.0"),
        ("center = [0.5, 0.0, 0.11]", "center = [0.5, 0.0, -1.0]"),
        ("value = [0.0, 0.0, 10.0, 0.0, 0.0, 0.0]", "value = [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]"),
    ]:
        assert old in text
        text = text.replace(old, new)
    path = tmp_path / "free.toml"
    path.write_text(text)
    return path


def test_the_booked_balance_closes_for_the_printed_law_and_not_for_the_published(tmp_path):
    """Free motion on MuJoCo, 3 s. Once the start transient is over (t > 1 s), the printed law
    (eq. 18 with C̃ and J̇_b) leaves nothing unexplained: the balance's only rise is the
    reference's work against the joint damping, which the audit names; the published torque
    (bias at the actual velocity, no J̇ term) keeps creating energy the named terms do not
    explain. A storage-only audit cannot tell them apart: its residual is 0 for both."""
    scenario = _free_space(tmp_path)
    late = {}
    for preset in ("published", "paper"):
        out = tmp_path / preset
        args = ["--scenario", str(scenario), "--controller", "gufic", "--preset", preset]
        assert main([*args, "--out", str(out), "--quiet"]) == 0
        row = pd.read_csv(out / "summary.csv").iloc[0]
        assert row.passivity_residual_j == 0.0  # the gap alone sees nothing in either
        ts = pd.read_parquet(next((out / "timeseries").iterdir()))
        after = ts[ts.t >= 1.0]
        u = after.unexplained_j.to_numpy()
        late[preset] = u[-1] - u[0]
        engine = after.reference_engine_j.to_numpy()
        assert 0.05 < (engine[-1] - engine[0]) / 2.0 < 0.5  # W: about the damping's power
    assert abs(late["paper"]) < 1e-3, late
    assert abs(late["paper"]) < 0.25 * abs(late["published"]), late  # measured: 0.6 and 4.0 mJ
