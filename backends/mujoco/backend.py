"""MuJoCo backend: the scenario's scene in MuJoCo, one :class:`RobotState` per control step.

Timing of one :meth:`MujocoBackend.step` (the mj_step1 / mj_step2 split):

1. ``tau`` goes to ``qfrc_applied`` (no actuators: nothing clips or filters the torque).
2. ``mj_step2`` at the current state x_k: actuation, acceleration, constraint solve, the
   acceleration-stage sensors (the F/T force and torque), then integration to x_{k+1}.
3. ``mj_step1`` at x_{k+1}: kinematics, M(q), bias, collision detection.

So in the returned snapshot q, q̇, g, J_b, M and bias belong to x_{k+1} at t_{k+1}, whereas
``wrench`` and ``in_contact`` come from the constraint solve of the step just taken, i.e. they
describe x_k under ``tau``. That is what the published setup reads (its controller samples
sensordata after mj_step); the core's F/T filter adds one more step of delay on top.

``contact_wrench`` comes from the constraint's joint force ``qfrc_constraint`` of that solve:
every contact in this scene involves a tool pad (collision filtering in
:mod:`gufic_bench.backends.mujoco.scene`), rigidly attached to the TCP's body, so
τ_c = J_b(q_k)ᵀ W with W the environment's wrench on the tool, and the tool's wrench on the
environment is −J_b(q_k)⁻ᵀ τ_c (:mod:`gufic_bench.backends.mujoco.snapshot`). The scene has no
other constraint than contacts and joint limits, and a run stops at a joint limit. The same
wrench summed over MuJoCo's contact list (:meth:`MujocoBackend.contact_list_wrench`) agrees to
1e-12 (tests/test_mujoco_backend.py); the constraint force is what a batch of worlds can read
(:mod:`gufic_bench.backends.mujoco.batch`), so both adapters use it.

``contact`` (the contact record, :mod:`gufic_bench.seam.contact_summary`) comes from MuJoCo's contact
sensors of the same solve, one per pad–environment pair (contact force in the contact frame,
distance, position, normal and tangent of each contact, the strongest eight per pair), and
``in_contact`` from its normal force.
"""

from __future__ import annotations

import time
from typing import ClassVar

import mujoco
import numpy as np

from gufic_bench.base.errors import BackendUnavailable, EngineFailure
from gufic_bench.config.scene import Scene
from gufic_bench.maths.se3 import cross
from gufic_bench.seam.backend import Backend, RobotState
from gufic_bench.seam.contact_summary import in_contact
from gufic_bench.seam.passive import passive_torque

from ..robot_model import RobotDescription, load_robot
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

_ZERO6 = np.zeros(6)
_ZERO6.flags.writeable = False

