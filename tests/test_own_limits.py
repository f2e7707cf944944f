"""Limits for one's own runs (docs/plugins.md, "Your own limits"): ``check DIR --thresholds
MINE.toml --update`` creates MINE.toml for the runs of DIR that ``--controller`` and
``--scenario`` select, a rewrite keeps the file's comments, and ``check`` then judges DIR or
fresh runs of the user's own scenario file against it. A plug-in controller whose first preset
is not called ``published`` keeps its preset out of run ids and thresholds."""

from __future__ import annotations

import json
from dataclasses import dataclass

import numpy as np
import pytest

from gufic_bench.analysis.limits import load_thresholds
from gufic_bench.base.paths import SCENARIO_DIR
from gufic_bench.base.registry import CONTROLLERS
from gufic_bench.commands.cli import main
from gufic_bench.controllers import Controller
from gufic_bench.maths.se3 import vee_skew

pytestmark = pytest.mark.slow


@dataclass(frozen=True)
class HoldConfig:
    stiffness: float


class Hold(Controller):
    """τ = J_bᵀ(F_d − K e − D V^b) + bias, e = (Rᵀ(p − p_d), (R_dᵀR − RᵀR_d)^∨), the position
    stiffness k by preset (stiff: 2k): a law whose presets are called soft and stiff."""

    name = "hold"
    presets = ("soft", "stiff")

    @classmethod
    def read_config(cls, r):
        return HoldConfig(r.number("stiffness", 800.0, positive=True))

    def control(self, s):
        k = self.config.stiffness * (1.0 if self.preset == "soft" else 2.0)
        e = np.r_[s.R.T @ (s.p - self.des.p), vee_skew(self.des.R.T @ s.R)]
        K, D = np.array([k, k, k, 60.0, 60.0, 60.0]), np.array([200.0] * 3 + [8.0] * 3)
        return s.J_b.T @ (self.F_d - K * e - D * (s.J_b @ s.qd)) + s.bias


@pytest.fixture
def own(tmp_path, monkeypatch):
    """The controller above installed as a distribution, and a scenario file of one's own."""
    site = tmp_path / "site"
    dist = site / "hold_bench-1.0.dist-info"
    dist.mkdir(parents=True)
    (dist / "METADATA").write_text("Metadata-Version: 2.1\nName: hold-bench\nVersion: 1.0\n")
    (dist / "entry_points.txt").write_text(
        "[gufic_bench.controllers]\nhold = tests.test_own_limits:Hold\n"
    )
    monkeypatch.syspath_prepend(str(site))
    assert "hold" in CONTROLLERS
    text = (SCENARIO_DIR / "plane_regulation.toml").read_text()
    text = text.replace('name = "plane_regulation"', 'name = "my_press"')
    text = text.replace("duration = 6.0", "duration = 1.5")
    (tmp_path / "mine").mkdir()
    scenario = tmp_path / "mine" / "my_press.toml"
    scenario.write_text(text)
    return tmp_path, scenario


def test_own_limits_from_a_result_directory_then_check(own, monkeypatch, capsys):
    tmp, scenario = own
    out = tmp / "out"
    args = ["--scenario", str(scenario), "--controller", "hold,gic", "--backend", "mujoco"]
    assert main([*args, "--out", str(out), "--quiet"]) == 0
    ids = [r["run_id"] for r in json.loads((out / "manifest.json").read_text())["runs"]]
    assert ids == ["my_press__hold__mujoco__published", "my_press__gic__mujoco__published"]

    mine = tmp / "limits" / "MINE.toml"
    mine.parent.mkdir()
    assert (
        main(["check", str(out), "--thresholds", str(mine), "--update", "--controller", "hold"])
        == 0
    )
    assert "created" in capsys.readouterr().out
    meta, (lim,) = load_thresholds(mine)
    assert (lim.scenario, lim.controller, lim.preset) == ("my_press", "hold", None)
    assert lim.scenario_file == "../mine/my_press.toml" and lim.upper
    assert "preset =" not in mine.read_text()  # the default preset is not written
    assert meta["plugins"] == {"hold-bench": "1.0"}

    # comments survive a rewrite; so does the run's note, next to the new limits
    text = mine.read_text().replace("[meta]", "# my own limits, reviewed by hand\n[meta]", 1)
    text = text.replace('controller = "hold"', 'controller = "hold" # the reference run', 1)
    mine.write_text(text)
    assert main(["check", str(out), "--thresholds", str(mine), "--update", "--margin", "0.2",
                 "--controller", "hold"]) == 0  # fmt: skip
    text = mine.read_text()
    assert "# my own limits, reviewed by hand" in text and "# the reference run" in text
    assert "Comments in this file are kept on rewrite" in text  # the header it was created with
    meta, (again,) = load_thresholds(mine)
    assert meta["margin"] == 0.2 and again.upper != lim.upper

    assert main(["check", str(out), "--thresholds", str(mine), "--quiet"]) == 0  # judged: 1 run
    assert "within limits" in capsys.readouterr().out
    monkeypatch.chdir(tmp / "mine")  # fresh runs from its own scenario file, from anywhere
    assert main(["check", "--thresholds", str(mine), "--quiet"]) == 0

    # --scenario selects by name; only GIC this time, into a second file
    other = tmp / "gic.toml"
    assert main(["check", str(out), "--thresholds", str(other), "--update",
                 "--scenario", "my_press", "--controller", "gic"]) == 0  # fmt: skip
    _, (g,) = load_thresholds(other)
    assert g.controller == "gic"


