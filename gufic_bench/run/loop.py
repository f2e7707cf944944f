"""The control loop, written once, over N >= 1 worlds: a serial run is the one-world case, a
lockstep batch the N-world one.

:func:`step_worlds` is the loop: every step, each running world's control stage (the sensor,
the law with its torque checks, the record), then the engine steps every running world at once
and each new state is checked against the safe set. A world that fails or reaches its last step
stops, its record closed and its status and reason set here; the others go on. What a step does
comes from a :class:`Stages` object, in two forms:

* :class:`PerWorld`: each world's controller called in turn through the stages of
  :mod:`gufic_bench.run.stages` (:func:`~gufic_bench.run.stages.sensed`,
  :func:`~gufic_bench.run.stages.control`, :func:`~gufic_bench.run.stages.outside_safe_set`),
  on a serial backend (:class:`OneWorld`) or lockstep worlds (:class:`BatchWorlds`);
* the lockstep runner's compiled batch (:class:`gufic_bench.run.lockstep.BatchLaw`): the same
  stages compiled, every world's law in one call.

The fused loop (:mod:`gufic_bench.run.fused`) is the one-world loop compiled whole.
"""

from __future__ import annotations

import gc
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from typing import Protocol

import numpy as np

from gufic_bench.base.errors import EngineFailure
from gufic_bench.run.stages import World, control, outside_safe_set, sensed
from gufic_bench.seam.snapshot import RobotState

#: Steps between calls of a run's progress callback.
PROGRESS_EVERY = 500

#: What an engine's step says of the worlds it stepped: the new states (world -> snapshot) and
#: the worlds it could not advance (world -> (the time it failed at, why)).
Stepped = tuple[dict[int, RobotState], dict[int, tuple[float, str]]]


class Stages(Protocol):
    """What one step of the loop does to the running worlds ``active`` (indices into the loop's
    worlds)."""

    def control(self, k: int, active: Sequence[int]) -> dict[int, tuple[str, bool]]:
        """Step ``k``'s sensor, law and record of each world in ``active``, and the torque each
        hands the engine; the worlds that stop here instead (their controller raised or returned
        a torque no engine may step): world -> (why, whether step ``k`` was recorded)."""

    def advance(self, active: Sequence[int]) -> dict[int, str]:
        """The engine step of the worlds in ``active`` with their torques, and the safe-set check
        of each new state; the worlds that end failed: world -> why."""


class OneWorld:
    """A serial backend as the engine of one world (world 0)."""

    def __init__(self, backend, dt: float) -> None:
        self.backend, self.dt = backend, dt

    def step(self, taus: np.ndarray, active: Sequence[int], states: list[RobotState]) -> Stepped:
        try:
            return {0: self.backend.step(taus[0])}, {}
        except EngineFailure as exc:  # the run ends here, at the time the step would reach
            return {}, {0: (states[0].t + self.dt, str(exc))}


class BatchWorlds:
    """N lockstep worlds (:class:`gufic_bench.seam.batch.Worlds`) as the loop's engine."""

    def __init__(self, worlds) -> None:
        self.worlds = worlds

    def step(self, taus: np.ndarray, active: Sequence[int], states: list[RobotState]) -> Stepped:
        st = self.worlds.step(taus, np.array(active))
        new = {i: st.world(i) for i in active}
        broken = self.worlds.failures()
        return new, {i: (new[i].t, why) for i, why in broken.items() if i in new}


class PerWorld:
    """The stages of a step world by world: each controller called on its own snapshot
    (:func:`~gufic_bench.run.stages.control`), the engine (:class:`OneWorld` or
    :class:`BatchWorlds`) stepping them together, each new state checked on its own."""

    def __init__(self, engine: OneWorld | BatchWorlds, ws: Sequence[World],
                 states: list[RobotState]) -> None:  # fmt: skip
        self.engine, self.ws, self.states = engine, ws, states
        self.shape = ws[0].q0.shape
        self.taus = np.zeros((len(ws), *self.shape))

    def control(self, k: int, active: Sequence[int]) -> dict[int, tuple[str, bool]]:
        stopped = {}
        for i in active:
            w = self.ws[i]
            why, recorded = control(w, sensed(w, self.states[i]), k, self.shape, self.taus[i])
            if why:
                stopped[i] = (why, recorded)
        return stopped

    def advance(self, active: Sequence[int]) -> dict[int, str]:
        new, broken = self.engine.step(self.taus, active, self.states)
        ended = {}
        for i in active:
            if i in broken:
                t, why = broken[i]
                ended[i] = f"engine failed at t={t:.3f} s: {why}"
                continue
            s = self.states[i] = new[i]
            why = outside_safe_set(s, self.ws[i].limits)
            if why:
                ended[i] = why
        return ended


@contextmanager
def collector_paused() -> Iterator[None]:
    """The cyclic garbage collector off while a loop runs. The loop creates no reference
    cycles: the collector would only walk the growing logs (about 1.5% of a PyBullet step)."""
    was_enabled = gc.isenabled()
    gc.disable()
    try:
        yield
    finally:
        if was_enabled:
            gc.enable()


def step_worlds(
    stages: Stages,
    ws: Sequence[World],
    progress: Callable[[float], None] | None = None,
) -> list[int]:
    """Step worlds ``ws`` (their controllers reset) through ``stages`` until each ends or fails;
    returns the steps recorded per world. A failure sets the world's status and reason; a world
    that stops has its record closed at its last step. ``progress``, if given, is called with
    the fraction done every :data:`PROGRESS_EVERY` steps."""
    lengths = [w.spec.scenario.steps for w in ws]
    longest = max(lengths)
    steps = [0] * len(ws)
    active = list(range(len(ws)))
    k = 0
    while active:
        if progress is not None and k % PROGRESS_EVERY == 0:
            progress(k / longest)
        stopped = stages.control(k, active)
        if stopped:  # these worlds end here: no engine steps a torque it cannot take
            for i, (why, recorded) in stopped.items():
                if recorded:
                    steps[i] = k + 1
                ws[i].status, ws[i].reason = "failed", why
                ws[i].rec.close_chunk(steps[i])
            active = [i for i in active if i not in stopped]
            if not active:
                break
        ended = stages.advance(active)
        still = []
        for i in active:
            steps[i] = k + 1
            if i in ended:
                ws[i].status, ws[i].reason = "failed", ended[i]
            elif k + 1 < lengths[i]:
                still.append(i)
                continue
            ws[i].rec.close_chunk(k + 1)
        active = still
        k += 1
    return steps
