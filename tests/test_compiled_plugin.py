"""The public compiled path (gufic_bench/controllers/compiled.py, docs/compiled.md): the parallel
force/position controller of docs/compiled.md (gufic_bench/examples/pfc.py), one compiled step
with declared parameters, state and outputs, registered by an entry point. It runs
serially and in lockstep with the same results bit for bit, its compiled step equals the same
step run as plain Python, its kernels come from numba's cache in a second process, and a step
whose arguments do not match its declarations is refused when the class is defined."""

from __future__ import annotations

import dataclasses
import os
import subprocess
import sys

import numpy as np
import pytest

from gufic_bench.base.registry import CONTROLLERS
from gufic_bench.config.scenario import load_scenario
from gufic_bench.controllers.compiled import Channel, CompiledController, Field, jit
from gufic_bench.examples.pfc import PFC


@pytest.fixture
def pfc(tmp_path):
    """The example of docs/compiled.md, registered by gufic_bench's own entry point."""
    assert CONTROLLERS.load("pfc") is PFC
    return tmp_path


def _scenario(duration: float, seed: int = 0, gains: dict | None = None):
    sc = load_scenario("plane_regulation")
    st = dataclasses.replace(sc.task.start, seed=seed, perturb_position_m=0.002 * (seed > 0),
                             perturb_rotation_deg=1.0 * (seed > 0))  # fmt: skip
    sc = dataclasses.replace(sc, duration=duration, task=dataclasses.replace(sc.task, start=st))
    if gains:
        raw = dict(sc.raw)
        raw["controllers"] = dict(raw.get("controllers", {})) | {"pfc": gains}
        from gufic_bench.config.scenario import parse_scenario

        sc = dataclasses.replace(parse_scenario(raw, sc.file), duration=duration,
                                 task=dataclasses.replace(sc.task, start=st))  # fmt: skip
    return sc


# --- the tests ---------------------------------------------------------------------------------


def test_the_compiled_plugin_runs_and_presses(pfc):
    from gufic_bench.run.runner import run
    from gufic_bench.run.spec import RunSpec

    r = run(RunSpec(_scenario(3.0), "pfc", "mujoco"))
    assert r.status == "ok", r.reason
    assert r.metrics["first_contact_s"] < 1.5
    assert r.metrics["force_normal_rmse_contact_n"] < 2.0  # the force loop holds 10 N
    assert r.config["controller"]["config"]["K_p"] == [2000.0, 2000.0, 100.0]  # the defaults
    assert set(r.config["channels"]) == {"e_pos", "F_cmd"}


@pytest.mark.slow
def test_lockstep_equals_serial_bit_for_bit(pfc, tmp_path):
    """Four worlds (two start perturbations, two gain sets, unequal lengths) against the same
    four runs one by one: statuses, metrics and every channel of the time series, bit for bit."""
    import pandas as pd

    from gufic_bench.run.lockstep import compiled_law, run_lockstep
    from gufic_bench.run.runner import run
    from gufic_bench.run.spec import RunSpec

    specs = [RunSpec(_scenario(d, seed, g), "pfc", "mujoco")
             for d, seed, g in ((1.5, 0, None), (1.2, 3, None), (1.5, 5, {"k_f": 2.0}),
                                (1.0, 7, {"K_p": [1500.0, 1500.0, 50.0]}))]  # fmt: skip
    paths = [tmp_path / f"b{i}.parquet" for i in range(len(specs))]
    batched = run_lockstep(specs, paths)
    assert all(r.config["lockstep"]["compiled_batch_law"] for r in batched)
    for i, (spec, b) in enumerate(zip(specs, batched, strict=True)):
        a = run(spec, timeseries_path=tmp_path / f"s{i}.parquet")
        assert (a.status, a.steps) == (b.status, b.steps) == ("ok", spec.scenario.steps)
        for k, v in a.metrics.items():
            assert (np.isnan(v) and np.isnan(b.metrics[k])) or v == b.metrics[k], k
        sa, sb = pd.read_parquet(tmp_path / f"s{i}.parquet"), pd.read_parquet(paths[i])
        pd.testing.assert_frame_equal(sa, sb, check_exact=True)
        assert {"e_pos_0", "F_cmd_5"} <= set(sa.columns)
    assert compiled_law


REPLAY = """
import sys
import numpy as np
from gufic_bench.maths import jit
from gufic_bench.seam.backend import RobotState
from gufic_bench.config.scenario import load_scenario
from gufic_bench.base.schema import Reader
from gufic_bench.examples.pfc import PFC
assert jit.COMPILED == (sys.argv[3] == "compiled")
sc = load_scenario("plane_regulation")
ctrl = PFC(sc.task, PFC.read_config(Reader("x", {})), sc.dt)
with np.load(sys.argv[1]) as f:
    d = {k: f[k] for k in f.files}
taus = []
for k in range(len(d["t"])):
    s = RobotState(float(d["t"][k]), d["q"][k], d["qd"][k], d["p"][k], d["R"][k], d["J_b"][k],
                   d["M"][k], d["bias"][k], d["wrench"][k], True, None)
    if k == 0:
        ctrl.reset(s)
    taus.append(ctrl(s))
np.save(sys.argv[2], np.array(taus))
if jit.COMPILED:
    print("cache hits", sum(PFC.kernels().serial.stats.cache_hits.values()))
"""


