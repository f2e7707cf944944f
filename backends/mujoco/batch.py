"""MuJoCo worlds in lockstep: N copies of one scene in a persistent ``mujoco.batch.Batch``,
stepped on a thread pool, each world's snapshot equal to the serial adapter's
(:mod:`gufic_bench.backends.mujoco.backend`) to the last bit.

Timing, as the serial adapter's mj_step2 / mj_step1 split: ``Batch.step(stage=mjSTAGE_VEL)``
advances each world with the torque in ``qfrc_applied`` and computes the position and velocity
stages at the new state, which the next step continues from. The F/T reading is the
acceleration-stage sensor of the step just taken (the position and velocity stages leave it as
it is); the contact's joint force ``qfrc_constraint`` too, from which the contact flag and
wrench follow as in the serial adapter (its module docstring), through the body Jacobian of the
state the constraint was solved at.
"""

from __future__ import annotations

import mujoco
import mujoco.batch
import numpy as np

from gufic_bench.maths.jit import jit
from gufic_bench.seam.batch import BatchState, Worlds
from gufic_bench.seam.contact_summary import SIZE, in_contact
from gufic_bench.seam.passive import passive_torque

from . import scene
from .engine_log import RESET_WARNING, WARNINGS, take_warnings
from .snapshot import (
    body_jacobian,
    contact_record,
    contact_sensors,
    contact_wrench_from_constraint,
    full_inertia,
    tcp_chain,
    tcp_root,
)

SLOTS, SLOT = scene.CONTACT_SLOTS, scene.CONTACT_SLOT


class MujocoWorlds(Worlds):
    """``n`` worlds of one MuJoCo scene (built as the serial adapter builds it)."""

    def __init__(self, one, n: int, threads: int = 0) -> None:
        """``n`` worlds of the model of ``one``, a serial adapter just built for the scene (the
        model exactly as a serial run has it; closed here)."""
        self._versions = one.versions()
        self.n, self.model = n, one.model
        m = self.model
        self.batch = mujoco.batch.Batch(m, n, nthread=threads, persistent=True)
        b = self.batch
        self._qpos, self._qvel, self._qfrc = b.bind("qpos"), b.bind("qvel"), b.bind("qfrc_applied")
        names = ("time", "cdof", "subtree_com", "site_xpos", "site_xmat", "qfrc_bias", "M",
                 "sensordata", "qfrc_constraint")  # fmt: skip
        self._out = tuple(b.bind(k) for k in names)
        site = int(m.site(scene.TCP_SITE).id)
        self._index = (
            site, tcp_chain(m, site), tcp_root(m, site), one._w_slice.start,
            m.M_rowadr.copy(), m.M_rownnz.copy(), m.M_colind.copy(), -m.dof_damping.copy(),
            *contact_sensors(m),
        )  # fmt: skip
        self._limits = one.joint_limits
        self._J_prev: np.ndarray | None = None
        self._failures: dict[int, str] = {}
        self._resets = np.zeros(n, dtype=np.int64)  # per world: MuJoCo's resets so far
        self._log: list[str] = []
        one.close()

    @property
    def joint_limits(self) -> tuple[np.ndarray, np.ndarray]:
        return self._limits

    def reset(self, q0: np.ndarray) -> BatchState:
        """As the serial reset: defaults, q = q0, at rest, mj_forward."""
        self.batch.reset(stage=mujoco.mjtStage.mjSTAGE_NONE)
        self._qpos[:] = q0
        self._qvel[:] = 0.0
        self._qfrc[:] = 0.0
        self.batch.forward()
        self._log += take_warnings()
        self._resets = np.asarray(self.batch.warning)[:, mujoco.mjtWarning.mjWARN_BADQACC, 1].copy()
        return self._snapshot(None)

    def step(self, tau: np.ndarray, active: np.ndarray) -> BatchState:
        self._qfrc[active] = tau[active]
        self.batch.step(ids=active, stage=mujoco.mjtStage.mjSTAGE_VEL)
        st = self._snapshot(active)
        if WARNINGS:  # a world MuJoCo reset (its count of the warning grew) ends as a failed run
            text = take_warnings()
            reset = [w for w in text if RESET_WARNING in w]
            self._log += text
            counts = np.asarray(self.batch.warning)[:, mujoco.mjtWarning.mjWARN_BADQACC, 1].copy()
            gone = active[counts[active] > self._resets[active]]
            self._resets = counts
            self._failures = {int(i): f"MuJoCo: {reset[0] if reset else text[0]} (MuJoCo reset "
                              "this world)" for i in gone}  # fmt: skip
        return st

    def engine_log(self) -> list[str]:
        """MuJoCo's warnings while the batch ran (Worlds.engine_log)."""
        return list(self._log)

    def failures(self) -> dict[int, str]:
        """The worlds MuJoCo reset in the last step (Worlds.failures)."""
        out, self._failures = self._failures, {}
        return out

    def _snapshot(self, active: np.ndarray | None) -> BatchState:
        J_prev = self._J_prev
        st = snapshot(self._qpos, self._qvel, *self._out, *self._index,
                      np.zeros((0, 6, 0)) if J_prev is None else J_prev)  # fmt: skip
        if active is not None and len(active) < self.n:  # rows of worlds that stood still
            prev = self._last
            idle = np.setdiff1d(np.arange(self.n), active)
            for name in BatchState._fields:
                getattr(st, name)[idle] = getattr(prev, name)[idle]
        self._J_prev, self._last = st.J_b, st
        return st

    def versions(self) -> dict[str, str]:
        return dict(self._versions)

    def close(self) -> None:
        self.batch = None


