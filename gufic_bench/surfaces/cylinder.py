"""A finite solid cylinder: ``radius`` and ``half_length`` (m), its axis along its own z axis
(turn it with the orientation keys, e.g. ``rotation_zyx_deg = [0, 90, 0]`` for an axis along
the world x axis)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gufic_bench.base.schema import Reader
from gufic_bench.maths.se3 import rotation_zyx_deg
from gufic_bench.surfaces.base import Surface


@dataclass(frozen=True, eq=False)
class Cylinder(Surface):
    kind = "cylinder"

    radius: float = 0.0
    half_length: float = 0.0

    @classmethod
    def read(cls, r: Reader, name, center, R) -> Cylinder:
        return cls(
            name, center, R, radius=r.number("radius", positive=True),
            half_length=r.number("half_length", positive=True),
        )  # fmt: skip

    @classmethod
    def example(cls) -> Cylinder:
        return cls("surface", (0.5, 0.0, 0.1), rotation_zyx_deg(25.0, 75.0, -10.0), 0.1, 0.2)

    def local_signed_distance(self, x: np.ndarray) -> np.ndarray:
        """min(max(d), 0) + ‖max(d, 0)‖ with d = (‖x_xy‖ − r, |z| − h)."""
        d = np.stack(
            (np.hypot(x[:, 0], x[:, 1]) - self.radius, np.abs(x[:, 2]) - self.half_length), axis=1
        )
        return np.minimum(d.max(axis=1), 0.0) + np.linalg.norm(np.maximum(d, 0.0), axis=1)
