"""PyBullet backend: a scene in PyBullet, one :class:`RobotState` per control step.

docs/engines.md explains every choice below, with what was measured and what else was tried.

Scene: the robot as one Bullet multibody built from Pinocchio's model of the shared URDF
(:mod:`gufic_bench.backends.pybullet.robot`), fixed base, the tool pads its only collision shapes; the
velocity motors, link damping and Bullet's joint damping switched off (−Dq̇ is applied in
:meth:`PybulletBackend.step`); floor and surfaces static bodies (:func:`add_surface`: a
primitive, or a convex hull per convex piece; ids in ``env``, names in ``env_names``); a
private DIRECT physics client per backend.

Step: PyBullet has no rotor armature, so the torque is pre-shaped with Pinocchio (one ABA):

    τ' = τ − Dq̇ − A_eff q̈*,    q̈* = (M + A_eff)⁻¹(τ − Dq̇ − h + τ̂_c),

A_eff = A + dt·D with implicit damping (as MuJoCo's Euler integrator), and τ̂_c the previous
step's generalized contact force (``armature_preshaping = "contact"``) or zero (``"free"``).

Snapshot: q, q̇ at x_{k+1} (one ``getJointStates``); p, R, J_b, M (armature included) and the
bias from Pinocchio at that state. ``contact_wrench``, ``wrench`` and ``in_contact`` describe the
step just taken, from the generalized contact force recovered exactly from Bullet's update,

    τ_c = M(q_k)q̈_k + h(x_k) − τ',   q̈_k = (q̇_{k+1} − q̇_k)/dt   (one RNEA pass),

``contact_wrench`` = −J_b⁻ᵀτ_c (every constraint row is a pad contact, and the pads sit on
link6), ``wrench`` = that plus Newton–Euler for the tool below the sensor (both only when
|τ_c|∞ > :data:`CONTACT_TORQUE_FLOOR`, else the free-motion values). ``contact`` (the contact
record, :mod:`gufic_bench.seam.contact_summary`) comes from Bullet's contact points of the step
(``getContactPoints``: normal and two lateral friction forces, distance, position), and
``in_contact`` from its normal force.

Contact models ``[contact.pybullet.models.<name>]``, ``kind`` = "rigid" or "compliant" (implied by
a model so named): ``lateral_friction``, ``spinning_friction``, ``rolling_friction`` (the pad-surface
coefficients; the environment gets Bullet's neutral values, so the combined ones are exactly
these), ``restitution``, ``solver_iterations``, ``solver_residual_threshold``; rigid adds
``contact_erp``; compliant adds ``contact_stiffness`` and ``contact_damping`` per contact point
(2k and d/2 on each side: combined, k and d); optional ``armature_preshaping``,
``damping_integration`` ("implicit", "explicit") and ``contact_slop`` (m, Bullet's
``contactSlop``: the penetration it leaves uncorrected, 1e-5 m by default).
"""

from __future__ import annotations

import time
from functools import partial
from importlib.metadata import PackageNotFoundError, version
from typing import Any, ClassVar

import numpy as np
import pinocchio as pin

from gufic_bench.config.scene import Scene
from gufic_bench.maths.linalg import wrench_of_torque
from gufic_bench.seam import contact_summary
from gufic_bench.seam.backend import Backend, RobotState
from gufic_bench.seam.passive import passive_torque

from ..pinocchio_model import PinocchioModel
from ..robot_model import RobotDescription, load_robot
from .bullet import BulletClient, connect, pybullet
from .contact import (
    PRESHAPING,
    PybulletContact,
    contact_record,
    point_rows,
    read_contact_model,
)
from .robot import (
    build_multibody,
    subtree_inertia,
    tool_collision_shapes,
)
from .surfaces import SURFACE_BUILDERS, add_surface

# ---------------------------------------------------------------------------------------------


