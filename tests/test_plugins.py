"""Bring your own: a controller, a metric and a surface kind defined here, in the test file,
registered the way a third-party package registers them (an installed distribution's entry
points), and run through the suite, the table, summary.csv, the figures, the report and
``check`` with no change to any file of the package."""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from gufic_bench.base.paths import SCENARIO_DIR
from gufic_bench.base.registry import CONTROLLERS, METRICS, SURFACES
from gufic_bench.base.schema import Reader
from gufic_bench.commands.cli import main
from gufic_bench.controllers import Channel, Controller
from gufic_bench.maths.se3 import vee_skew
from gufic_bench.metrics import metric
from gufic_bench.store.provenance import code_sha256
from gufic_bench.surfaces.base import Surface

# --- the third party's code ------------------------------------------------------------------


@dataclass(frozen=True)
class PushConfig:
    stiffness: float
    damping: float
    rot_stiffness: float
    rot_damping: float


class PushImpedance(Controller):
    """A plain body-frame impedance with the desired wrench fed forward:
    τ = J_bᵀ(F_d − K e − D V^b) + C(q, q̇)q̇ + g(q), e = (Rᵀ(p − p_d), (R_dᵀR − RᵀR_d)^∨)."""

    name = "push"
    channels = (Channel("e_pos", (3,), "m", "position error in the TCP frame"),)

    @classmethod
    def read_config(cls, r: Reader) -> PushConfig:
        return PushConfig(
            stiffness=r.number("stiffness", 800.0, positive=True),
            damping=r.number("damping", 200.0, positive=True),
            rot_stiffness=r.number("rot_stiffness", 60.0, positive=True),
            rot_damping=r.number("rot_damping", 8.0, positive=True),
        )

    def __init__(self, task, config, dt, preset=None) -> None:
        super().__init__(task, config, dt, preset)
        self.e_pos = np.zeros(3)

    @classmethod
    def figures(cls, scenario, runs, line):
        """Its own figure: the distance from the desired position, from the channel."""
        import matplotlib.pyplot as plt

        fig, ax = plt.subplots()
        for r in runs:
            e = r.data[["e_pos_0", "e_pos_1", "e_pos_2"]].to_numpy()
            ax.plot(r.data["t"], np.linalg.norm(e, axis=1), **line(r))
        ax.set_ylabel("|e_pos| [m]")
        return {"error_norm": fig}

    def control(self, s) -> np.ndarray:
        c, d = self.config, self.des
        e_p = s.R.T @ (s.p - d.p)
        e_r = vee_skew(d.R.T @ s.R)
        V = s.J_b @ s.qd
        K = np.r_[c.stiffness * e_p, c.rot_stiffness * e_r]
        D = np.r_[c.damping * V[:3], c.rot_damping * V[3:]]
        self.e_pos = e_p
        return s.J_b.T @ (self.F_d - K - D) + s.bias


@metric("final_position_error_m", "m", "TCP position error at the end of the run", header="e_end",
        limit="max")  # fmt: skip
def final_position_error_m(log) -> float:
    return float(np.linalg.norm(log.p[-1] - log.pd[-1]))


@dataclass(frozen=True, eq=False)
class Torus(Surface):
    kind = "torus"
    radius: float = 0.0
    tube: float = 0.0

    @classmethod
    def read(cls, r, name, center, R) -> Torus:
        return cls(
            name, center, R, r.number("radius", positive=True), r.number("tube", positive=True)
        )

    def local_signed_distance(self, x):
        q = np.hypot(x[:, 0], x[:, 1]) - self.radius
        return np.hypot(q, x[:, 2]) - self.tube


ENTRY_POINTS = """\
[gufic_bench.controllers]
push = tests.test_plugins:PushImpedance

[gufic_bench.metrics]
final_position_error_m = tests.test_plugins:final_position_error_m

[gufic_bench.surfaces]
torus = tests.test_plugins:Torus
"""


@pytest.fixture
def third_party(tmp_path, monkeypatch):
    """An installed distribution that registers the plug-ins above."""
    site = tmp_path / "site"
    dist = site / "third_party_bench-0.1.dist-info"
    dist.mkdir(parents=True)
    (dist / "METADATA").write_text("Metadata-Version: 2.1\nName: third-party-bench\nVersion: 0.1\n")
    (dist / "entry_points.txt").write_text(ENTRY_POINTS)
    monkeypatch.syspath_prepend(str(site))
    assert "push" in CONTROLLERS and "torus" in SURFACES and "final_position_error_m" in METRICS
    return tmp_path


