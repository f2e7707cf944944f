"""The one robot description: the URDF is what the parameter table of make_urdf.py generates, and robot.toml is
validated like a scenario."""

from __future__ import annotations

import shutil
import subprocess
import sys

import pytest
from gufic_bench.backends.robot_model import load_robot

from gufic_bench.base.errors import ScenarioError
from gufic_bench.base.paths import ROBOT_DIR

INDY7 = ROBOT_DIR / "indy7"


def test_committed_urdf_is_what_the_table_generates():
    res = subprocess.run(
        [sys.executable, str(INDY7 / "make_urdf.py"), "--check"], capture_output=True, text=True
    )
    assert res.returncode == 0, res.stderr


def test_indy7_description():
    r = load_robot(INDY7)
    assert r.joints == tuple(f"joint{i}" for i in range(1, 7))
    assert r.armature == (4.0, 4.0, 1.0, 1.0, 0.8, 0.8)
    assert (r.tcp_link, r.sensor_body) == ("tcp", "ft_adapter")


@pytest.mark.parametrize(
    ("old", "new", "key"),
    [
        ("armature = [4.0, 4.0, 1.0, 1.0, 0.8, 0.8]", "armature = [4.0, 4.0]", "armature"),
        ('tcp_link = "tcp"', 'tcp_link = "tool0"', "tcp_link"),
        ('name = "indy7"', 'name = "indy7"\ncolour = "blue"', "colour"),
        ('"joint6"]', '"joint7"]', "joints"),
    ],
)
def test_robot_toml_errors_name_file_and_key(tmp_path, old, new, key):
    d = tmp_path / "indy7"
    shutil.copytree(INDY7, d)
    text = (d / "robot.toml").read_text()
    assert old in text
    (d / "robot.toml").write_text(text.replace(old, new))
    with pytest.raises(ScenarioError) as err:
        load_robot(d)
    assert str(d / "robot.toml") in str(err.value) and f"'{key}'" in str(err.value)
