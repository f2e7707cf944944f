"""MuJoCo's step for the fused loop (:mod:`gufic_bench.run.fused`): one compiled kernel that applies
the torque, calls MuJoCo's own ``mj_step2`` and ``mj_step1`` (C functions of the library the
Python bindings load, through their addresses) and writes the snapshot of the new state — the
serial adapter's :meth:`~gufic_bench.backends.mujoco.backend.MujocoBackend.step`, compiled, with
the same functions of :mod:`gufic_bench.backends.mujoco.snapshot` in the same order, so its
snapshot equals the adapter's bit for bit (tests/test_fused.py).

What differs from calling MuJoCo through its bindings: the bindings turn a MuJoCo error
(``mju_error``) into a Python exception, while a call from compiled code goes to MuJoCo's own
handler, which prints the error and ends the process. In the scenes of this benchmark MuJoCo
raises none (its warnings, e.g. a bad state that makes it reset the data, are not errors: the
loop sees the reset by the time, :class:`gufic_bench.seam.backend.FusedEngine`). The simulation time
is counted in the kernel (t += dt, MuJoCo's own update of ``mjData.time``), which the bindings
expose only as a Python float.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import glob
import os

import mujoco
import numpy as np
from llvmlite import ir
from numba import types
from numba.extending import intrinsic

from gufic_bench.maths.jit import jit
from gufic_bench.seam.backend import FusedEngine
from gufic_bench.seam.contact_summary import in_contact
from gufic_bench.seam.passive import passive_torque

from . import scene
from .snapshot import (
    body_jacobian,
    contact_record,
    contact_wrench_from_constraint,
    full_inertia,
)

SLOTS, SLOT = scene.CONTACT_SLOTS, scene.CONTACT_SLOT
_CLOCK_MONOTONIC = 1


@intrinsic
def _ccall(typingctx, fn, a, b):
    """Call the C function at address ``fn`` with two pointer-sized arguments ``a``, ``b``
    (``void f(void*, void*)``; an int first argument, as clock_gettime's, is passed the same way
    on the 64-bit ABIs)."""
    for x in (fn, a, b):
        if not isinstance(x, types.Integer):
            return None

    def codegen(context, builder, signature, args):
        ptr = ir.IntType(8).as_pointer()
        fty = ir.FunctionType(ir.VoidType(), [ptr, ptr])
        f = builder.inttoptr(args[0], fty.as_pointer())
        builder.call(f, [builder.inttoptr(args[1], ptr), builder.inttoptr(args[2], ptr)])
        return context.get_dummy_value()

    return types.void(fn, a, b), codegen


@jit
def _now(clock: int, ts: np.ndarray) -> float:
    """CLOCK_MONOTONIC in seconds (libc's clock_gettime at address ``clock``)."""
    _ccall(clock, _CLOCK_MONOTONIC, ts.ctypes.data)
    return ts[0] + 1e-9 * ts[1]


@jit
def engine_step(E, tau, cur, timing):
    """Apply ``tau[0]``, mj_step2 at x_k, read the constraint stage (F/T wrench and contact
    sensors, the contact wrench through J_b(q_k): mujoco_snapshot.contact_wrench_from_constraint,
    least squares for more joints than six), mj_step1 at x_{k+1}, and write the snapshot
    of x_{k+1} into ``cur`` (gufic_bench.run.fused); ``timing[0]`` adds the engine's wall time when
    ``timing[1]`` is set."""
    (m, d, step1, step2, clock, ts, dt, qfrc_applied, qpos, qvel, cdof, c_root, site_xpos,
     site_xmat, qfrc_bias, M_csr, sensordata, qfrc_constraint, sensors, chain, rowadr, rownnz,
     colind, neg_damping, cs_adr, cs_mu, w0) = E  # fmt: skip
    t, q, qd, p, R, J, M, bias = cur.t, cur.q, cur.qd, cur.p, cur.R, cur.J_b, cur.M, cur.bias
    wrench, cw, passive, contact = cur.wrench, cur.contact_wrench, cur.passive_torque, cur.in_contact
    record = cur.contact
    nv = qd.shape[1]
    for j in range(nv):  # element loops throughout: a slice assignment compiles numba's
        qfrc_applied[j] = tau[0, j]  # shape-checking error path (seconds on a first run)
    timed = timing[1] != 0.0
    t0 = _now(clock, ts) if timed else 0.0
    _ccall(step2, m, d)
    for j in range(sensordata.shape[0]):
        sensors[j] = sensordata[j]
    pushed = False
    for j in range(nv):
        if qfrc_constraint[j] != 0.0:
            pushed = True
    if pushed:
        w = contact_wrench_from_constraint(J[0], qfrc_constraint.copy())
        for j in range(6):
            cw[0, j] = w[j]
    else:
        for j in range(6):
            cw[0, j] = 0.0
    _ccall(step1, m, d)
    if timed:
        timing[0] += _now(clock, ts) - t0
    t[0] = t[0] + dt
    Rk = site_xmat.reshape(3, 3).copy()
    Jk = body_jacobian(cdof, chain, site_xpos, c_root, Rk)
    Mk = full_inertia(M_csr, rowadr, rownnz, colind)
    for i in range(3):
        p[0, i] = site_xpos[i]
        for j in range(3):
            R[0, i, j] = Rk[i, j]
    for i in range(6):
        wrench[0, i] = sensors[w0 + i]
        for j in range(nv):
            J[0, i, j] = Jk[i, j]
    for i in range(nv):
        q[0, i] = qpos[i]
        qd[0, i] = qvel[i]
        bias[0, i] = qfrc_bias[i]
        for j in range(nv):
            M[0, i, j] = Mk[i, j]
    passive_torque(neg_damping, qvel, passive[0])
    rec = contact_record(sensors, cs_adr, cs_mu, SLOTS, SLOT, p[0], Rk, Jk, qd[0])
    for i in range(rec.shape[0]):
        record[0, i] = rec[i]
    contact[0] = in_contact(rec)


def _library_functions() -> tuple[int, int, int] | None:
    """Addresses of mj_step1, mj_step2 (the library the bindings loaded) and libc's
    clock_gettime, or None where they cannot be found."""
    here = os.path.dirname(mujoco.__file__)
    names = sorted(glob.glob(os.path.join(here, "libmujoco.so*")) +
                   glob.glob(os.path.join(here, "libmujoco*.dylib")))  # fmt: skip
    libc_name = ctypes.util.find_library("c")
    if not names or libc_name is None:
        return None
    try:
        lib, libc = ctypes.CDLL(names[0]), ctypes.CDLL(libc_name)
        addr = [ctypes.cast(f, ctypes.c_void_p).value
                for f in (lib.mj_step1, lib.mj_step2, libc.clock_gettime)]  # fmt: skip
    except (OSError, AttributeError):
        return None
    if any(a is None for a in addr):
        return None
    return addr[0], addr[1], addr[2]


_FUNCTIONS: list = []


def fused_engine(b) -> FusedEngine | None:
    """The fused loop's engine for MujocoBackend ``b`` at its current state (right after
    ``reset``), or None where the library's functions cannot be reached."""
    if not _FUNCTIONS:
        _FUNCTIONS.append(_library_functions())
    fns = _FUNCTIONS[0]
    if fns is None or not hasattr(b.data, "_address"):
        return None
    m, d = b.model, b.data
    step1, step2, clock = fns
    E = (np.uint64(m._address), np.uint64(d._address), np.uint64(step1), np.uint64(step2),
         np.uint64(clock), np.zeros(2, dtype=np.int64), float(m.opt.timestep), b._qfrc,
         b._qpos, b._qvel, b._cdof, b._c_root, b._site_xpos, b._site_xmat, b._bias, b._M_csr,
         b._sensordata, b._qfrc_constraint, b._sensors.copy(), b._chain, *b._M_index,
         b._neg_damping, b._cs_adr, b._cs_mu, b._w_slice.start)  # fmt: skip

    def sync(cur) -> None:
        """The adapter's own record of the last solve and state, as its step() leaves them."""
        b._J_b = cur.J_b[0].copy()
        b._sensors = E[18].copy()
        b._wrench = b._sensors[b._w_slice]
        b._contact_wrench = cur.contact_wrench[0].copy()

    return FusedEngine(engine_step, E, sync, lambda: float(d.time))
