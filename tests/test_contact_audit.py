"""The contact record, the one meaning of "in contact", and the contact-physics audit: closed-form
checks of the reduction and the metrics, and a contract every registered engine keeps (the
record of a press means the same in each)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from gufic_bench.base.errors import BenchError, ScenarioError
from gufic_bench.base.registry import BACKENDS, METRICS
from gufic_bench.config.scenario import load_scenario
from gufic_bench.run import plausibility
from gufic_bench.seam import contact_summary as cs
from gufic_bench.seam.backend import load_backend
from gufic_bench.seam.runlog import RunLog

# --- the record of one step -------------------------------------------------------------------


def test_summarize_in_closed_form():
    """Two contacts: one pushing 10 N with 2 N of friction opposing the slip, 0.5 mm deep; one
    pushing 3 N from 2 mm away. The tool slides at 0.1 m/s along x and turns about z."""
    n = np.array([[0.0, 0.0, -1.0], [0.0, 0.0, -1.0]])  # from the tool into the environment
    f = np.array([[2.0, 0.0, -10.0], [0.0, 0.0, -3.0]])  # tool on environment: friction +x
    c = np.array([[0.1, 0.0, 0.0], [0.0, 0.2, 0.0]])
    gap = np.array([-5e-4, 2e-3])
    mu = np.array([0.3, 0.5])
    p, R = np.zeros(3), np.eye(3)
    Vb = np.array([0.1, 0.0, 0.0, 0.0, 0.0, 0.5])  # v = 0.1 x; ω = 0.5 z
    out = cs.summarize(f, n, c, gap, mu, 2, p, R, Vb)
    r = dict(zip(cs.FIELDS, out, strict=True))
    assert r["fn"] == pytest.approx(13.0) and r["ft"] == pytest.approx(2.0)
    assert r["mu_fn"] == pytest.approx(0.3 * 10 + 0.5 * 3)
    assert r["fn_far"] == pytest.approx(3.0) and r["gap"] == pytest.approx(2e-3)
    assert r["depth"] == pytest.approx(5e-4)
    # contact 1 at (0.1, 0, 0): v = (0.1, 0.05, 0); contact 2 at (0, 0.2, 0): v = (0.0, 0, 0)
    assert r["slip"] == pytest.approx(math.hypot(0.1, 0.05))
    # friction on the tool is (−2, 0, 0): power −0.2 W; its largest magnitude 2·|v_t,1|
    assert r["p_fric"] == pytest.approx(-0.2)
    assert r["p_slip"] == pytest.approx(2.0 * math.hypot(0.1, 0.05))
    assert r["points"] == 2
    assert np.array_equal(cs.summarize(f, n, c, gap, mu, 0, p, R, Vb), cs.empty())


def test_the_contact_flag_bridges_breaks_shorter_than_10_ms():
    dt = 1e-3
    touch = np.zeros(200, dtype=bool)
    touch[10:50] = True
    touch[59:80] = True  # a 9 ms break: bridged
    touch[90:120] = True  # a 10 ms break: kept
    touch[125:126] = True  # a 5 ms break: bridged
    flag = cs.contact_flag(touch, dt)
    assert flag[50:59].all() and not flag[80:90].any() and flag[120:125].all()
    assert not flag[126:].any() and not flag[:10].any()  # nothing before the first, after the last


# --- the audit's metrics ----------------------------------------------------------------------


def _log(records: np.ndarray, dt: float = 1e-3) -> RunLog:
    n = len(records)
    touch = records[:, cs.FN] > cs.CONTACT_FORCE_N
    z = np.zeros((n, 6))
    R = np.tile(np.eye(3), (n, 1, 1))
    return RunLog(
        dt=dt, F_d=np.array([0, 0, 10.0, 0, 0, 0]), t=np.arange(n) * dt, q=z, qd=z, tau=z,
        p=np.zeros((n, 3)), R=R, pd=np.zeros((n, 3)), Rd=R, f_m=z, wrench=z,
        contact=cs.contact_flag(touch, dt), port_wrench=z, J=np.tile(np.eye(6), (n, 1, 1)),
        M=np.tile(np.eye(6), (n, 1, 1)), contact_data=records, touch=touch,
    )  # fmt: skip


def _records(n: int = 1000) -> np.ndarray:
    """A press from step 100 on: 10 N, friction at 0.9 of its cone, sliding at 0.1 m/s with
    friction opposing the slip, 20 µm deep."""
    r = np.zeros((n, cs.SIZE))
    r[100:, cs.FN] = 10.0
    r[100:, cs.MU_FN] = 3.0
    r[100:, cs.FT] = 2.7
    r[100:, cs.DEPTH] = 2e-5
    r[100:, cs.SLIP] = 0.1
    r[100:, cs.P_FRIC] = -0.27
    r[100:, cs.P_SLIP] = 0.27
    return r


def metric(name: str, log: RunLog) -> float:
    return METRICS.load(name)(log)


def test_a_physical_press_passes_every_criterion():
    log = _log(_records())
    assert metric("cone_exceed_frac", log) == 0.0
    assert metric("cone_ratio_max", log) == pytest.approx(0.9)
    assert metric("force_at_distance_n", log) == 0.0
    assert metric("penetration_max_m", log) == pytest.approx(2e-5)
    assert metric("friction_work_frac", log) == 0.0
    assert metric("impact_impulse_ns", log) == pytest.approx(10.0 * 0.02)  # 20 ms of 10 N
    assert metric("chatter_hz", log) == 0.0
    assert plausibility.contact_breaches(_metrics(log)) == {}


def _metrics(log: RunLog) -> dict[str, float]:
    return {m: metric(m, log) for m in ("cone_exceed_frac", "cone_ratio_max", "force_at_distance_n",
                                        "contact_gap_max_m", "penetration_max_m", "friction_work_frac")}  # fmt: skip


def test_each_broken_criterion_is_named():
    r = _records()
    r[500:600, cs.FT] = 3.3  # 1.1 μ f_n in 100 of 900 loaded steps
    r[300:310, cs.FN_FAR] = 5.0  # pushing from a distance
    r[300:310, cs.GAP] = 4e-3
    r[700:800, cs.P_FRIC] = +0.2  # friction driving the slip
    log = _log(r)
    assert metric("cone_exceed_frac", log) == pytest.approx(100 / 900)
    assert metric("cone_ratio_max", log) == pytest.approx(1.1)
    got = plausibility.contact_breaches(_metrics(log))
    assert set(got) == {"cone", "signorini", "dissipation"}
    assert "Coulomb" in got["cone"] and "4 mm" in got["signorini"] and "11%" in got["dissipation"]


def test_chatter_counts_breaks_and_the_flag_bridges_them():
    r = _records()
    r[200:1000:20, cs.FN] = 0.0  # a 1-step break every 20 ms
    log = _log(r)
    assert metric("chatter_hz", log) == pytest.approx(40 / 0.9)
    assert log.contact[100:].all()  # bridged: no loss
    assert metric("contact_loss_frac", log) == 0.0


def test_a_large_peak_alone_is_not_suspect_a_broken_cone_is_and_a_declared_breach_is_not():
    quiet = {"peak_force_n": 1e6, "cone_exceed_frac": 0.0, "force_at_distance_n": 0.0,
             "penetration_max_m": 1e-5, "friction_work_frac": 0.0, "energy_created_j": 0.0}  # fmt: skip
    assert plausibility.suspicion(quiet, True) is None
    broken = quiet | {"cone_exceed_frac": 0.36, "cone_ratio_max": 3.6}
    assert "Coulomb's cone" in plausibility.suspicion(broken, True)
    assert plausibility.suspicion(broken, True, declared=("cone",)) is None


def test_without_a_record_the_audit_is_empty():
    log = _log(_records())
    log.contact_data = None
    for name in ("cone_exceed_frac", "force_at_distance_n", "penetration_max_m",
                 "friction_work_frac", "impact_impulse_ns"):  # fmt: skip
        assert math.isnan(metric(name, log)), name


# --- the library's core keys ------------------------------------------------------------------


def test_a_declared_criterion_must_be_one_the_audit_knows(tmp_path):
    from gufic_bench.base.paths import SCENARIO_DIR

    path = tmp_path / "s.toml"
    path.write_text((SCENARIO_DIR / "plane_regulation.toml").read_text()
                    + '\n[contact.mujoco.models.published.nonphysical]\nsignorni = "typo"\n')  # fmt: skip
    sc = load_scenario(path)
    with pytest.raises(ScenarioError) as err:
        load_backend("mujoco").check_scene(sc.scene, "published")
    assert "signorni" in str(err.value) and "cone, signorini or dissipation" in str(err.value)


# --- every engine: the record of a press ------------------------------------------------------


def _engines() -> list[str]:
    out = []
    for name in BACKENDS.names():
        try:
            load_backend(name)
        except BenchError:
            continue
        out.append(name)
    return out


@pytest.mark.parametrize("engine", _engines())
def test_every_engine_reports_a_press_the_same_way(engine):
    """A 10 N press on the plane with the engine's matched model: the record's normal force is
    the contact-only wrench's along the surface normal (to 2%), the friction stays inside the
    cone, nothing pushes from a distance, and in_contact is "normal force above 0.1 N"; in free
    space the record is empty."""
    from gufic_bench.backends.contact_fit import joint_damping
    from gufic_bench.backends.pybullet.armature import press_start

    sc = load_scenario("plane_regulation")
    b = load_backend(engine)(sc.scene, "matched")
    try:
        s = b.reset(press_start(b, sc.scene, 0.02))  # 2 cm above the plate
        assert s.contact is not None and s.contact.shape == (cs.SIZE,)
        D = joint_damping(sc.scene.robot_dir)
        kd = np.array([100.0, 100.0, 100.0, 5.0, 5.0, 5.0])
        for k in range(1500):
            W = np.r_[0.0, 0.0, 10.0 if k > 50 else 0.0, 0.0, 0.0, 0.0] - kd * (s.J_b @ s.qd)
            s = b.step(s.bias + D * s.qd + s.J_b.T @ W)
            rec = s.contact
            assert s.in_contact == (rec[cs.FN] > cs.CONTACT_FORCE_N)
            if k < 40:  # still in the air
                assert not s.in_contact and rec[cs.FN] == 0.0
            if rec[cs.FN] > 1.0:
                assert rec[cs.FT] <= 1.02 * rec[cs.MU_FN]
                assert rec[cs.FN_FAR] == 0.0
        assert s.in_contact
        normal = -(s.R @ s.contact_wrench[:3])[2]  # the plate's normal is +z: the tool pushes −z
        assert rec[cs.FN] == pytest.approx(normal, rel=0.02)
        assert rec[cs.FN] == pytest.approx(10.0, rel=0.05)
        assert 0.0 < rec[cs.DEPTH] < 1e-3
    finally:
        b.close()


def test_compliant_surfaces_break_coulombs_cone_and_the_run_is_suspect(tmp_path):
    """Drake's hydroelastic pads against compliant surfaces (``surface_modulus``): the contact
    surface where two pressure fields meet tilts off the plate's normal, the force across the
    plate exceeds what friction can give, and the audit makes the run suspect naming the cone;
    the same run on the library's rigid surfaces is ok."""
    pytest.importorskip("pydrake")
    from gufic_bench.base.paths import SCENARIO_DIR
    from gufic_bench.run.runner import run
    from gufic_bench.run.spec import RunSpec

    text = (SCENARIO_DIR / "plane_circle.toml").read_text().replace("duration = 10.0", "duration = 2.5")
    rigid = tmp_path / "rigid.toml"
    rigid.write_text(text)
    soft = tmp_path / "soft.toml"
    soft.write_text(text + "\n[contact.drake.models.hydroelastic]\nsurface_modulus = 7.46e7\n")
    bad = run(RunSpec(load_scenario(soft), "gufic", "drake", "hydroelastic"))
    assert bad.status == "suspect" and "Coulomb's cone" in bad.reason, bad.reason
    assert bad.metrics["cone_exceed_frac"] > 0.05 and bad.metrics["cone_ratio_max"] > 1.5
    good = run(RunSpec(load_scenario(rigid), "gufic", "drake", "hydroelastic"))
    assert good.status == "ok" and good.metrics["cone_exceed_frac"] == 0.0
