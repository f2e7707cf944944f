"""Scenario files: every shipped scenario loads; a wrong key, type or value is refused before
anything runs, naming the file, the key and what was expected; the CLI exits 2 on bad input."""

from __future__ import annotations

import tomllib
from pathlib import Path

import numpy as np
import pytest
from gufic_bench.backends.mujoco.backend import MujocoBackend

from gufic_bench.base.errors import ScenarioError
from gufic_bench.base.paths import SCENARIO_DIR, scenario_files
from gufic_bench.commands.cli import main
from gufic_bench.config.contact import load_library
from gufic_bench.config.scenario import load_scenario

BASE = (SCENARIO_DIR / "plane_circle.toml").read_text()


def variant(tmp_path: Path, old: str, new: str) -> Path:
    assert old in BASE, old
    path = tmp_path / "variant.toml"
    path.write_text(BASE.replace(old, new, 1))
    return path


@pytest.mark.parametrize("path", scenario_files(), ids=lambda p: p.stem)
def test_shipped_scenarios_load(path):
    sc = load_scenario(path)
    assert sc.name == path.stem and sc.dt == 0.001
    des = sc.task.trajectory(0.0)
    assert np.allclose(des.R @ des.R.T, np.eye(3))
    assert set(sc.scene.contact) >= {"mujoco", "pybullet"}


def test_paper_numbers_live_in_the_files():
    """A few of the paper's numbers, read back from the data (none of them is in code)."""
    plane, sphere = load_scenario("plane_circle"), load_scenario("sphere_line")
    (box,), (ball,) = plane.scene.surfaces, sphere.scene.surfaces
    assert box.half_size == (0.2, 0.2, 0.015) and box.center == (0.5, 0.0, 0.11)
    assert ball.radius == 0.3 and ball.center == (0.4, 0.0, -0.1)
    gic, gufic = plane.controller_config("gic"), plane.controller_config("gufic")
    assert gic.K_p == (2500.0, 2500.0, 1500.0) and gufic.K_p == (2000.0, 2000.0, 10.0)
    s = sphere.controller_config("gufic")
    assert (s.force_kp, s.force_kd, s.force_ki) == (1.5, 0.75, 6.0)
    assert (s.impedance_tank.initial, s.impedance_tank.upper) == (90.0, 100.0)
    assert plane.task.filter.natural_frequency == 5.0
    assert plane.task.desired_wrench == (0.0, 0.0, 10.0, 0.0, 0.0, 0.0)


def test_contact_models_come_from_the_library_once():
    """No scenario file repeats a contact model: each names a library model, and the merged
    parameters are the library's."""
    library = load_library()
    for path in scenario_files():
        assert (
            not tomllib.loads(path.read_text()).get("contact", {}).get("mujoco", {}).get("models")
        ), path
        sc = load_scenario(path)
        for engine, models in library.items():
            assert dict(sc.scene.contact[engine].models) == dict(models.models)


def test_a_scenario_overrides_single_keys_of_a_library_model(tmp_path):
    path = variant(tmp_path, '[contact.mujoco]\ndefault = "published"',
                   '[contact.mujoco]\ndefault = "soft"\n\n[contact.mujoco.models.soft]\n'
                   'tool_margin = 0.0\n\n[contact.mujoco.models.mine]\nsolver = "cg"')  # fmt: skip
    sc = load_scenario(path)
    soft = sc.scene.contact["mujoco"]
    assert soft.default == "soft"
    lib = load_library()["mujoco"].models["soft"]
    assert soft.models["soft"] == {**lib, "tool_margin": 0.0}
    assert soft.models["mine"] == {"solver": "cg"}  # a new model: complete or refused by MuJoCo
    with pytest.raises(ScenarioError, match=r"contact\.mujoco\.models\.mine\.iterations.*required"):
        MujocoBackend.check_scene(sc.scene, "mine")


