"""The MuJoCo snapshot's arithmetic, compiled (:mod:`gufic_bench.maths.jit`), shared by the serial
adapter (:mod:`gufic_bench.backends.mujoco.backend`) and the lockstep one
(:mod:`gufic_bench.backends.mujoco.batch`), so that a world of a batch sees exactly what a
serial run sees.

The TCP body Jacobian is formed from MuJoCo's motion subspaces ``cdof`` (rows (ω, v) of each
dof's unit twist, about the subtree centre of mass of its tree's root), the same quantity
``mj_jac`` reads: for each dof j in the TCP body's chain, the world-frame columns are
jacr_j = ω_j and jacp_j = v_j + ω_j × (p_tcp − c_root); J_b = [Rᵀ jacp; Rᵀ jacr].
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from gufic_bench.maths.jit import jit
from gufic_bench.maths.linalg import lu, lu_solve, matvec
from gufic_bench.seam.contact_summary import POINTS, summarize

if TYPE_CHECKING:
    import mujoco


@jit
def body_jacobian(
    cdof: np.ndarray, chain: np.ndarray, p: np.ndarray, c_root: np.ndarray, R: np.ndarray
) -> np.ndarray:
    """J_b (6, nv) at the TCP (position ``p``, rotation ``R``, world frame) from ``cdof``;
    ``chain[j]`` marks the dofs that move the TCP's body."""
    nv = cdof.shape[0]
    o0, o1, o2 = p[0] - c_root[0], p[1] - c_root[1], p[2] - c_root[2]
    jac = np.zeros((6, nv))  # rows: jacp (3), jacr (3), world frame
    for j in range(nv):
        if chain[j]:
            w0, w1, w2 = cdof[j, 0], cdof[j, 1], cdof[j, 2]
            jac[0, j] = cdof[j, 3] + (w1 * o2 - w2 * o1)
            jac[1, j] = cdof[j, 4] + (w2 * o0 - w0 * o2)
            jac[2, j] = cdof[j, 5] + (w0 * o1 - w1 * o0)
            jac[3, j], jac[4, j], jac[5, j] = w0, w1, w2
    out = np.empty((6, nv))
    for b in range(2):
        for i in range(3):
            for j in range(nv):
                out[3 * b + i, j] = (R[0, i] * jac[3 * b, j] + R[1, i] * jac[3 * b + 1, j]
                                     + R[2, i] * jac[3 * b + 2, j])  # fmt: skip
    return out


@jit
def full_inertia(
    M_csr: np.ndarray, rowadr: np.ndarray, rownnz: np.ndarray, colind: np.ndarray
) -> np.ndarray:
    """The dense M(q) from MuJoCo's compressed lower triangle ``M`` (``M_rowadr``,
    ``M_rownnz``, ``M_colind`` of the model), mirrored."""
    nv = rowadr.shape[0]
    out = np.zeros((nv, nv))
    for i in range(nv):
        for k in range(rowadr[i], rowadr[i] + rownnz[i]):
            j = colind[k]
            out[i, j] = M_csr[k]
            out[j, i] = M_csr[k]
    return out


@jit
def contact_wrench_from_constraint(J_b: np.ndarray, qfrc_constraint: np.ndarray) -> np.ndarray:
    """The wrench the tool exerts on the environment, at the TCP, from the constraint's joint
    force of a solve at the state where the TCP Jacobian was ``J_b``: τ_c = J_bᵀ W_env-on-tool,
    so W = −J_b⁻ᵀ τ_c (every contact is on the tool, rigidly attached to the TCP's body); with
    more joints than twist coordinates the least-squares W = −(J_b J_bᵀ)⁻¹J_b τ_c, exact for
    such a τ_c."""
    if J_b.shape[0] == J_b.shape[1]:
        F, order = lu(J_b.T.copy())
        return -lu_solve(F, order, qfrc_constraint)
    m, n = J_b.shape
    G = np.zeros((m, m))  # J_b J_bᵀ
    for i in range(m):
        for k in range(m):
            for j in range(n):
                G[i, k] += J_b[i, j] * J_b[k, j]
    F, order = lu(G)
    return -lu_solve(F, order, matvec(J_b, qfrc_constraint))


