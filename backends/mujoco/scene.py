"""MuJoCo scene building: contact-model validation and the MjSpec of robot + surface.

The robot comes from the shared URDF (robots/<name>/, via :mod:`gufic_bench.backends.robot_model`); this
module adds in MjSpec what URDF cannot say (rotor armature, the F/T sensor site and sensors), the
floor and the scenario's surfaces (world-body geoms: a primitive, or a mesh per convex piece),
the simulation options and the contact parameters.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import mujoco
import numpy as np

from gufic_bench.base.errors import ScenarioError
from gufic_bench.base.schema import Reader
from gufic_bench.config.scene import Scene
from gufic_bench.maths.se3 import quat_wxyz
from gufic_bench.surfaces import Surface
from gufic_bench.surfaces.geometry import checked_pieces, piece_names

from ..robot_model import RobotDescription

#: Names of what this module adds to the model.
TCP_SITE = "tcp"
FORCE_SENSOR = "tcp_force"
TORQUE_SENSOR = "tcp_torque"
FLOOR_GEOM = "floor"
#: Contact sensors, one per (tool pad, environment geom) pair: the contact audit's data
#: (gufic_bench.seam.contact_summary). Each reports up to CONTACT_SLOTS contacts, the strongest
#: first, with these fields per contact slot (CONTACT_SLOT numbers).
CONTACT_SENSOR_PREFIX = "contact:"
CONTACT_SLOTS = 8
_CONTACT_DATA = ("found", "force", "dist", "pos", "normal", "tangent")
CONTACT_SLOT = 14  # found 1, force 3 (contact frame), dist 1, pos 3, normal 3, tangent 3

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


def _solref(r: Reader, key: str) -> tuple[float, float]:
    what = "a list of 2 numbers, both > 0 (time constant, damping ratio) or both < 0"
    a, b = r.vector(key, 2, what=what)
    if not ((a > 0 and b > 0) or (a < 0 and b < 0)):
        raise r.fail(key, what)
    return a, b


def _solimp(r: Reader, key: str) -> tuple[float, ...]:
    what = "a list of 3 or 5 numbers: 0 < d_min, d_max < 1, width > 0[, midpoint, power]"
    v = r.vector(key, (3, 5), what=what)
    if not (0 < v[0] < 1 and 0 < v[1] < 1 and v[2] > 0):
        raise r.fail(key, what)
    return v


def contact_model(scene: Scene, model: str | None) -> MujocoContact:
    """Read and validate the scene's MuJoCo contact model ``model`` (None: the default)."""
    name, r = scene.contact_reader("mujoco", model)
    c = MujocoContact(
        name=name,
        solver=r.string("solver", choices=_SOLVERS),
        iterations=r.integer("iterations", positive=True),
        tolerance=r.number("tolerance", nonneg=True),
        cone=r.string("cone", choices=_CONES),
        integrator=r.string("integrator", choices=_INTEGRATORS),
        tool_solref=_solref(r, "tool_solref"),
        tool_solimp=_solimp(r, "tool_solimp"),
        tool_margin=r.number("tool_margin", nonneg=True),
        tool_condim=r.integer("tool_condim", allowed=(1, 3, 4, 6)),
        tool_friction=r.vector(  # type: ignore[arg-type]
            "tool_friction",
            3,
            nonneg=True,
            what="a list of 3 non-negative numbers (sliding, torsional, rolling)",
        ),
        other_solref=_solref(r, "other_solref"),
        other_solimp=_solimp(r, "other_solimp"),
    )
    r.done()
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


def _box(world: Any, s: Surface) -> Any:
    return world.add_geom(type=mujoco.mjtGeom.mjGEOM_BOX, size=list(s.half_size))  # type: ignore[attr-defined]


def _sphere(world: Any, s: Surface) -> Any:
    return world.add_geom(type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[s.radius, 0, 0])  # type: ignore[attr-defined]


def _cylinder(world: Any, s: Surface) -> Any:
    size = [s.radius, s.half_length, 0]  # type: ignore[attr-defined]
    return world.add_geom(type=mujoco.mjtGeom.mjGEOM_CYLINDER, size=size)


#: Surface kind -> the MjSpec geom builder of MuJoCo's own primitive (the fast path); any other
#: kind is built from its convex pieces (:func:`add_surface`).
SURFACE_BUILDERS: dict[str, Callable[[Any, Surface], Any]] = {
    "box": _box, "sphere": _sphere, "cylinder": _cylinder,
}  # fmt: skip
#: Mesh asset names of a surface's convex pieces: ``surface:<surface name>:<k>``.
MESH_PREFIX = "surface:"


