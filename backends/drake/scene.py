"""Drake scene building: the Drake contact model of a scene, and the diagram of robot + world.

Contact models ``[contact.drake.models.<name>]`` (docs/engines.md says how each number was
chosen). Every number is the *combined* value of one pad–surface pair; the adapter gives both
sides what Drake's combination rules turn into exactly that number (stiffness and pressure
gradient in series: 2k and 2E on each side; Hunt–Crossley dissipation weighted by stiffness:
d on each side; relaxation times summed: τ/2 on each side; friction 2μ₁μ₂/(μ₁ + μ₂): μ on
each side):

* ``contact`` — ``"point"`` (one penetration point per pad–surface pair) or ``"hydroelastic"``
  (compliant pressure fields on the pads and the surfaces, contact over a patch);
* ``solver`` — the discrete contact approximation: ``"tamsi"`` or ``"sap"``;
* ``friction`` — Coulomb friction μ (static = dynamic: Drake's discrete solvers use one);
* point contact: ``point_stiffness`` (N/m per contact point);
* hydroelastic: ``hydroelastic_modulus`` (Pa; the pressure at a pad's deepest interior point,
  half its smallest side inside) and ``resolution_hint`` (m, the mesh edge length of spheres
  and cylinders); optional ``surface_modulus`` (Pa): the surfaces compliant too, with that
  modulus (absent: rigid). Two compliant boxes meet where their pressure fields are equal, a
  surface whose faces tilt away from the plate's normal, so their contact breaks Coulomb's cone
  (docs/engines.md); it is there to show that, not to be used;
* dissipation: ``hunt_crossley_dissipation`` (s/m) with ``"tamsi"``, ``relaxation_time`` (s)
  with ``"sap"`` (each solver reads only its own);
* optional ``stiction_tolerance`` (m/s, TAMSI's regularisation of static friction; default 1e-4).

The robot is the shared URDF parsed by Drake's own parser (link0 welded to the world), with one
joint actuator per joint carrying the rotor armature as rotor inertia at gear ratio 1 (Drake adds
ρ²·I_rotor to the diagonal of M), the joint limits removed (the runner stops a run at a limit, as
on the other engines, so every constraint Drake solves is a contact), the pads the tool's only
collision geometry. Environment: the floor (a 4 x 4 x 0.1 m box whose top face is z = 0) and the
scene's surfaces (a Drake primitive, or a ``Convex`` per convex piece), on the world body, every
one in ``DrakeWorld.environment``.
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from pydrake.geometry import (
    AddCompliantHydroelasticProperties,
    AddContactMaterial,
    AddRigidHydroelasticProperties,
    Box,
    CollisionFilterDeclaration,
    Convex,
    Cylinder,
    GeometrySet,
    ProximityProperties,
    Shape,
    Sphere,
)
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import AddMultibodyPlant, CoulombFriction, MultibodyPlantConfig
from pydrake.systems.framework import DiagramBuilder

from gufic_bench.config.scene import Scene
from gufic_bench.surfaces import Surface
from gufic_bench.surfaces.geometry import checked_pieces, piece_names

from ..robot_model import RobotDescription


class _TamsiDeprecation(logging.Filter):
    """Drops Drake's "The TAMSI solver is deprecated" warning, which it printed on every command
    that built a TAMSI plant (docs/engines.md, "Drake": the models point_tamsi and hydroelastic
    are kept, fitted and committed with TAMSI; the removal date is recorded there)."""

    def filter(self, record: logging.LogRecord) -> bool:
        return "TAMSI solver is deprecated" not in record.getMessage()


logging.getLogger("drake").addFilter(_TamsiDeprecation())

CONTACTS = ("point", "hydroelastic")
SOLVERS = ("tamsi", "sap")
#: The floor: a box this thick, this wide, top face at z = 0 (MuJoCo's plane is 4 x 4 m too).
FLOOR_HALF_SIZE = (2.0, 2.0, 0.05)
FLOOR_NAME = "floor"


@dataclass(frozen=True)
class DrakeContact:
    """A validated Drake contact model (module docstring for every key)."""

    name: str
    contact: str
    solver: str
    friction: float
    point_stiffness: float | None
    hydroelastic_modulus: float | None
    resolution_hint: float | None
    surface_modulus: float | None
    hunt_crossley_dissipation: float | None
    relaxation_time: float | None
    stiction_tolerance: float

    @property
    def implicit_damping(self) -> bool:
        """Whether the solver takes joint damping at the end of the step (−D q̇_{k+1}): SAP does,
        TAMSI takes −D q̇_k (measured: docs/engines.md)."""
        return self.solver == "sap"


def read_contact_model(scene: Scene, model: str | None) -> DrakeContact:
    """Read and validate the scene's Drake contact model ``model`` (None: the default)."""
    name, r = scene.contact_reader("drake", model)
    contact = r.string("contact", choices=CONTACTS)
    solver = r.string("solver", choices=SOLVERS)
    friction = r.number("friction", nonneg=True)
    k = E = h = d = tau = E_s = None
    if contact == "point":
        k = r.number("point_stiffness", positive=True)
    else:
        E = r.number("hydroelastic_modulus", positive=True)
        h = r.number("resolution_hint", positive=True)
        if r.has("surface_modulus"):
            E_s = r.number("surface_modulus", positive=True)
    if solver == "tamsi":
        d = r.number("hunt_crossley_dissipation", nonneg=True)
    else:
        tau = r.number("relaxation_time", nonneg=True)
    stiction = r.number("stiction_tolerance", 1e-4, positive=True)
    r.done()
    return DrakeContact(name, contact, solver, friction, k, E, h, E_s, d, tau, stiction)