@pytest.mark.slow
def test_the_compiled_step_equals_the_plain_python_step_and_is_cached(pfc, tmp_path):
    """Snapshots of a MuJoCo run replayed through the controller compiled and with numba
    disabled: the same torques (≤ 1e-12 of their size). The compiled replay runs twice in fresh
    interpreters: the second loads the generated kernels from numba's cache."""
    from gufic_bench.backends.mujoco.backend import MujocoBackend

    from gufic_bench.config.start import start_configuration
    from gufic_bench.controllers import make_controller

    sc = _scenario(2.0)
    backend = MujocoBackend(sc.scene)
    ctrl = make_controller("pfc", sc)
    s = backend.reset(start_configuration(sc, backend.kinematics, backend.joint_limits).q0)
    ctrl.reset(s)
    rows: dict[str, list] = {
        k: [] for k in ("t", "q", "qd", "p", "R", "J_b", "M", "bias", "wrench")
    }
    contact = False
    for _ in range(sc.steps):
        contact |= s.in_contact
        for k in rows:
            rows[k].append(getattr(s, k))
        s = backend.step(ctrl(s))
    assert contact
    states = tmp_path / "states.npz"
    np.savez(states, **{k: np.array(v) for k, v in rows.items()})
    root = os.path.dirname(os.path.dirname(__file__))
    out = {}
    for mode, disable in (("plain", "1"), ("compiled", "0"), ("again", "0")):
        env = dict(os.environ, NUMBA_DISABLE_JIT=disable, PYTHONPATH=root)
        res = subprocess.run([sys.executable, "-c", REPLAY, str(states), str(tmp_path / mode),
                              "plain" if disable == "1" else "compiled"],
                             env=env, capture_output=True, text=True, cwd=root)  # fmt: skip
        assert res.returncode == 0, res.stderr[-2000:]
        out[mode] = (np.load(tmp_path / f"{mode}.npy"), res.stdout)
    plain, compiled = out["plain"][0], out["compiled"][0]
    scale = np.maximum(1.0, np.abs(compiled).max(axis=1, keepdims=True))
    assert np.all(np.abs(plain - compiled) <= 1e-12 * scale)
    assert np.array_equal(out["again"][0], compiled)
    assert "cache hits 1" in out["again"][1], out["again"][1]


def test_a_step_that_does_not_match_its_declarations_is_refused():
    @jit
    def bad_step(x, K, state, out):  # declared: K, then e (state), then y (output)
        return x.bias

    with pytest.raises(TypeError, match=r"\['K', 'e', 'y'\]; it takes \['K', 'state', 'out'\]"):

        class Bad(CompiledController):
            name = "bad"
            parameters = (Field("K", 6, default=(1.0,) * 6),)
            state = (Field("e", 3),)
            channels = (Channel("y", (3,)),)
            step = bad_step


def test_the_contract_holds_for_the_compiled_plugin(pfc):
    """The kit's controller contract (every preset builds, finite torque, its channels)."""
    from gufic_bench.testing.contracts import check_controller

    check_controller("pfc")


@pytest.mark.slow
def test_a_sweep_of_a_gain_element_with_only_a_python_default_says_to_set_it_first(pfc, capsys):
    from gufic_bench.commands.sweep import main_sweep

    sweep = pfc / "kp.toml"
    text = ('name = "kp"\nscenario = "plane_regulation"\ncontrollers = ["pfc"]\n'
            '[[axis]]\nkey = "controllers.pfc.K_p[2]"\nvalues = [50.0, 100.0]\n')  # fmt: skip
    sweep.write_text(text)
    assert main_sweep([str(sweep), "--out", str(pfc / "out"), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "'axis[0].key'" in err and "[set]" in err
    assert "controllers.pfc.K_p = [2000.0, 2000.0, 100.0]" in err  # what to write, with the default
    # doing what it says works
    sweep.write_text(
        text.replace("[[axis]]", '[set]\n"controllers.pfc.K_p" = [2000.0, 2000.0, 100.0]\n[[axis]]')
    )
    assert main_sweep([str(sweep), "--out", str(pfc / "out"), "--quiet", "--jobs", "2"]) == 0
    import pandas as pd

    df = pd.read_csv(pfc / "out" / "sweep.csv")
    assert sorted(df["controllers.pfc.K_p[2]"]) == [50.0, 100.0] and set(df.status) == {"ok"}