def add_surface(spec: mujoco.MjSpec, s: Surface) -> list[Any]:
    """The static geoms of surface ``s`` on the world body, at its pose: one primitive geom
    named after it for the kinds of :data:`SURFACE_BUILDERS`, else one mesh geom per convex
    piece (MuJoCo collides a mesh by its convex hull, which is each piece), named
    :func:`~gufic_bench.surfaces.geometry.piece_names`. MuJoCo moves a mesh's frame to its
    centroid and principal axes and offsets the geom by the same amount, so the vertices sit
    where the piece puts them (the equivalence report checks the compiled vertices)."""
    world = spec.worldbody
    if s.kind in SURFACE_BUILDERS:
        geoms = [SURFACE_BUILDERS[s.kind](world, s)]
        names = [s.name]
    else:
        pieces = checked_pieces(s)
        if pieces is None:
            raise ValueError(f"surface kind '{s.kind}' gives no convex pieces for MuJoCo to build")
        names = piece_names(s.name, len(pieces))
        geoms = []
        for k, piece in enumerate(pieces):
            mesh = f"{MESH_PREFIX}{s.name}:{k}"
            spec.add_mesh(name=mesh, uservert=piece.ravel().tolist())
            geoms.append(world.add_geom(type=mujoco.mjtGeom.mjGEOM_MESH, meshname=mesh))
    quat = list(quat_wxyz(s.R))
    for geom, name in zip(geoms, names, strict=True):
        geom.name = name
        geom.pos = list(s.center)
        geom.quat = quat
    return geoms


def build_spec(scene: Scene, robot: RobotDescription, contact: MujocoContact) -> mujoco.MjSpec:
    """The world of ``scene``: robot from the shared URDF + sensor site/sensors, floor,
    surfaces, options and contact parameters. Returns the (uncompiled) spec."""
    spec = mujoco.MjSpec.from_file(str(robot.urdf_path))
    spec.modelname = f"{robot.name}_{scene.name}"

    # Options.
    opt = spec.option
    opt.timestep = scene.dt
    opt.gravity = list(scene.gravity)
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

    # Environment: floor z = 0 and the scene's surfaces, static (world-body) geoms.
    world = spec.worldbody
    floor = world.add_geom(name=FLOOR_GEOM, type=mujoco.mjtGeom.mjGEOM_PLANE, size=[2.0, 2.0, 0.05])
    floor.contype, floor.conaffinity = _ENV_BITS
    _contact_params(floor, contact.other_solref, contact.other_solimp)
    env = [floor]
    for s in scene.surfaces:
        for surface in add_surface(spec, s):
            surface.contype, surface.conaffinity = _ENV_BITS
            _contact_params(surface, contact.tool_solref, contact.tool_solimp)
            surface.margin = contact.tool_margin
            surface.condim = contact.tool_condim
            surface.friction = list(contact.tool_friction)
            env.append(surface)
    _add_contact_sensors(spec, [g for g in spec.geoms if g.parent.name in tool_links and g.contype], env)
    return spec


def _add_contact_sensors(spec: mujoco.MjSpec, pads: list, env: list) -> None:
    """One contact sensor per (pad, environment geom) pair (CONTACT_SENSOR_PREFIX): the pad is
    geom1, so the reported normal points from the pad into the environment and a pushing
    contact has a positive normal force."""
    bits = sum(1 << int(getattr(mujoco.mjtConDataField, f"mjCONDATA_{f.upper()}")) for f in _CONTACT_DATA)
    reduce_maxforce = 2
    for i, pad in enumerate(pads):
        if not pad.name:
            pad.name = f"tool_pad_{i}"
        for e in env:
            spec.add_sensor(
                name=f"{CONTACT_SENSOR_PREFIX}{pad.name}:{e.name}", type=mujoco.mjtSensor.mjSENS_CONTACT,
                objtype=mujoco.mjtObj.mjOBJ_GEOM, objname=pad.name,
                reftype=mujoco.mjtObj.mjOBJ_GEOM, refname=e.name,
                intprm=[bits, reduce_maxforce, CONTACT_SLOTS],
            )  # fmt: skip


def _contact_params(geom: Any, solref: tuple[float, ...], solimp: tuple[float, ...]) -> None:
    """solref and solimp (3 values are completed with MuJoCo's defaults midpoint 0.5, power 2)."""
    geom.solref = list(solref)
    geom.solimp = [*solimp, 0.5, 2.0] if len(solimp) == 3 else list(solimp)
