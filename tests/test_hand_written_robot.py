"""A robot folder written by hand from the documentation alone (docs/plugins.md, "Writing a robot
folder by hand"): docs/examples/xarm7, the UFACTORY xArm7 of example-robot-data 6.0.0 with the
benchmark's tool, copied outside the repository and named by path. It holds the robot contracts
the testing kit takes by path, and ``--robot PATH`` runs a built-in scene on every installed
engine at the folder's own ``max_dt``. Needs no example-robot-data: the folder is committed."""

from __future__ import annotations

import hashlib
import json
import shutil
from importlib import metadata

import pytest

from gufic_bench.base.errors import ScenarioError
from gufic_bench.base.paths import REPO_ROOT
from gufic_bench.config.robot import load_robot
from gufic_bench.config.scenario import load_scenario, resolve_scenario_path
from gufic_bench.testing.robot_contracts import (
    ENGINE_PACKAGES,
    check_robot_description,
    check_robot_starts,
)

EXAMPLE = REPO_ROOT / "docs" / "examples" / "xarm7"


@pytest.fixture
def arm(tmp_path):
    """The example folder, copied where no repository path leads to it."""
    d = tmp_path / "elsewhere" / "xarm7"
    shutil.copytree(EXAMPLE, d)
    return d


def _installed(engine: str) -> bool:
    import importlib.util

    return all(importlib.util.find_spec(p) is not None for p in ENGINE_PACKAGES[engine])


def test_the_folder_loads_by_path_and_keeps_its_step(arm):
    r = load_robot(arm)
    assert r.name == "xarm7" and r.nq == 7 and r.max_dt == 0.00012
    check_robot_description(str(arm))  # the testing kit takes a folder by path too
    sc = load_scenario("plane_circle", str(arm))
    assert sc.name == "plane_circle.xarm7" and sc.dt == 0.00012
    with pytest.raises(ScenarioError, match=r"a folder with a robot\.toml"):
        load_scenario("plane_circle", str(arm.parent / "no_such_arm"))


def test_a_bare_folder_name_is_a_name_and_the_refusal_says_so(arm, monkeypatch):
    """``--robot xarm7`` from the folder's parent is a robot's name, refused; the refusal
    points at ``./xarm7``, which runs."""
    monkeypatch.chdir(arm.parent)
    with pytest.raises(ScenarioError, match=r"a path has a '/', \./xarm7"):
        load_scenario("plane_circle", "xarm7")
    assert load_scenario("plane_circle", "./xarm7").name == "plane_circle.xarm7"


def test_its_source_is_the_installed_package_file(arm):
    """robot.toml's [source] names the file it was written from; where example-robot-data is
    installed (the test and robots extras), the sha256 is that file's."""
    try:
        dist = metadata.distribution("example-robot-data")
    except metadata.PackageNotFoundError:
        pytest.skip("example-robot-data is not installed (the robots extra)")
    src = load_robot(arm).source
    assert src["package"] == "example-robot-data" and src["version"] == dist.version
    path = dist.locate_file(src["file"])
    assert hashlib.sha256(path.read_bytes()).hexdigest() == src["sha256"]


def test_every_builtin_scene_start_is_reachable(arm):
    pytest.importorskip("mujoco", reason="the mujoco engine is not installed")
    check_robot_starts(str(arm))


def test_the_main_command_runs_it_on_every_installed_engine(arm, tmp_path):
    """``--robot PATH`` with a built-in scene (plane_circle, cut to 40 ms) on each engine: ok,
    named for the robot, at the robot's max_dt, seven joints."""
    from gufic_bench.commands.cli import main

    engines = [e for e in ENGINE_PACKAGES if _installed(e)]
    if not engines:
        pytest.skip("no engine installed")
    text = resolve_scenario_path("plane_circle").read_text()
    assert "\nduration = 10.0" in text
    short = tmp_path / "plane_circle.toml"
    short.write_text(text.replace("\nduration = 10.0", "\nduration = 0.04", 1))
    out = tmp_path / "out"
    code = main(["--robot", str(arm), "--scenario", str(short), "--controller", "gufic",
                 "--backend", ",".join(engines), "--out", str(out), "--quiet"])  # fmt: skip
    assert code == 0
    runs = json.loads((out / "manifest.json").read_text())["runs"]
    assert sorted(r["backend"] for r in runs) == sorted(engines)
    for r in runs:
        assert r["status"] == "ok", r.get("reason")
        assert r["run_id"].startswith("plane_circle.xarm7__gufic__")
        assert r["scenario_config"]["dt"] == 0.00012 and len(r["start"]["q0"]) == 7
        assert r["robot_source"] == dict(load_robot(arm).source)
