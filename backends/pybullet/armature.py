"""How well the PyBullet backend reproduces the rotor armature PyBullet lacks.

PyBullet's realised joint acceleration (q̇_{k+1} − q̇_k)/dt against the plant the backend
emulates, q̈_ref = (M + A_eff)⁻¹(τ − Dq̇ − h + τ_c), with τ_c the generalized contact force
PyBullet applied in that very step (zero in free space) and A_eff = A (+ dt·D with implicit
damping). Reported as max_k ‖q̈ − q̈_ref‖∞ / max_k ‖q̈_ref‖∞, in free space and while pressing
10 N onto the scene's first surface for 1 s, for a pre-shaping variant of
:mod:`gufic_bench.backends.pybullet.backend`. The equivalence report and the backend's manifest diagnostics
both use it.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from gufic_bench.config.ik import solve_ik
from gufic_bench.config.scene import Scene

#: Tool pointing down (the paper's R_d0).
R_DOWN = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])
#: The IK seed of the Indy7 scenarios (robots/indy7): the arm folded over the table. The seed of
#: a robot description without ``q_reference`` of the Indy7's joint count.
Q_GUESS = (0.0, 0.0, -1.5707963267948966, 0.0, -1.5707963267948966, 1.5707963267948966)
#: The Indy7's start of the free rollouts (a pose away from singularities and limits).
INDY7_ROLLOUT_Q0 = (0.1, 0.3, -1.8, 0.2, -1.2, 0.5)
#: The offset (rad, every joint) of a rollout start from a robot's ``q_reference``.
ROLLOUT_OFFSET = 0.1


def reference_configuration(robot=None) -> np.ndarray:
    """The IK seed of the diagnostics for a robot description (backends/robot_model.py): its
    ``q_reference``, or the Indy7's :data:`Q_GUESS` for a description without one (refused for
    another number of joints, naming the key)."""
    if robot is not None and robot.q_reference is not None:
        return np.array(robot.q_reference)
    if robot is not None and robot.nq != len(Q_GUESS):
        raise ValueError(
            f"{robot.file}: key 'q_reference': a reference configuration of {robot.nq} joints is "
            "needed for the diagnostics (the built-in seed is the Indy7's)"
        )
    return np.array(Q_GUESS)


def rollout_q0(robot=None) -> np.ndarray:
    """The start of the free rollouts: the Indy7's for a description without ``q_reference``,
    else ``q_reference`` moved by :data:`ROLLOUT_OFFSET` on every joint."""
    if robot is not None and robot.q_reference is not None:
        return np.array(robot.q_reference) + ROLLOUT_OFFSET
    reference_configuration(robot)  # refuses a robot of another joint count
    return np.array(INDY7_ROLLOUT_Q0)


def sinusoid(k: int, dt: float, nq: int | None = None) -> np.ndarray:
    """The small fixed excitation of the rollouts (N·m): 2 sin(2π t j / 3) on joint j = 1..nq
    (default: the Indy7's joint count)."""
    t = k * dt
    n = len(INDY7_ROLLOUT_Q0) if nq is None else nq
    return 2.0 * np.sin(2.0 * np.pi * t * np.arange(1, n + 1) / 3.0)


def press_start(backend, scene: Scene, gap: float, q_guess=None) -> np.ndarray:
    """Joint position with the tool down above the first surface's top, pads ``gap`` above it
    (IK from ``q_guess``, default the backend's robot's :func:`reference_configuration`)."""
    if q_guess is None:
        q_guess = reference_configuration(getattr(backend, "robot", None))
    s = scene.surfaces[0]
    top = s.closest_point(np.asarray(s.center) + np.array([0.0, 0.0, 1.0]))
    p = np.array([top[0], top[1], top[2] + 0.0035 + gap])  # pads stick out 3.5 mm
    q, _ = solve_ik(backend.kinematics, p, R_DOWN, np.array(q_guess), backend.joint_limits)
    return q


def armature_residual(
    backend_cls, sc: Scene, mode: str, press: bool, seconds: float = 1.0, force: float = 10.0
) -> tuple[float, float]:
    """Check 3 for one pre-shaping ``mode``, in free space (small torques about gravity
    compensation) or pressing ``force`` onto the surface from 2 mm above it.

    Returns (max_k ‖e_k‖∞ / max_k ‖q̈_ref,k‖∞ over the whole run, the same ratio of RMS values
    over its second half — the steady press, where q̈_ref is small and the residual is
    normalised by the contact's own acceleration (M + A_eff)⁻¹τ_c instead). ``backend_cls``
    is the PyBullet backend class (passed in, so that this module and the backend do not import
    each other)."""
    pb = backend_cls(sc, armature_preshaping=mode)
    try:
        plant = pb._plant  # the armature plant the backend emulates (A_eff)
        kd = np.array([100.0, 100.0, 100.0, 5.0, 5.0, 5.0])
        s = pb.reset(press_start(pb, sc, 0.002) if press else rollout_q0(pb.robot))
        n = round(seconds / sc.dt)
        err, ref_n, contact_n = np.zeros(n), np.zeros(n), np.zeros(n)
        for k in range(n):
            if press:
                w = np.array([0.0, 0.0, force, 0.0, 0.0, 0.0]) - kd * (s.J_b @ s.qd)
                tau = s.bias + s.J_b.T @ w
            else:
                tau = s.bias + sinusoid(k, sc.dt, len(s.qd))
            q, qd, M_pb, h = s.q, s.qd, s.M - np.diag(pb.A), s.bias
            s = pb.step(tau)
            acc = (s.qd - qd) / sc.dt
            # the generalized contact force PyBullet applied in this step (zero in free space)
            tau_c = M_pb @ acc - pb.sent_torque + h
            ref = pin.aba(plant.model, plant.data, q, qd, tau - pb.D * qd + tau_c)
            err[k] = np.abs(acc - ref).max()
            ref_n[k] = np.abs(ref).max()
            contact_n[k] = np.abs(
                ref - pin.aba(plant.model, plant.data, q, qd, tau - pb.D * qd)
            ).max()
        whole = float(err.max() / max(ref_n.max(), 1e-300))
        late = slice(n // 2, n)
        scale = contact_n[late] if press else ref_n[late]
        steady = float(np.sqrt(np.mean(err[late] ** 2)) / max(np.sqrt(np.mean(scale**2)), 1e-300))
        return whole, steady
    finally:
        pb.close()
