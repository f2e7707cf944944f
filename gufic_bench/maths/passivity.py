"""Passivity audit of a run: the storage, the energy supplied through the port, the energy
that left or entered through everything else the run knows of, and what is left: the energy the
closed loop created.

For the environment port (V^b, F_e), with F_e = −(the wrench the tool exerts on the surface),
a passive closed loop satisfies S(t) − S(0) ≤ ∫₀ᵗ V^bᵀF_e dt. Each controller states its
storage S (``Controller.storage``); for instance

    GUFIC:  S_tot = ½ e_V'ᵀ M̃ e_V' + P(g, g_d') + T_f + T_i,   e_V' = V^b − V_d'
    GIC:    S     = ½ e_Vᵀ M̃ e_V + P(g, g_d),                 e_V = V^b − V_d*

with M̃ = (J_b M⁻¹ J_bᵀ)⁻¹ and P the elastic potential (paper eq. 5). The *gap*
S(t) − S(0) − ∫V^bᵀF_e dt gives two figures as the paper's inequality states them:

    passivity residual  max_t gap(t)                       (J; 0 when it never rose above 0)
    energy created      max over t1 ≤ t2 of gap(t2) − gap(t1)

Both are blind to creation slower than the run's dissipation: the engine's joint damping
(q̇ᵀDq̇, 0.1-0.2 W along the built-in trajectories) and whatever the law dissipates by design
lower the gap. The *booked balance* closes the account:

    created(t) = gap(t) − ∫q̇ᵀτ_passive dt + ∫D_law dt

For a redundant arm (more joints than twist coordinates) the recorder adds the self-motion's
kinetic energy ½(Nq̇)ᵀM(Nq̇) to the storage and books the power the law's null-space damping
takes out, d_null|Nq̇|², with D_law (:func:`null_space_energy`, :func:`null_space_dissipation`;
docs/passivity.md); a 6-joint arm has neither.

with τ_passive the engine's passive joint torque (``RobotState.passive_torque``) and D_law the
power the law's own energy account sends out of its storage (``Controller.booked_power``: the
damping GIC does not refund, a full tank's overflow, GUFIC's dissipation cap). For the exact law
(paper eq. 18) on an exact plant created(t) stays 0 up to the discretisation; what remains is
energy the implementation created: a torque that is not eq. 18, a sensor that is not the port
(the filtered wrench the impedance tank sees), the time step. Its headline is the largest net
rise over any 1 s window, per second (W): a large initial storage cannot mask it.

An impedance law's storage measures the error to a moving reference V_ref, so every force its
energy account does not meter does work on that storage through the reference:
``Controller.unmetered_power`` names these terms (:func:`reference_power`): the environment's
wrench beyond what the law meters (GIC meters none; GUFIC's impedance tank meters the filtered
reading, not the true wrench) and the engine's passive torque (a reference moving against joint
damping is pushed along by the controller at about the damping's power). What the named terms do
not explain is the *unexplained* remainder: the torque law and the time step.

Discrete time: each power is booked over the step with the rule that makes a constant-M plant's
kinetic energy exact: the wrench (or torque) of the step that ended in snapshot k times the mean
twist (velocity) over the step, ½(V_{k−1} + V_k); the law's power with the trapezoid rule. Even an
exactly passive law shows a balance of order dt. Everything here is vectorised over the logged
steps; nothing runs inside the control loop.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass(frozen=True)
class Audit:
    """Per-step storage (J), supplied energy ∫V^bᵀF_e (J), the gap S − S(0) − supplied (J), the
    energy the engine's passive elements put in, ∫q̇ᵀτ_passive (J, ≤ 0 for damping), and the
    energy the law's account sent out, ∫D_law (J)."""

    storage: np.ndarray
    supplied: np.ndarray
    gap: np.ndarray
    engine: np.ndarray
    booked: np.ndarray
    #: Named creation mechanisms the controller identifies, cumulative (J).
    terms: dict[str, np.ndarray] = field(default_factory=dict)

    @property
    def residual(self) -> float:
        """max_t of the gap (J), at least 0 (the gap starts at 0): energy created since t = 0."""
        return float(np.max(self.gap)) if self.gap.size else float("nan")

    @property
    def created(self) -> float:
        """max over t1 ≤ t2 of gap(t2) − gap(t1) (J): the most energy the loop created over
        any interval by the gap alone (dissipation hides slower creation)."""
        return _largest_rise(self.gap)

    @property
    def balance(self) -> np.ndarray:
        """The booked balance per step (J): gap − ∫q̇ᵀτ_passive + ∫D_law, the energy created."""
        return self.gap - self.engine + self.booked

    @property
    def created_booked(self) -> float:
        """max over t1 ≤ t2 of balance(t2) − balance(t1) (J)."""
        return _largest_rise(self.balance)

    @property
    def unexplained(self) -> np.ndarray:
        """The balance minus every named term (J): the torque law and the discretisation."""
        return self.balance - sum(self.terms.values(), np.zeros_like(self.gap))

    def created_rate(self, dt: float, window_s: float = 1.0) -> float:
        """The largest net rise of the booked balance over any window of ``window_s`` (the
        whole run if shorter), per second (W)."""
        return largest_window_rate(self.balance, dt, window_s)


