"""The fused closed loop: many control steps in one compiled call (docs/design.md, "The fused
loop"; what it buys: docs/speed.md).

A run whose three parts each offer a compiled kernel runs its loop compiled, in calls of at most
:data:`STEPS_PER_CALL` steps:

* the **engine** (:meth:`gufic_bench.seam.backend.Backend.fused_engine`): a :class:`FusedEngine`,
  whose ``kernel(args, tau, cur, timing)`` applies ``tau[0]`` for one dt, advances, and writes
  the snapshot of the new state into the buffers ``cur`` (a
  :class:`~gufic_bench.seam.batch.BatchState` with a world axis of one, read by name), with exactly
  the arithmetic of the adapter's own :meth:`~gufic_bench.seam.backend.Backend.step`;
* the **law** (:meth:`gufic_bench.controllers.base.Controller.law_kernel` with the
  controller's :meth:`~gufic_bench.controllers.base.Controller.law_arrays`): the compiled step
  the lockstep runner loops over a batch, here over a batch of one world;
* the **trajectory** (:meth:`gufic_bench.trajectories.base.Trajectory.batch_kernel`).

The loop's body is the stepped loop's step (:func:`gufic_bench.run.loop.step_worlds`) with the F/T
filter (:func:`gufic_bench.maths.filters.zoh_batch`), the record (written straight into the run's
:class:`~gufic_bench.run.recorder.Recorder`) and the safe-set check (:func:`gufic_bench.seam.runfaults.
safe_set`) compiled beside them; the law's state and output rows of each step are kept, and
the declared channels are derived from them after each call by the controller's own
:meth:`~gufic_bench.controllers.base.Controller.batch_values`. Every value is computed by the
same compiled functions as in a step-by-step run or a lockstep batch, so the three agree bit
for bit (tests/test_fused.py, tests/test_lockstep.py).

The loop is a plain function, :func:`fused_steps`, whose stages call the names
``reference``, ``law`` and ``engine_step``; :func:`compiled_loop` compiles it with the run's three
kernels bound to those names (numba needs static calls) and caches it like every law, under a
name that carries a hash of the kernels' files, so a changed kernel compiles anew. Its record
stage ``record_step`` is generated from :data:`~gufic_bench.run.recorder.STEP_RECORD`;
``print(fused.loop_text())`` shows both. This module imports no engine and no controller: it is
handed their compiled functions.
"""

from __future__ import annotations

import hashlib
import inspect
import math
import os
import types
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from gufic_bench.maths import jit as _jit
from gufic_bench.maths.filters import zoh_batch
from gufic_bench.run.recorder import CHUNK, FIELD_SHAPES, STEP_RECORD
from gufic_bench.run.stages import diverged, reading_offset
from gufic_bench.seam import runfaults
from gufic_bench.seam.batch import BatchState
from gufic_bench.seam.runfaults import safe_set

#: Whether runs may go fused (``GUFIC_BENCH_FUSED=0`` in the environment: every run steps
#: through Backend.step, for comparison; bench measures both).
ENABLED = os.environ.get("GUFIC_BENCH_FUSED", "1") != "0"
#: Steps per compiled call: between calls the runner reports progress and Python sees signals
#: (Ctrl-C stops a run within one call, a few ms).
STEPS_PER_CALL = 500


@dataclass(frozen=True)
class FusedOutcome:
    """Steps recorded, the safe-set verdict of the last state (0: inside), the joint speed it
    found and its time, and the engine's share of the loop's wall time (s; NaN unless timed)."""

    steps: int
    verdict: int
    speed: float
    t: float
    engine_s: float


def _bound_per_run(*args) -> None:
    """A stage of :func:`fused_steps` that :func:`compiled_loop` binds for each run."""
    raise RuntimeError("fused_steps runs compiled, its stages bound by compiled_loop")


#: The stages :func:`fused_steps` calls, bound for each run by :func:`compiled_loop` (numba
#: calls them statically): the trajectory's kernel, the law's, the engine's, and the record
#: stage generated from :data:`~gufic_bench.run.recorder.STEP_RECORD`.
reference = law = engine_step = record_step = _bound_per_run


