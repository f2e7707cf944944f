"""Scenario files: every shipped scenario loads; a wrong key, type or value is refused before
anything runs, naming the file, the key and what was expected; the CLI exits 2 on bad input."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from gufic_bench.cli import main
from gufic_bench.controllers import make_controller
from gufic_bench.errors import ScenarioError
from gufic_bench.scenario import SCENARIO_DIR, load_scenario

BASE = (SCENARIO_DIR / "plane_circle.toml").read_text()


def variant(tmp_path: Path, old: str, new: str) -> Path:
    assert old in BASE, old
    path = tmp_path / "variant.toml"
    path.write_text(BASE.replace(old, new, 1))
    return path


@pytest.mark.parametrize("name", ["plane_circle", "sphere_line", "plane_line", "plane_regulation"])
def test_shipped_scenarios_load(name):
    sc = load_scenario(name)
    assert sc.name == name and sc.dt == 0.001
    assert sc.desired_wrench == (0.0, 0.0, 10.0, 0.0, 0.0, 0.0)
    des = sc.trajectory(0.0)
    assert np.allclose(des.R @ des.R.T, np.eye(3))


def test_paper_numbers_live_in_the_files():
    """A few reference-facts numbers, read back from the data (none of them is in code)."""
    plane, sphere = load_scenario("plane_circle"), load_scenario("sphere_line")
    assert plane.surface.half_size == (0.2, 0.2, 0.015) and plane.surface.center == (0.5, 0.0, 0.11)
    assert sphere.surface.radius == 0.3 and sphere.surface.center == (0.4, 0.0, -0.1)
    assert plane.gic.K_p == (2500.0, 2500.0, 1500.0) and plane.gufic.K_p == (2000.0, 2000.0, 10.0)
    assert (sphere.gufic.force_kp, sphere.gufic.force_kd, sphere.gufic.force_ki) == (1.5, 0.75, 6.0)
    assert (sphere.gufic.impedance_tank.initial, sphere.gufic.impedance_tank.upper) == (90.0, 100.0)
    assert plane.filter_natural_frequency == 5.0


@pytest.mark.parametrize(
    ("old", "new", "key", "expected"),
    [
        ("duration = 10.0", "duration = 10.0\nspeed = 2", "speed", "a known key"),
        ("radius = 0.1", "radius = 0.1\nphase = 0.0", "trajectory.phase", "a known key"),
        ("dt = 0.001", 'dt = "1 ms"', "dt", "a number"),
        ("dt = 0.001", "dt = -0.001", "dt", "a positive number"),
        ("dt = 0.001 ", "", "dt", "required"),
        ('kind = "box"\n', 'kind = "cylinder"\n', "surface.kind", "one of box, sphere"),
        ("half_size = [0.2, 0.2, 0.015]", "half_size = [0.2, 0.2]", "surface.half_size", "3"),
        ("radius = 0.1", "radius = 0.0", "trajectory.radius", "a positive number"),
        ("[0.0, 0.0, -1.0]]", "[0.0, 0.0, 1.0]]", "trajectory.R0", "rotation matrix"),
        ("K_d = [500.0, 500.0, 500.0, 500.0, 500.0, 500.0]\n\n[controllers.gufic]",
         "K_d = [500.0, 500.0]\n\n[controllers.gufic]", "controllers.gic.K_d", "6"),
        ("zeta = 5.0", "zeta = -5.0", "controllers.gufic.zeta", "non-negative"),
        ("upper = 20.0", "upper = 1.0", "controllers.gufic.force_tank.upper", "upper >= lower"),
        ("natural_frequency = 5.0", "natural_frequency = 5000.0", "filter.natural_frequency", "ω_n"),
        ('default = "published"', 'default = "stiff"', "contact.mujoco.default", "one of published"),
        ('robot = "indy7"', 'robot = "ur5"', "robot", "a robot under robots/"),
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
        make_controller("gufic", load_scenario(path))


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
    bad = variant(tmp_path, "iterations = 300", "iterations = 0")
    code = main(
        ["--scenario", "plane_circle", "--scenario", str(bad), "--out", str(tmp_path / "o")]
    )
    assert code == 2
    err = capsys.readouterr().err
    assert str(bad) in err and "iterations" in err
    assert "[1/" not in err  # no run started