def _box(s: Surface) -> Shape:
    return Box(*(2.0 * np.asarray(s.half_size)))  # type: ignore[attr-defined]


def _sphere(s: Surface) -> Shape:
    return Sphere(s.radius)  # type: ignore[attr-defined]


def _cylinder(s: Surface) -> Shape:
    return Cylinder(s.radius, 2.0 * s.half_length)  # type: ignore[attr-defined]


#: Surface kind -> Drake's own shape (its frame at the surface's centre, axes the surface's): the
#: fast path; any other kind is built from its convex pieces (:func:`surface_shapes`).
SURFACE_BUILDERS: dict[str, Callable[[Surface], Shape]] = {
    "box": _box, "sphere": _sphere, "cylinder": _cylinder,
}  # fmt: skip


def surface_shapes(s: Surface) -> list[tuple[Shape, str]]:
    """The Drake shapes of surface ``s`` in its own frame, with their geometry names: Drake's
    primitive for the kinds of :data:`SURFACE_BUILDERS`, else a ``Convex`` per convex piece
    (Drake takes the convex hull of the points), named
    :func:`~gufic_bench.surfaces.geometry.piece_names`."""
    if s.kind in SURFACE_BUILDERS:
        return [(SURFACE_BUILDERS[s.kind](s), s.name)]
    pieces = checked_pieces(s)
    if pieces is None:
        raise ValueError(f"surface kind '{s.kind}' gives no convex pieces for Drake to build")
    names = piece_names(s.name, len(pieces))
    return [(Convex(np.ascontiguousarray(p.T), n), n) for p, n in zip(pieces, names, strict=True)]


def register_surface(plant, s: Surface, props: ProximityProperties) -> dict:
    """Surface ``s`` on the world body of ``plant`` at its pose, each shape with ``props``:
    geometry id -> name."""
    X_WS = surface_pose(s)
    out = {}
    for shape, name in surface_shapes(s):
        out[plant.RegisterCollisionGeometry(plant.world_body(), X_WS, shape, name, props)] = name
    return out


def surface_pose(s: Surface) -> RigidTransform:
    """X_WS of surface ``s``: its rotation and centre."""
    return RigidTransform(RotationMatrix(np.asarray(s.R, dtype=float)), np.asarray(s.center))


