"""Gains per robot: robot.toml's optional ``[controllers.<name>]`` tables override a scenario's
keys when the scenario is put on the robot by ``--robot`` (as ``max_dt`` lowers its step), are
recorded in the run's scenario, and are refused naming robot.toml and the key; a file that names
the robot itself keeps its own gains."""

from __future__ import annotations

import json
import shutil

import pytest

from gufic_bench.base.errors import ScenarioError
from gufic_bench.base.paths import REPO_ROOT, ROBOT_DIR, SCENARIO_DIR
from gufic_bench.config.robot import load_robot
from gufic_bench.config.scenario import load_scenario

UR10 = ROBOT_DIR / "ur10"
K_D = [300.0, 300.0, 300.0, 300.0, 300.0, 300.0]
GAINS = f"""
[controllers.gic]            # this arm's damping
K_d = {K_D}

[controllers.gufic.force_tank]
initial = 12.0
"""


def _arm(tmp_path, extra: str = GAINS, source=UR10):
    d = tmp_path / "arms" / "myarm"
    shutil.copytree(source, d)
    toml = d / "robot.toml"
    toml.write_text(toml.read_text() + extra)
    return d


def test_the_builtin_robots_keep_the_papers_gains():
    """No built-in robot overrides a gain: a scenario on the Panda or the UR10 runs the
    Indy7's task-space gains (only dt moves, to max_dt)."""
    indy = load_scenario("plane_circle")
    for name in ("indy7", "panda", "ur10"):
        assert not load_robot(ROBOT_DIR / name).controllers
        sc = load_scenario("plane_circle", name)
        assert sc.raw["controllers"] == indy.raw["controllers"]
    assert not load_robot(REPO_ROOT / "docs" / "examples" / "xarm7").controllers


def test_robot_gains_override_the_scenarios_keys_under_robot(tmp_path):
    d = _arm(tmp_path)
    r = load_robot(d)
    assert dict(r.controllers["gic"]) == {"K_d": K_D}
    base = load_scenario("plane_circle")
    sc = load_scenario("plane_circle", str(d))
    assert sc.dt == r.max_dt and sc.name == "plane_circle.ur10"
    assert sc.controllers["gic"].K_d == tuple(K_D)
    assert sc.controllers["gic"].K_p == base.controllers["gic"].K_p  # the other keys kept
    tank = sc.raw["controllers"]["gufic"]["force_tank"]  # a nested table merged key by key
    assert tank == dict(base.raw["controllers"]["gufic"]["force_tank"], initial=12.0)
    assert sc.controllers["gufic"].force_tank.initial == 12.0
    assert sc.raw["controllers"]["ufic"] == base.raw["controllers"]["ufic"]
    assert base.raw["controllers"]["gic"]["K_d"] == [500.0] * 6  # the file is not changed
    # the recorded document parses to the same gains without --robot (its robot is named)
    from gufic_bench.config.scenario import parse_scenario

    again = parse_scenario(json.loads(json.dumps(dict(sc.raw))), sc.file)
    assert again.controllers == sc.controllers and again.dt == sc.dt


def test_a_controller_the_scenario_does_not_configure_takes_no_table(tmp_path):
    """The scenario's tables decide which controllers run: the robot's table of a controller
    the file does not configure is not added."""
    from gufic_bench.base.schema import read_toml
    from gufic_bench.config.scenario import parse_scenario

    d = _arm(tmp_path)
    file = str(SCENARIO_DIR / "plane_circle.toml")
    doc = read_toml(file)
    del doc["controllers"]["gic"]
    sc = parse_scenario(doc, file, str(d))
    assert "gic" not in sc.controllers and "gic" not in sc.raw["controllers"]
    assert sc.controllers["gufic"].force_tank.initial == 12.0


def test_a_file_naming_the_robot_keeps_its_gains(tmp_path):
    d = _arm(tmp_path)
    text = (SCENARIO_DIR / "plane_circle.toml").read_text()
    path = tmp_path / "mine.toml"
    path.write_text(text.replace('robot = "indy7"', f'robot = "{d}"'))
    own = load_scenario(path)
    assert own.scene.own_robot and own.dt == 0.001
    assert own.controllers["gic"].K_d == (500.0,) * 6
    assert own.controllers["gufic"].force_tank.initial == 10.0
    same = load_scenario(path, str(d))  # --robot naming the file's own robot: the same
    assert same.raw == own.raw


