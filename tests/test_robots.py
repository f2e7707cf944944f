"""Robots as a registry (gufic_bench/config/robot.py): built-in folders, an installed
distribution's entry point, a folder by path; the URDF's physics refused before anything runs,
naming the file and the link; ``--robot`` on the main command; the Panda's derivation."""

from __future__ import annotations

import hashlib
import shutil
import sys
import types
from importlib.metadata import EntryPoint
from pathlib import Path

import pytest

from gufic_bench.base import registry
from gufic_bench.base.errors import BenchError, ScenarioError
from gufic_bench.base.paths import ROBOT_DIR
from gufic_bench.config.robot import load_robot, robot_folder, robot_names, tool_mass
from gufic_bench.config.scenario import load_scenario

INDY7 = ROBOT_DIR / "indy7"
PANDA = ROBOT_DIR / "panda"
UR10 = ROBOT_DIR / "ur10"


def test_builtin_robots_are_registered():
    names = robot_names()
    assert {"indy7", "panda", "ur10"} <= set(names)
    assert robot_folder("indy7") == INDY7 and robot_folder("panda") == PANDA
    assert robot_folder("ur10") == UR10
    with pytest.raises(BenchError, match=r"unknown robot 'ur5'.*indy7"):
        robot_folder("ur5")


def test_builtin_robots_are_entry_points_too():
    """pyproject.toml registers the built-ins as modules of the group: a module entry's folder
    is the robot (what a plug-in package does)."""
    from gufic_bench.config.robot import ROBOTS, _entry_folder

    assert {"indy7", "panda", "ur10"} <= set(ROBOTS.names())
    assert _entry_folder("indy7") == INDY7 and _entry_folder("panda") == PANDA
    assert _entry_folder("ur10") == UR10


def test_a_robot_from_an_entry_point(tmp_path, monkeypatch):
    """A distribution's ``gufic_bench.robots`` entry: a module (its folder is the robot) or a
    callable returning the folder; a scenario's ``robot`` key and --robot then name it."""
    pkg = tmp_path / "myarm"
    shutil.copytree(INDY7, pkg)
    (pkg / "robot.toml").write_text(
        (pkg / "robot.toml").read_text().replace('name = "indy7"', 'name = "myarm"')
    )
    mod = types.ModuleType("myarm_pkg")
    mod.folder = lambda: pkg  # type: ignore[attr-defined]
    monkeypatch.setitem(sys.modules, "myarm_pkg", mod)
    eps = [EntryPoint("myarm", "myarm_pkg:folder", "gufic_bench.robots")]
    real = registry.entry_points
    monkeypatch.setattr(
        registry,
        "entry_points",
        lambda group: eps if group == "gufic_bench.robots" else real(group=group),
    )
    assert "myarm" in robot_names() and robot_folder("myarm") == pkg
    sc = load_scenario("plane_circle", "myarm")
    assert sc.scene.robot_dir == pkg and sc.name == "plane_circle.myarm"
    assert not sc.scene.own_robot


def test_robot_override_names_the_run_only_for_another_robot():
    from gufic_bench.run.spec import RunSpec

    own = RunSpec(load_scenario("plane_circle"), "gic", "mujoco")
    same = RunSpec(load_scenario("plane_circle", "indy7"), "gic", "mujoco")
    other = RunSpec(load_scenario("plane_circle", "panda"), "gic", "mujoco")
    assert own.run_id == same.run_id == "plane_circle__gic__mujoco__published"
    assert same.scenario.raw == own.scenario.raw  # so the identity is the same
    assert other.run_id == "plane_circle.panda__gic__mujoco__published"
    assert other.scenario.raw["robot"] == "panda"


def test_robot_by_path_and_refusals(tmp_path):
    d = tmp_path / "arm"
    shutil.copytree(INDY7, d)
    sc = load_scenario("plane_circle", str(d))
    assert sc.scene.robot_dir == d and sc.name == "plane_circle.indy7"
    with pytest.raises(ScenarioError, match=r"--robot: key 'robot': .*known: indy7"):
        load_scenario("plane_circle", "no_such_arm")
    with pytest.raises(ScenarioError, match=r"a folder with a robot\.toml"):
        load_scenario("plane_circle", str(tmp_path / "missing"))


