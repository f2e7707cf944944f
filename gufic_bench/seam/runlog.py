"""The per-step record of one run, as metrics, the passivity audit and the time series read it.

Rows are control steps. What the runner logs for every controller: time, joint state and torque,
the TCP pose and the desired pose, the raw and the filtered wrench, the contact flag, the
contact-only wrench and the engine's contact record, J_b and M (for the audit). What each controller logs: its declared channels,
by name in :attr:`RunLog.channels`.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from gufic_bench.maths.passivity import Audit


@dataclass
class RunLog:
    dt: float
    #: F_d of the task (TCP frame): the wrench the tool should exert on the surface.
    F_d: np.ndarray
    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    tau: np.ndarray
    p: np.ndarray
    R: np.ndarray
    pd: np.ndarray
    Rd: np.ndarray
    #: The filtered wrench the controller used (N, N·m; TCP frame).
    f_m: np.ndarray
    #: The raw F/T reading (noise included, if any).
    wrench: np.ndarray
    #: The run's contact flag: touching, with breaks shorter than
    #: gufic_bench.seam.contact_summary.BRIDGE_S bridged (docs/design.md, "Contact").
    contact: np.ndarray
    #: The contact-only wrench (the audit's port wrench); the raw reading where an engine has none.
    port_wrench: np.ndarray
    J: np.ndarray
    M: np.ndarray
    channels: dict[str, np.ndarray] = field(default_factory=dict)
    #: The passivity audit, once computed (None for a controller that states no storage).
    audit: Audit | None = None
    #: The engine's passive joint torque over each step (joint damping; zeros if it cannot say).
    passive: np.ndarray | None = None
    #: The engine's contact record per step (gufic_bench.seam.contact_summary.FIELDS); None when
    #: the engine gives none.
    contact_data: np.ndarray | None = None
    #: Per step: the contact-only normal force exceeded CONTACT_FORCE_N (chatter is its
    #: breaks); by default the contact flag itself.
    touch: np.ndarray | None = None
    #: (lower, upper) of the controller's bounded channels (its tanks), by channel name.
    bounds: dict[str, tuple[float, float]] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.touch is None:
            self.touch = self.contact

    def __len__(self) -> int:
        return len(self.t)

    @cached_property
    def V(self) -> np.ndarray:
        """The body twist V^b = J_b q̇ per step."""
        return np.einsum("nij,nj->ni", self.J, self.qd)

    def channel(self, name: str) -> np.ndarray | None:
        """A controller channel by name, or None if this run's controller does not log it."""
        return self.channels.get(name)
