"""Drake backend: a scene in a discrete Drake MultibodyPlant, one :class:`RobotState` per step.

docs/engines.md explains the choices below, with what was measured.

Scene (:mod:`gufic_bench.backends.drake.scene`): the shared URDF through Drake's parser, rotor
armature as joint-actuator rotor inertia (it enters M exactly), URDF joint damping, the pads
the only tool collision geometry, floor and surfaces on the world body, contact model and
discrete solver from the contact-model library, time step = the scene's dt.

Step: the torque goes to the actuation input port (actuators without effort limit: nothing
clips it). Output ports are *live*: at x_k, with the torque fixed, the plant's reaction forces
and contact results are those of the discrete solve of the step x_k → x_{k+1}; the adapter reads
them, then takes the plant's discrete update (the same, cached solve) as the new state. So, as on
MuJoCo, q, q̇, pose, J_b, M and bias of the snapshot belong to x_{k+1}, while ``wrench``,
``contact_wrench`` and ``in_contact`` describe the step just taken.

Snapshot at x_{k+1}:

* p, R: the TCP frame's pose in the world;
* J_b: Drake's spatial-velocity Jacobian of the TCP frame's origin with respect to q̇, measured
  in the world and expressed in the TCP frame, rows (ω, v) reordered to (v, ω);
* M: ``CalcMassMatrix`` (rotor inertia included);
* bias = C q̇ + g = ``CalcBiasTerm`` − ``CalcGravityGeneralizedForces`` (Drake's τ_g is the
  generalized force of gravity, −g(q) in the seam's convention);
* wrench: the reaction at the F/T adapter's weld joint — the spatial force link6 applies to the
  tool subtree at the joint's child frame — moved to the TCP, in the TCP frame. That is already
  the seam's sign: pressing 10 N down reads +10 N along the tool z less the fingers' weight;
* contact_wrench: the wrench the pads exert on the environment, at the TCP in the TCP frame,
  from the step's own momentum balance (:func:`contact_wrench`; it equals the explicit sum over
  Drake's contact results, :meth:`DrakeBackend.contact_results_wrench`, to SAP's convergence);
* contact: the contact record (:mod:`gufic_bench.seam.contact_summary`) from Drake's contact results
  (:meth:`DrakeBackend._contact_points`), in_contact from its normal force;
* passive_torque: −D q̇_{k+1} with SAP (which takes joint damping implicitly), −D q̇_k with TAMSI
  (explicitly), measured against the plant's own update (tests/test_drake_backend.py).
"""

from __future__ import annotations

import time
from importlib.metadata import PackageNotFoundError, version
from typing import ClassVar

import numpy as np
import pydrake
from pydrake.multibody.tree import JacobianWrtVariable

from gufic_bench.base.errors import BackendUnavailable, EngineFailure
from gufic_bench.config.scene import Scene
from gufic_bench.maths.jit import jit
from gufic_bench.maths.linalg import wrench_of_torque
from gufic_bench.maths.se3 import cross
from gufic_bench.seam import contact_summary
from gufic_bench.seam.backend import Backend, RobotState
from gufic_bench.seam.passive import passive_torque

from ..robot_model import RobotDescription, load_robot
from . import scene as drake_scene

_ZERO6 = np.zeros(6)
_ZERO6.flags.writeable = False
_KV = JacobianWrtVariable.kV
#: How far outside the environment a hydroelastic contact's normal is read (m): on a face of a
#: convex piece the distance's gradient is undefined (Drake 1.51 returns an arbitrary one).
NORMAL_PROBE_M = 1e-6


