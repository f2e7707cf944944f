"""The robot description every backend loads: ``robots/<name>/robot.toml`` + its URDF.

The description, its validation and the robot registry are engine-free and live in
:mod:`gufic_bench.config.robot` (the core reads them too); adapters import them from here.
"""

from __future__ import annotations

from gufic_bench.config.robot import ROBOT_FILE, RobotDescription, check_urdf, load_robot

__all__ = ["ROBOT_FILE", "RobotDescription", "check_urdf", "load_robot"]