_ZERO6 = np.zeros(6)
_ZERO6.flags.writeable = False
#: |τ_c| (N·m) above which a step had a contact force. The recovery of τ_c leaves rounding only
#: in free motion (≤ 1.1e-12 N·m over the paper scenarios) and the weakest contact step of the
#: paper scenarios gives 3e-4 N·m (measured): four orders of magnitude either side.
CONTACT_TORQUE_FLOOR = 1e-8


class PybulletBackend(Backend):
    """A scenario simulated by PyBullet (one private physics world), with Pinocchio for M, bias
    and the TCP kinematics. Holds no control law."""

    name: ClassVar[str] = "pybullet"
    surface_kinds = tuple(SURFACE_BUILDERS)
    builds_convex_pieces = True

    def __init__(
        self,
        scene: Scene,
        contact_model: str | None = None,
        armature_preshaping: str | None = None,
    ) -> None:
        """``armature_preshaping`` ("contact" or "free") overrides the contact model's choice."""
        self.scene = scene
        self.robot: RobotDescription = load_robot(scene.robot_dir)
        self.contact: PybulletContact = read_contact_model(scene, contact_model)
        mode = armature_preshaping or self.contact.armature_preshaping
        if mode not in PRESHAPING:
            raise ValueError(
                f"armature_preshaping must be one of {', '.join(PRESHAPING)}, got {mode!r}"
            )
        self.armature_preshaping = mode
        self.pin = PinocchioModel(self.robot, scene.gravity)
        self.dt = scene.dt
        # The plant the pre-shaping realises: armature A, plus dt·D with implicit damping.
        self.implicit_damping = self.contact.damping_integration == "implicit"
        a_eff = self.pin.armature + (self.dt * self.pin.damping if self.implicit_damping else 0.0)
        self._plant = PinocchioModel(self.robot, scene.gravity, armature=a_eff)
        self._A_eff = a_eff
        self.D = self.pin.damping.copy()  # −Dq̇ is applied in step(), Bullet's damping is off
        self._neg_D = -self.D
        self.A = self.pin.armature.copy()
        model = self.pin.model
        # Bullet link i - 1 is Pinocchio joint i; the TCP is rigidly attached to one of them.
        tcp = model.frames[self.pin.tcp_frame]
        self.joints = list(range(self.robot.nq))
        self.tcp_link = tcp.parentJoint - 1
        self.tcp_placement = tcp.placement.copy()  # TCP in that link's frame
        # The F/T sensor's load: the tool below the sensor, a spatial inertia in that joint's
        # frame, moved by the rigid-body model (no armature: Bullet's own M and h).
        self._tool = subtree_inertia(model, self.robot.sensor_body, pin.SE3.Identity())
        self._rigid = PinocchioModel(self.robot, scene.gravity, armature=np.zeros(self.robot.nq))
        self._inv_dt = 1.0 / self.dt
        self.client: BulletClient | None = connect()
        shapes = tool_collision_shapes(self.robot, model)
        self.body = build_multibody(self.client._client, self.robot, model, shapes)
        self.tool_links = sorted({s.joint - 1 for s in shapes})
        self._configure_robot()
        self.env, self.env_names = self._build_environment()
        self._configure_world()
        self._bind_calls()
        self._coriolis = False
        self._contact_aware = mode == "contact"
        n = self.robot.nq
        self._zero = np.zeros(n)
        self._t = 0.0
        self._q, self._qd = np.zeros(n), np.zeros(n)
        self._wrench = np.zeros(6)
        self._contact_wrench = _ZERO6
        self._rows = None  # Bullet's contact points of the last step (pybullet_contact.point_rows)
        self._tau_c = self._zero  # generalized contact force of the last step (τ̂_c)
        self.sent_torque = self._zero  # the pre-shaped torque of the last step
        self._J_b = np.zeros((6, n))  # J_b(q_k), kept for the step that leaves x_k

    @classmethod
    def check_scene(cls, scene: Scene, contact_model: str | None) -> None:
        """Every surface kind is one this backend builds; the contact model is valid."""
        super().check_scene(scene, contact_model)
        read_contact_model(scene, contact_model)

    # --- scene -----------------------------------------------------------------------------

    def _configure_robot(self) -> None:
        c, b, k = self.client, self.body, self.contact
        off = [0.0] * len(self.joints)
        c.setJointMotorControlArray(b, self.joints, pybullet.VELOCITY_CONTROL, forces=off)
        for link in range(-1, c.getNumJoints(b)):
            c.changeDynamics(b, link, linearDamping=0.0, angularDamping=0.0)
            if link >= 0:
                c.changeDynamics(b, link, jointDamping=0.0)  # −Dq̇ is applied in step()
        for link in self.tool_links:
            c.changeDynamics(
                b, link, lateralFriction=k.lateral_friction, spinningFriction=k.spinning_friction,
                rollingFriction=k.rolling_friction, restitution=k.restitution,
            )  # fmt: skip
            self._set_compliance(b, link)

    def _set_compliance(self, body: int, link: int) -> None:
        """Compliant model: 2k and d/2 on each side of a contact (combined: k and d)."""
        k = self.contact
        if k.kind == "compliant":
            self.client.changeDynamics(
                body, link, contactStiffness=2.0 * k.contact_stiffness,
                contactDamping=0.5 * k.contact_damping,
            )  # fmt: skip

    def _build_environment(self) -> tuple[tuple[int, ...], tuple[str, ...]]:
        """The floor (plane z = 0) and every surface of the scene, static bodies: (their ids,
        their names: ``floor``, then each surface's, one per body)."""
        c = self.client
        plane = c.createCollisionShape(pybullet.GEOM_PLANE)
        built = [(c.createMultiBody(0.0, plane, basePosition=[0, 0, 0]), "floor")]
        for s in self.scene.surfaces:
            built += add_surface(c, s)
        bodies, names = zip(*built, strict=True)
        for env in bodies:
            # Neutral elements of Bullet's combination rules (module docstring).
            c.changeDynamics(
                env, -1, lateralFriction=1.0, spinningFriction=0.0, rollingFriction=0.0,
                restitution=1.0,
            )  # fmt: skip
            self._set_compliance(env, -1)
        return tuple(bodies), tuple(names)

    def _configure_world(self) -> None:
        c, k = self.client, self.contact
        c.setTimeStep(self.dt)
        c.setGravity(*self.scene.gravity)
        params: dict[str, Any] = {
            "numSolverIterations": k.solver_iterations,
            "solverResidualThreshold": k.solver_residual_threshold,
            "numSubSteps": 0,
        }
        if k.kind == "rigid":
            params["contactERP"] = k.contact_erp
        if k.contact_slop is not None:
            params["contactSlop"] = k.contact_slop
        c.setPhysicsEngineParameter(**params)

    def _bind_calls(self) -> None:
        """The per-step engine calls, bound once to this client and body."""
        cid, b = self.client._client, self.body
        self._send = partial(
            pybullet.setJointMotorControlArray, b, self.joints, pybullet.TORQUE_CONTROL,
            physicsClientId=cid,
        )  # fmt: skip
        self._advance = self._advance_untimed = partial(
            pybullet.stepSimulation, physicsClientId=cid
        )
        self._states = partial(pybullet.getJointStates, b, self.joints, physicsClientId=cid)
        self._points = partial(pybullet.getContactPoints, bodyA=b, physicsClientId=cid)

    # --- stepping --------------------------------------------------------------------------

    def reset(self, q: np.ndarray) -> RobotState:
        """At rest at ``q``, t = 0: the sensor reads the tool's static load (module docstring)."""
        c, b = self.client, self.body
        for j, qj in zip(self.joints, q, strict=True):
            c.resetJointState(b, j, float(qj), 0.0)
        self._t = 0.0
        self._q = np.array(q, dtype=float)
        self._qd = np.zeros(self.robot.nq)
        self._rows = None
        self._contact_wrench = _ZERO6
        self._tau_c = self._zero
        _, self._wrench = self._inverse_dynamics(self._q, self._qd, self._zero)  # at rest
        self._passive = self._zero
        return self._state()

    def step(self, tau: np.ndarray) -> RobotState:
        """Apply ``tau`` (N·m) for one dt through the armature pre-shaping (module docstring)."""
        q, qd = self._q, self._qd
        u = tau - self.D * qd
        # q̈* = (M + A_eff)⁻¹(τ − Dq̇ − h + τ̂_c): Pinocchio's ABA with armature.
        plant = self._plant
        qdd_star = pin.aba(plant.model, plant.data, q, qd, u + self._tau_c)
        tau_pb = u - self._A_eff * qdd_star
        self.sent_torque = tau_pb  # what PyBullet integrates (for diagnostics)
        self._send(forces=tau_pb.tolist())
        self._advance()
        self._t += self.dt
        pos, vel, _, _ = zip(*self._states(), strict=True)
        self._q, self._qd = np.array(pos), np.array(vel)
        points = self._points()
        self._rows = point_rows(points) if points else None
        # the damping the step realised: −Dq̇_k in u, plus −dt·D q̈* through A_eff if implicit
        damped = self._qd if self.implicit_damping else qd
        self._passive = passive_torque(self._neg_D, damped, np.empty(len(damped)))
        self._measure(q, qd, tau_pb)
        return self._state()

    def _measure(self, q: np.ndarray, qd: np.ndarray, tau_pb: np.ndarray) -> None:
        """Contact force, contact flag and F/T wrench of the step just taken from x_k = (q, q̇)
        (module docstring): τ_c = M(q_k)q̈_k + h(x_k) − τ' with q̈_k = (q̇_{k+1} − q̇_k)/dt,
        one RNEA pass of the rigid model, then the contact wrench through J_b(q_k)ᵀ."""
        qdd = (self._qd - qd) * self._inv_dt
        tau_rigid, load = self._inverse_dynamics(q, qd, qdd)
        tau_c = tau_rigid - tau_pb
        if max(map(abs, tau_c.tolist())) > CONTACT_TORQUE_FLOOR:
            # τ_c = J_bᵀ W_env: W_env the wrench the environment exerts on the tool.
            self._contact_wrench = -wrench_of_torque(self._J_b, tau_c)
            self._wrench = load + self._contact_wrench
        else:
            tau_c = self._zero
            self._contact_wrench = _ZERO6
            self._wrench = load
        if self._contact_aware:
            self._tau_c = tau_c

    def _inverse_dynamics(
        self, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """(M(q)q̈ + h(q, q̇) of the rigid model, the wrench link6 exerts on the tool to move it
        so), from one RNEA pass. The wrench is Newton-Euler for the tool, I (a − g) + v ×* I v,
        with v and a − g the velocity and the acceleration minus gravity of the joint frame
        that carries it (the pass leaves them in data.v and data.a_gf), moved to the TCP frame."""
        m, d = self._rigid.model, self._rigid.data
        tau = pin.rnea(m, d, q, qd, qdd) + 0.0  # a copy: data.tau is overwritten by the next pass
        Y, j = self._tool, self.tcp_link + 1
        load = self.tcp_placement.actInv(Y * d.a_gf[j] + Y.vxiv(d.v[j])).vector.copy()
        return tau, load

    def _state(self) -> RobotState:
        """The snapshot of the current state (Pinocchio terms at x_{k+1}; J_b kept for the next
        step's contact wrench)."""
        p, R, J_b, M, bias = self.pin.compute(self._q, self._qd)
        self._J_b = J_b
        rows = self._rows
        record = (
            contact_summary.empty()
            if rows is None
            else contact_record(rows, self.contact.lateral_friction, p, R, J_b, self._qd)
        )
        C = J_dot = None
        if self._coriolis:
            C, J_dot = self.pin.coriolis(self._q, self._qd)
        # _q, _qd and _wrench are fresh arrays every step (never written in place): the
        # snapshot may own them without copies.
        return RobotState(
            t=self._t, q=self._q, qd=self._qd, p=p, R=R, J_b=J_b, M=M, bias=bias,
            wrench=self._wrench,
            in_contact=bool(contact_summary.in_contact(record)),
            contact_wrench=self._contact_wrench, C=C, J_b_dot=J_dot,
            passive_torque=self._passive, contact=record,
        )

    @classmethod
    def diagnostics(cls, scene: Scene) -> dict:
        """The armature residual of the default pre-shaping (backends/equivalence.py): PyBullet's
        joint accelerations against Pinocchio's forward dynamics with armature under the same
        torques, 1 s in free space and 1 s pressing 10 N on the surface (relative)."""
        from .armature import armature_residual

        out = {}
        for label, press in (("free_space", False), ("pressing", True)):
            whole, steady = armature_residual(cls, scene, "contact", press)
            out[label] = {"max_rel": whole, "steady_rms_rel": steady}
        return {"armature_preshaping": "contact", "armature_residual": out}

    def enable_coriolis(self) -> None:
        """C(q, q̇) and J̇_b from the same Pinocchio model as the rest of the snapshot."""
        self._coriolis = True

    def enable_engine_clock(self) -> None:
        """Time ``stepSimulation`` inside :meth:`step` (Backend.enable_engine_clock)."""
        self.engine_seconds = 0.0
        advance, clock = self._advance_untimed, time.perf_counter

        def timed() -> None:
            t0 = clock()
            advance()
            self.engine_seconds += clock() - t0

        self._advance = timed

    def start_clearance(self, q: np.ndarray) -> tuple[float, str, str]:
        """The closest (tool link, environment body) pair at ``q`` by getClosestPoints; the
        joints are put back where they were."""
        c, b = self.client, self.body
        held = [(s[0], s[1]) for s in c.getJointStates(b, self.joints)]
        for j, qj in zip(self.joints, q, strict=True):
            c.resetJointState(b, j, float(qj), 0.0)
        best = (np.inf, "", "")
        for link in self.tool_links:
            for env, name in zip(self.env, self.env_names, strict=True):
                for cp in c.getClosestPoints(b, env, 1.0, linkIndexA=link):
                    if cp[8] < best[0]:
                        best = (float(cp[8]), f"tool link {link}", name)
        for j, (qj, vj) in zip(self.joints, held, strict=True):
            c.resetJointState(b, j, qj, vj)
        return best

    def bare_step_seconds(self, n: int) -> float:
        """``n`` plain ``stepSimulation`` calls with zero joint torque (velocity motors stay
        off; no pre-shaping, no snapshot, no state read)."""
        self._send(forces=[0.0] * len(self.joints))  # applied torques last one step
        advance, clock = self._advance_untimed, time.perf_counter
        t0 = clock()
        for _ in range(n):
            advance()
        return clock() - t0

    # --- queries ---------------------------------------------------------------------------

    def kinematics(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """TCP pose (p, R) and body Jacobian J_b at ``q`` (Pinocchio; the simulation is untouched)."""
        return self.pin.kinematics(np.asarray(q, dtype=float))

    @staticmethod
    def versions() -> dict[str, str]:
        out = {"pybullet_api": str(pybullet.getAPIVersion()), "pinocchio": pin.__version__}
        for dist in ("pybullet", "pin"):
            try:
                out[dist] = version(dist)
            except PackageNotFoundError:
                pass
        return out

    @property
    def joint_limits(self) -> tuple[np.ndarray, np.ndarray]:
        m = self.pin.model
        return m.lowerPositionLimit.copy(), m.upperPositionLimit.copy()

    def close(self) -> None:
        """Disconnect this backend's physics world (idempotent)."""
        if self.client is not None:
            try:
                self.client.disconnect()
            except pybullet.error:
                pass
            self.client = None
