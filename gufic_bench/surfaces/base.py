"""What every surface kind shares: a pose in the world and a signed distance.

A surface is static environment geometry the tool presses on. Its pose g_s = (p_s, R_s) maps the
surface's own frame into the world frame (the orientation convention of every file: see
:func:`read_pose`). A kind is a module registered under the entry-point group
``gufic_bench.surfaces`` (the built-ins live under ``gufic_bench/surfaces/``); it says which size
keys it reads, its signed distance in its own frame, and the same solid in the form every engine
builds, convex pieces (:meth:`Surface.convex_pieces`, :mod:`gufic_bench.surfaces.geometry`).
Engines build a kind from a primitive of their own (box, sphere, cylinder) or from its convex
pieces, and refuse a kind that gives neither before anything runs (``Backend.check_scene``).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from gufic_bench.base.errors import ScenarioError
from gufic_bench.base.schema import Reader
from gufic_bench.maths.lie import SE3
from gufic_bench.maths.se3 import rotation_zyx_deg

#: Keys that older scenario files used for a surface's orientation, with the migration text.
_LEGACY_ORIENTATION = {
    "roll_deg": "rotation_zyx_deg = [yaw, pitch, roll]",
    "pitch_deg": "rotation_zyx_deg = [yaw, pitch, roll]",
}


def read_pose(r: Reader) -> tuple[tuple[float, float, float], np.ndarray]:
    """(position, rotation matrix) of a table: ``center`` (m, world frame) and the orientation,
    either ``rotation_zyx_deg = [z, y, x]`` (R = R_z·R_y·R_x, degrees) or ``R`` (a rotation
    matrix, rows), or for a box in older files ``yaw_deg`` (about the world z axis). None of
    them: no rotation."""
    center = r.vector("center", 3)
    given = [k for k in ("rotation_zyx_deg", "R", "yaw_deg") if r.has(k)]
    for k, how in _LEGACY_ORIENTATION.items():
        if r.has(k):
            raise r.fail(k, f"an orientation written as {how} (degrees)")
    if len(given) > 1:
        raise r.fail(given[1], f"one orientation key, not both {given[0]} and {given[1]}")
    if not given:
        R = np.eye(3)
    elif given[0] == "R":
        R = r.rotation("R")
    elif given[0] == "yaw_deg":
        R = rotation_zyx_deg(r.number("yaw_deg", lo=-360.0, hi=360.0), 0.0, 0.0)
    else:
        z, y, x = r.vector("rotation_zyx_deg", 3)
        R = rotation_zyx_deg(z, y, x)
    return center, R  # type: ignore[return-value]


@dataclass(frozen=True, eq=False)
class Surface(ABC):
    """A surface of kind :attr:`kind` at pose (``center``, ``R``) in the world.

    Subclasses add their size fields and implement the two methods below.
    """

    kind: ClassVar[str]
    #: How far (m) the convex pieces may lie from the zero level set of the signed distance: 0
    #: for a kind whose pieces are its solid exactly (polytopes), the tessellation error for one
    #: that approximates a curved solid. The contract tests and the equivalence report allow it.
    geometry_tolerance: ClassVar[float] = 0.0

    name: str
    center: tuple[float, float, float]
    R: np.ndarray

    @classmethod
    @abstractmethod
    def read(
        cls, r: Reader, name: str, center: tuple[float, float, float], R: np.ndarray
    ) -> Surface:
        """Read this kind's size keys from ``r`` (the pose is already read)."""

    @abstractmethod
    def local_signed_distance(self, x: np.ndarray) -> np.ndarray:
        """Signed distance (m; negative inside) of points ``x`` (n, 3) given in the surface frame."""

    def convex_pieces(self) -> tuple[np.ndarray, ...] | None:
        """The solid as a union of convex polytopes, for engines to build: each piece the
        vertices (n, 3) of its convex hull, in the surface's own frame (the frame of
        :meth:`local_signed_distance`). A non-convex solid is several pieces (an engine
        collides each piece by its convex hull). None: the kind gives no geometry, and runs
        only on engines with a primitive of their own for it. Pieces may overlap."""
        return None

    @classmethod
    def example(cls) -> Surface:
        """A representative instance (turned about a skew axis), for the contract tests every
        registered kind runs (tests/test_surfaces.py, the equivalence report). Kinds should
        override it."""
        raise NotImplementedError(f"surface kind '{cls.kind}' gives no example()")

    # --- derived -------------------------------------------------------------------------------

    def to_local(self, x: np.ndarray) -> np.ndarray:
        """World points (n, 3) in the surface frame: g_s⁻¹x."""
        return SE3(self.R, np.asarray(self.center)).inverse().apply(np.atleast_2d(x))

    def signed_distance(self, x: np.ndarray) -> np.ndarray:
        """Signed distance (m) of world points ``x`` (n, 3) to the surface (negative inside)."""
        return self.local_signed_distance(self.to_local(x))

    def outward_normal(self, x: np.ndarray, h: float = 1e-6) -> np.ndarray:
        """The unit outward normal at the surface point nearest to world point ``x`` (the
        gradient of the signed distance, by central differences)."""
        x = np.asarray(x, dtype=float)
        g = np.array(
            [
                (self.signed_distance(x + h * e)[0] - self.signed_distance(x - h * e)[0]) / (2 * h)
                for e in np.eye(3)
            ]
        )
        return g / np.linalg.norm(g)

    def closest_point(self, x: np.ndarray) -> np.ndarray:
        """The surface point nearest to world point ``x`` (outside, away from edges)."""
        x = np.asarray(x, dtype=float)
        return x - self.signed_distance(x)[0] * self.outward_normal(x)

    def record(self) -> dict:
        """Plain data for result manifests."""
        out: dict = {"kind": self.kind, "name": self.name, "center": list(self.center),
                     "R": self.R.tolist()}  # fmt: skip
        for k, v in self.__dict__.items():
            if k not in out and k != "R":
                out[k] = list(v) if isinstance(v, tuple) else v
        return out


#: Names of the environment every scene has (each engine names its ground plane so).
RESERVED_NAMES = ("floor",)


def unique_names(file: str, surfaces: list[Surface]) -> None:
    """Surfaces of one scene need distinct names, none of them the floor's (engines name their
    geometry after them)."""
    seen: set[str] = set()
    for i, s in enumerate(surfaces):
        key = f"surface[{i}].name" if len(surfaces) > 1 else "surface.name"
        if s.name in RESERVED_NAMES:
            raise ScenarioError(file, key, "a name other than 'floor' (the ground plane of every "
                                "scene)", s.name)  # fmt: skip
        if s.name in seen:
            raise ScenarioError(file, key, "a name no other surface has", s.name)
        seen.add(s.name)
