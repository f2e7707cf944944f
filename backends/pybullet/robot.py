"""The robot as one Bullet multibody, built from the Pinocchio model of the shared URDF.

One link per actuated joint: its joint placement and axis, and the inertia of its body with the
fixed links below it lumped in (``model.inertias``, diagonalised into Bullet's principal frame);
the tool's ``<collision>`` boxes, spheres or cylinders on the link of the joint that carries
them; no joint limits as constraints (the runner stops a run at a limit), so every constraint
row Bullet solves is a contact. The link frame of Bullet link i is Pinocchio's joint frame i.
docs/engines.md says why PyBullet's own URDF importer is not used.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from ..robot_model import RobotDescription
from .bullet import pybullet

#: Pinocchio joint model -> its axis in the joint frame.
_AXES = {
    "JointModelRX": (1.0, 0.0, 0.0),
    "JointModelRY": (0.0, 1.0, 0.0),
    "JointModelRZ": (0.0, 0.0, 1.0),
}


@dataclass(frozen=True)
class CollisionShape:
    """One tool collision shape on the link of joint ``joint`` (1-based, Pinocchio's index)."""

    joint: int
    placement: pin.SE3  # in the joint frame
    kind: str  # "box", "sphere" or "cylinder"
    size: tuple[float, ...]  # box: half extents; sphere: (radius,); cylinder: (radius, length)


def xyzw(R: np.ndarray) -> list[float]:
    """The unit quaternion of rotation ``R`` in Bullet's (x, y, z, w) order."""
    q = pin.Quaternion(R)
    return [q.x, q.y, q.z, q.w]


def _floats(text: str | None, n: int, default: float = 0.0) -> list[float]:
    return [default] * n if text is None else [float(x) for x in text.split()]


def tool_collision_shapes(robot: RobotDescription, model: pin.Model) -> list[CollisionShape]:
    """The ``<collision>`` elements of the robot's tool links, in their joint's frame."""
    root = ET.parse(robot.urdf_path).getroot()
    shapes = []
    for link in root.findall("link"):
        name = link.get("name")
        if name not in robot.tool_collision_links:
            continue
        frame = model.frames[model.getFrameId(name)]
        for col in link.iter("collision"):
            origin = col.find("origin")
            xyz = _floats(None if origin is None else origin.get("xyz"), 3)
            rpy = _floats(None if origin is None else origin.get("rpy"), 3)
            local = pin.SE3(pin.rpy.rpyToMatrix(*rpy), np.array(xyz))
            geometry = col.find("geometry")
            if geometry is None or len(geometry) != 1:
                raise ValueError(
                    f"{robot.urdf_path}: link '{name}': one <geometry> per <collision>"
                )
            g = geometry[0]
            if g.tag == "box":
                size = tuple(0.5 * s for s in _floats(g.get("size"), 3))
            elif g.tag == "sphere":
                size = (float(g.get("radius")),)
            elif g.tag == "cylinder":
                size = (float(g.get("radius")), float(g.get("length")))
            else:
                raise ValueError(
                    f"{robot.urdf_path}: link '{name}': collision <{g.tag}> is not supported "
                    "by the PyBullet backend (box, sphere or cylinder)"
                )
            shapes.append(CollisionShape(frame.parentJoint, frame.placement * local, g.tag, size))
    if not shapes:
        raise ValueError(
            f"{robot.urdf_path}: the tool links {robot.tool_collision_links} have no <collision>"
        )
    return shapes


def _collision_shape(client: int, shapes: list[CollisionShape]) -> int:
    """One (compound) Bullet collision shape of ``shapes``, in their link frame."""
    types = {
        "box": pybullet.GEOM_BOX,
        "sphere": pybullet.GEOM_SPHERE,
        "cylinder": pybullet.GEOM_CYLINDER,
    }
    kw: dict[str, list] = {"shapeTypes": [], "halfExtents": [], "radii": [], "lengths": []}
    for s in shapes:
        kw["shapeTypes"].append(types[s.kind])
        kw["halfExtents"].append(list(s.size) if s.kind == "box" else [0.0, 0.0, 0.0])
        kw["radii"].append(s.size[0] if s.kind != "box" else 0.0)
        kw["lengths"].append(s.size[1] if s.kind == "cylinder" else 0.0)
    return pybullet.createCollisionShapeArray(
        **kw,
        collisionFramePositions=[s.placement.translation.tolist() for s in shapes],
        collisionFrameOrientations=[xyzw(s.placement.rotation) for s in shapes],
        physicsClientId=client,
    )


def build_multibody(
    client: int, robot: RobotDescription, model: pin.Model, shapes: list[CollisionShape]
) -> int:
    """Create the robot in PyBullet world ``client`` (fixed base at the world origin) with the
    tool collision ``shapes`` (:func:`tool_collision_shapes`); returns the body id. Bullet link
    i - 1 is Pinocchio joint i (q order)."""
    n = model.njoints - 1
    masses, positions, orientations, com, com_orientations, axes, principal = ([] for _ in range(7))
    for i in range(1, model.njoints):
        kind = model.joints[i].shortname()
        if kind not in _AXES:
            raise ValueError(f"{robot.urdf_path}: joint {model.names[i]} is {kind}; "
                             "the PyBullet backend builds revolute joints about x, y or z")  # fmt: skip
        X, Y = model.jointPlacements[i], model.inertias[i]
        moments, axes_of_inertia = np.linalg.eigh(Y.inertia)
        if np.linalg.det(axes_of_inertia) < 0.0:  # a rotation, not a reflection
            axes_of_inertia[:, 0] *= -1.0
        masses.append(Y.mass)
        positions.append(X.translation.tolist())
        orientations.append(xyzw(X.rotation))
        com.append(Y.lever.tolist())
        com_orientations.append(xyzw(axes_of_inertia))
        principal.append(moments.tolist())
        axes.append(list(_AXES[kind]))
    collision = [-1] * n
    for joint in sorted({s.joint for s in shapes}):
        if joint < 1:
            raise ValueError(f"{robot.urdf_path}: tool collision shapes on the fixed base")
        collision[joint - 1] = _collision_shape(client, [s for s in shapes if s.joint == joint])
    body = pybullet.createMultiBody(
        baseMass=0.0,  # fixed base
        basePosition=[0.0, 0.0, 0.0],
        linkMasses=masses,
        linkCollisionShapeIndices=collision,
        linkVisualShapeIndices=[-1] * n,
        linkPositions=positions,
        linkOrientations=orientations,
        linkInertialFramePositions=com,
        linkInertialFrameOrientations=com_orientations,
        linkParentIndices=list(range(n)),  # a chain: link i hangs from link i - 1 (0: the base)
        linkJointTypes=[pybullet.JOINT_REVOLUTE] * n,
        linkJointAxis=axes,
        physicsClientId=client,
    )
    for link in range(n):  # createMultiBody derives inertia from the shapes: set the real one
        pybullet.changeDynamics(
            body, link, localInertiaDiagonal=principal[link], physicsClientId=client
        )
    return body


def _hangs_below(model: pin.Model, frame: int, root: int) -> bool:
    """Whether Pinocchio frame ``frame`` is ``root`` or hangs below it."""
    while frame != root:
        parent = model.frames[frame].parentFrame
        if parent == frame:  # the universe
            return False
        frame = parent
    return True


def subtree_inertia(model: pin.Model, root_body: str, frame: pin.SE3) -> pin.Inertia:
    """Spatial inertia of the body ``root_body`` and every fixed link below it, expressed in
    ``frame`` (a placement in the joint frame that carries them). Pinocchio keeps the inertia of
    a link welded by a fixed joint on that FIXED_JOINT frame, in the frame's own coordinates."""
    body = model.frames[model.getFrameId(root_body)]
    root = body.parentFrame  # the fixed joint into the root body
    if model.frames[root].type != pin.FrameType.FIXED_JOINT:
        raise ValueError(f"'{root_body}' must hang from a fixed joint (it is the sensor body)")
    total = pin.Inertia.Zero()
    for j, f in enumerate(model.frames):
        if f.type != pin.FrameType.FIXED_JOINT or not _hangs_below(model, j, root):
            continue
        if f.parentJoint != body.parentJoint:
            raise ValueError(f"frame '{f.name}' below '{root_body}' moves with another joint")
        total += frame.actInv(f.placement.act(f.inertia))
    return total