def test_a_hand_written_list_of_runs_gets_its_limits_and_a_preset_keeps_its_name(own, capsys):
    tmp, _ = own
    mine = tmp / "mine" / "limits.toml"
    mine.write_text(
        "# the runs I care about; check --update fills in the limits\n"
        '[[run]]\nscenario = "my_press"\nscenario_file = "my_press.toml"\ncontroller = "hold"\n'
        'backend = "mujoco"\ncontact_model = "published"\npreset = "stiff"\n'
    )
    assert main(["check", "--thresholds", str(mine), "--update", "--quiet"]) == 0
    _, (lim,) = load_thresholds(mine)
    assert lim.preset == "stiff" and lim.run_id.endswith("__stiff") and lim.upper
    assert mine.read_text().startswith("# the runs I care about")
    assert main(["check", "--thresholds", str(mine), "--quiet"]) == 0
    assert "my_press__hold__mujoco__published__stiff" in capsys.readouterr().out


def test_the_committed_thresholds_file_keeps_loading_and_round_trips(tmp_path):
    from gufic_bench.analysis.limits import write_thresholds
    from gufic_bench.commands.check import DEFAULT_PATH

    meta, limits = load_thresholds(DEFAULT_PATH)
    copy = tmp_path / "t.toml"
    copy.write_text(DEFAULT_PATH.read_text())
    write_thresholds(copy, limits, meta["margin"], meta["versions"])
    meta2, limits2 = load_thresholds(copy)
    assert limits2 == limits and meta2["versions"] == meta["versions"]
    head = DEFAULT_PATH.read_text().split("[meta]")[0]
    assert copy.read_text().startswith(head)  # its comment header, unchanged


def test_a_rewrite_keeps_the_layout_and_adds_no_blank_lines(tmp_path):
    """Rewriting a thresholds file with the same runs changes only ``[meta]``'s time: tomlkit
    parses the blank line between two runs into the first, and every rewrite used to add
    another one per run. A note beside a run stays."""
    from gufic_bench.analysis.limits import Limits, write_thresholds

    path = tmp_path / "MINE.toml"
    runs = [Limits("s", c, "mujoco", "published", {"trans_rmse_m": 0.1}) for c in "abc"]
    write_thresholds(path, runs, 0.1, {"numpy": "2"})
    fresh = path.read_text().split("[[run]]", 1)[1]
    path.write_text(path.read_text().replace('controller = "b"', 'controller = "b"   # my note'))
    texts = []
    for _ in range(3):
        write_thresholds(path, runs, 0.1, {"numpy": "2"})
        texts.append(path.read_text().split("[[run]]", 1)[1])
    assert texts[0] == texts[1] == texts[2]
    assert texts[0] == fresh.replace('controller = "b"', 'controller = "b"   # my note')
    assert "\n\n\n" not in path.read_text()


def test_a_built_in_scenario_run_from_another_checkout_gets_no_scenario_file(tmp_path):
    """Results written from another clone record that clone's path to a built-in scenario; the
    limits name the scenario (the text is the built-in's), not a path into the other clone."""
    from gufic_bench.commands.check import _scenario_files

    other = tmp_path / "other_clone" / "scenarios"
    other.mkdir(parents=True)
    same, changed = other / "plane_circle.toml", other / "sphere_line.toml"
    same.write_bytes((SCENARIO_DIR / "plane_circle.toml").read_bytes())
    changed.write_text((SCENARIO_DIR / "sphere_line.toml").read_text() + "\n# edited\n")
    out = tmp_path / "out"
    out.mkdir()
    runs = [{"scenario": "plane_circle", "scenario_file": str(same)},
            {"scenario": "sphere_line", "scenario_file": str(changed)}]  # fmt: skip
    (out / "manifest.json").write_text(json.dumps({"runs": runs}))
    files = _scenario_files(out, tmp_path / "MINE.toml")
    assert files == {"sphere_line": "other_clone/scenarios/sphere_line.toml"}