def contact_sensors(m) -> tuple[np.ndarray, np.ndarray]:
    """(sensordata address, Coulomb μ) of each contact sensor of the model
    (:mod:`gufic_bench.backends.mujoco.scene` adds one per pad–environment pair). μ is the
    pair's sliding friction as MuJoCo mixes it: the geom of higher priority's, else the larger."""
    import mujoco

    adr, mu = [], []
    for s in range(m.nsensor):
        if m.sensor_type[s] != mujoco.mjtSensor.mjSENS_CONTACT:
            continue
        g1, g2 = int(m.sensor_objid[s]), int(m.sensor_refid[s])
        p1, p2 = m.geom_priority[g1], m.geom_priority[g2]
        f1, f2 = float(m.geom_friction[g1, 0]), float(m.geom_friction[g2, 0])
        adr.append(int(m.sensor_adr[s]))
        mu.append(f1 if p1 > p2 else f2 if p2 > p1 else max(f1, f2))
    return np.array(adr, dtype=np.int64), np.array(mu)


@jit
def contact_points(
    sensordata: np.ndarray, adr: np.ndarray, mu: np.ndarray, slots: int, width: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, int, int]:
    """The contacts the contact sensors at ``adr`` report (``slots`` slots of ``width`` numbers
    each: found, force in the contact frame, dist, pos, normal from the pad into the
    environment, first tangent), in the arrays of :func:`gufic_bench.seam.contact_summary.summarize`:
    (f, n, c, gap, μ, how many were reported, how many MuJoCo's contact list matched)."""
    k = adr.shape[0] * slots
    f, n, c = np.zeros((k, 3)), np.zeros((k, 3)), np.zeros((k, 3))
    gap, mus = np.zeros(k), np.zeros(k)
    m = 0
    matched = 0
    for s in range(adr.shape[0]):
        matched += int(sensordata[adr[s]])
        for j in range(slots):
            o = adr[s] + j * width
            if sensordata[o] == 0.0:
                break
            F0, F1, F2 = sensordata[o + 1], sensordata[o + 2], sensordata[o + 3]
            n0, n1, n2 = sensordata[o + 8], sensordata[o + 9], sensordata[o + 10]
            t0, t1, t2 = sensordata[o + 11], sensordata[o + 12], sensordata[o + 13]
            b0, b1, b2 = n1 * t2 - n2 * t1, n2 * t0 - n0 * t2, n0 * t1 - n1 * t0
            f[m, 0] = F0 * n0 + F1 * t0 + F2 * b0
            f[m, 1] = F0 * n1 + F1 * t1 + F2 * b1
            f[m, 2] = F0 * n2 + F1 * t2 + F2 * b2
            n[m, 0], n[m, 1], n[m, 2] = n0, n1, n2
            c[m, 0], c[m, 1], c[m, 2] = sensordata[o + 5], sensordata[o + 6], sensordata[o + 7]
            gap[m] = sensordata[o + 4]
            mus[m] = mu[s]
            m += 1
    return f, n, c, gap, mus, m, matched


@jit
def contact_record(
    sensordata: np.ndarray, adr: np.ndarray, mu: np.ndarray, slots: int, width: int,
    p: np.ndarray, R: np.ndarray, J_b: np.ndarray, qd: np.ndarray,
) -> np.ndarray:  # fmt: skip
    """The step's contact record (:mod:`gufic_bench.seam.contact_summary`) from the contact sensors
    at ``adr`` (:func:`contact_points`), the tool at (p, R) moving with body twist J_b q̇."""
    Vb = np.zeros(6)
    for i in range(6):
        for j in range(qd.shape[0]):
            Vb[i] += J_b[i, j] * qd[j]
    f, n, c, gap, mus, m, matched = contact_points(sensordata, adr, mu, slots, width)
    out = summarize(f, n, c, gap, mus, m, p, R, Vb)
    out[POINTS] = matched
    return out


def tcp_chain(m: mujoco.MjModel, site: int) -> np.ndarray:
    """Which dofs move the body that carries ``site`` (the dofs of its ancestors)."""
    body, bodies = int(m.site_bodyid[site]), set()
    while body > 0:
        bodies.add(body)
        body = int(m.body_parentid[body])
    return np.array([int(b) in bodies for b in m.dof_bodyid])


def tcp_root(m: mujoco.MjModel, site: int) -> int:
    """The root body of the tree that carries ``site`` (``cdof`` is taken about its subtree
    centre of mass)."""
    return int(m.body_rootid[m.site_bodyid[site]])
