"""A box: ``half_size`` (m) along its own x, y and z axes, any orientation."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gufic_bench.base.schema import Reader
from gufic_bench.maths.se3 import rotation_zyx_deg
from gufic_bench.surfaces.base import Surface
from gufic_bench.surfaces.geometry import box_vertices


@dataclass(frozen=True, eq=False)
class Box(Surface):
    kind = "box"

    half_size: tuple[float, float, float] = (0.0, 0.0, 0.0)

    @classmethod
    def read(cls, r: Reader, name, center, R) -> Box:
        return cls(name, center, R, half_size=r.vector("half_size", 3, positive=True))  # type: ignore[arg-type]

    @classmethod
    def example(cls) -> Box:
        return cls(
            "surface", (0.5, 0.05, 0.1), rotation_zyx_deg(25.0, 15.0, -10.0), (0.2, 0.15, 0.03)
        )

    def convex_pieces(self) -> tuple[np.ndarray, ...]:
        """One piece, the 8 corners (engines with a box primitive use that instead)."""
        return (box_vertices(self.half_size),)

    def local_signed_distance(self, x: np.ndarray) -> np.ndarray:
        """‖max(q, 0)‖ + min(max_i q_i, 0) with q = |x| − h."""
        q = np.abs(x) - np.asarray(self.half_size)
        return np.linalg.norm(np.maximum(q, 0.0), axis=1) + np.minimum(q.max(axis=1), 0.0)
