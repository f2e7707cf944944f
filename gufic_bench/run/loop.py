"""The stepped control loop, written once, over N >= 1 worlds: a serial run is the one-world
case (:class:`OneWorld`, a :class:`~gufic_bench.seam.backend.Backend`), a lockstep batch the
N-world one (:class:`BatchWorlds`, a :class:`~gufic_bench.seam.batch.Worlds`).

Each step of each running world goes through the stages of :mod:`gufic_bench.run.stages`: the
sensor (:func:`~gufic_bench.run.stages.sensed`), the law with its torque checks and the record
(:func:`~gufic_bench.run.stages.control`), then the engine steps every running world at once and
each new state is checked against the safe set (:func:`~gufic_bench.run.stages.outside_safe_set`).
A world that fails or reaches its last step stops; the others go on. The compiled loops run the
same stages compiled (:mod:`gufic_bench.run.fused`, :func:`gufic_bench.run.lockstep.run_lockstep`).
"""

from __future__ import annotations

import gc
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager

import numpy as np

from gufic_bench.base.errors import EngineFailure
from gufic_bench.run.stages import World, control, outside_safe_set, sensed
from gufic_bench.seam.snapshot import RobotState

#: Steps between calls of a run's progress callback.
PROGRESS_EVERY = 500

#: What an engine's step says of the worlds it stepped: the new states (world -> snapshot) and
#: the worlds it could not advance (world -> (the time it failed at, why)).
Stepped = tuple[dict[int, RobotState], dict[int, tuple[float, str]]]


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
    engine: OneWorld | BatchWorlds,
    ws: Sequence[World],
    states: list[RobotState],
    progress: Callable[[float], None] | None = None,
) -> list[int]:
    """Step worlds ``ws`` (their controllers reset at ``states``) until each ends or fails;
    returns the steps recorded per world. A failure sets the world's status and reason.
    ``progress``, if given, is called with the fraction done every :data:`PROGRESS_EVERY` steps."""
    n = len(ws)
    lengths = [w.spec.scenario.steps for w in ws]
    longest = max(lengths)
    shape = ws[0].q0.shape
    taus = np.zeros((n, *shape))
    steps = [0] * n
    active = list(range(n))
    k = 0
    while active:
        if progress is not None and k % PROGRESS_EVERY == 0:
            progress(k / longest)
        stopped = []
        for i in active:
            w = ws[i]
            why, recorded = control(w, sensed(w, states[i]), k, shape, taus[i])
            if recorded:
                steps[i] = k + 1
            if why:
                w.status, w.reason = "failed", why
                stopped.append(i)
        if stopped:  # these worlds end here: no engine steps a torque it cannot take
            for i in stopped:
                ws[i].rec.close_chunk(steps[i])
            active = [i for i in active if i not in stopped]
            if not active:
                break
        new, broken = engine.step(taus, active, states)
        still = []
        for i in active:
            w = ws[i]
            steps[i] = k + 1
            if i in broken:
                t, why = broken[i]
                w.status, w.reason = "failed", f"engine failed at t={t:.3f} s: {why}"
                continue
            s = states[i] = new[i]
            why = outside_safe_set(s, w.limits)
            if why:
                w.status, w.reason = "failed", why
            elif k + 1 < lengths[i]:
                still.append(i)
        for i in set(active) - set(still):
            ws[i].rec.close_chunk(k + 1)
        active = still
        k += 1
    return steps