# --- the tests ------------------------------------------------------------------------------


def test_a_third_party_controller_runs_through_suite_table_plots_and_check(third_party, capsys):
    out = third_party / "out"
    args = ["--scenario", "plane_regulation", "--controller", "push,gic", "--backend", "mujoco"]
    assert main([*args, "--out", str(out), "--quiet", "--jobs", "2", "--plot"]) == 0
    table = capsys.readouterr().out
    assert any(
        line.startswith("plane_regulation") and " push " in line for line in table.splitlines()
    )
    assert "e_end" in table  # the third-party metric has a table column
    df = pd.read_csv(out / "summary.csv")
    row = df[df.controller == "push"].iloc[0]
    assert row.status == "ok" and row.final_position_error_m < 0.01
    assert math.isnan(row.tank_f_min_j)  # no tanks: the tank metrics are empty, not zero
    ts = pd.read_parquet(out / "timeseries" / "plane_regulation__push__mujoco__published.parquet")
    assert {"e_pos_0", "e_pos_1", "e_pos_2"} <= set(ts.columns)  # its channel, by name
    assert (out / "figures" / "plane_regulation_position.png").is_file()
    report = (out / "report.md").read_text()
    assert "push" in report
    # its channel is drawn, and the figure it contributes is written and linked
    assert (out / "figures" / "plane_regulation_channels_push.png").is_file()
    assert "figures/plane_regulation_push_error_norm.png" in report and "PUSH: error norm" in report
    # the manifest names the plug-in distribution behind the controller and the metric
    (dist,) = json.loads((out / "manifest.json").read_text())["plugins"]
    assert dist["name"] == "third-party-bench" and dist["version"] == "0.1"
    assert dist["entries"] == {
        "controllers": ["push = tests.test_plugins:PushImpedance"],
        "metrics": ["final_position_error_m = tests.test_plugins:final_position_error_m"],
    }
    assert Path(dist["location"]) == Path(__file__).parent  # the code that ran: this package
    assert dist["code_sha256"] == code_sha256("tests.test_plugins") and dist["code_files"] > 1
    assert dist["vcs"] is None or len(dist["vcs"]["commit"]) == 40  # a checkout, or none

    limits = third_party / "thresholds.toml"
    limits.write_text(
        '[[run]]\nscenario = "plane_regulation"\ncontroller = "push"\nbackend = "mujoco"\n'
        'contact_model = "published"\nmax = { final_position_error_m = 1e-9 }\n'
    )
    assert main(["check", "--thresholds", str(limits), "--quiet"]) == 1  # breached, by name
    assert "final_position_error_m" in capsys.readouterr().err
    assert main(["check", "--thresholds", str(limits), "--update", "--quiet"]) == 0
    assert "final_position_error_m" in limits.read_text()
    assert main(["check", "--thresholds", str(limits), "--quiet"]) == 0


def test_a_sweep_finds_the_third_party_controller_and_metric_by_name(third_party):
    from gufic_bench.commands.sweep import main_sweep

    sweep = third_party / "stiffness.toml"
    sweep.write_text(
        'name = "stiffness"\nscenario = "plane_regulation"\ncontrollers = ["push"]\n'
        'metrics = ["final_position_error_m"]\n'
        '[[axis]]\nkey = "controllers.push.stiffness"\nvalues = [400.0, 1600.0]\n'
    )
    out = third_party / "sweep"
    assert main_sweep([str(sweep), "--out", str(out), "--jobs", "2", "--quiet"]) == 0
    df = pd.read_csv(out / "sweep.csv").set_index("controllers.push.stiffness")
    assert set(df.controller) == {"push"} and set(df.status) == {"ok"}
    # a stiffer spring holds the set-point closer against the same desired wrench
    assert df.loc[1600.0, "final_position_error_m"] < df.loc[400.0, "final_position_error_m"]
    assert (out / "figures" / "final_position_error_m_vs_controllers.push.stiffness.png").is_file()
    (dist,) = json.loads((out / "manifest.json").read_text())["plugins"]
    assert (dist["name"], dist["version"]) == ("third-party-bench", "0.1")
    assert set(dist["entries"]) == {"controllers", "metrics"} and dist["code_sha256"]