class DrakeBackend(Backend):
    """A scenario simulated by a discrete Drake MultibodyPlant. Holds no control law."""

    name: ClassVar[str] = "drake"
    surface_kinds = tuple(drake_scene.SURFACE_BUILDERS)
    builds_convex_pieces = True

    def __init__(self, scene: Scene, contact_model: str | None = None) -> None:
        self.scene = scene
        self.robot: RobotDescription = load_robot(scene.robot_dir)
        self.contact = drake_scene.read_contact_model(scene, contact_model)
        self.world = drake_scene.build_world(scene, self.robot, self.contact)
        self.dt = scene.dt
        plant = self.plant = self.world.plant
        self.diagram = self.world.diagram
        self.root = self.diagram.CreateDefaultContext()
        self.ctx = plant.GetMyMutableContextFromRoot(self.root)
        self._scratch_root = self.diagram.CreateDefaultContext()  # for kinematics(q)
        self._scratch = plant.GetMyMutableContextFromRoot(self._scratch_root)
        n = self.robot.nq
        if plant.num_positions() != n or plant.num_velocities() != n:
            raise RuntimeError(f"Drake plant has nq={plant.num_positions()}; expected {n}")
        for i, name in enumerate(self.robot.joints):  # q order is the URDF chain order
            j = plant.GetJointByName(name)
            if j.position_start() != i or j.velocity_start() != i:
                raise RuntimeError(f"joint {name} is at q[{j.position_start()}], expected q[{i}]")
        self._world_frame = plant.world_frame()
        self._tcp = plant.GetFrameByName(self.robot.tcp_link)
        ft = self._sensor_joint(plant)
        self._ft_index = int(ft.index())
        # Pose of the weld's child frame Jc in the TCP frame (constant: both on the tool).
        X_TJ = plant.CalcRelativeTransform(self._scratch, self._tcp, ft.frame_on_child())
        self._R_TJ = X_TJ.rotation().matrix().copy()
        self._p_TJ = X_TJ.translation().copy()
        self._pad_bodies = frozenset(
            int(
                plant.GetBodyFromFrameId(
                    self.world.scene_graph.model_inspector().GetFrameId(g)
                ).index()
            )
            for g in self.world.pads
        )
        self._damping = np.array(
            [plant.GetJointByName(j).default_damping() for j in self.robot.joints]
        )
        self._neg_damping = -self._damping
        self._lower = np.array(self._urdf_limits()[0])
        self._upper = np.array(self._urdf_limits()[1])
        self._act = plant.get_actuation_input_port()
        self._fixed = self._act.FixValue(self.ctx, np.zeros(n))
        self._tau_vec = self._fixed.GetMutableData().get_mutable_value()
        self._reactions = plant.get_reaction_forces_output_port()
        self._results = plant.get_contact_results_output_port()
        self._update = plant.EvalUniquePeriodicDiscreteUpdate
        self._advance = self._advance_untimed
        self._coriolis = None
        self._wrench = np.zeros(6)
        self._contact_wrench = _ZERO6
        self._pushed = False  # some contact of the last solve carries a force
        self._no_points: tuple = (np.zeros((0, 3)),) * 3 + (np.zeros(0), np.zeros(0), 0)
        self._points = self._no_points
        self._origin = np.zeros(3)  # the TCP frame's origin, for its Jacobian
        self._passive = np.zeros(n)
        self._inv_dt = 1.0 / scene.dt
        self._last: RobotState | None = None

    def _sensor_joint(self, plant):
        """The weld joint into the robot's sensor body (its reaction is the F/T reading)."""
        body = plant.GetBodyByName(self.robot.sensor_body)
        for j in plant.GetJointIndices():
            joint = plant.get_joint(j)
            if joint.child_body().index() == body.index():
                if joint.num_velocities() != 0:
                    raise ValueError(f"{self.robot.file}: sensor_body must hang from a fixed joint")
                return joint
        raise ValueError(f"{self.robot.file}: sensor_body '{self.robot.sensor_body}' has no joint")

    def _urdf_limits(self) -> tuple[list[float], list[float]]:
        """The URDF's joint limits (the plant's are removed; drake_scene)."""
        import xml.etree.ElementTree as ET

        root = ET.parse(self.robot.urdf_path).getroot()
        limits = {}
        for j in root.findall("joint"):
            lim = j.find("limit")
            if lim is not None:
                limits[j.get("name")] = (float(lim.get("lower")), float(lim.get("upper")))
        lo = [limits.get(n, (-np.pi, np.pi))[0] for n in self.robot.joints]
        hi = [limits.get(n, (-np.pi, np.pi))[1] for n in self.robot.joints]
        return lo, hi

    @classmethod
    def check_scene(cls, scene: Scene, contact_model: str | None) -> None:
        """Every surface kind is one Drake builds; the Drake contact model is valid."""
        super().check_scene(scene, contact_model)
        drake_scene.read_contact_model(scene, contact_model)

    # --- stepping --------------------------------------------------------------------------

    def reset(self, q: np.ndarray) -> RobotState:
        """At rest at ``q``, t = 0, zero torque; wrench and contact from the solve of a first
        step under zero torque (not taken), as MuJoCo's mj_forward reading at reset."""
        self.root.SetTime(0.0)
        self.plant.SetPositions(self.ctx, np.asarray(q, dtype=float))
        self.plant.SetVelocities(self.ctx, np.zeros(self.robot.nq))
        self._set_torque(np.zeros(self.robot.nq))
        self._read_solve()
        self._contact_wrench = self.contact_results_wrench() if self._pushed else _ZERO6
        self._passive = np.zeros(self.robot.nq)
        return self._snapshot()

    def _set_torque(self, tau: np.ndarray) -> None:
        self._tau_vec.SetFromVector(tau)
        self._fixed.GetMutableData()  # marks the port's value changed (cache invalidated)

    def step(self, tau: np.ndarray) -> RobotState:
        """Apply ``tau`` (N·m) for one dt; see the module docstring for the timing."""
        last = self._last  # the snapshot of x_k
        self._set_torque(tau)
        try:
            self._read_solve()
            self._advance()
        except RuntimeError as exc:  # the discrete solver did not converge: a failed run
            first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
            raise EngineFailure(first.split(". ")[0]) from exc
        qd = self.plant.GetVelocities(self.ctx)
        damped = qd if self.contact.implicit_damping else last.qd
        self._passive = passive_torque(self._neg_damping, damped, np.empty(len(damped)))
        if self._pushed:
            self._contact_wrench = contact_wrench(
                last.M, last.bias, last.J_b, last.qd, qd, tau, self._passive, self._inv_dt
            )
        else:
            self._contact_wrench = _ZERO6
        return self._snapshot(qd)

    def _advance_untimed(self) -> None:
        """x_{k+1} from the plant's discrete update (the solve _read_solve evaluated)."""
        root = self.root
        nxt = self._update(self.ctx)
        self.ctx.SetDiscreteState(nxt.value())
        root.SetTime(root.get_time() + self.dt)

    def enable_engine_clock(self) -> None:
        """Time the discrete solve (the first output-port evaluation at x_k, which runs it) and
        the state update inside :meth:`step`."""
        self.engine_seconds = 0.0
        clock = time.perf_counter
        read = self._read_solve

        def timed_read() -> None:
            t0 = clock()
            self._reactions.Eval(self.ctx)  # the solve itself (cached for what follows)
            self.engine_seconds += clock() - t0
            read()

        def timed_advance() -> None:
            t0 = clock()
            self._advance_untimed()
            self.engine_seconds += clock() - t0

        self._read_solve = timed_read
        self._advance = timed_advance

    def _read_solve(self) -> None:
        """F/T wrench and contact flag of the step from the current state under the torque
        fixed on the actuation port (live output ports)."""
        F = self._reactions.Eval(self.ctx)[self._ft_index]
        self._wrench = shift_wrench(self._R_TJ, self._p_TJ, F.translational(), F.rotational())
        self._points = self._contact_points(self._results.Eval(self.ctx))
        self._pushed = bool(self._points[0][: self._points[5]].any())

    def _contact_points(self, results) -> tuple:
        """The contacts of the solve as the arrays of :func:`gufic_bench.seam.contact_summary.
        summarize` (f, n, c, gap, μ, count): every contact involves a pad (nothing else has
        collision geometry that may touch, drake_scene). A point pair gives its force, normal,
        point and depth; a hydroelastic contact surface its total force at its centroid, with
        the normal of the environment geometry there (its distance's gradient
        ``NORMAL_PROBE_M`` outside it) and the pad's signed distance to it (both from
        SceneGraph's queries: the surface's own face normals are not the environment's)."""
        n_pp, n_hy = results.num_point_pair_contacts(), results.num_hydroelastic_contacts()
        k = n_pp + n_hy
        if k == 0:  # free motion: the empty arrays, allocated once
            return self._no_points
        f, n, c = np.zeros((k, 3)), np.zeros((k, 3)), np.zeros((k, 3))
        gap = np.zeros(k)
        pads = self._pad_bodies
        for i in range(n_pp):
            info = results.point_pair_contact_info(i)
            pair = info.point_pair()
            # the force acts on B, nhat_BA_W points from B into A
            sign = -1.0 if int(info.bodyB_index()) in pads else 1.0  # pad B: it exerts −f
            f[i] = sign * info.contact_force()
            n[i] = -sign * pair.nhat_BA_W  # from the pad into the environment
            c[i] = info.contact_point()
            gap[i] = -pair.depth
        if n_hy:
            sg = self.world.scene_graph
            query = sg.get_query_output_port().Eval(sg.GetMyContextFromRoot(self.root))
            inspector = query.inspector()
            for j in range(n_hy):
                i = n_pp + j
                info = results.hydroelastic_contact_info(j)
                surface = info.contact_surface()
                id_m, id_n = surface.id_M(), surface.id_N()
                pad, env = (id_m, id_n) if id_m in self.world.pads else (id_n, id_m)
                body_m = self.plant.GetBodyFromFrameId(inspector.GetFrameId(id_m))
                sign = -1.0 if int(body_m.index()) in pads else 1.0  # F acts on M's body
                f[i] = sign * info.F_Ac_W().translational()
                c[i] = surface.centroid()
                # The centroid lies on the rigid surface, where a convex piece's distance has
                # no gradient: probe just outside it, against the force the pad exerts.
                fn = float(np.sqrt(f[i] @ f[i]))
                probe = c[i] - NORMAL_PROBE_M * f[i] / fn if fn > 0.0 else c[i]
                for d in query.ComputeSignedDistanceToPoint(probe, np.inf):
                    if d.id_G == env:
                        n[i] = -np.asarray(d.grad_W)
                gap[i] = query.ComputeSignedDistancePairClosestPoints(pad, env).distance
        return f, n, c, gap, np.full(k, self.contact.friction), k

    def contact_results_wrench(self) -> np.ndarray:
        """Σ over the contact results of the current solve of the force and moment the pads
        exert on the environment, about the TCP, in the TCP frame (the slow, explicit sum the
        snapshot's ``contact_wrench`` is checked against, tests/test_drake_backend.py)."""
        results = self._results.Eval(self.ctx)
        X = self._tcp.CalcPoseInWorld(self.ctx)
        p_tcp = X.translation()
        F, T = np.zeros(3), np.zeros(3)
        pads = self._pad_bodies
        for i in range(results.num_point_pair_contacts()):
            info = results.point_pair_contact_info(i)
            f = info.contact_force()  # on body B, at the contact point, in the world
            sign = -1.0 if int(info.bodyB_index()) in pads else 1.0  # pad B: it exerts −f
            F += sign * f
            T += sign * cross(info.contact_point() - p_tcp, f)
        inspector = self.world.scene_graph.model_inspector()
        for i in range(results.num_hydroelastic_contacts()):
            info = results.hydroelastic_contact_info(i)
            surface = info.contact_surface()
            spatial = info.F_Ac_W()  # on the body of geometry M, at the centroid, in the world
            body_m = self.plant.GetBodyFromFrameId(inspector.GetFrameId(surface.id_M()))
            sign = -1.0 if int(body_m.index()) in pads else 1.0  # on the pad: it exerts −F
            f, m = spatial.translational(), spatial.rotational()
            F += sign * f
            T += sign * (cross(surface.centroid() - p_tcp, f) + m)
        Rt = X.rotation().matrix().T
        return np.concatenate((Rt @ F, Rt @ T))

    def _snapshot(self, qd: np.ndarray | None = None) -> RobotState:
        """The state after the step, with every rigid-body term evaluated at it (``qd``: the
        velocities, when the caller has read them already)."""
        plant, ctx = self.plant, self.ctx
        X = self._tcp.CalcPoseInWorld(ctx)
        J = plant.CalcJacobianSpatialVelocity(
            ctx, _KV, self._tcp, self._origin, self._world_frame, self._tcp
        )
        J_b = np.concatenate((J[3:], J[:3]))
        M = plant.CalcMassMatrix(ctx)
        bias = plant.CalcBiasTerm(ctx) - plant.CalcGravityGeneralizedForces(ctx)
        q = plant.GetPositions(ctx)
        if qd is None:
            qd = plant.GetVelocities(ctx)
        C = J_dot = None
        if self._coriolis is not None:
            C, J_dot = self._coriolis.coriolis(q, qd)
        p, R = X.translation().copy(), X.rotation().matrix().copy()
        record = contact_summary.summarize(*self._points, p, R, J_b @ qd)
        self._last = state = RobotState(
            t=ctx.get_time(), q=q, qd=qd, p=p, R=R, J_b=J_b, M=M, bias=bias,
            wrench=self._wrench,
            in_contact=bool(contact_summary.in_contact(record)),
            contact_wrench=self._contact_wrench, C=C, J_b_dot=J_dot,
            passive_torque=self._passive, contact=record,
        )
        return state

    def enable_coriolis(self) -> None:
        """C(q, q̇) and J̇_b from Pinocchio on the same URDF (Drake gives C q̇ only)."""
        try:
            from ..pinocchio_model import PinocchioModel
        except ModuleNotFoundError as exc:
            raise BackendUnavailable(
                "the exact Coriolis term on Drake needs Pinocchio: pip install 'gufic_bench[pybullet]'"
            ) from exc
        self._coriolis = PinocchioModel(self.robot, tuple(self.scene.gravity))

    # --- queries ---------------------------------------------------------------------------

    def kinematics(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """TCP pose (p, R) and body Jacobian J_b at ``q``, on a scratch context."""
        plant, ctx = self.plant, self._scratch
        plant.SetPositions(ctx, np.asarray(q, dtype=float))
        X = self._tcp.CalcPoseInWorld(ctx)
        J = plant.CalcJacobianSpatialVelocity(
            ctx, _KV, self._tcp, np.zeros(3), self._world_frame, self._tcp
        )
        return X.translation().copy(), X.rotation().matrix().copy(), np.concatenate((J[3:], J[:3]))

    def start_clearance(self, q: np.ndarray) -> tuple[float, str, str] | None:
        """The closest (pad, environment geometry) pair at ``q`` by SceneGraph's signed
        distance query on the scratch context."""
        self.plant.SetPositions(self._scratch, np.asarray(q, dtype=float))
        sg = self.world.scene_graph
        query = sg.get_query_output_port().Eval(sg.GetMyContextFromRoot(self._scratch_root))
        best = (np.inf, "", "")
        for pad, pad_name in self.world.pads.items():
            for env, env_name in self.world.environment.items():
                d = query.ComputeSignedDistancePairClosestPoints(pad, env).distance
                if d < best[0]:
                    best = (float(d), pad_name, env_name)
        return best

    def pad_penetration(self) -> float:
        """How deep the pads' box corners are inside the scene's surfaces at the current state
        (m, 0 if none is): the geometric penetration the contact-model fit reads
        (:mod:`gufic_bench.backends.drake_fit`)."""
        inspector = self.world.scene_graph.model_inspector()
        deepest = 0.0
        for gid in self.world.pads:
            shape = inspector.GetShape(gid)
            half = 0.5 * np.array([shape.width(), shape.depth(), shape.height()])
            body = self.plant.GetBodyFromFrameId(inspector.GetFrameId(gid))
            X = body.EvalPoseInWorld(self.ctx).multiply(inspector.GetPoseInFrame(gid))
            signs = np.array([[i, j, k] for i in (-1, 1) for j in (-1, 1) for k in (-1, 1)])
            corners = (X.rotation().matrix() @ (signs * half).T).T + X.translation()
            for surface in self.scene.surfaces:
                deepest = max(deepest, float(-surface.signed_distance(corners).min()))
        return deepest

    def bare_step_seconds(self, n: int) -> float:
        """``n`` discrete updates with zero torque (no snapshot, no sensor read)."""
        self._set_torque(np.zeros(self.robot.nq))
        advance = self._advance_untimed
        t0 = time.perf_counter()
        for _ in range(n):
            advance()
        return time.perf_counter() - t0

    @staticmethod
    def versions() -> dict[str, str]:
        try:
            return {"drake": version("drake")}
        except PackageNotFoundError:  # a Drake built from source: no distribution metadata
            return {"drake": getattr(pydrake, "__version__", "unknown")}

    @property
    def joint_limits(self) -> tuple[np.ndarray, np.ndarray]:
        return self._lower.copy(), self._upper.copy()


@jit
def shift_wrench(R: np.ndarray, p: np.ndarray, f: np.ndarray, m: np.ndarray) -> np.ndarray:
    """The wrench (f, m) given at a point J in J's axes, at the TCP in the TCP's axes: R = R_TJ,
    p = p_TJ (J in the TCP frame); f_T = R f, m_T = R m + p × f_T."""
    out = np.empty(6)
    for i in range(3):
        out[i] = R[i, 0] * f[0] + R[i, 1] * f[1] + R[i, 2] * f[2]
        out[3 + i] = R[i, 0] * m[0] + R[i, 1] * m[1] + R[i, 2] * m[2]
    out[3] += p[1] * out[2] - p[2] * out[1]
    out[4] += p[2] * out[0] - p[0] * out[2]
    out[5] += p[0] * out[1] - p[1] * out[0]
    return out


def contact_wrench(
    M: np.ndarray, bias: np.ndarray, J_b: np.ndarray, qd0: np.ndarray, qd1: np.ndarray,
    tau: np.ndarray, passive: np.ndarray, inv_dt: float,
) -> np.ndarray:  # fmt: skip
    """The wrench the pads exert on the environment, at the TCP in the TCP frame, from the step
    x_k → x_{k+1} the plant took: its momentum balance M(q_k)(q̇_{k+1} − q̇_k)/dt =
    τ − bias(x_k) + passive + τ_c (symplectic Euler, M and bias at x_k, measured exact to
    rounding) gives the generalized contact force τ_c; every contact is a pad's, and the pads
    are rigid with the TCP, so τ_c = J_b(q_k)ᵀ W_env with W_env the environment's wrench on the
    tool, and the pads exert −W_env."""
    tau_c = _generalized_contact_force(M, bias, qd0, qd1, tau, passive, inv_dt)
    return -wrench_of_torque(J_b, tau_c)


@jit
def _generalized_contact_force(M, bias, qd0, qd1, tau, passive, inv_dt):
    """τ_c = M (q̇₁ − q̇₀)/dt + bias − τ − passive."""
    n = qd0.shape[0]
    out = np.empty(n)
    for i in range(n):
        s = bias[i] - tau[i] - passive[i]
        for j in range(n):
            s += M[i, j] * (qd1[j] - qd0[j]) * inv_dt
        out[i] = s
    return out
