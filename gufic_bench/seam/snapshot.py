"""The snapshot an engine hands the core each control step (definitions of every field:
:mod:`gufic_bench.seam.backend`, whose seam it belongs to; it lives here so that the batched seam,
:mod:`gufic_bench.seam.batch`, can build it without importing the backend base)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True, slots=True)
class RobotState:
    """One control-step snapshot; arrays are owned by the snapshot (never engine buffers).

    ``in_contact``: the contact-only normal force of the step exceeds
    :data:`gufic_bench.seam.contact_summary.CONTACT_FORCE_N` (the one meaning in every engine)."""

    t: float
    q: np.ndarray
    qd: np.ndarray
    p: np.ndarray
    R: np.ndarray
    J_b: np.ndarray
    M: np.ndarray
    bias: np.ndarray
    wrench: np.ndarray
    in_contact: bool
    #: Ground truth for audits (never read by a controller): the wrench the tool exerts on the
    #: environment through its contacts alone — no finger weight or inertia, unlike ``wrench``
    #: — at the TCP, in the TCP frame, from the same solve as ``wrench``.
    contact_wrench: np.ndarray | None = None
    #: Only after :meth:`Backend.enable_coriolis`: the Coriolis matrix C(q, q̇) in Christoffel
    #: form (C q̇ + g = bias, Ṁ − 2C skew-symmetric) and the body Jacobian's rate J̇_b.
    C: np.ndarray | None = None
    J_b_dot: np.ndarray | None = None
    #: Ground truth for audits (never read by a controller): the joint torque the engine's own
    #: passive elements (joint damping) applied over the step that ended in this snapshot, with
    #: the velocity its integrator used (−D q̇_{k+1} for implicit damping). None: the engine
    #: cannot say (the audit then books none).
    passive_torque: np.ndarray | None = None
    #: Ground truth for audits (never read by a controller): the step's contact record, from
    #: the engine's own contact data of the same solve as ``wrench``
    #: (:mod:`gufic_bench.seam.contact_summary`: normal and friction force, friction capacity, force
    #: at a distance, penetration, slip, friction power). None: the engine gives none (then the
    #: contact flag is ``in_contact`` and the contact audit is empty).
    contact: np.ndarray | None = None
