"""A sphere of ``radius`` (m) about its centre (an orientation may be given; it changes nothing)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gufic_bench.base.schema import Reader
from gufic_bench.maths.se3 import rotation_zyx_deg
from gufic_bench.surfaces.base import Surface


@dataclass(frozen=True, eq=False)
class Sphere(Surface):
    kind = "sphere"

    radius: float = 0.0

    @classmethod
    def read(cls, r: Reader, name, center, R) -> Sphere:
        return cls(name, center, R, radius=r.number("radius", positive=True))

    @classmethod
    def example(cls) -> Sphere:
        return cls("surface", (0.45, 0.0, -0.05), rotation_zyx_deg(25.0, 15.0, -10.0), 0.25)

    def local_signed_distance(self, x: np.ndarray) -> np.ndarray:
        return np.linalg.norm(x, axis=1) - self.radius