def test_cli_takes_repeatable_and_comma_robots():
    """--robot repeatable and comma lists, a robot named twice run once; the file's own robot
    keeps its ids."""
    from gufic_bench.commands.cli import build_specs, run_parser

    args = run_parser().parse_args(
        ["--robot", "indy7,panda", "--robot", "panda", "--scenario", "plane_circle",
         "--controller", "gic"]
    )  # fmt: skip
    ids = [sp.run_id for sp in build_specs(args)]
    assert ids == [
        "plane_circle__gic__mujoco__published",
        "plane_circle.panda__gic__mujoco__published",
    ]


def test_a_robots_start_guess_and_step():
    """The Indy7's 6-joint q_guess seeds nothing on the Panda: its q_reference does; the
    Panda runs at its max_dt, the Indy7 at the scenario's dt."""
    from gufic_bench.config.task import scene_guess

    indy = load_scenario("plane_circle")
    panda = load_scenario("plane_circle", "panda")
    assert scene_guess(indy.task.start, indy.scene, 6).tolist() == list(indy.task.start.q_guess)
    assert scene_guess(panda.task.start, panda.scene, 7).tolist() == list(
        load_robot(PANDA).q_reference
    )
    assert indy.dt == 0.001 and panda.dt == load_robot(PANDA).max_dt == 0.0002
    assert panda.raw["dt"] == 0.0002  # recorded as run


def test_a_file_naming_the_robot_keeps_its_step(tmp_path):
    """max_dt lowers only the step of a scenario put on the robot by --robot: a file that
    names the Panda itself (or a sweep variant of one) runs at the dt it says."""
    from gufic_bench.base.paths import SCENARIO_DIR

    text = (SCENARIO_DIR / "plane_circle.toml").read_text()
    path = tmp_path / "panda_1ms.toml"
    path.write_text(text.replace('robot = "indy7"', 'robot = "panda"'))
    sc = load_scenario(path)
    assert sc.scene.own_robot and sc.dt == 0.001 and sc.name == "plane_circle"


def test_tool_mass_from_the_urdf():
    assert tool_mass(load_robot(INDY7)) == pytest.approx(0.02)
    assert tool_mass(load_robot(PANDA)) == pytest.approx(0.02)
    assert tool_mass(load_robot(UR10)) == pytest.approx(0.02)


# --- the URDF's physics, refused naming the file and the link -------------------------------------

PAD = '<collision name="finger_left_pad">'


@pytest.mark.parametrize(
    ("old", "new", "what"),
    [
        ('<mass value="11.803"/>', '<mass value="-1.0"/>', "link link1 mass"),
        ('ixx="0.001" ixy="0.0"', 'ixx="-0.001" ixy="0.0"', "link finger_left inertia"),
        ('ixx="0.001" ixy="0.0"', 'ixx="0.01" ixy="0.0"', "triangle inequality"),
        ('lower="-3.05432619" upper="3.05432619"', 'lower="1.0" upper="-1.0"', "joint joint1 limit"),
        ('<box size="0.019000000000000003 0.0335 0.0853"/></geometry>\n    </collision>',
         '<mesh filename="pad.stl"/></geometry>\n    </collision>', "link finger_left collision"),
        # a packaged URDF's Coulomb friction (xArm7's is 1 N·m): MuJoCo would apply it, Drake not
        ('damping="1.0" friction="0.0"', 'damping="1.0" friction="1.0"', "joint joint1 dynamics friction"),
        # what a packaged URDF brings and docs/plugins.md says to drop: refused by name, and a
        # <transmission>'s own <joint name="joint1"> is not taken for the arm's joint1
        ("</robot>", '<transmission name="t1"><joint name="joint1"/></transmission></robot>',
         "<transmission>"),
        ("</robot>", '<link name="world"/><joint name="w" type="fixed"><parent link="world"/>'
         '<child link="link0"/></joint></robot>', "link world"),
        ("</robot>", '<link name="f"><inertial><mass value="0"/><inertia ixx="0" ixy="0" ixz="0" '
         'iyy="0" iyz="0" izz="0"/></inertial></link><joint name="grip" type="prismatic">'
         '<parent link="link6"/><child link="f"/><limit lower="0" upper="0.04"/></joint></robot>',
         "joint grip"),
    ],
)  # fmt: skip
def test_urdf_physics_refused_naming_the_link(tmp_path, old, new, what):
    d = tmp_path / "indy7"
    shutil.copytree(INDY7, d)
    urdf = d / "indy7.urdf"
    text = urdf.read_text()
    assert old in text
    urdf.write_text(text.replace(old, new, 1))
    with pytest.raises(ScenarioError) as err:
        load_robot(d)
    assert str(urdf) in str(err.value) and what in str(err.value)