def largest_window_rate(x: np.ndarray, dt: float, window_s: float = 1.0) -> float:
    """max_k (x[k + n] − x[k]) / (n dt) with n dt = ``window_s`` (the whole series if shorter)."""
    if x.size < 2:
        return float("nan")
    n = min(max(1, round(window_s / dt)), x.size - 1)
    return float(np.max(x[n:] - x[:-n]) / (n * dt))


def _largest_rise(x: np.ndarray) -> float:
    if not x.size:
        return float("nan")
    return float(np.max(x - np.minimum.accumulate(x)))


def kinetic_error_energy(J: np.ndarray, M: np.ndarray, e: np.ndarray) -> np.ndarray:
    """½ eᵀM̃e per step for stacks J (n, 6, nq), M (n, nq, nq) and e (n, 6), M̃ = (J_b M⁻¹ J_bᵀ)⁻¹
    (paper eq. 1): for a square J_b, with x = J⁻¹e, eᵀM̃e = xᵀMx; otherwise eᵀ(J_b M⁻¹ J_bᵀ)⁻¹e."""
    if J.shape[-1] == J.shape[-2]:
        x = np.linalg.solve(J, e[..., None])[..., 0]
        return 0.5 * np.einsum("ni,nij,nj->n", x, M, x)
    A = J @ np.linalg.solve(M, np.swapaxes(J, -1, -2))  # J_b M⁻¹ J_bᵀ
    return 0.5 * np.einsum("ni,ni->n", e, np.linalg.solve(A, e[..., None])[..., 0])


def generalized_inverse(J: np.ndarray, M: np.ndarray) -> np.ndarray:
    """J̄ = M⁻¹J_bᵀ(J_b M⁻¹ J_bᵀ)⁻¹ per step (n, nq, 6), the dynamically consistent generalized
    inverse (Khatib 1987; J_b⁻¹ for a square J_b), vectorised as
    :func:`gufic_bench.maths.linalg.task_factor` computes it in the loop."""
    X = np.linalg.solve(M, np.swapaxes(J, -1, -2))  # M⁻¹J_bᵀ
    return X @ np.linalg.inv(J @ X)


def twist_joint_velocity(J: np.ndarray, M: np.ndarray, V: np.ndarray) -> np.ndarray:
    """The joint velocity that moves twist V per step: J_b⁻¹V for a square J_b, J̄V otherwise."""
    if J.shape[-1] == J.shape[-2]:
        return np.linalg.solve(J, V[..., None])[..., 0]
    return np.einsum("nij,nj->ni", generalized_inverse(J, M), V)


def null_space_velocity(J: np.ndarray, M: np.ndarray, qd: np.ndarray) -> np.ndarray:
    """N q̇ = q̇ − J̄ J_b q̇ per step: the self-motion of a redundant arm (zero for a square J_b)."""
    return qd - np.einsum("nij,nj->ni", generalized_inverse(J, M), np.einsum("nij,nj->ni", J, qd))


def null_space_energy(J: np.ndarray, M: np.ndarray, qd: np.ndarray) -> np.ndarray:
    """½ (Nq̇)ᵀM(Nq̇) per step: the kinetic energy of a redundant arm's self-motion, which no
    task-space storage holds (½q̇ᵀMq̇ = ½VᵀM̃V + ½(Nq̇)ᵀM(Nq̇), the two parts M-orthogonal)."""
    u = null_space_velocity(J, M, qd)
    return 0.5 * np.einsum("ni,nij,nj->n", u, M, u)


def null_space_dissipation(
    J: np.ndarray, M: np.ndarray, qd: np.ndarray, d_null: float
) -> np.ndarray:
    """−q̇ᵀτ_null = d_null |Nq̇|² ≥ 0 per step (W): the power the law's null-space damping
    τ_null = −Nᵀ D_null N q̇ (gufic_bench.maths.linalg.null_space_torque) takes out."""
    u = null_space_velocity(J, M, qd)
    return d_null * np.einsum("ni,ni->n", u, u)