@pytest.mark.parametrize(
    ("extra", "key", "what"),
    [
        ("\n[controllers.nope]\nK_d = 1.0\n", "controllers.nope", "registered controller"),
        ("\n[controllers]\ngic = 3\n", "controllers.gic", "a table"),
        ('\n[controllers.gic]\nK_d = "soft"\n', "controllers.gic.K_d", "a list of 6 positive"),
        ("\n[controllers.gic]\nK_d = [1.0, 2.0]\n", "controllers.gic.K_d", "a list of 6"),
        ("\n[controllers.gic]\nK_dd = [1.0]\n", "controllers.gic.K_dd", "a known key"),
        ("\n[controllers.gufic.force_tank]\nlevel = 1.0\n", "controllers.gufic.force_tank.level",
         "a known key"),
        ("\n[controllers.gufic.options]\nbogus = true\n", "controllers.gufic.options.bogus",
         "an option of this controller"),
        ("\n[controllers.gufic]\nzeta = -1.0\n", "controllers.gufic.zeta", "non-negative"),
    ],
)  # fmt: skip
def test_bad_gains_are_refused_naming_robot_toml(tmp_path, extra, key, what):
    d = _arm(tmp_path, extra)
    with pytest.raises(ScenarioError) as info:
        load_scenario("plane_circle", str(d))
    exc = info.value
    assert exc.file == str(d / "robot.toml"), str(exc)
    assert exc.key == key and what in exc.expected, str(exc)


def test_a_robot_key_that_breaks_a_scenario_key_says_so(tmp_path):
    """A check across keys that names the scenario's key says which keys the robot set."""
    d = _arm(tmp_path, "\n[controllers.gufic.force_tank]\nlower = 30.0\n")
    with pytest.raises(ScenarioError) as info:
        load_scenario("plane_circle", str(d))
    exc = info.value
    assert exc.file.endswith("plane_circle.toml")
    assert exc.key == "controllers.gufic.force_tank.upper"
    assert "controllers.gufic.force_tank.lower" in exc.expected and str(d) in exc.expected


def test_the_main_command_refuses_bad_gains_with_exit_2(tmp_path, capsys):
    from gufic_bench.commands.cli import main

    d = _arm(tmp_path, "\n[controllers.gic]\nK_dd = [1.0]\n")
    code = main(["--robot", str(d), "--scenario", "plane_circle", "--controller", "gic",
                 "--out", str(tmp_path / "out"), "--quiet"])  # fmt: skip
    assert code == 2
    err = capsys.readouterr().err
    assert "robot.toml" in err and "controllers.gic.K_dd" in err
    assert not (tmp_path / "out" / "manifest.json").exists()


def test_the_main_command_runs_and_records_the_robots_gains(tmp_path):
    """--robot PATH on a built-in scene cut to 20 ms: the run's manifest records the robot's
    K_d in its scenario and in the controller's resolved record."""
    pytest.importorskip("mujoco", reason="the mujoco engine is not installed")
    from gufic_bench.commands.cli import main

    d = _arm(tmp_path)
    text = (SCENARIO_DIR / "plane_circle.toml").read_text()
    assert "\nduration = 10.0" in text
    short = tmp_path / "plane_circle.toml"
    short.write_text(text.replace("\nduration = 10.0", "\nduration = 0.02", 1))
    out = tmp_path / "out"
    code = main(["--robot", str(d), "--scenario", str(short), "--controller", "gic",
                 "--backend", "mujoco", "--out", str(out), "--quiet"])  # fmt: skip
    assert code == 0
    (run,) = json.loads((out / "manifest.json").read_text())["runs"]
    assert run["status"] == "ok", run.get("reason")
    assert run["run_id"].startswith("plane_circle.ur10__gic__mujoco")
    cfg = run["scenario_config"]
    assert cfg["controllers"]["gic"]["K_d"] == K_D and cfg["dt"] == 0.000175
    assert cfg["controllers"]["gufic"]["force_tank"]["initial"] == 12.0
    assert run["controller"]["config"]["K_d"] == K_D  # what the controller ran with


def test_a_sweeps_robot_axis_keeps_the_scenarios_gains(tmp_path):
    """A sweep variant names its robot in the document, as a file does: the robot's table is
    not applied (docs/sweeps.md); a sweep gives per-robot gains by an axis of its own."""
    pytest.importorskip("mujoco", reason="the mujoco engine is not installed")
    from gufic_bench.sweep.runs import spec_of
    from gufic_bench.sweep.variants import load_sweep

    d = _arm(tmp_path)
    sweep = tmp_path / "robots.toml"
    sweep.write_text(
        'name = "robots"\nscenario = "plane_regulation"\nbackends = ["mujoco"]\n'
        'controllers = ["gic"]\n[set]\nduration = 0.01\n'
        f'[[axis]]\nkey = "robot"\nvalues = ["{d}"]\nzip = "robot"\n'
        '[[axis]]\nkey = "dt"\nvalues = [0.000175]\nzip = "robot"\n'
    )
    (task,) = load_sweep(sweep).tasks
    assert task.doc["controllers"]["gic"]["K_d"] == [500.0] * 6
    sc = spec_of(task).scenario
    assert sc.scene.own_robot and sc.controllers["gic"].K_d == (500.0,) * 6
