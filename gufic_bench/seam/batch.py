"""The optional batched seam: N worlds of one scene stepped per call (docs/design.md, "Lockstep").

A backend that can step many copies of one scene at once — the same robot, surfaces, contact
model and dt; different start poses and torques — offers :meth:`Worlds.open` through
:meth:`gufic_bench.seam.backend.Backend.open_worlds`. Its snapshots are :class:`BatchState`: every
field of :class:`~gufic_bench.seam.backend.RobotState` with a leading batch axis and the same
definition, world by world. Backends without it run one world per process, as always.
"""

from __future__ import annotations

import dataclasses
from abc import ABC, abstractmethod
from collections import namedtuple

import numpy as np

from gufic_bench.seam.snapshot import RobotState

#: The fields of :class:`~gufic_bench.seam.snapshot.RobotState` a batch does not carry: the
#: Coriolis terms, which only a serial run that asks for them computes
#: (:meth:`gufic_bench.seam.backend.Backend.enable_coriolis`); runs whose law needs them run alone.
SERIAL_ONLY = ("C", "J_b_dot")
#: A batch snapshot's fields: RobotState's, in its order, but :data:`SERIAL_ONLY`.
BATCH_FIELDS = tuple(f.name for f in dataclasses.fields(RobotState) if f.name not in SERIAL_ONLY)


class BatchState(namedtuple("BatchArrays", BATCH_FIELDS)):
    """The snapshots of N worlds: each field of :class:`RobotState` (:data:`BATCH_FIELDS`) as an
    array with a leading axis of N (fresh arrays every step, owned by the snapshot, so views of
    a world stay valid). The one layout of a snapshot's arrays, derived from RobotState's fields:
    the lockstep adapters return it, and the fused loop's engine kernel writes into one with a
    world axis of one (a named tuple, so compiled code builds and reads it by name)."""

    __slots__ = ()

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