def fused_steps(k0, k1, E, cur, tau, P, S, O, targs, phi, gamma, Y, YD, noise, rec, hist, lo,
                hi, max_speed, timing, out):  # fmt: skip
    """Control steps ``k0`` to ``k1 - 1`` of one world, in the stages of the stepped loop
    (:func:`gufic_bench.run.loop.step_worlds`): reference, sensor, law, filter, record, engine
    step, safe set. ``cur`` is the engine's snapshot, a :class:`~gufic_bench.seam.batch.BatchState`
    of one world; ``rec`` the run's :class:`~gufic_bench.run.recorder.RecordBuffers`; ``out``
    receives (steps done, safe-set verdict, joint speed). Compiled by :func:`compiled_loop` with
    the run's three kernels bound to the names ``reference``, ``law`` and ``engine_step``."""
    hS, hO = hist
    ids = np.zeros(1, dtype=np.int64)
    Rd, pd = np.empty((1, 3, 3)), np.empty((1, 3))
    Vd, dVd = np.empty((1, 6)), np.empty((1, 6))
    f_m, fdot, u = np.empty((1, 6)), np.empty((1, 6)), np.empty((1, 6))
    noisy = noise.shape[0] > 0
    for k in range(k0, k1):
        # reference: g_d(t) and its twist and acceleration
        reference(targs, cur.t, ids, Rd, pd, Vd, dVd)
        # sensor: the law reads the filter's last output; the raw wrench (with the noise of an
        # ensemble member's sensor) goes into the filter after the law
        for i in range(6):
            f_m[0, i] = Y[0, i]
            fdot[0, i] = YD[0, i]
            u[0, i] = cur.wrench[0, i] + noise[k - k0, i] if noisy else cur.wrench[0, i]
        # law
        law(cur.t, cur.R, cur.p, cur.J_b, cur.qd, cur.M, cur.bias, Rd, pd, Vd, dVd, f_m, fdot, P,
            S, O, ids, tau)  # fmt: skip
        zoh_batch(phi, gamma, Y, YD, u, ids)
        # record
        j = k % CHUNK
        record_step(rec, k, cur, tau, pd, Rd, f_m, u)
        _row(hS, j, S)
        _row(hO, j, O)
        _mat(rec.J, j, cur.J_b)
        _mat(rec.M, j, cur.M)
        # engine step, then the safe set
        engine_step(E, tau, cur, timing)
        verdict, speed = safe_set(cur.q[0], cur.qd[0], lo, hi, max_speed)
        if verdict != 0:
            out[0], out[1], out[2] = k + 1, verdict, speed
            return
    out[0], out[1], out[2] = k1, 0, 0.0


#: The record stage's names of the step values of :data:`~gufic_bench.run.recorder.STEP_RECORD`.
_STEP_VALUES = {"tau": "tau", "pd": "pd", "Rd": "Rd", "f_m": "f_m", "wrench": "u"}


def _record_text() -> str:
    """The source of ``record_step(rec, k, cur, tau, pd, Rd, f_m, u)``: one line per field of
    STEP_RECORD (the record's one field list), scalars by element, vectors by row, matrices by
    matrix (numba reads a named tuple's fields by static name only, so the lines are
    generated)."""
    lines = ["def record_step(rec, k, cur, tau, pd, Rd, f_m, u):"]
    for name, (kind, source) in STEP_RECORD.items():
        src = _STEP_VALUES[source] if kind == "step" else f"cur.{source}"
        dims = len(FIELD_SHAPES.get(name, ()))
        if dims == 0:
            lines.append(f"    rec.{name}[k] = {src}[0]")
        else:
            lines.append(f"    {'_row' if dims == 1 else '_mat'}(rec.{name}, k, {src})")
    return "\n".join(lines) + "\n"


def loop_text() -> str:
    """The fused loop's source as it is compiled: :func:`fused_steps` and its record stage."""
    return inspect.getsource(fused_steps) + "\n\n" + _record_text()


@_jit.jit
def _row(dst: np.ndarray, k: int, src: np.ndarray) -> None:
    """dst[k] = src[0] for a vector row (an element loop: a slice assignment compiles numba's
    shape-checking error path, seconds on a first run)."""
    for i in range(src.shape[1]):
        dst[k, i] = src[0, i]


@_jit.jit
def _mat(dst: np.ndarray, k: int, src: np.ndarray) -> None:
    """dst[k] = src[0] for a matrix row (as :func:`_row`)."""
    for i in range(src.shape[1]):
        for j in range(src.shape[2]):
            dst[k, i, j] = src[0, i, j]


def _source_hash(fn) -> str:
    """The text of the file that defines compiled function ``fn`` (its cached code's source)."""
    py = getattr(fn, "py_func", fn)
    try:
        return hashlib.sha256(Path(inspect.getfile(py)).read_bytes()).hexdigest()
    except (OSError, TypeError):
        return f"{py.__module__}.{py.__qualname__}"


_LOOPS: dict[tuple, Any] = {}


def compiled_loop(engine_kernel, law_kernel, traj_kernel):
    """:func:`fused_steps` with these three kernels bound as its ``engine_step``, ``law`` and
    ``reference``, compiled (and cached on disk) at first use. Its cached name carries a hash of
    this file, the kernels' files and the record stage, so a changed kernel compiles anew."""
    key = (engine_kernel, law_kernel, traj_kernel)
    if key in _LOOPS:
        return _LOOPS[key]
    record = _record_text()
    parts = [record, *(_source_hash(f) for f in (*key, safe_set, zoh_batch, compiled_loop))]
    parts += [f"{getattr(f, 'py_func', f).__qualname__}" for f in key]
    tag = hashlib.sha256("\n".join(parts).encode()).hexdigest()[:12]
    g = dict(globals(), engine_step=engine_kernel, law=law_kernel, reference=traj_kernel)
    # laid in this file (numba names a cached function after its file, name and line)
    exec(compile(record, __file__, "exec"), g)
    g["record_step"] = _jit.jit(g["record_step"])
    name = f"fused_steps_{tag}"
    fn = types.FunctionType(fused_steps.__code__, g, name)
    fn.__qualname__ = name
    loop = _LOOPS[key] = _jit.jit(fn)
    return loop


