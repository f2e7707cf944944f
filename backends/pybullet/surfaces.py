"""PyBullet's surfaces: the static bodies of a scene's surfaces, Bullet's own primitives for
box, sphere and cylinder and a convex hull per convex piece for any other kind
(gufic_bench.surfaces.geometry). The backend keeps the bodies in ``PybulletBackend.env`` with
their names in ``env_names`` and gives them the neutral friction values."""

from __future__ import annotations

from gufic_bench.maths.se3 import quat_wxyz
from gufic_bench.surfaces import Surface
from gufic_bench.surfaces.geometry import checked_pieces, piece_names

from .bullet import BulletClient, pybullet


def _box(c: BulletClient, s: Surface) -> int:
    return c.createCollisionShape(pybullet.GEOM_BOX, halfExtents=list(s.half_size))  # type: ignore[attr-defined]


def _sphere(c: BulletClient, s: Surface) -> int:
    return c.createCollisionShape(pybullet.GEOM_SPHERE, radius=s.radius)  # type: ignore[attr-defined]


def _cylinder(c: BulletClient, s: Surface) -> int:
    return c.createCollisionShape(
        pybullet.GEOM_CYLINDER,
        radius=s.radius,
        height=2.0 * s.half_length,  # type: ignore[attr-defined]
    )


#: Surface kind -> the collision shape builder of Bullet's own primitive (the fast path); any
#: other kind is built from its convex pieces (:func:`add_surface`).
SURFACE_BUILDERS = {"box": _box, "sphere": _sphere, "cylinder": _cylinder}


def add_surface(c: BulletClient, s: Surface) -> list[tuple[int, str]]:
    """The static bodies of surface ``s`` at its pose (Bullet quaternions are (x, y, z, w)),
    with their names: one body of Bullet's primitive for the kinds of :data:`SURFACE_BUILDERS`,
    else one convex hull body per convex piece, named
    :func:`~gufic_bench.surfaces.geometry.piece_names`. A hull's collision margin is set to 0:
    Bullet's default (1 mm) inflates a hull by that much (measured: every distance 1.000 mm
    short), while its primitives keep their margin inside the shape."""
    w, x, y, z = quat_wxyz(s.R)
    pose = {"basePosition": list(s.center), "baseOrientation": [x, y, z, w]}
    if s.kind in SURFACE_BUILDERS:
        return [(c.createMultiBody(0.0, SURFACE_BUILDERS[s.kind](c, s), **pose), s.name)]
    pieces = checked_pieces(s)
    if pieces is None:
        raise ValueError(f"surface kind '{s.kind}' gives no convex pieces for PyBullet to build")
    out = []
    for piece, name in zip(pieces, piece_names(s.name, len(pieces)), strict=True):
        shape = c.createCollisionShape(pybullet.GEOM_MESH, vertices=piece.tolist())
        body = c.createMultiBody(0.0, shape, **pose)
        c.changeDynamics(body, -1, collisionMargin=0.0)
        out.append((body, name))
    return out
