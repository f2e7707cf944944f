"""MuJoCo scene building: contact-model validation and the MjSpec of robot + surface.

The robot comes from the shared URDF (robots/<name>/, via :mod:`backends.robot_model`); this
module adds in MjSpec what URDF cannot say (rotor armature, the F/T sensor site and sensors), the
floor and the scenario surface, the simulation options and the contact parameters.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import mujoco
import numpy as np

from backends.params import ParamReader
from backends.robot_model import RobotDescription
from gufic_bench.errors import ScenarioError
from gufic_bench.scenario import Scenario

#: Names of what this module adds to the model.
TCP_SITE = "tcp"
FORCE_SENSOR = "tcp_force"
TORQUE_SENSOR = "tcp_torque"
FLOOR_GEOM = "floor"
SURFACE_GEOM = "surface"

# Collision filtering (MuJoCo collides a pair when contype_a & conaffinity_b or vice versa):
# tool pads collide with the environment only, never with each other or with the arm; the
# environment (world-body geoms) never collides with itself; arm visuals collide with nothing.
_TOOL_BITS = (2, 1)  # (contype, conaffinity)
_ENV_BITS = (1, 2)

_SOLVERS = {"newton": mujoco.mjtSolver.mjSOL_NEWTON, "cg": mujoco.mjtSolver.mjSOL_CG,
            "pgs": mujoco.mjtSolver.mjSOL_PGS}  # fmt: skip
_CONES = {"pyramidal": mujoco.mjtCone.mjCONE_PYRAMIDAL, "elliptic": mujoco.mjtCone.mjCONE_ELLIPTIC}
# RK4 is absent on purpose: the mj_step1/mj_step2 split the backend relies on integrates with
# Euler when RK4 is selected, so accepting it would silently run something else.
_INTEGRATORS = {
    "euler": mujoco.mjtIntegrator.mjINT_EULER,
    "implicitfast": mujoco.mjtIntegrator.mjINT_IMPLICITFAST,
    "implicit": mujoco.mjtIntegrator.mjINT_IMPLICIT,
}


@dataclass(frozen=True)
class MujocoContact:
    """A validated MuJoCo contact model (``[contact.mujoco.models.<name>]``).

    Solver options apply to the whole model; ``tool_*`` to the fingertip pads and the scenario
    surface, ``other_*`` to every other geom (the floor). solref = (time constant s, damping
    ratio) or (−stiffness, −damping); solimp = (d_min, d_max, width m[, midpoint, power]);
    friction = (sliding, torsional, rolling); margin in m; condim ∈ {1, 3, 4, 6}.
    """

    name: str
    solver: str
    iterations: int
    tolerance: float
    cone: str
    integrator: str
    tool_solref: tuple[float, float]
    tool_solimp: tuple[float, ...]
    tool_margin: float
    tool_condim: int
    tool_friction: tuple[float, float, float]
    other_solref: tuple[float, float]
    other_solimp: tuple[float, ...]


class _Params(ParamReader):
    """The shared reader plus MuJoCo's solref/solimp rules."""

    def solref(self, key: str) -> tuple[float, float]:
        what = "a list of 2 numbers, both > 0 (time constant, damping ratio) or both < 0"
        a, b = self.vector(key, (2,), what)
        if not ((a > 0 and b > 0) or (a < 0 and b < 0)):
            raise self.fail(key, what)
        return a, b

    def solimp(self, key: str) -> tuple[float, ...]:
        what = "a list of 3 or 5 numbers: 0 < d_min, d_max < 1, width > 0[, midpoint, power]"
        v = self.vector(key, (3, 5), what)
        if not (0 < v[0] < 1 and 0 < v[1] < 1 and v[2] > 0):
            raise self.fail(key, what)
        return v


def contact_model(scenario: Scenario, model: str | None) -> MujocoContact:
    """Read and validate the scenario's MuJoCo contact model ``model`` (None: the default)."""
    name, data = scenario.contact_params("mujoco", model)
    r = _Params(scenario.file, f"contact.mujoco.models.{name}", data)
    c = MujocoContact(
        name=name,
        solver=r.choice("solver", _SOLVERS),
        iterations=r.integer("iterations"),
        tolerance=r.number("tolerance"),
        cone=r.choice("cone", _CONES),
        integrator=r.choice("integrator", _INTEGRATORS),
        tool_solref=r.solref("tool_solref"),  # type: ignore[arg-type]
        tool_solimp=r.solimp("tool_solimp"),
        tool_margin=r.number("tool_margin"),
        tool_condim=r.integer("tool_condim", (1, 3, 4, 6)),
        tool_friction=r.vector(  # type: ignore[arg-type]
            "tool_friction", (3,), "a list of 3 non-negative numbers (sliding, torsional, rolling)"
        ),
        other_solref=r.solref("other_solref"),  # type: ignore[arg-type]
        other_solimp=r.solimp("other_solimp"),
    )
    if min(c.tool_friction) < 0:
        raise r.fail("tool_friction", "a list of 3 non-negative numbers")
    r.refuse_unknown(tuple(k for k in MujocoContact.__dataclass_fields__ if k != "name"))
    return c


# ---------------------------------------------------------------------------------------------