def test_link_without_inertial_and_package_uri_refused(tmp_path):
    d = tmp_path / "indy7"
    shutil.copytree(INDY7, d)
    urdf = d / "indy7.urdf"
    text = urdf.read_text()
    urdf.write_text(text.replace("</robot>", '  <link name="bare"/>\n</robot>'))
    with pytest.raises(ScenarioError, match=r"link bare.*<inertial>.*1 kg"):
        load_robot(d)
    mesh = '<visual><geometry><mesh filename="package://x/y.dae"/></geometry></visual>\n  </link>'
    urdf.write_text(text.replace("  </link>", "  " + mesh, 1))
    with pytest.raises(ScenarioError, match=r"package://"):
        load_robot(d)


def test_a_bad_robot_stops_the_scenario_before_anything_runs(tmp_path):
    d = tmp_path / "arm"
    shutil.copytree(INDY7, d)
    urdf = d / "indy7.urdf"
    urdf.write_text(urdf.read_text().replace('<mass value="11.803"/>', '<mass value="-1"/>'))
    with pytest.raises(ScenarioError, match="link link1 mass"):
        load_scenario("plane_circle", str(d))


# --- the Panda's derivation ---------------------------------------------------------------------


DERIVED = {"panda": PANDA, "ur10": UR10}


@pytest.mark.parametrize(("name", "nq"), [("panda", 7), ("ur10", 6)])
def test_derived_folder_records_its_source(name, nq):
    r = load_robot(DERIVED[name])
    assert r.nq == nq and r.source["package"] == "example-robot-data"
    assert r.source["version"] == "6.0.0" and len(r.source["sha256"]) == 64


@pytest.mark.parametrize("name", sorted(DERIVED))
def test_derivation_reproduces_the_committed_folder(tmp_path, name):
    """derive-robot on the installed package writes robots/<name> byte for byte (twice the
    same), and the file it read has the recorded sha256."""
    pytest.importorskip(
        "cmeel", reason="example-robot-data (pip install 'gufic_bench[robots]') is not installed"
    )
    from importlib.metadata import PackageNotFoundError, distribution

    try:
        distribution("example-robot-data")
    except PackageNotFoundError:
        pytest.skip("example-robot-data (pip install 'gufic_bench[robots]') is not installed")
    from gufic_bench.commands.derive_robot import RECIPES, main, package_file

    folder = DERIVED[name]
    for run in ("a", "b"):
        assert main([name, "--out", str(tmp_path / run)]) == 0
        for file in ("robot.toml", f"{name}.urdf"):
            assert (tmp_path / run / file).read_bytes() == (folder / file).read_bytes(), file
    _, data = package_file(RECIPES[name])
    assert hashlib.sha256(data).hexdigest() == load_robot(folder).source["sha256"]


def test_panda_urdf_has_no_mesh_and_primitive_pads():
    text = Path(PANDA / "panda.urdf").read_text()
    assert "<mesh" not in text and "package://" not in text
    assert text.count("<collision") == 2 and "panda_hand" not in text


