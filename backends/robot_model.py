"""The robot description every backend loads: ``robots/<name>/robot.toml`` + its URDF.

The URDF holds kinematics, inertia, damping, limits and geometry; ``robot.toml`` holds what URDF
cannot say (joint order, rotor armature, which frames are the TCP and the F/T sensor, which links
carry the tool's collision pads). Backends share this loader; the engine-free core never needs it.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

from gufic_bench.base.errors import ScenarioError
from gufic_bench.base.schema import Reader, read_toml

ROBOT_FILE = "robot.toml"


@dataclass(frozen=True)
class RobotDescription:
    """A validated robot description.

    * ``urdf_path`` — the URDF file every engine loads.
    * ``joints`` — actuated joint names in q order; ``armature`` (kg·m²) per joint, added to the
      diagonal of M(q).
    * ``tcp_link`` — the TCP frame (a massless fixed link).
    * ``sensor_body`` — the F/T sensor measures the wrench between this body's parent and its
      subtree, reported at the TCP in the TCP frame.
    * ``tool_collision_links`` — links whose collision geometry is the tool (the fingertip pads).
    * ``q_reference`` — optional: a configuration (rad, q order) with the tool down over the
      workspace, the IK seed of the engine diagnostics (backends/pybullet/armature.py); without
      it they use the Indy7's.
    """

    name: str
    file: str
    urdf_path: Path
    base_link: str
    joints: tuple[str, ...]
    armature: tuple[float, ...]
    tcp_link: str
    sensor_body: str
    tool_collision_links: tuple[str, ...]
    q_reference: tuple[float, ...] | None = None

    @property
    def nq(self) -> int:
        """Number of actuated joints."""
        return len(self.joints)


def _string(r: Reader, key: str) -> str:
    v = r.string(key)
    if not v:
        raise r.fail(key, "a non-empty string")
    return v


def _names(r: Reader, key: str) -> tuple[str, ...]:
    return tuple(r.names(key))


def _check_names(file: str, urdf: Path, robot: RobotDescription) -> None:
    """Every name in robot.toml must exist in the URDF (joints: revolute or continuous)."""
    try:
        root = ET.parse(urdf).getroot()
    except ET.ParseError as exc:
        raise ScenarioError(str(urdf), "<syntax>", f"well-formed URDF XML ({exc})") from exc
    links = {e.get("name") for e in root.iter("link")}
    joints = {e.get("name"): e.get("type") for e in root.iter("joint")}
    for j in robot.joints:
        if joints.get(j) not in ("revolute", "continuous"):
            raise ScenarioError(file, "joints", f"revolute joints of {urdf.name}", j)
    for key in ("base_link", "tcp_link", "sensor_body"):
        if getattr(robot, key) not in links:
            raise ScenarioError(file, key, f"a link of {urdf.name}", getattr(robot, key))
    for link in robot.tool_collision_links:
        if link not in links:
            raise ScenarioError(file, "tool_collision_links", f"links of {urdf.name}", link)


def load_robot(robot_dir: str | Path) -> RobotDescription:
    """Load and validate ``robot_dir/robot.toml``; errors name the file and the key."""
    path = Path(robot_dir) / ROBOT_FILE
    file = str(path)
    if not path.is_file():
        raise ScenarioError(file, "<file>", "an existing robot description file")
    r = Reader(file, read_toml(path, "robot description file"))
    joints = _names(r, "joints")
    urdf = path.parent / _string(r, "urdf")
    if not urdf.is_file():
        raise r.fail("urdf", f"a URDF file next to {ROBOT_FILE}")
    robot = RobotDescription(
        name=_string(r, "name"),
        file=file,
        urdf_path=urdf,
        base_link=_string(r, "base_link"),
        joints=joints,
        armature=r.vector(
            "armature",
            len(joints),
            nonneg=True,
            what=f"a list of {len(joints)} non-negative numbers (one per joint)",
        ),
        tcp_link=_string(r, "tcp_link"),
        sensor_body=_string(r, "sensor_body"),
        tool_collision_links=_names(r, "tool_collision_links"),
        q_reference=r.vector("q_reference", len(joints)) if r.has("q_reference") else None,
    )
    r.done()
    _check_names(file, urdf, robot)
    return robot