def test_an_engine_refuses_a_surface_kind_it_cannot_build(third_party, capsys):
    text = (SCENARIO_DIR / "plane_regulation.toml").read_text()
    old = 'kind = "box"\ncenter = [0.5, 0.0, 0.11]\nhalf_size = [0.2, 0.2, 0.015]'
    assert old in text
    path = third_party / "ring.toml"
    path.write_text(
        text.replace(old, 'kind = "torus"\ncenter = [0.5, 0.0, 0.11]\nradius = 0.2\ntube = 0.02')
    )
    out = third_party / "out"
    assert main(["--scenario", str(path), "--backend", "mujoco", "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()[-1]
    assert str(path) in err and "'surface.kind'" in err and "mujoco" in err and "torus" in err
    assert not out.exists()


def test_unknown_controllers_are_refused_naming_the_registered_ones(capsys):
    assert main(["--controller", "push", "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "push" in err and "gufic" in err and "gic" in err


def test_the_code_hash_follows_every_module_of_the_plugin_package(tmp_path, monkeypatch):
    pkg = tmp_path / "mypkg"
    pkg.mkdir()
    (pkg / "__init__.py").write_text("")
    (pkg / "law.py").write_text("K = 1.0\n")
    (pkg / "helpers.py").write_text("def f():\n    return 2\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    before = code_sha256("mypkg.law")
    assert code_sha256("mypkg.helpers") == before  # one hash per top-level package
    (pkg / "__pycache__").mkdir()
    (pkg / "__pycache__" / "law.cpython-311.pyc").write_bytes(b"junk")
    assert code_sha256("mypkg.law") == before  # compiled caches are not code
    (pkg / "helpers.py").write_text("def f():\n    return 3\n")
    assert code_sha256("mypkg.law") != before  # a helper module changed


def test_the_vcs_commit_comes_from_direct_url_or_the_checkout(tmp_path, monkeypatch):
    import subprocess

    from gufic_bench.store.provenance import plugins_used

    code = tmp_path / "src"
    (code / "vcspkg").mkdir(parents=True)
    (code / "vcspkg" / "__init__.py").write_text(
        "from gufic_bench.metrics import metric\n\n"
        "@metric('always_one', '', 'one', limit=None)\ndef always_one(log):\n    return 1.0\n"
    )
    site = tmp_path / "site"
    dist = site / "vcs_bench-2.3.dist-info"
    dist.mkdir(parents=True)
    (dist / "METADATA").write_text("Metadata-Version: 2.1\nName: vcs-bench\nVersion: 2.3\n")
    (dist / "entry_points.txt").write_text(
        "[gufic_bench.metrics]\nalways_one = vcspkg:always_one\n"
    )
    monkeypatch.syspath_prepend(str(site))
    monkeypatch.syspath_prepend(str(code))
    (rec,) = plugins_used([("metrics", "always_one"), ("controllers", "gic")])  # gic: our own
    assert (rec["name"], rec["version"], rec["vcs"]) == ("vcs-bench", "2.3", None)
    run = {"cwd": code, "check": True, "capture_output": True}
    subprocess.run(["git", "init", "-q"], **run)
    subprocess.run(["git", "-c", "user.name=t", "-c", "user.email=t@t", "commit", "-q",
                    "--allow-empty", "-m", "x"], **run)  # fmt: skip
    head = subprocess.run(["git", "rev-parse", "HEAD"], text=True, **run).stdout.strip()
    from gufic_bench.store import provenance

    provenance._git.cache_clear()
    (rec,) = plugins_used([("metrics", "always_one")])
    assert rec["vcs"] == {"vcs": "git", "commit": head, "dirty": True, "from": "checkout"}
    (dist / "direct_url.json").write_text(json.dumps(
        {"url": "https://example.org/vcs-bench.git",
         "vcs_info": {"vcs": "git", "commit_id": "ab" * 20}}))  # fmt: skip
    (rec,) = plugins_used([("metrics", "always_one")])
    assert rec["vcs"]["commit"] == "ab" * 20 and rec["vcs"]["from"] == "direct_url.json"