def proximity(
    c: DrakeContact, rigid: bool = False, modulus: float | None = None
) -> ProximityProperties:
    """One side's proximity properties such that the pair combines to ``c``'s values (module
    docstring); ``rigid``: the environment's side (floor and surfaces), rigid in a hydroelastic
    model unless ``modulus`` (a surface's, ``surface_modulus``) is given."""
    props = ProximityProperties()
    AddContactMaterial(
        dissipation=c.hunt_crossley_dissipation,
        point_stiffness=None if c.point_stiffness is None else 2.0 * c.point_stiffness,
        friction=CoulombFriction(c.friction, c.friction),
        properties=props,
    )
    if c.relaxation_time is not None:
        props.AddProperty("material", "relaxation_time", 0.5 * c.relaxation_time)
    if c.contact == "hydroelastic":
        if rigid and modulus is None:
            AddRigidHydroelasticProperties(c.resolution_hint, props)
        else:
            E = c.hydroelastic_modulus if modulus is None else modulus
            AddCompliantHydroelasticProperties(c.resolution_hint, E, props)
    return props


@dataclass
class DrakeWorld:
    """The built diagram and what the backend reads from it."""

    diagram: object
    plant: object
    scene_graph: object
    #: Collision geometry ids: the pads (with their names) and the environment (with names).
    pads: dict
    environment: dict


def build_world(scene: Scene, robot: RobotDescription, c: DrakeContact) -> DrakeWorld:
    """Robot from the shared URDF + armature as rotor inertia, floor and surfaces, contact
    properties of ``c``; a discrete plant with time step ``scene.dt`` and live output ports
    (the backend reads the step's contact solve before it applies the step)."""
    builder = DiagramBuilder()
    config = MultibodyPlantConfig(
        time_step=scene.dt,
        contact_model=c.contact,
        discrete_contact_approximation=c.solver,
        stiction_tolerance=c.stiction_tolerance,
        use_sampled_output_ports=False,
    )
    plant, sg = AddMultibodyPlant(config, builder)
    plant.mutable_gravity_field().set_gravity_vector(np.asarray(scene.gravity, dtype=float))
    parser = Parser(plant)
    parser.SetAutoRenaming(False)
    (model,) = parser.AddModels(str(robot.urdf_path))
    plant.WeldFrames(plant.world_frame(), plant.GetFrameByName(robot.base_link, model))
    for name, a in zip(robot.joints, robot.armature, strict=True):
        joint = plant.GetJointByName(name, model)
        n = joint.num_velocities()
        joint.set_position_limits(np.full(n, -np.inf), np.full(n, np.inf))
        joint.set_velocity_limits(np.full(n, -np.inf), np.full(n, np.inf))
        actuator = plant.AddJointActuator(f"{name}_motor", joint, float("inf"))
        actuator.set_default_rotor_inertia(a)
        actuator.set_default_gear_ratio(1.0)
    # The pads: the URDF's collision geometry of the tool links gets this model's properties.
    inspector = sg.model_inspector()
    pads = {}
    robot_bodies = [plant.get_body(i) for i in plant.GetBodyIndices(model)]
    for body in robot_bodies:
        for gid in plant.GetCollisionGeometriesForBody(body):
            if body.name() not in robot.tool_collision_links:
                raise ValueError(
                    f"{robot.urdf_path}: link '{body.name()}' has collision geometry; only the "
                    f"tool links {robot.tool_collision_links} may"
                )
            sg.AssignRole(plant.get_source_id(), gid, proximity(c), _replace())
            pads[gid] = inspector.GetName(gid)
    world = plant.world_body()
    env = {}
    floor = plant.RegisterCollisionGeometry(
        world, RigidTransform([0.0, 0.0, -FLOOR_HALF_SIZE[2]]),
        Box(*(2.0 * np.asarray(FLOOR_HALF_SIZE))), FLOOR_NAME, proximity(c, rigid=True),
    )  # fmt: skip
    env[floor] = FLOOR_NAME
    for s in scene.surfaces:
        env |= register_surface(plant, s, proximity(c, rigid=True, modulus=c.surface_modulus))
    plant.Finalize()
    # The tool pads never touch each other or the arm (the arm has no collision geometry).
    sg.collision_filter_manager().Apply(
        CollisionFilterDeclaration().ExcludeWithin(GeometrySet(list(pads)))
    )
    diagram = builder.Build()
    return DrakeWorld(diagram, plant, sg, pads, env)


def _replace():
    from pydrake.geometry import RoleAssign

    return RoleAssign.kReplace