def qualifies(ctrl) -> bool:
    """Whether a run of ``ctrl`` can run fused on an engine that offers a kernel: the laws run
    compiled, the controller has a compiled batch law, its trajectory a compiled kernel, and
    the law needs no Coriolis terms (which the batched snapshot does not carry)."""
    return _law_fuses(ctrl) and ctrl.trajectory.batch_kernel([ctrl.trajectory]) is not None


def _law_fuses(ctrl) -> bool:
    return ENABLED and _jit.COMPILED and type(ctrl).has_batch_law() and not ctrl.needs_coriolis


def run_fused(
    w, backend, reset_state, progress=None, timed: bool = False
) -> FusedOutcome | None:
    """Run world ``w`` (:class:`gufic_bench.run.stages.World`, its controller reset at the
    snapshot ``reset_state`` of ``backend``) to its end or until it leaves the safe set, fused
    (module docstring); None, with nothing run, when the run cannot go fused (:func:`qualifies`,
    and an engine that offers a kernel). A failure sets the world's status and reason, as the
    stepped loop does; the record is closed at the last step."""
    ctrl, rec = w.ctrl, w.rec
    traj = ctrl.trajectory.batch_kernel([ctrl.trajectory]) if _law_fuses(ctrl) else None
    engine = None if traj is None else backend.fused_engine()  # taken only for a run it steps
    if engine is None:
        return None
    traj_kernel, targs = traj
    cls = type(ctrl)
    # this module's fused_steps, compiled with the run's three kernels bound
    fused_steps = compiled_loop(engine.kernel, cls.law_kernel(), traj_kernel)
    n = w.spec.scenario.steps
    s = reset_state
    cur = BatchState(**{name: np.array([getattr(s, name)], dtype=bool if name == "in_contact" else float)
                        for name in BatchState._fields})  # fmt: skip
    P, S, O = (x.reshape(1, -1) for x in ctrl.law_arrays())  # views: the controller's own
    filt = ctrl.filter
    phi, gamma = filt.phi.reshape(1, 2, 2), filt.gamma.reshape(1, 2, 1)
    Y, YD = filt.y.reshape(1, -1).copy(), filt.yd.reshape(1, -1).copy()
    record = rec.buffers()
    m = min(n, CHUNK)
    hist = (np.empty((m, S.shape[1])), np.empty((m, O.shape[1])))
    tau = np.zeros((1, len(w.q0)))
    lo, hi = w.limits
    timing = np.array([0.0, 1.0 if timed else 0.0])
    out = np.zeros(3)
    no_noise = np.zeros((0, 6))
    k, verdict, speed = 0, 0, 0.0
    while k < n:
        if progress is not None:
            progress(k / n)
        k1 = min(n, k + STEPS_PER_CALL, (k // CHUNK + 1) * CHUNK)
        noise = reading_offset(w, k1 - k)
        noise = no_noise if noise is None else noise
        fused_steps(k, k1, engine.args, cur, tau, P, S, O, targs, phi, gamma, Y, YD, noise, record,
             hist, lo, hi, runfaults.MAX_JOINT_SPEED, timing, out)  # fmt: skip
        done, verdict, speed = int(out[0]), int(out[1]), float(out[2])
        if done > k:  # the declared channels of these steps, from the law's rows kept
            j0 = k % CHUNK
            values = cls.batch_values(hist[0][j0 : j0 + done - k], hist[1][j0 : j0 + done - k])
            for c, v in zip(cls.channels, values, strict=True):
                rec.channels[c.name][k:done] = v
        k = done
        t = float(cur.t[0])
        if engine.time() != t:  # MuJoCo resets its data on a bad state, time included
            w.status, w.reason = "failed", (
                f"engine failed at t={t:.3f} s: the engine reset its state (its time "
                f"{engine.time():.3f} s, the loop's {t:.3f} s)"
            )
            break
        if verdict:
            w.status, w.reason = "failed", diverged(verdict, speed, t)
            break
        if k % CHUNK == 0 and k < n:
            rec.close_chunk(k)
    rec.close_chunk(k)
    engine.sync(cur)
    filt.y, filt.yd = Y[0].copy(), YD[0].copy()
    return FusedOutcome(k, verdict, speed, float(cur.t[0]), timing[0] if timed else math.nan)
