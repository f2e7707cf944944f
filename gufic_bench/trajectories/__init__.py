"""Desired TCP trajectories (a registry: entry-point group ``gufic_bench.trajectories``) and
the reader of a task's ``[trajectory]`` table."""

from __future__ import annotations

from gufic_bench.base.registry import TRAJECTORIES
from gufic_bench.base.schema import Reader, words
from gufic_bench.trajectories.base import DesiredState, Trajectory

__all__ = ["DesiredState", "Trajectory", "read_trajectory"]


def read_trajectory(r: Reader) -> Trajectory:
    """The trajectory of kind ``kind`` read from table ``r``; unknown keys are refused."""
    kinds = TRAJECTORIES.names()
    kind = r.string("kind")
    if kind not in kinds:
        raise r.fail("kind", f"one of {words(kinds)} (registered trajectory kinds)", kind)
    traj = TRAJECTORIES.load(kind).read(r)
    r.done()
    return traj