@pytest.mark.parametrize(
    ("old", "new", "key", "expected"),
    [
        ("duration = 10.0", "duration = 10.0\nspeed = 2", "speed", "a known key"),
        ("radius = 0.1", "radius = 0.1\nphase = 0.0", "trajectory.phase", "a known key"),
        ('kind = "circle"', 'kind = "spiral"', "trajectory.kind", "registered trajectory kinds"),
        ("dt = 0.001", 'dt = "1 ms"', "dt", "a number"),
        ("dt = 0.001", "dt = -0.001", "dt", "a positive number"),
        ("dt = 0.001 ", "", "dt", "required"),
        ('kind = "box"\n', 'kind = "torus"\n', "surface.kind", "one of box, cylinder or sphere"),
        ('kind = "box"\n', 'kind = "cylinder"\n', "surface.radius", "required"),
        ("half_size = [0.2, 0.2, 0.015]", "half_size = [0.2, 0.2, 0.015]\nroll_deg = 3",
         "surface.roll_deg", "rotation_zyx_deg = [yaw, pitch, roll]"),
        ("half_size = [0.2, 0.2, 0.015]", "half_size = [0.2, 0.2]", "surface.half_size", "3"),
        ("radius = 0.1", "radius = 0.0", "trajectory.radius", "a positive number"),
        ("[0.0, 0.0, -1.0]]", "[0.0, 0.0, 1.0]]", "trajectory.R0", "rotation matrix"),
        ("K_d = [500.0, 500.0, 500.0, 500.0, 500.0, 500.0]\n\n[controllers.ufic]",
         "K_d = [500.0, 500.0]\n\n[controllers.ufic]", "controllers.gic.K_d", "6"),
        ("zeta = 5.0", "zeta = -5.0", "controllers.gufic.zeta", "non-negative"),
        ("zeta = 5.0", "zeta = 5.0\nzetta = 1.0", "controllers.gufic.zetta", "a known key"),
        ("[controllers.gic]", "[controllers.gicc]", "controllers.gicc", "registered controller"),
        ("upper = 20.0", "upper = 1.0", "controllers.gufic.force_tank.upper", "upper >= lower"),
        ("natural_frequency = 5.0", "natural_frequency = 5000.0", "filter.natural_frequency", "ω_n"),
        ('default = "published"', 'default = "stiff"', "contact.mujoco.default", "one of published"),
        ("omega = 1.0", "omega = 1.0\nphase_deg = true", "trajectory.phase_deg", "a number"),
        ('robot = "indy7"', 'robot = "ur5"', "robot", "the name of a robot (known: indy7"),
        ("value = [0.0, 0.0, 10.0, 0.0, 0.0, 0.0]", "value = [0.0, 0.0, true, 0.0, 0.0, 0.0]",
         "desired_wrench.value[2]", "a number"),
    ],
)  # fmt: skip
def test_loader_names_file_key_and_expectation(tmp_path, old, new, key, expected):
    path = variant(tmp_path, old, new)
    with pytest.raises(ScenarioError) as err:
        load_scenario(path)
    msg = str(err.value)
    assert msg.startswith(str(path)), msg
    assert f"key '{key}'" in msg, msg
    assert expected in msg, msg


def test_bad_toml_syntax(tmp_path):
    path = variant(tmp_path, "dt = 0.001", "dt = = 0.001")
    with pytest.raises(ScenarioError, match="valid TOML"):
        load_scenario(path)


def test_missing_file_lists_known_names():
    with pytest.raises(ScenarioError, match=r"known names: .*plane_circle"):
        load_scenario("no_such_scenario")


def test_controller_options_are_validated(tmp_path):
    path = variant(
        tmp_path,
        "force_ki = 4.0",
        "force_ki = 4.0\n\n[controllers.gufic.options]\nfield_sign = 'up'",
    )
    with pytest.raises(ScenarioError, match=r"controllers\.gufic\.options\.field_sign.*descent"):
        load_scenario(path)


@pytest.mark.parametrize(
    "args",
    [
        ["--scenario", "no_such_scenario"],
        ["--backend", "no_such_engine"],
        ["--controller", "pid"],
        ["--contact-model", "stiff"],
        ["--preset", "fast"],
    ],
)
def test_cli_bad_input_exits_2(capsys, tmp_path, args):
    try:
        code = main([*args, "--out", str(tmp_path / "out"), "--quiet"])
    except SystemExit as exc:  # argparse's own usage errors
        code = exc.code
    assert code == 2
    assert (
        capsys.readouterr()
        .err.strip()
        .splitlines()[-1]
        .startswith(("gufic_bench: error", "python -m"))
    )
    assert not (tmp_path / "out").exists()  # nothing ran, nothing written


def test_cli_refuses_a_bad_scenario_before_running_the_good_one(tmp_path, capsys):
    bad = variant(tmp_path, '[contact.mujoco]\ndefault = "published"',
                  '[contact.mujoco]\ndefault = "published"\n\n[contact.mujoco.models.published]\n'
                  "iterations = 0")  # fmt: skip
    code = main(
        ["--scenario", "plane_circle", "--scenario", str(bad), "--out", str(tmp_path / "o")]
    )
    assert code == 2
    err = capsys.readouterr().err
    assert str(bad) in err and "iterations" in err
    assert "[1/" not in err  # no run started
