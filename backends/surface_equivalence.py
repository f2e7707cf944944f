"""Same surfaces in every engine: every registered surface kind, built-in or third-party, is
built in MuJoCo, PyBullet and Drake through the builder each backend uses (the engine's
primitive for box, sphere and cylinder, else the kind's convex pieces), at the pose of the
kind's example (turned about a skew axis), and each engine's own distance query between the
surface and a 1 mm probe sphere is held against the analytic signed distance of
gufic_bench.surfaces. The surfaces of a scenario (``equivalence --scenario FILE``) are checked
the same way, at their own pose and size.

Pose: a primitive's geometry frame against the surface's (R, p); a surface built from convex
pieces by its vertices as the engine holds them, in the world, against R_s v + p_s (MuJoCo moves
a mesh's frame to its centroid, so its geometry frame is not the surface's); Bullet's body pose.

Probe points are placed off the surface along its outward normal, 2-50 mm out. A point whose
closest surface point lies inside a smooth patch (3 mm tangential moves stay on the surface) is
a *face* point, with a tolerance (the engine's, plus the kind's ``geometry_tolerance``); the
others (near edges and rims) are reported only: Bullet's sphere-box and sphere-cylinder distance
is not the Euclidean one there (measured: up to 0.7 mm for the box example), while MuJoCo's
agrees everywhere to 1e-16. (A tool sliding off an edge meets that difference: docs/engines.md.)
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence

import mujoco
import numpy as np

from gufic_bench.base.registry import SURFACES
from gufic_bench.surfaces import Surface
from gufic_bench.surfaces.geometry import GeometryError, checked_pieces, world_vertices

from .mujoco import scene as mujoco_scene

PROBE_RADIUS = 0.001
TOL_POSE = 1e-12
#: The vertices of a surface built from convex pieces, as MuJoCo holds them (m): it stores a
#: mesh in single precision about its centroid and principal axes (measured: 6.7e-9 m).
TOL_VERTICES = 1e-7
#: Face-point distance tolerance per engine and build path (m), from what was measured on the
#: examples (docs/engines.md, "Surfaces in every engine"). Primitives: MuJoCo's, Drake's and
#: Bullet's box and sphere agree to 1e-16; Bullet's cylinder is a convex shape whose distance
#: GJK finds iteratively (9e-6 m off on the example's side face). Convex pieces: MuJoCo's mesh
#: vertices are single precision (7e-9 m); Bullet's hulls (margin 0) agree to 1e-16 when they
#: are boxes, and GJK's iteration leaves 3-6e-6 m on other polytopes (a ramp's slope, at 15-60
#: degrees); Drake's point query is exact (1e-16).
TOL_DISTANCE = {
    ("MuJoCo", "primitive"): 1e-9, ("MuJoCo", "pieces"): 1e-7,
    ("PyBullet", "primitive"): 2e-5, ("PyBullet", "pieces"): 2e-5,
    ("Drake", "primitive"): 1e-9, ("Drake", "pieces"): 1e-9,
}  # fmt: skip


def probe_points(s: Surface, n: int, seed: int) -> list[tuple[np.ndarray, float, bool]]:
    """(point, signed distance, on a smooth patch) for ``n`` points 2-50 mm off the surface."""
    rng = np.random.default_rng(seed)
    out: list[tuple[np.ndarray, float, bool]] = []
    while len(out) < n:
        x = np.asarray(s.center) + rng.normal(size=3) * 0.3
        c = s.closest_point(x)
        normal = s.outward_normal(x)
        y = c + rng.uniform(0.002, 0.05) * normal
        d = float(s.signed_distance(y)[0])
        t1 = np.cross(normal, [1.0, 0.0, 0.0] if abs(normal[0]) < 0.9 else [0.0, 1.0, 0.0])
        t1 /= np.linalg.norm(t1)
        t2 = np.cross(normal, t1)
        moves = [c + 0.003 * sign * t for t in (t1, t2) for sign in (1.0, -1.0)]
        smooth = all(abs(s.signed_distance(m)[0]) < 1e-4 for m in moves)
        out.append((y, d, smooth))
    return out


def _vertex_gap(expected: np.ndarray, held: np.ndarray) -> float:
    """The largest distance from a vertex of either set to the nearest of the other (m)."""
    gap = np.linalg.norm(expected[:, None, :] - held[None, :, :], axis=2)
    return float(max(gap.min(axis=1).max(), gap.min(axis=0).max()))


def mujoco_distances(s: Surface, points: list[np.ndarray]) -> tuple[float, list[float]]:
    """(pose error of the built geoms, distances MuJoCo's mj_geomDistance gives to the probe:
    the smallest over the surface's geoms)."""
    spec = mujoco.MjSpec()
    geoms = mujoco_scene.add_surface(spec, s)
    body = spec.worldbody.add_body(name="probe", mocap=True)
    body.add_geom(name="probe", type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[PROBE_RADIUS, 0, 0])
    m = spec.compile()
    d = mujoco.MjData(m)
    ids, gp = [m.geom(g.name).id for g in geoms], m.geom("probe").id
    mujoco.mj_forward(m, d)
    if s.kind in mujoco_scene.SURFACE_BUILDERS:
        (gs,) = ids
        pose = max(
            float(np.abs(d.geom_xpos[gs] - s.center).max()),
            float(np.abs(d.geom_xmat[gs].reshape(3, 3) - s.R).max()),
        )
    else:
        pose = 0.0
        for gid, piece in zip(ids, checked_pieces(s) or (), strict=True):
            mesh = int(m.geom_dataid[gid])
            a, n = int(m.mesh_vertadr[mesh]), int(m.mesh_vertnum[mesh])
            held = m.mesh_vert[a : a + n] @ d.geom_xmat[gid].reshape(3, 3).T + d.geom_xpos[gid]
            pose = max(pose, _vertex_gap(world_vertices(s, piece), held))
    out, fromto = [], np.zeros(6)
    for x in points:
        d.mocap_pos[0] = x
        mujoco.mj_forward(m, d)
        out.append(min(float(mujoco.mj_geomDistance(m, d, g, gp, 0.2, fromto)) for g in ids))
    return pose, out


def pybullet_distances(s: Surface, points: list[np.ndarray]) -> tuple[float, list[float]]:
    """(pose error of the built bodies, distances Bullet's getClosestPoints gives to the probe:
    the smallest over the surface's bodies)."""
    from .pybullet import backend as pybullet_backend
    from .pybullet.bullet import connect, pybullet

    c = connect()
    try:
        bodies = [b for b, _ in pybullet_backend.add_surface(c, s)]
        shape = c.createCollisionShape(pybullet.GEOM_SPHERE, radius=PROBE_RADIUS)
        probe = c.createMultiBody(0.0, shape, basePosition=[0.0, 0.0, 5.0])
        pose = 0.0
        for body in bodies:
            pos, orn = c.getBasePositionAndOrientation(body)
            R = np.array(c.getMatrixFromQuaternion(orn)).reshape(3, 3)
            err = max(float(np.abs(np.array(pos) - s.center).max()), float(np.abs(R - s.R).max()))
            pose = max(pose, err)
        out = []
        for x in points:
            c.resetBasePositionAndOrientation(probe, x.tolist(), [0.0, 0.0, 0.0, 1.0])
            out.append(min(cp[8] for body in bodies for cp in c.getClosestPoints(body, probe, 0.2)))
        return pose, out
    finally:
        c.disconnect()


def drake_distances(s: Surface, points: list[np.ndarray]) -> tuple[float, list[float]]:
    """(pose error of the registered geometries, distances SceneGraph's signed-distance query
    from each probe centre gives, less the probe radius: the smallest over the surface's
    geometries). The point query is exact on every shape (1e-16 on the examples); the pair query
    against a probe sphere goes through FCL's GJK for a ``Convex``, measured up to 0.9 mm off
    near edges and 0.3 mm on a face, while the pads' penetration into a ``Convex`` that contact
    uses agreed with the analytic depth to 1e-16 (docs/engines.md)."""
    from pydrake.geometry import ProximityProperties
    from pydrake.multibody.plant import AddMultibodyPlant, MultibodyPlantConfig
    from pydrake.systems.framework import DiagramBuilder

    from .drake import scene as drake_scene

    builder = DiagramBuilder()
    plant, sg = AddMultibodyPlant(MultibodyPlantConfig(time_step=1e-3), builder)
    ids = set(drake_scene.register_surface(plant, s, ProximityProperties()))
    plant.Finalize()
    diagram = builder.Build()
    root = diagram.CreateDefaultContext()
    query = sg.get_query_output_port().Eval(sg.GetMyContextFromRoot(root))
    pose = 0.0
    for gid in ids:
        X = query.GetPoseInWorld(gid)
        err = max(float(np.abs(X.translation() - s.center).max()),
                  float(np.abs(X.rotation().matrix() - s.R).max()))  # fmt: skip
        pose = max(pose, err)
    out = []
    for x in points:
        found = query.ComputeSignedDistanceToPoint(np.asarray(x, dtype=float), 1.0)
        out.append(min(r.distance for r in found if r.id_G in ids) - PROBE_RADIUS)
    return pose, out


def _primitives(module: str) -> Callable[[], tuple[str, ...]]:
    """The kinds the adapter module ``module`` builds from primitives (imported when asked)."""

    def kinds() -> tuple[str, ...]:
        import importlib

        return tuple(importlib.import_module(f".{module}", __package__).SURFACE_BUILDERS)

    return kinds


#: Engine -> (the backend's primitive builders, its distance probe); PyBullet's and Drake's
#: packages are imported only when their rows are made.
ENGINES: dict[str, tuple[Callable[[], Sequence[str]], Callable]] = {
    "MuJoCo": (_primitives("mujoco.scene"), mujoco_distances),
    "PyBullet": (_primitives("pybullet.backend"), pybullet_distances),
    "Drake": (_primitives("drake.scene"), drake_distances),
}
#: The Python package each engine's rows need.
ENGINE_PACKAGES = {"MuJoCo": "mujoco", "PyBullet": "pybullet", "Drake": "pydrake"}


def build_path(s: Surface, primitives: Sequence[str]) -> str | None:
    """How an engine with ``primitives`` builds ``s``: "primitive", "pieces", or None (the kind
    gives no convex pieces: no engine builds it)."""
    if s.kind in primitives:
        return "primitive"
    try:
        return "pieces" if checked_pieces(s) is not None else None
    except GeometryError:
        return None


def examples() -> list[tuple[str, Surface | None]]:
    """(kind, its example or None when the kind gives none) of every registered surface kind."""
    out = []
    for kind in SURFACES.names():
        try:
            out.append((kind, SURFACES.load(kind).example()))
        except NotImplementedError:
            out.append((kind, None))
    return out


def surface_rows(
    n: int = 100,
    seed: int = 0,
    scenario_surfaces: Sequence[Surface] = (),
    engines: Sequence[str] = tuple(ENGINES),
) -> list[tuple[str, str, float, float | None]]:
    """(check, quantity, value, tolerance or None) for every registered kind's example and
    every surface of ``scenario_surfaces``, on every engine of ``engines``. A kind no engine
    can build (no convex pieces, no primitive) or without an example is a reported row."""
    cases: list[tuple[str, Surface | None]] = [(f"'{k}'", s) for k, s in examples()]
    cases += [(f"'{s.kind}' (scenario: {s.name})", s) for s in scenario_surfaces]
    rows: list[tuple[str, str, float, float | None]] = []
    for engine in engines:
        primitives, fn = ENGINES[engine]
        for label, s in cases:
            check = f"{engine} surface {label}"
            if s is None:
                rows.append((check, "not checked: the kind gives no example()", math.nan, None))
                continue
            path = build_path(s, primitives())
            if path is None:
                rows.append((check, "not built: gives no convex pieces", math.nan, None))
                continue
            probes = probe_points(s, n, seed)
            pose, dist = fn(s, [p for p, _, _ in probes])
            err = [abs(g - (d - PROBE_RADIUS)) for g, (_, d, _) in zip(dist, probes, strict=True)]
            face = [e for e, (_, _, smooth) in zip(err, probes, strict=True) if smooth]
            edge = [e for e, (_, _, smooth) in zip(err, probes, strict=True) if not smooth]
            if path == "pieces" and engine == "MuJoCo":
                rows.append((check, "vertices (max abs, m)", pose, TOL_VERTICES))
            else:
                rows.append((check, f"pose (max abs){' [pieces]' if path == 'pieces' else ''}",
                             pose, TOL_POSE))  # fmt: skip
            tol = TOL_DISTANCE[engine, path] + type(s).geometry_tolerance
            if face:
                rows.append((check, f"distance, {len(face)} face points (m)", max(face), tol))
            if edge:
                rows.append((check, f"distance, {len(edge)} edge points (m)", max(edge), None))
    return rows
