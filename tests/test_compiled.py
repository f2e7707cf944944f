"""The compiled laws equal the same code run as plain Python (NUMBA_DISABLE_JIT=1), along a
recorded 10 s closed loop on MuJoCo (plane_circle:
approach, impact — at 0.66 s for GUFIC and GIC, 4.34 s for UFIC — pressing and tracking): the snapshots of a compiled run are saved, replayed through
each controller in a fresh interpreter with numba disabled, and the torques compared (≤ 1e-12,
relative to the torque's size). Replaying the same snapshots keeps both laws on one trajectory,
so what is compared is the arithmetic, not the contact's amplification of it."""

from __future__ import annotations

import os
import subprocess
import sys

import numpy as np
import pytest
from gufic_bench.backends.mujoco.backend import MujocoBackend

from gufic_bench.config.scenario import load_scenario
from gufic_bench.config.start import start_configuration
from gufic_bench.controllers import make_controller

FIELDS = ("t", "q", "qd", "p", "R", "J_b", "M", "bias", "wrench", "C", "J_b_dot")

REPLAY = """
import sys
import numpy as np
from gufic_bench.maths import jit
from gufic_bench.seam.backend import RobotState
from gufic_bench.controllers import make_controller
from gufic_bench.config.scenario import load_scenario
assert not jit.COMPILED
with np.load(sys.argv[1]) as f:
    d = {k: f[k] for k in f.files}  # an NpzFile reads a key from the zip at every access
ctrl = make_controller(sys.argv[2], load_scenario("plane_circle"), sys.argv[3])
taus = []
for k in range(len(d["t"])):
    s = RobotState(float(d["t"][k]), d["q"][k], d["qd"][k], d["p"][k], d["R"][k], d["J_b"][k],
                   d["M"][k], d["bias"][k], d["wrench"][k], True, None, d["C"][k], d["J_b_dot"][k])
    if k == 0:
        ctrl.reset(s)
    taus.append(ctrl(s))
np.save(sys.argv[4], np.array(taus))
"""


@pytest.mark.slow
@pytest.mark.parametrize(("controller", "preset"), [("gufic", "published"), ("gufic", "paper"),
                                                    ("gic", "paper"), ("ufic", "published")])  # fmt: skip
def test_the_compiled_law_equals_the_plain_python_law(tmp_path, controller, preset):
    sc = load_scenario("plane_circle")
    backend = MujocoBackend(sc.scene)
    backend.enable_coriolis()
    ctrl = make_controller(controller, sc, preset)
    s = backend.reset(start_configuration(sc, backend.kinematics, backend.joint_limits).q0)
    ctrl.reset(s)
    rows: dict[str, list] = {k: [] for k in FIELDS}
    taus = []
    contact = False
    for _ in range(sc.steps):
        contact |= s.in_contact
        for k in FIELDS:
            rows[k].append(getattr(s, k))
        tau = ctrl(s)
        taus.append(tau)
        s = backend.step(tau)
    assert contact
    path = tmp_path / "states.npz"
    np.savez(path, **{k: np.array(v) for k, v in rows.items()})
    env = dict(os.environ, NUMBA_DISABLE_JIT="1")
    out = tmp_path / "tau.npy"
    subprocess.run([sys.executable, "-c", REPLAY, str(path), controller, preset, str(out)],
                   check=True, env=env, capture_output=True)  # fmt: skip
    plain, compiled = np.load(out), np.array(taus)
    scale = np.maximum(1.0, np.abs(compiled).max(axis=1, keepdims=True))
    assert np.all(np.abs(plain - compiled) <= 1e-12 * scale), np.abs(plain - compiled).max()


#: The paper's identities and the oracle comparisons, which must hold for the plain-Python law too.
IDENTITY_TESTS = ("test_se3.py", "test_trajectories_fields.py", "test_tanks_filters.py",
                  "test_controllers.py", "test_left_invariance.py",
                  "test_contracts.py::test_controllers_that_claim_left_invariance_have_it")  # fmt: skip


@pytest.mark.slow
def test_the_identity_and_oracle_tests_pass_with_numba_disabled():
    here = os.path.dirname(__file__)
    env = dict(os.environ, NUMBA_DISABLE_JIT="1")
    cmd = [sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider",
           *(os.path.join(here, f) for f in IDENTITY_TESTS)]  # fmt: skip
    res = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=600)
    assert res.returncode == 0, res.stdout[-3000:]
    assert " passed" in res.stdout and "skipped" not in res.stdout, res.stdout[-500:]
