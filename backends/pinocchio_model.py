"""Pinocchio model of the shared robot description: M(q), bias, TCP pose and body Jacobian.

Built from the same URDF every engine loads (:func:`gufic_bench.backends.robot_model.load_robot`), with
``model.armature`` set from ``robot.toml``. Fixed joints (F/T adapter, TCP, fingers) become
Pinocchio frames; their inertia is lumped into link6, which is what the other engines compute.

Conventions, the same as :class:`gufic_bench.seam.backend.RobotState`:

* ``J_b`` is Pinocchio's ``LOCAL`` frame Jacobian of the TCP frame: rows (v, ω) of the TCP
  frame's twist expressed in the TCP frame, linear rows first (checked against MuJoCo in
  ``tests/test_pybullet_backend.py``).
* ``M`` from ``crba`` (armature on the diagonal, Pinocchio ≥ 3 honours ``model.armature``);
  crba fills the upper triangle only, so it is mirrored here.
* ``bias`` = ``nonLinearEffects`` = C(q, q̇)q̇ + g(q), without joint damping.

Cost per call on this machine class (2 cores, Python 3.11, pin 4.1): ≈6 µs for ``compute``
(WORLD-convention crba, which leaves oMi and the joint Jacobians behind, + nonLinearEffects +
getFrameJacobian + one frame placement, copies included); ``computeAllTerms`` alone is ≈5 µs.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from .robot_model import RobotDescription

_LOCAL = pin.ReferenceFrame.LOCAL
_WORLD = pin.Convention.WORLD


class PinocchioModel:
    """Rigid-body quantities of one robot; one instance per thread (it owns its ``pin.Data``)."""

    def __init__(
        self,
        robot: RobotDescription,
        gravity: tuple[float, float, float],
        armature: np.ndarray | None = None,
    ) -> None:
        """``armature`` overrides robot.toml's (e.g. an effective armature A + dt·D)."""
        self.robot = robot
        self.model: pin.Model = pin.buildModelFromUrdf(str(robot.urdf_path))
        m = self.model
        names = [m.names[i] for i in range(1, m.njoints)]
        if tuple(names) != robot.joints or m.nq != robot.nq or m.nv != robot.nq:
            raise RuntimeError(f"Pinocchio joints {names} do not match robot.toml {robot.joints}")
        self.armature = np.array(robot.armature if armature is None else armature, dtype=float)
        m.armature[:] = self.armature
        m.gravity.linear[:] = gravity
        #: URDF joint damping D (N·m·s/rad), a vector; never applied inside Pinocchio calls.
        self.damping = np.array(m.damping, dtype=float).copy()
        self.data: pin.Data = m.createData()
        self.tcp_frame = m.getFrameId(robot.tcp_link)
        if self.tcp_frame >= len(m.frames):
            raise RuntimeError(f"frame '{robot.tcp_link}' not found in the Pinocchio model")
        self.nv = m.nv
        il = np.tril_indices(m.nv, -1)
        self._lower, self._upper = il[0] * m.nv + il[1], il[1] * m.nv + il[0]  # flat (i,j), (j,i)
        self._mirror = self._crba_leaves_lower_triangle_stale()

    def _crba_leaves_lower_triangle_stale(self) -> bool:
        """Pinocchio's C++ crba fills the upper triangle of data.M only; some Python bindings
        (pin 4) mirror it already. Find out once, so the per-step copy mirrors only if needed."""
        d = self.model.createData()
        d.M[:] = np.nan
        pin.crba(self.model, d, pin.neutral(self.model), _WORLD)
        return not np.all(np.isfinite(d.M)) or not np.array_equal(d.M, d.M.T)

    def _symmetric_M(self) -> np.ndarray:
        """Copy of data.M, symmetric (lower triangle mirrored from the upper one if needed)."""
        M = self.data.M.copy()
        if self._mirror:
            flat = M.reshape(-1)
            flat[self._lower] = flat[self._upper]
        return M

    def compute(
        self, q: np.ndarray, qd: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(p, R, J_b, M, bias) at (q, q̇); M includes the armature. Arrays are fresh copies."""
        m, d = self.model, self.data
        # WORLD-convention crba also leaves the joint placements oMi and the joint Jacobians
        # data.J behind, so the frame Jacobian and placement below need no second pass.
        pin.crba(m, d, q, _WORLD)
        M = self._symmetric_M()
        bias = pin.nonLinearEffects(m, d, q, qd).copy()
        J = pin.getFrameJacobian(m, d, self.tcp_frame, _LOCAL)
        oMf = pin.updateFramePlacement(m, d, self.tcp_frame)
        return oMf.translation.copy(), oMf.rotation.copy(), J, M, bias

    def kinematics(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(p, R, J_b) of the TCP at ``q``."""
        m, d = self.model, self.data
        pin.computeJointJacobians(m, d, q)  # oMi and data.J
        J = pin.getFrameJacobian(m, d, self.tcp_frame, _LOCAL)
        oMf = pin.updateFramePlacement(m, d, self.tcp_frame)
        return oMf.translation.copy(), oMf.rotation.copy(), J

    def aba(self, q: np.ndarray, qd: np.ndarray, tau: np.ndarray) -> np.ndarray:
        """Forward dynamics q̈ of (M + A)q̈ = τ − h (armature included, damping not: put −Dq̇
        into ``tau`` for the damped plant)."""
        return pin.aba(self.model, self.data, q, qd, tau).copy()

    def coriolis(self, q: np.ndarray, qd: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(C(q, q̇), J̇_b): the Coriolis matrix in Christoffel form (Ṁ − 2C skew-symmetric;
        the armature adds none) and the time derivative of the TCP body Jacobian."""
        m, d = self.model, self.data
        C = pin.computeCoriolisMatrix(m, d, q, qd).copy()
        pin.computeJointJacobiansTimeVariation(m, d, q, qd)
        Jdot = pin.getFrameJacobianTimeVariation(m, d, self.tcp_frame, _LOCAL).copy()
        return C, Jdot