@jit
def snapshot(
    qpos, qvel, time, cdof, subtree_com, site_xpos, site_xmat, qfrc_bias, M_csr, sensordata,
    qfrc_constraint, site, chain, root, w0, rowadr, rownnz, colind, neg_damping, cs_adr, cs_mu,
    J_prev,
):  # fmt: skip
    """Every world's snapshot fields from the batch's arrays (fresh arrays); the contact wrench
    (mujoco_snapshot.contact_wrench_from_constraint: least squares for more joints than six)
    through ``J_prev``, the body Jacobians of the states the constraint forces were solved at
    (at the reset, where there is no previous step, through this state's); the contact record
    from the contact sensors at ``cs_adr`` as the serial adapter reads it."""
    n, nv = qpos.shape
    t = time.copy()
    q, qd = qpos.copy(), qvel.copy()
    p = np.empty((n, 3))
    R = np.empty((n, 3, 3))
    J = np.empty((n, 6, nv))
    M = np.empty((n, nv, nv))
    bias = qfrc_bias.copy()
    wrench = np.empty((n, 6))
    contact = np.zeros(n, dtype=np.bool_)
    cw = np.zeros((n, 6))
    passive = np.empty((n, nv))
    record = np.empty((n, SIZE))
    for i in range(n):
        p[i] = site_xpos[i, site]
        R[i] = site_xmat[i, site].reshape(3, 3)
        J[i] = body_jacobian(cdof[i], chain, site_xpos[i, site], subtree_com[i, root], R[i])
        M[i] = full_inertia(M_csr[i], rowadr, rownnz, colind)
        wrench[i] = sensordata[i, w0 : w0 + 6]
        passive_torque(neg_damping, qd[i], passive[i])
        pushed = False
        for j in range(nv):
            if qfrc_constraint[i, j] != 0.0:
                pushed = True
        if pushed:
            Jc = J_prev[i] if J_prev.shape[0] == n else J[i]
            cw[i] = contact_wrench_from_constraint(Jc, qfrc_constraint[i])
        record[i] = contact_record(sensordata[i], cs_adr, cs_mu, SLOTS, SLOT, p[i], R[i], J[i],
                                   qd[i])  # fmt: skip
        contact[i] = in_contact(record[i])
    return BatchState(t=t, q=q, qd=qd, p=p, R=R, J_b=J, M=M, bias=bias, wrench=wrench,
                      in_contact=contact, contact_wrench=cw, passive_torque=passive,
                      contact=record)  # fmt: skip