class MujocoBackend(Backend):
    """A scenario simulated by MuJoCo. Holds no control law."""

    name: ClassVar[str] = "mujoco"
    surface_kinds = tuple(scene.SURFACE_BUILDERS)
    builds_convex_pieces = True

    def __init__(self, world: Scene, contact_model: str | None = None) -> None:
        self.scene = world
        self.robot: RobotDescription = load_robot(world.robot_dir)
        self.contact: scene.MujocoContact = scene.contact_model(world, contact_model)
        self.spec = scene.build_spec(world, self.robot, self.contact)
        self.model: mujoco.MjModel = self.spec.compile()
        self.data = mujoco.MjData(self.model)
        self._kin = mujoco.MjData(self.model)  # scratch data for kinematics(q)
        m = self.model
        self.nv = m.nv
        if m.nv != self.robot.nq or m.nq != self.robot.nq:
            raise RuntimeError(f"MuJoCo model has nq={m.nq}, nv={m.nv}; expected {self.robot.nq}")
        adr = [int(m.joint(j).qposadr[0]) for j in self.robot.joints]
        if adr != list(range(self.robot.nq)):  # q order is the URDF chain order: no permutation
            raise RuntimeError(f"joint order {self.robot.joints} maps to qpos {adr}")
        self._site = int(m.site(scene.TCP_SITE).id)
        f, t = m.sensor(scene.FORCE_SENSOR), m.sensor(scene.TORQUE_SENSOR)
        f_adr, t_adr = int(f.adr[0]), int(t.adr[0])
        if t_adr != f_adr + 3:
            raise RuntimeError("force and torque sensors are expected to be adjacent")
        self._w_slice = slice(f_adr, f_adr + 6)
        # Engine buffers, viewed once (a binding attribute access allocates a new view).
        d = self.data
        self._qpos, self._qvel, self._qfrc = d.qpos, d.qvel, d.qfrc_applied
        self._site_xpos, self._site_xmat = d.site_xpos[self._site], d.site_xmat[self._site]
        self._bias, self._sensordata = d.qfrc_bias, d.sensordata
        self._qfrc_constraint = d.qfrc_constraint
        #: Joint damping D: every integrator of the scene applies it implicitly (−D q̇_{k+1}).
        self._neg_damping = -m.dof_damping
        self._cdof, self._M_csr = d.cdof, d.M
        self._chain, self._c_root = tcp_chain(m, self._site), d.subtree_com[tcp_root(m, self._site)]
        self._M_index = (m.M_rowadr, m.M_rownnz, m.M_colind)
        self._wrench = np.zeros(6)
        #: The contact sensors (sensordata address, μ of the pair) and the sensor readings of
        #: the last solve (copied: mj_step1 must not be able to touch them).
        self._cs_adr, self._cs_mu = contact_sensors(m)
        self._sensors = d.sensordata.copy()
        self._coriolis = None  # a PinocchioModel once enable_coriolis() was called
        self._contact_wrench = _ZERO6
        self._f6 = np.zeros(6)
        self._step1, self._step2 = mujoco.mj_step1, mujoco.mj_step2  # wrapped by the engine clock
        self._log: list[str] = []
        take_warnings()  # those of building the model belong to no run
        tool = {int(m.body(name).id) for name in self.robot.tool_collision_links}
        self._pad_geoms = frozenset(
            g for g in range(m.ngeom) if int(m.geom_bodyid[g]) in tool and m.geom_contype[g]
        )

    @classmethod
    def check_scene(cls, world: Scene, contact_model: str | None) -> None:
        """Every surface is one MuJoCo builds (a primitive or convex pieces); the MuJoCo contact
        model is valid."""
        super().check_scene(world, contact_model)
        scene.contact_model(world, contact_model)

    # --- stepping --------------------------------------------------------------------------

    def reset(self, q: np.ndarray) -> RobotState:
        """At rest at ``q``, t = 0, no applied torque; wrench and contact from mj_forward."""
        m, d = self.model, self.data
        mujoco.mj_resetData(m, d)
        self._qpos[:] = q
        mujoco.mj_forward(m, d)
        self._J_b = self._jacobian()
        self._read_constraint_stage()
        return self._snapshot()

    def step(self, tau: np.ndarray) -> RobotState:
        """Apply ``tau`` (N·m) for one dt; see the module docstring for the timing."""
        m, d = self.model, self.data
        self._qfrc[:] = tau
        self._step2(m, d)
        self._read_constraint_stage()
        self._step1(m, d)
        if WARNINGS:
            self._warned()
        return self._snapshot()

    def _warned(self) -> None:
        """Keep MuJoCo's warnings of this step in the run's log; a reset of the simulation
        (MuJoCo's answer to an unstable state) ends the run."""
        new = take_warnings()
        self._log += new
        reset = [w for w in new if RESET_WARNING in w]
        if reset:
            raise EngineFailure(f"MuJoCo: {reset[0]} (MuJoCo reset the simulation)")

    def engine_log(self) -> list[str]:
        """MuJoCo's warnings during this run (Backend.engine_log)."""
        if WARNINGS:
            self._log += take_warnings()
        return list(self._log)

    def enable_engine_clock(self) -> None:
        """Time mj_step2 and mj_step1 inside :meth:`step` (Backend.enable_engine_clock)."""
        self.engine_seconds = 0.0
        clock = time.perf_counter

        def timed(call):
            def run(m: mujoco.MjModel, d: mujoco.MjData) -> None:
                t0 = clock()
                call(m, d)
                self.engine_seconds += clock() - t0

            return run

        self._step1, self._step2 = timed(mujoco.mj_step1), timed(mujoco.mj_step2)

    def _read_constraint_stage(self) -> None:
        """F/T wrench, contact flag and contact wrench from the constraint solve just done, at
        the state whose body Jacobian is ``self._J_b`` (module docstring)."""
        self._sensors = self._sensordata.copy()
        self._wrench = self._sensors[self._w_slice]  # (force, torque), adjacent
        tau_c = self._qfrc_constraint
        self._contact_wrench = (
            contact_wrench_from_constraint(self._J_b, tau_c.copy()) if tau_c.any() else _ZERO6
        )

    def contact_list_wrench(self) -> np.ndarray:
        """The contact wrench summed over MuJoCo's contact list of the last solve (call right
        after mj_step2 or mj_forward, before mj_step1 remakes the list): the cross-check of
        :meth:`_read_constraint_stage`'s."""
        return self._sum_contacts(self.data.ncon)

    def _sum_contacts(self, ncon: int) -> np.ndarray:
        """Σ over contacts of the force and moment the pads exert on the environment, about the
        TCP, in the TCP frame (state x_k: kinematics not yet advanced by mj_step1)."""
        m, d = self.model, self.data
        f6 = self._f6
        F = np.zeros(3)
        T = np.zeros(3)
        p = self._site_xpos
        for i in range(ncon):
            c = d.contact[i]
            mujoco.mj_contactForce(m, d, i, f6)  # in the contact frame: on geom2 from geom1
            frame = c.frame.reshape(3, 3)  # rows: normal (geom1 -> geom2), tangents
            f, t = frame.T @ f6[:3], frame.T @ f6[3:]
            if c.geom1 in self._pad_geoms:  # pad is geom1: it exerts +f on the environment
                sign = 1.0
            else:
                sign = -1.0
            F += sign * f
            T += sign * (cross(c.pos - p, f) + t)
        Rt = self._site_xmat.reshape(3, 3).T
        return np.concatenate((Rt @ F, Rt @ T))

    def _jacobian(self) -> np.ndarray:
        R = self._site_xmat.reshape(3, 3)
        return body_jacobian(self._cdof, self._chain, self._site_xpos, self._c_root, R)

    def _snapshot(self) -> RobotState:
        """Copies of the engine state after the position/velocity stage (mj_step1/mj_forward)."""
        d = self.data
        R = self._site_xmat.reshape(3, 3).copy()
        J_b = self._J_b = body_jacobian(self._cdof, self._chain, self._site_xpos, self._c_root, R)
        M = full_inertia(self._M_csr, *self._M_index)  # dense M(q), armature included
        q, qd = self._qpos.copy(), self._qvel.copy()
        p = self._site_xpos.copy()
        record = contact_record(
            self._sensors, self._cs_adr, self._cs_mu, scene.CONTACT_SLOTS, scene.CONTACT_SLOT, p,
            R, J_b, qd,
        )  # fmt: skip
        C = J_dot = None
        if self._coriolis is not None:
            C, J_dot = self._coriolis.coriolis(q, qd)
        return RobotState(
            t=d.time, q=q, qd=qd, p=p, R=R, J_b=J_b, M=M, bias=self._bias.copy(),
            wrench=self._wrench, in_contact=bool(in_contact(record)),
            contact_wrench=self._contact_wrench, C=C, J_b_dot=J_dot,
            passive_torque=passive_torque(self._neg_damping, qd, np.empty(len(qd))),
            contact=record,
        )

    def enable_coriolis(self) -> None:
        """C(q, q̇) and J̇_b from Pinocchio on the same URDF (MuJoCo offers C q̇ only; the two
        models agree to 1e-15, tests/test_mujoco_backend.py)."""
        try:
            from ..pinocchio_model import PinocchioModel
        except ModuleNotFoundError as exc:
            raise BackendUnavailable(
                "the exact Coriolis term on MuJoCo needs Pinocchio: pip install 'gufic_bench[pybullet]'"
            ) from exc
        self._coriolis = PinocchioModel(self.robot, tuple(self.scene.gravity))

    # --- queries ---------------------------------------------------------------------------

    def kinematics(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """TCP pose (p, R) and body Jacobian J_b at ``q``, computed on scratch data."""
        m, k = self.model, self._kin
        k.qpos[:] = q
        mujoco.mj_kinematics(m, k)
        mujoco.mj_comPos(m, k)
        jacp, jacr = np.zeros((3, self.nv)), np.zeros((3, self.nv))
        mujoco.mj_jacSite(m, k, jacp, jacr, self._site)
        R = k.site_xmat[self._site].reshape(3, 3).copy()
        return k.site_xpos[self._site].copy(), R, np.vstack((R.T @ jacp, R.T @ jacr))

    def start_clearance(self, q: np.ndarray) -> tuple[float, str, str]:
        """The closest (tool pad, environment geom) pair at ``q`` by mj_geomDistance on scratch
        data (the contact margin is not counted: this is the geometric distance)."""
        m, k = self.model, self._kin
        k.qpos[:] = q
        mujoco.mj_kinematics(m, k)
        env = [g for g in range(m.ngeom) if int(m.geom_bodyid[g]) == 0 and m.geom_contype[g]]
        best = (np.inf, "", "")
        fromto = np.zeros(6)
        for pad in sorted(self._pad_geoms):
            for g in env:
                d = float(mujoco.mj_geomDistance(m, k, pad, g, 1.0, fromto))
                if d < best[0]:
                    best = (d, m.geom(pad).name or f"geom {pad}", m.geom(g).name or f"geom {g}")
        return best

    def bare_step_seconds(self, n: int) -> float:
        """``n`` plain ``mj_step`` calls with zero applied torque (no snapshot, no sensors read)."""
        m, d = self.model, self.data
        self._qfrc[:] = 0.0
        step = mujoco.mj_step
        t0 = time.perf_counter()
        for _ in range(n):
            step(m, d)
        return time.perf_counter() - t0

    def fused_engine(self):
        """mj_step2, the constraint stage, mj_step1 and the snapshot in one compiled kernel
        (gufic_bench.backends.mujoco.fused); None without the Coriolis terms' Pinocchio pass
        only: a run that needs C and J̇_b steps through step()."""
        if self._coriolis is not None:
            return None
        from .fused import fused_engine

        return fused_engine(self)

    batched = True

    @classmethod
    def open_worlds(cls, world: Scene, contact_model: str | None, n: int, threads: int = 0):
        """``n`` worlds in lockstep (gufic_bench.backends.mujoco.batch)."""
        from .batch import MujocoWorlds

        return MujocoWorlds(cls(world, contact_model), n, threads)

    @staticmethod
    def versions() -> dict[str, str]:
        return {"mujoco": mujoco.__version__}

    @property
    def joint_limits(self) -> tuple[np.ndarray, np.ndarray]:
        r = self.model.jnt_range
        return r[:, 0].copy(), r[:, 1].copy()