def _relative_pose(spec: mujoco.MjSpec, child: str, ancestor: str) -> tuple[np.ndarray, np.ndarray]:
    """Pose (pos, quat wxyz) of body ``child`` in body ``ancestor`` (ValueError unless rigidly below)."""
    pos, quat = np.zeros(3), np.array([1.0, 0.0, 0.0, 0.0])
    body = spec.body(child)
    while body is not None and body.name != ancestor:
        if body.joints or body.name == "world":
            raise ValueError(f"'{child}' is not rigidly attached below '{ancestor}'")
        # T_parent_child composed with what we have so far: T = T_pb · T
        rotated = np.zeros(3)
        mujoco.mju_rotVecQuat(rotated, pos, np.asarray(body.quat, dtype=float))
        new_quat = np.zeros(4)
        mujoco.mju_mulQuat(new_quat, np.asarray(body.quat, dtype=float), quat)
        pos, quat = np.asarray(body.pos, dtype=float) + rotated, new_quat
        body = body.parent
    if body is None:
        raise ValueError(f"'{child}' is not below '{ancestor}'")
    return pos, quat


def build_spec(
    scenario: Scenario, robot: RobotDescription, contact: MujocoContact
) -> mujoco.MjSpec:
    """The scene of ``scenario``: robot from the shared URDF + sensor site/sensors, floor,
    surface, options and contact parameters. Returns the (uncompiled) spec."""
    spec = mujoco.MjSpec.from_file(str(robot.urdf_path))
    spec.modelname = f"{robot.name}_{scenario.name}"

    # Options.
    opt = spec.option
    opt.timestep = scenario.dt
    opt.gravity = list(scenario.gravity)
    opt.solver = _SOLVERS[contact.solver]
    opt.iterations = contact.iterations
    opt.tolerance = contact.tolerance
    opt.cone = _CONES[contact.cone]
    opt.integrator = _INTEGRATORS[contact.integrator]

    # Joints: armature from robot.toml; damping comes from the URDF (<dynamics damping>), which
    # MuJoCo imports (tests/test_mujoco_backend.py checks it).
    for name, armature in zip(robot.joints, robot.armature, strict=True):
        spec.joint(name).armature = armature

    # F/T sensor: site on the sensor body at the TCP pose; MuJoCo's force/torque sensors report
    # the interaction between that body's subtree and its parent, in the site frame, about the
    # site. Its sign is already "wrench the tool exerts on the surface" (+F_z when pressing).
    try:
        pos, quat = _relative_pose(spec, robot.tcp_link, robot.sensor_body)
    except ValueError as exc:
        raise ScenarioError(
            robot.file, "tcp_link", f"a link rigidly below sensor_body ({exc})"
        ) from exc
    spec.body(robot.sensor_body).add_site(name=TCP_SITE, pos=pos, quat=quat)
    site = mujoco.mjtObj.mjOBJ_SITE
    spec.add_sensor(
        name=FORCE_SENSOR, type=mujoco.mjtSensor.mjSENS_FORCE, objtype=site, objname=TCP_SITE
    )
    spec.add_sensor(
        name=TORQUE_SENSOR, type=mujoco.mjtSensor.mjSENS_TORQUE, objtype=site, objname=TCP_SITE
    )

    # Robot geoms: collision geoms of the tool links are the pads; everything else is visual.
    tool_links = set(robot.tool_collision_links)
    for geom in spec.geoms:
        is_collision = geom.contype != 0 or geom.conaffinity != 0
        if is_collision and geom.parent.name in tool_links:
            geom.contype, geom.conaffinity = _TOOL_BITS
            _contact_params(geom, contact.tool_solref, contact.tool_solimp)
            geom.margin = contact.tool_margin
            geom.condim = contact.tool_condim
            geom.friction = list(contact.tool_friction)
        else:
            geom.contype, geom.conaffinity = 0, 0

    # Environment: floor z = 0 and the scenario surface, static (world-body) geoms.
    world = spec.worldbody
    floor = world.add_geom(name=FLOOR_GEOM, type=mujoco.mjtGeom.mjGEOM_PLANE, size=[2.0, 2.0, 0.05])
    floor.contype, floor.conaffinity = _ENV_BITS
    _contact_params(floor, contact.other_solref, contact.other_solimp)
    s = scenario.surface
    if s.kind == "box":
        half = math.radians(s.yaw_deg) / 2  # rotation about world z: quat (cos, 0, 0, sin)
        surface = world.add_geom(
            name=SURFACE_GEOM,
            type=mujoco.mjtGeom.mjGEOM_BOX,
            pos=list(s.center),
            size=list(s.half_size),
            quat=[math.cos(half), 0.0, 0.0, math.sin(half)],
        )
    else:
        surface = world.add_geom(
            name=SURFACE_GEOM,
            type=mujoco.mjtGeom.mjGEOM_SPHERE,
            pos=list(s.center),
            size=[s.radius, 0, 0],
        )
    surface.contype, surface.conaffinity = _ENV_BITS
    _contact_params(surface, contact.tool_solref, contact.tool_solimp)
    surface.margin = contact.tool_margin
    surface.condim = contact.tool_condim
    surface.friction = list(contact.tool_friction)
    return spec


def _contact_params(geom: Any, solref: tuple[float, ...], solimp: tuple[float, ...]) -> None:
    """solref and solimp (3 values are completed with MuJoCo's defaults midpoint 0.5, power 2)."""
    geom.solref = list(solref)
    geom.solimp = [*solimp, 0.5, 2.0] if len(solimp) == 3 else list(solimp)