def test_ur10_urdf_has_the_tool_on_tool0_and_nothing_ros_only():
    """The UR10's tool hangs on tool0 (z out of the flange); no world root link (Drake has
    its own), no transmission (Drake would make actuators of it), no mesh."""
    import xml.etree.ElementTree as ET

    root = ET.parse(UR10 / "ur10.urdf").getroot()
    links = {e.get("name") for e in root.findall("link")}
    assert "world" not in links and "ee_link" not in links and "tool0" in links
    assert not root.findall("transmission") and not root.findall("gazebo")
    mount = next(j for j in root.findall("joint") if j.get("name") == "ft_adapter_joint")
    assert mount.find("parent").get("link") == "tool0"  # type: ignore[union-attr]
    text = (UR10 / "ur10.urdf").read_text()
    assert "<mesh" not in text and text.count("<collision") == 2
    damping = [float(d.get("damping")) for d in root.iter("dynamics")]  # type: ignore[arg-type]
    assert damping == [10.0, 10.0, 5.0, 2.0, 2.0, 2.0]


def test_ur10_reference_is_tool_down():
    """q_reference puts the tool's z axis straight down, its pads as R_d0 has them."""
    import numpy as np

    pytest.importorskip(
        "pinocchio", reason="pin (pip install 'gufic_bench[pybullet]') is not installed"
    )
    from gufic_bench.backends.pinocchio_model import PinocchioModel

    r = load_robot(UR10)
    _, R, _ = PinocchioModel(r, (0.0, 0.0, -9.81)).kinematics(np.array(r.q_reference))
    assert np.allclose(R, [[0, 1, 0], [1, 0, 0], [0, 0, -1]], atol=1e-9)
    assert load_scenario("plane_circle", "ur10").dt == r.max_dt == 0.000175


def test_main_command_runs_another_robot_and_records_its_source(tmp_path):
    """--robot panda on the main command: the run is named for the robot, runs at its step, and
    its manifest entry records the package description it was derived from."""
    import json

    pytest.importorskip("mujoco", reason="the mujoco engine is not installed")
    from gufic_bench.commands.cli import main

    out = tmp_path / "out"
    code = main(["--robot", "panda", "--scenario", "plane_regulation", "--controller", "gic",
                 "--backend", "mujoco", "--out", str(out), "--quiet"])  # fmt: skip
    assert code == 0
    (run,) = json.loads((out / "manifest.json").read_text())["runs"]
    assert run["run_id"] == "plane_regulation.panda__gic__mujoco__published"
    assert run["status"] == "ok" and len(run["start"]["q0"]) == 7
    assert run["scenario_config"]["dt"] == 0.0002
    assert run["robot_source"] == dict(load_robot(PANDA).source)


def test_a_sweep_takes_the_robot_as_an_axis(tmp_path):
    """``key = "robot"`` is an axis like any key of the scenario document (zipped with each
    robot's step): one row per robot, each run on its own joint count."""
    import pandas as pd

    pytest.importorskip("mujoco", reason="the mujoco engine is not installed")
    from gufic_bench.commands.cli import main

    sweep = tmp_path / "robots.toml"
    sweep.write_text(
        'name = "robots"\nscenario = "plane_regulation"\nbackends = ["mujoco"]\n'
        'controllers = ["gic"]\nmetrics = ["trans_rmse_m"]\n[set]\nduration = 0.2\n'
        '[[axis]]\nkey = "robot"\nvalues = ["indy7", "panda"]\nzip = "robot"\n'
        '[[axis]]\nkey = "dt"\nvalues = [0.001, 0.0002]\nzip = "robot"\n'
    )
    assert main(["sweep", str(sweep), "--out", str(tmp_path / "out"), "--quiet"]) == 0
    df = pd.read_csv(tmp_path / "out" / "sweep.csv")
    assert df["robot"].tolist() == ["indy7", "panda"]
    assert df["status"].tolist() == ["ok", "ok"]
