"""The robot contracts (gufic_bench/testing/robot_contracts.py) over every registered robot
(gufic_bench.config.robot.robot_names: built-in and installed), as the testing kit runs its
contracts over every controller: M, bias and J_b across engines and Pinocchio to 1e-12, the
sensor's sign in a static press, every built-in start reachable, 0.3 s of each law ok on each
engine. An engine that is not installed is skipped with its reason; a robot never is."""

from __future__ import annotations

import pytest

from gufic_bench.config.robot import robot_names
from gufic_bench.testing.robot_contracts import (
    ENGINE_PACKAGES,
    PRESS_PACKAGES,
    check_robot_closed_loop,
    check_robot_description,
    check_robot_press,
    check_robot_starts,
    check_robot_terms,
)

ROBOTS = robot_names()
ENGINES = tuple(ENGINE_PACKAGES)


def engine(name: str) -> None:
    for package in ENGINE_PACKAGES.get(name, PRESS_PACKAGES if name == "press" else ()):
        pytest.importorskip(package, reason=f"the {name} backend needs '{package}', not installed")


def test_every_builtin_robot_is_tested():
    assert {"indy7", "panda", "ur10"} <= set(ROBOTS)


@pytest.mark.parametrize("robot", ROBOTS)
def test_robot_description_is_valid(robot):
    check_robot_description(robot)


@pytest.mark.parametrize("robot", ROBOTS)
def test_rigid_body_terms_equal_across_engines(robot):
    for e in ENGINES:
        engine(e)
    worst = check_robot_terms(robot)
    assert set(worst) >= {"mujoco M", "drake M", "pybullet M", "mujoco bias", "drake J_b"}


@pytest.mark.parametrize("backend", ENGINES)
@pytest.mark.parametrize("robot", ROBOTS)
def test_static_press_sensor_sign(robot, backend):
    engine(backend)
    engine("press")
    check_robot_press(robot, backend)


@pytest.mark.parametrize("robot", ROBOTS)
def test_every_builtin_scene_start_is_reachable(robot):
    engine("mujoco")
    check_robot_starts(robot)


@pytest.mark.parametrize("backend", ENGINES)
@pytest.mark.parametrize("robot", ROBOTS)
def test_short_closed_loop_ok(robot, backend):
    engine(backend)
    check_robot_closed_loop(robot, backend)