def elastic_potential(
    R: np.ndarray, p: np.ndarray, R_d: np.ndarray, p_d: np.ndarray, k_p: np.ndarray, k_R: np.ndarray
) -> np.ndarray:
    """P(g, g_d) = tr(K_R(I − R_dᵀR)) + ½ dᵀK_p d, d = R_dᵀ(p − p_d), diagonal gains, per step."""
    Q = np.einsum("nji,njk->nik", R_d, R)  # R_dᵀR
    d = np.einsum("nji,nj->ni", R_d, p - p_d)
    rot = np.sum(k_R) - np.einsum("i,nii->n", k_R, Q)
    return rot + 0.5 * np.einsum("i,ni,ni->n", k_p, d, d)


def impedance_storage(
    log,
    V_ref: np.ndarray,
    R_set: np.ndarray,
    p_set: np.ndarray,
    k_p: np.ndarray,
    k_R: np.ndarray,
) -> np.ndarray:
    """½ e_Vᵀ M̃ e_V + P(g, g_set) per logged step, e_V = V^b − V_ref: the storage of an impedance
    law that damps towards ``V_ref`` and pulls towards the set-point (``R_set``, ``p_set``).
    ``log`` is a run's log (gufic_bench.seam.runlog.RunLog): J, M, V, R, p per step."""
    return kinetic_error_energy(log.J, log.M, log.V - V_ref) + elastic_potential(
        log.R, log.p, R_set, p_set, k_p, k_R
    )


def audit(
    dt: float,
    V: np.ndarray,
    storage: np.ndarray,
    wrench: np.ndarray,
    qd: np.ndarray | None = None,
    passive_torque: np.ndarray | None = None,
    booked_power: np.ndarray | None = None,
    terms: dict[str, np.ndarray] | None = None,
) -> Audit:
    """The audit from per-step logs (rows are control steps): ``V`` the body twist, ``storage``
    the controller's storage function, ``wrench`` what the tool exerts on the environment (the
    snapshot's contact_wrench; F_e is its negative); optionally the joint velocity ``qd`` and the
    engine's ``passive_torque`` per step, the law's ``booked_power`` (W) per step and the named
    creation ``terms`` (W per step)."""
    S = storage
    # Work of the step k-1 -> k: its wrench (the snapshot-k reading) times the mean body twist
    # over the step. With the end-of-step twist alone, every contact impulse (MuJoCo's stiff
    # contact: ~1 kN for one step) would be booked with the rebound velocity, a bias of
    # ½ F·Δv·dt per impulse that looks like created energy.
    V_mid = 0.5 * (V[1:] + V[:-1])
    power = -np.einsum("ni,ni->n", V_mid, wrench[1:])  # V^bᵀF_e, F_e = −wrench
    supplied = _cumulative(power, dt)
    engine = np.zeros_like(S)
    if qd is not None and passive_torque is not None:
        qd_mid = 0.5 * (qd[1:] + qd[:-1])
        engine = _cumulative(np.einsum("ni,ni->n", qd_mid, passive_torque[1:]), dt)
    booked = np.zeros_like(S) if booked_power is None else _trapezoid(booked_power, dt)
    named = {k: _trapezoid(v, dt) for k, v in (terms or {}).items()}
    return Audit(S, supplied, S - S[0] - supplied, engine, booked, named)


def _trapezoid(power: np.ndarray, dt: float) -> np.ndarray:
    return _cumulative(0.5 * (power[1:] + power[:-1]), dt)


def reference_power(log, metered: np.ndarray | None) -> dict[str, np.ndarray]:
    """The work per step (W) that forces an impedance law's account does not meter do on its
    storage through its reference V_ref (channel ``V_ref``, the twist its damping acts on):

    * ``reference_environment`` = V_refᵀ(w − w_metered): w the wrench the tool exerts (the port's),
      w_metered the one the law meters (GUFIC: its filtered reading f_m; None: none, as GIC);
    * ``reference_engine`` = −(J_b⁻¹V_ref)ᵀτ_passive: the engine's passive torque (damping);
      J̄V_ref for a redundant arm (:func:`twist_joint_velocity`).

    ``log`` is a chunk's log with J and M (gufic_bench/run/recorder.py)."""
    V_ref = log.channels["V_ref"]
    w = log.port_wrench if metered is None else log.port_wrench - metered
    out = {"reference_environment": np.einsum("ni,ni->n", V_ref, w)}
    qd_ref = twist_joint_velocity(log.J, log.M, V_ref)
    out["reference_engine"] = -np.einsum("ni,ni->n", qd_ref, log.passive)
    return out


def _cumulative(power: np.ndarray, dt: float) -> np.ndarray:
    """Energy per step from the power of each step k-1 -> k (J; 0 at the first step)."""
    return np.concatenate(([0.0], np.cumsum(power) * dt))
