"""The engine-neutral contact record of one control step, and the one meaning of "in contact".

Every adapter reads its engine's own contact data of the step just taken (MuJoCo's contact
sensors over ``mjData.contact``, PyBullet's contact points, Drake's contact results) into the
same per-contact arrays and reduces them with :func:`summarize` into a fixed-layout vector, the
snapshot's ``contact`` field (:class:`gufic_bench.seam.snapshot.RobotState`). Per contact i:

* ``f[i]``   — the force the tool exerts on the environment at the contact (N, world frame);
* ``n[i]``   — the unit contact normal pointing from the tool into the environment (world);
* ``c[i]``   — the contact point (world);
* ``gap[i]`` — the signed distance between the tool geometry and the environment geometry at
  that contact (m; negative: penetration), as the engine's collision detection measured it;
* ``mu[i]``  — the Coulomb friction coefficient the engine applies to that pair.

The normal part of a contact force is f_n = f·n (positive: the tool pushes), its tangential
part f_t = f − f_n n. The slip velocity of the tool at a contact comes from the tool's rigid
motion at the end of the step (the velocity every time-stepping contact solver applies its
friction law to): v = ṗ + ω × (c − p) of the TCP frame, v_t its tangential part; the
environment does not move. The friction force on the tool is −f_t, so its power on the tool,
−f_t·v_t, is never positive under the maximum-dissipation principle.

The layout of the record (:data:`FIELDS`, each one float):

* ``fn``      Σ f_n,i (N), the contact-only normal force;
* ``ft``      Σ |f_t,i| (N), the friction load;
* ``mu_fn``   Σ μ_i f_n,i (N), what Coulomb's cone allows of ``ft``;
* ``fn_far``  Σ f_n,i over contacts farther than :data:`GAP_TOL_M` from the surface (N): force
  at a distance (a contact margin);
* ``gap``     the largest gap of a contact that pushes (m; 0 without one);
* ``depth``   the largest penetration max(0, −gap_i) over every contact (m);
* ``slip``    the largest slip speed |v_t,i| of a contact that pushes (m/s);
* ``p_fric``  Σ −f_t,i·v_t,i (W), friction's power on the tool;
* ``p_slip``  Σ |f_t,i||v_t,i| (W), the largest friction power could be in magnitude;
* ``points``  the number of contacts the engine reported.

**In contact** (docs/design.md, "Contact"): a step is *touching* when ``fn`` exceeds
:data:`CONTACT_FORCE_N`, in every engine and contact model; the run's contact flag bridges
breaks shorter than :data:`BRIDGE_S` (:func:`contact_flag`), so that a press whose force comes
in impulses a few steps apart reads as one contact, and the breaks themselves are counted as
chatter (``chatter_hz``, gufic_bench/metrics/audit.py).
"""

from __future__ import annotations

import numpy as np

from gufic_bench.maths.jit import jit

FIELDS = ("fn", "ft", "mu_fn", "fn_far", "gap", "depth", "slip", "p_fric", "p_slip", "points")
FN, FT, MU_FN, FN_FAR, GAP, DEPTH, SLIP, P_FRIC, P_SLIP, POINTS = range(len(FIELDS))
SIZE = len(FIELDS)

#: Contact-only normal force (N) above which a step is touching: 1% of the paper's 10 N press
#: and half the fingers' weight; free motion gives exactly 0 in every engine.
CONTACT_FORCE_N = 0.1
#: A contact that pushes while farther than this from the surface (m) acts at a distance.
GAP_TOL_M = 1e-4
#: Breaks of touching shorter than this (s) do not end a contact: they are chatter.
BRIDGE_S = 0.01


def empty() -> np.ndarray:
    """The record of a step without contacts."""
    return np.zeros(SIZE)


@jit
def summarize(
    f: np.ndarray, n: np.ndarray, c: np.ndarray, gap: np.ndarray, mu: np.ndarray, m: int,
    p: np.ndarray, R: np.ndarray, Vb: np.ndarray,
) -> np.ndarray:  # fmt: skip
    """The record (layout :data:`FIELDS`) of the first ``m`` contacts of ``f, n, c, gap, mu``
    (module docstring), with the tool's twist ``Vb`` = (v^b, ω^b) at the TCP pose (p, R)."""
    out = np.zeros(SIZE)
    # the TCP's linear and angular velocity in the world
    v = np.empty(3)
    w = np.empty(3)
    for i in range(3):
        v[i] = R[i, 0] * Vb[0] + R[i, 1] * Vb[1] + R[i, 2] * Vb[2]
        w[i] = R[i, 0] * Vb[3] + R[i, 1] * Vb[4] + R[i, 2] * Vb[5]
    ft_vec = np.empty(3)
    vt = np.empty(3)
    for i in range(m):
        fn = f[i, 0] * n[i, 0] + f[i, 1] * n[i, 1] + f[i, 2] * n[i, 2]
        r0, r1, r2 = c[i, 0] - p[0], c[i, 1] - p[1], c[i, 2] - p[2]
        u0 = v[0] + w[1] * r2 - w[2] * r1
        u1 = v[1] + w[2] * r0 - w[0] * r2
        u2 = v[2] + w[0] * r1 - w[1] * r0
        un = u0 * n[i, 0] + u1 * n[i, 1] + u2 * n[i, 2]
        vt[0], vt[1], vt[2] = u0 - un * n[i, 0], u1 - un * n[i, 1], u2 - un * n[i, 2]
        for j in range(3):
            ft_vec[j] = f[i, j] - fn * n[i, j]
        ft = np.sqrt(ft_vec[0] ** 2 + ft_vec[1] ** 2 + ft_vec[2] ** 2)
        speed = np.sqrt(vt[0] ** 2 + vt[1] ** 2 + vt[2] ** 2)
        out[FN] += fn
        out[FT] += ft
        out[MU_FN] += mu[i] * fn
        out[DEPTH] = max(out[DEPTH], -gap[i])
        if fn > 0.0:
            if gap[i] > GAP_TOL_M:
                out[FN_FAR] += fn
            out[GAP] = max(out[GAP], gap[i])
            out[SLIP] = max(out[SLIP], speed)
        out[P_FRIC] -= ft_vec[0] * vt[0] + ft_vec[1] * vt[1] + ft_vec[2] * vt[2]
        out[P_SLIP] += ft * speed
    out[POINTS] = m
    return out


@jit
def in_contact(record: np.ndarray) -> bool:
    """Whether the step of contact record ``record`` (:data:`SIZE` values) is *touching*: its
    contact-only normal force exceeds :data:`CONTACT_FORCE_N` — the snapshot's ``in_contact`` in
    every engine, computed here only."""
    return record[FN] > CONTACT_FORCE_N


def contact_flag(touch: np.ndarray, dt: float) -> np.ndarray:
    """The run's contact flag: ``touch`` with every break shorter than :data:`BRIDGE_S`
    between two touching steps filled (a break at the end of the run is kept)."""
    out = touch.copy()
    idx = np.flatnonzero(touch)
    if idx.size < 2:
        return out
    gaps = np.diff(idx) - 1  # steps without touch between consecutive touching steps
    short = np.flatnonzero((gaps > 0) & (gaps * dt < BRIDGE_S - 1e-12))
    for j in short:
        out[idx[j] + 1 : idx[j + 1]] = True
    return out
