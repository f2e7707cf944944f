"""The optional batched seam: N worlds of one scene stepped per call (docs/design.md, "Lockstep").

A backend that can step many copies of one scene at once — the same robot, surfaces, contact
model and dt; different start poses and torques — offers :meth:`Worlds.open` through
:meth:`gufic_bench.seam.backend.Backend.open_worlds`. Its snapshots are :class:`BatchState`: every
field of :class:`~gufic_bench.seam.backend.RobotState` with a leading batch axis and the same
definition, world by world. Backends without it run one world per process, as always.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass

import numpy as np

from gufic_bench.seam.snapshot import RobotState


@dataclass(frozen=True, slots=True)
class BatchState:
    """The snapshots of N worlds: each array has a leading axis of N (fresh arrays every step,
    owned by the snapshot, so views of a world stay valid)."""

    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    p: np.ndarray
    R: np.ndarray
    J_b: np.ndarray
    M: np.ndarray
    bias: np.ndarray
    wrench: np.ndarray
    in_contact: np.ndarray
    contact_wrench: np.ndarray
    passive_torque: np.ndarray
    contact: np.ndarray

    def world(self, i: int) -> RobotState:
        """World ``i``'s snapshot (views of the batch's arrays)."""
        return RobotState(
            float(self.t[i]), self.q[i], self.qd[i], self.p[i], self.R[i], self.J_b[i],
            self.M[i], self.bias[i], self.wrench[i], bool(self.in_contact[i]),
            self.contact_wrench[i], None, None, self.passive_torque[i], self.contact[i],
        )  # fmt: skip


class Worlds(ABC):
    """N worlds of one scene, stepped together; a context manager (``close`` on exit)."""

    #: Number of worlds.
    n: int

    @abstractmethod
    def reset(self, q0: np.ndarray) -> BatchState:
        """World i at rest at ``q0[i]`` (an (N, nq) array), time 0."""

    @abstractmethod
    def step(self, tau: np.ndarray, active: np.ndarray) -> BatchState:
        """Apply ``tau[i]`` for one dt in each world whose index is in ``active`` (the others
        stand still and keep their last snapshot rows)."""

    @staticmethod
    @abstractmethod
    def versions() -> dict[str, str]:
        """Engine versions, as the backend's."""

    def engine_log(self) -> list[str]:
        """What the engine reported while the worlds ran (recorded with each world's run, as
        Backend.engine_log). Default: none."""
        return []

    def failures(self) -> dict[int, str]:
        """The worlds the last :meth:`step` could not advance as asked (world -> why, e.g. the
        engine reset it): they end there as failed runs, the others go on. Default: none."""
        return {}

    def close(self) -> None:  # noqa: B027 - optional hook
        """Release engine resources."""

    def __enter__(self) -> Worlds:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
