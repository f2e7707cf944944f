"""The engine-neutral geometry of a surface kind: its solid as a union of convex pieces.

A kind gives its shape twice: once as the signed distance the core reads
(:meth:`~gufic_bench.surfaces.base.Surface.local_signed_distance`), once as
:meth:`~gufic_bench.surfaces.base.Surface.convex_pieces`, the vertices of convex polytopes in
the surface's own frame whose union is the same solid. Convex pieces are the form every engine
builds: MuJoCo collides a mesh by its convex hull (so a non-convex solid must come as several
pieces), Bullet builds a convex hull shape from vertices, Drake a ``Convex`` from points. Each
engine adapter builds a kind from its pieces unless it has a primitive of its own for that
kind (box, sphere and cylinder: the fast path), and names the geometry of a surface of ``n``
pieces :func:`piece_names` so that whatever lists an engine's environment geometry can tell
which surface a piece belongs to (:func:`surface_of`).

This module checks a kind's pieces before anything runs (:func:`checked_pieces`) and holds
both forms against each other (:func:`inside_pieces`, used by the contract tests).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from gufic_bench.surfaces.base import Surface

#: A piece thinner than this in volume (m³) is degenerate (coplanar or collinear vertices).
MIN_VOLUME = 1e-12
#: Separates a surface's name from a piece's index in engine geometry names.
PIECE_SEPARATOR = "/"


class GeometryError(ValueError):
    """A kind's convex pieces are not a usable solid (the message says why)."""


def box_vertices(
    half_size: Sequence[float], center: Sequence[float] = (0.0, 0.0, 0.0)
) -> np.ndarray:
    """The 8 corners (8, 3) of the box of ``half_size`` about ``center``, axes of the frame."""
    signs = np.array([[i, j, k] for i in (-1, 1) for j in (-1, 1) for k in (-1, 1)], dtype=float)
    return np.asarray(center, dtype=float) + signs * np.asarray(half_size, dtype=float)


def prism_vertices(polygon: Sequence[Sequence[float]], half_width: float) -> np.ndarray:
    """The vertices (2n, 3) of a prism: the convex polygon ``polygon`` (n points (x, z) in the
    x-z plane) swept from y = −half_width to y = +half_width (a ramp or wedge)."""
    xz = np.asarray(polygon, dtype=float)
    out = [(x, s * half_width, z) for s in (-1.0, 1.0) for x, z in xz]
    return np.array(out)


def _hull(piece: np.ndarray):
    from scipy.spatial import ConvexHull, QhullError

    try:
        return ConvexHull(piece)
    except (QhullError, ValueError) as exc:
        raise GeometryError(f"its vertices span no volume ({str(exc).splitlines()[0]})") from None


def checked_pieces(surface: Surface) -> tuple[np.ndarray, ...] | None:
    """The kind's convex pieces as float arrays (n, 3), each at least 4 finite vertices
    spanning a volume; None when the kind gives none. :class:`GeometryError` otherwise."""
    raw = surface.convex_pieces()
    if raw is None:
        return None
    pieces = tuple(np.array(p, dtype=float) for p in raw)
    if not pieces:
        raise GeometryError("convex_pieces() gave no piece")
    for i, p in enumerate(pieces):
        if p.ndim != 2 or p.shape[1] != 3 or p.shape[0] < 4:
            raise GeometryError(
                f"piece {i}: expected an (n, 3) array of n >= 4 vertices, got shape {p.shape}"
            )
        if not np.all(np.isfinite(p)):
            raise GeometryError(f"piece {i}: vertices must be finite")
        try:
            volume = _hull(p).volume
        except GeometryError as exc:
            raise GeometryError(f"piece {i}: {exc}") from None
        if volume < MIN_VOLUME:
            raise GeometryError(f"piece {i}: its vertices span no volume ({volume:.3g} m³)")
    return pieces


def inside_pieces(pieces: Sequence[np.ndarray], x: np.ndarray) -> np.ndarray:
    """Per point of ``x`` (n, 3, surface frame): the largest signed distance to the face planes
    of the piece it is deepest in, min over pieces of max over faces of (n·x + d). Negative
    inside the union, positive outside; exact as a distance in the face regions of a piece,
    a lower bound elsewhere."""
    x = np.atleast_2d(np.asarray(x, dtype=float))
    best = np.full(len(x), np.inf)
    for p in pieces:
        eq = _hull(np.asarray(p, dtype=float)).equations  # rows (n, d), unit n outward
        best = np.minimum(best, (x @ eq[:, :3].T + eq[:, 3]).max(axis=1))
    return best


def world_vertices(surface: Surface, piece: np.ndarray) -> np.ndarray:
    """A piece's vertices in the world frame: R_s v + p_s."""
    return np.asarray(piece) @ np.asarray(surface.R).T + np.asarray(surface.center)


def piece_names(name: str, n: int) -> list[str]:
    """Engine geometry names of a surface of ``n`` pieces: the surface's own name for the first,
    then ``name/1``, ``name/2``, ... (a surface built from a primitive is one geometry, ``name``)."""
    return [name] + [f"{name}{PIECE_SEPARATOR}{k}" for k in range(1, n)]


def surface_of(geometry_name: str, surfaces: Sequence[str]) -> str | None:
    """The surface (of the names ``surfaces``) whose geometry ``geometry_name`` is, or None."""
    if geometry_name in surfaces:
        return geometry_name
    head, sep, tail = geometry_name.rpartition(PIECE_SEPARATOR)
    return head if sep and tail.isdigit() and head in surfaces else None
