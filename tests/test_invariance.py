"""SE(3) invariance in simulation: rotating the whole task (surface, trajectory with its phase,
start pose) about the robot base's vertical axis must leave every metric unchanged, because the
controller and the robot are invariant and gravity is vertical. What the test found: it holds with MuJoCo's elliptic
friction cone, and it does not hold with the pyramidal cone of the published contact model,
whose facets are laid out in a contact frame derived from world axes."""

from __future__ import annotations

import copy
import math
import tomllib

import numpy as np
import pytest

from gufic_bench.base.paths import SCENARIO_DIR
from gufic_bench.config.scenario import parse_scenario
from gufic_bench.run.runner import run
from gufic_bench.run.spec import RunSpec

pytestmark = pytest.mark.slow

METRICS = ("trans_rmse_m", "rot_rmse", "force_rmse_n", "force_rmse_contact_n", "peak_force_n",
           "tank_f_min_j", "tank_i_min_j", "contact_loss_frac")  # fmt: skip


def rotated(name: str, deg: float, cone: str):
    """Scenario ``name`` turned by ``deg`` about the world z axis through the robot base."""
    doc = copy.deepcopy(tomllib.loads((SCENARIO_DIR / f"{name}.toml").read_text()))
    a = math.radians(deg)
    Rz = np.array([[math.cos(a), -math.sin(a), 0.0], [math.sin(a), math.cos(a), 0.0], [0, 0, 1]])
    doc["surface"]["center"] = (Rz @ doc["surface"]["center"]).tolist()
    doc["surface"]["rotation_zyx_deg"] = [deg, 0.0, 0.0]
    tr = doc["trajectory"]
    if tr["kind"] == "line":
        tr["p0"] = (Rz @ tr["p0"]).tolist()
        tr["velocity"] = (Rz @ tr["velocity"]).tolist()
    else:
        assert tr["kind"] == "circle"  # the circle turns by its phase
        tr["center"] = (Rz @ tr["center"]).tolist()
        tr["phase_deg"] = tr.get("phase_deg", 0.0) + deg
    tr["R0"] = (Rz @ np.array(tr["R0"])).tolist()
    doc["start"]["q_guess"][0] += a  # joint 1 turns about the base's vertical axis
    doc["contact"]["mujoco"] = {"models": {"published": {"cone": cone}}}
    return parse_scenario(doc, f"{name} turned {deg}°")


def metrics(name: str, deg: float, controller: str, cone: str) -> dict[str, float]:
    row = run(RunSpec(rotated(name, deg, cone), controller, "mujoco")).summary_row()
    assert row["status"] == "ok", row["reason"]
    return {k: row[k] for k in METRICS}


def rel_diff(a: dict, b: dict) -> dict[str, float]:
    out = {}
    for k in METRICS:
        if math.isnan(a[k]) and math.isnan(b[k]):
            out[k] = 0.0
        else:
            out[k] = abs(a[k] - b[k]) / max(abs(a[k]), 1e-12)
    return out


@pytest.mark.parametrize("deg", [30.0, -137.0])
def test_gic_is_invariant_with_the_elliptic_cone(deg):
    ref = metrics("plane_regulation", 0.0, "gic", "elliptic")
    d = rel_diff(ref, metrics("plane_regulation", deg, "gic", "elliptic"))
    assert max(d.values()) < 1e-6, d


@pytest.mark.parametrize(("scenario", "controller", "deg"), [
    ("plane_regulation", "gufic", 30.0), ("plane_regulation", "gufic", -137.0),
    ("plane_circle", "gufic", -137.0), ("plane_regulation", "ufic", 30.0),
])  # fmt: skip
def test_force_controllers_are_invariant_with_the_elliptic_cone(scenario, controller, deg):
    """Pose metrics to 1e-4 (measured: 1e-15-1e-7 on the regulation task, 3.9e-5 on the
    circle). The contact meets the force loop in a train of one-step impulses, and rounding
    differences of 1e-16 at the first impulse grow: a 1e-9 m start perturbation of the same run
    moves the circle's translation RMSE by 3.5e-5 and its force metrics by 1e-4 to 2e-4, so the
    rotated world can agree no better than that. The force metrics agree to 1e-3; the peak
    force, the largest of those impulses, to 15% (measured: 7.5% on the circle, as much as the
    1e-9 m start perturbation moves it). The contact loss, a share of a few milliseconds of
    chatter on this near-rigid contact, to 0.5% of the settled contact (absolute). UFIC's
    base-frame stiffness (2000, 2000, 10) is isotropic about the vertical axis, so it passes
    this test too (tests/test_left_invariance.py turns the world about other axes)."""
    ref = metrics(scenario, 0.0, controller, "elliptic")
    turned = metrics(scenario, deg, controller, "elliptic")
    d = rel_diff(ref, turned)
    assert d["trans_rmse_m"] < 1e-4 and d["rot_rmse"] < 1e-5 and d["tank_f_min_j"] < 1e-5, d
    assert d.pop("peak_force_n") < 0.15, d
    d.pop("contact_loss_frac")
    assert abs(ref["contact_loss_frac"] - turned["contact_loss_frac"]) < 0.005
    assert max(d.values()) < 1e-3, d


def test_the_published_pyramidal_cone_breaks_invariance():
    """Turning the task by 30° changes GIC's steady-state force RMSE by tens of per cent with
    the published pyramidal cone: its friction pyramid is not symmetric about the normal. A
    regression signal too: if a MuJoCo release changes this, this test says so."""
    ref = metrics("plane_regulation", 0.0, "gic", "pyramidal")
    d = rel_diff(ref, metrics("plane_regulation", 30.0, "gic", "pyramidal"))
    assert d["trans_rmse_m"] < 1e-3  # the pose is barely affected
    assert d["force_rmse_contact_n"] > 0.05, d
