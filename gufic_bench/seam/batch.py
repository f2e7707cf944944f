"""The optional batched seam: N worlds of one scene stepped per call (docs/design.md, "Lockstep").

A backend that can step many copies of one scene at once — the same robot, surfaces, contact
model and dt; different start poses and torques — offers :meth:`Worlds.open` through
:meth:`gufic_bench.seam.backend.Backend.open_worlds`. Its snapshots are :class:`BatchState`: every
field of :class:`~gufic_bench.seam.backend.RobotState` with a leading batch axis and the same
definition, world by world. Backends without it run one world per process, as always.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import NamedTuple

import numpy as np

from gufic_bench.seam.snapshot import RobotState


class BatchState(NamedTuple):
    """The snapshots of N worlds: each array has a leading axis of N (fresh arrays every step,
    owned by the snapshot, so views of a world stay valid). The one layout of a snapshot's
    arrays: the lockstep adapters return it, and the fused loop's engine kernel writes into one
    with a world axis of one (a named tuple, so compiled code reads its fields by name)."""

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
        fields = {name: getattr(self, name)[i] for name in self._fields}
        fields["t"], fields["in_contact"] = float(fields["t"]), bool(fields["in_contact"])
        return RobotState(**fields)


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
