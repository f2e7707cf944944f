"""Same robot in every engine: MuJoCo, Pinocchio, PyBullet and Drake compared quantity by quantity.

``python -m backends.equivalence [--n 200] [--seed 0] [--scenario plane_circle] [--robot NAME|PATH]``
prints a
table and exits 1 when a tolerance fails. What it checks:

1. **Rigid-body terms** at ``n`` random states (q uniform within the joint limits, q̇ uniform in
   ±2 rad/s, seeded): TCP position p, orientation R, body Jacobian J_b, M(q) and the bias
   C(q, q̇)q̇ + g(q). MuJoCo (the backend's own snapshot after setting qpos/qvel and
   ``mj_forward``) against Pinocchio to 1e-9 relative; PyBullet's own calls
   (``calculateMassMatrix``, ``calculateInverseDynamics`` with q̈ = 0, ``getLinkState`` with
   forward kinematics, ``calculateJacobian`` of the TCP link, rotated to the TCP frame) against
   Pinocchio to 1e-6 relative. PyBullet cannot report armature: its M is compared with
   Pinocchio's M − A. Relative error = max|a − b| / max|b| per sample, worst sample reported.
2. **Free-motion rollout**, 1 s from the same state in MuJoCo and in the PyBullet backend (with
   its armature pre-shaping), torque = bias + a small fixed sinusoid: final TCP position gap (m)
   and rotation gap ‖log(R_mjᵀR_pb)‖ (rad), tolerance 1e-6.
3. **Armature residual**: PyBullet's realised joint acceleration (q̇_{k+1} − q̇_k)/dt against
   the plant the backend emulates, q̈_ref = (M + A_eff)⁻¹(τ − Dq̇ − h + τ_c), with τ_c the
   generalized contact force PyBullet applied in that very step (zero in free space) and
   A_eff = A (+ dt·D with implicit damping). Reported as max_k ‖q̈ − q̈_ref‖∞ / max_k ‖q̈_ref‖∞,
   in free space (tolerance 1e-6) and while pressing 10 N onto the plane for 1 s (reported,
   no tolerance), for both pre-shaping variants of :mod:`gufic_bench.backends.pybullet.backend`. The
   pressing maximum is set by the first impact (both variants are identical until the first
   contact force exists); the steady figure is the RMS residual over the second half of the
   press relative to the RMS of the acceleration the contact force alone gives,
   (M + A_eff)⁻¹τ_c.
4. **Drake** (:func:`drake_rows`): its snapshot's p, R, J_b, M and bias against Pinocchio to
   1e-9 at the same random states, a 1 s free-motion rollout against MuJoCo, and the F/T sign
   of a static 10 N press.
5. **Surfaces**: every registered surface kind, built-in or third-party, and every surface of the
   scenario, built by MuJoCo, PyBullet and Drake, at the same pose, gives the same signed
   distance as gufic_bench.surfaces (:mod:`gufic_bench.backends.surface_equivalence`).
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from dataclasses import dataclass

import mujoco
import numpy as np
import pinocchio as pin

from gufic_bench.config.robot import tool_mass
from gufic_bench.config.scenario import load_scenario
from gufic_bench.config.scene import Scene
from gufic_bench.maths.se3 import log_so3

from .mujoco.backend import MujocoBackend
from .pinocchio_model import PinocchioModel
from .pybullet.armature import armature_residual, rollout_q0, sinusoid
from .pybullet.backend import PybulletBackend
from .pybullet.bullet import pybullet
from .surface_equivalence import surface_rows

TOL_MUJOCO = 1e-9
TOL_PYBULLET = 1e-6
TOL_ROLLOUT = 1e-6
TOL_FREE_RESIDUAL = 1e-6
QUANTITIES = ("p", "R", "J_b", "M", "bias")
#: Drake's static 10 N press must read 10 N less the fingers' weight to this (N).
TOL_PRESS = 0.1


@dataclass(frozen=True)
class Row:
    """One line of the report; ``tol`` None means reported only."""

    check: str
    quantity: str
    value: float
    tol: float | None

    @property
    def ok(self) -> bool:
        return self.tol is None or self.value <= self.tol


def _rel(a: np.ndarray, b: np.ndarray) -> float:
    scale = float(np.abs(b).max())
    return float(np.abs(a - b).max()) / (scale if scale > 0 else 1.0)


def _mujoco_terms(mb: MujocoBackend, q: np.ndarray, qd: np.ndarray) -> tuple[np.ndarray, ...]:
    mb.data.qpos[:] = q
    mb.data.qvel[:] = qd
    mujoco.mj_forward(mb.model, mb.data)
    s = mb._snapshot()
    return s.p, s.R, s.J_b, s.M, s.bias


def _pybullet_terms(pb: PybulletBackend, q: np.ndarray, qd: np.ndarray) -> tuple[np.ndarray, ...]:
    """PyBullet's own rigid-body terms at (q, q̇) (its world is moved there; M without armature).
    The TCP is the frame ``tcp_placement`` on link ``tcp_link`` (backends/pybullet/robot.py)."""
    c, b, link, X = pb.client, pb.body, pb.tcp_link, pb.tcp_placement
    for j, qj, vj in zip(pb.joints, q, qd, strict=True):
        c.resetJointState(b, j, float(qj), float(vj))
    ql, vl, zero = q.tolist(), qd.tolist(), [0.0] * len(q)
    M = np.array(c.calculateMassMatrix(b, ql))
    bias = np.array(c.calculateInverseDynamics(b, ql, vl, zero))
    ls = c.getLinkState(b, link, computeForwardKinematics=1)
    R_link = np.array(c.getMatrixFromQuaternion(ls[5])).reshape(3, 3)
    p, R = np.array(ls[4]) + R_link @ X.translation, R_link @ X.rotation
    # calculateJacobian takes the point relative to the link frame's origin, in the axes of
    # the link's inertial frame (measured; bullet3 #4668)
    R_com = np.array(c.getMatrixFromQuaternion(c.getDynamicsInfo(b, link)[4])).reshape(3, 3)
    point = (R_com.T @ X.translation).tolist()
    jv, jw = c.calculateJacobian(b, link, point, ql, zero, zero)
    J_b = np.vstack((R.T @ np.array(jv), R.T @ np.array(jw)))
    return p, R, J_b, M, bias


def rigid_body_rows(sc: Scene, n: int, seed: int) -> list[Row]:
    """Check 1: worst relative error per quantity over ``n`` random states."""
    mb, pb = MujocoBackend(sc), PybulletBackend(sc)
    try:
        pm = PinocchioModel(pb.robot, sc.gravity)
        lo, hi = pb.joint_limits
        rng = np.random.default_rng(seed)
        A = np.diag(pm.armature)
        worst_mj = dict.fromkeys(QUANTITIES, 0.0)
        worst_pb = dict.fromkeys(QUANTITIES, 0.0)
        for _ in range(n):
            q, qd = rng.uniform(lo, hi), rng.uniform(-2.0, 2.0, len(lo))
            ref = pm.compute(q, qd)
            ref_pb = (*ref[:3], ref[3] - A, ref[4])
            for key, a, b, c in zip(
                QUANTITIES,
                _mujoco_terms(mb, q, qd),
                _pybullet_terms(pb, q, qd),
                ref_pb,
                strict=True,
            ):
                i = QUANTITIES.index(key)
                worst_mj[key] = max(worst_mj[key], _rel(a, ref[i]))
                worst_pb[key] = max(worst_pb[key], _rel(b, c))
    finally:
        pb.close()
    rows = [Row("MuJoCo vs Pinocchio", k, v, TOL_MUJOCO) for k, v in worst_mj.items()]
    rows += [Row("PyBullet vs Pinocchio", k, v, TOL_PYBULLET) for k, v in worst_pb.items()]
    return rows


def rollout_rows(sc: Scene, seconds: float = 1.0) -> list[Row]:
    """Check 2: MuJoCo vs PyBullet, same torque law, same start, free space."""
    mb, pb = MujocoBackend(sc), PybulletBackend(sc)
    try:
        q0 = rollout_q0(mb.robot)
        s_mj, s_pb = mb.reset(q0), pb.reset(q0)
        for k in range(round(seconds / sc.dt)):
            s_mj = mb.step(s_mj.bias + sinusoid(k, sc.dt, len(q0)))
            s_pb = pb.step(s_pb.bias + sinusoid(k, sc.dt, len(q0)))
        dp = float(np.linalg.norm(s_mj.p - s_pb.p))
        dr = float(np.linalg.norm(log_so3(s_mj.R.T @ s_pb.R)))
    finally:
        pb.close()
    return [
        Row(f"rollout {seconds:g} s MuJoCo vs PyBullet", "TCP position gap (m)", dp, TOL_ROLLOUT),
        Row(f"rollout {seconds:g} s MuJoCo vs PyBullet", "TCP rotation gap (rad)", dr, TOL_ROLLOUT),
    ]


def residual_rows(sc: Scene) -> list[Row]:
    """Check 3 for both pre-shaping variants."""
    rows = []
    for mode in ("contact", "free"):
        check = f"armature residual [{mode}]"
        free, _ = armature_residual(PybulletBackend, sc, mode, press=False)
        rows.append(Row(check, "free space, max rel.", free, TOL_FREE_RESIDUAL))
        whole, steady = armature_residual(PybulletBackend, sc, mode, press=True)
        rows.append(Row(check, "pressing: max rel.", whole, None))
        rows.append(Row(check, "pressing: steady RMS rel.", steady, None))
    return rows


def drake_rows(sc: Scene, n: int, seed: int, rollout: bool) -> list[Row]:
    """Drake: its own snapshot (state set, then the snapshot's terms) against Pinocchio at ``n``
    random states to 1e-9; a 1 s free-motion rollout against MuJoCo (SAP point contact, which
    takes joint damping implicitly as MuJoCo's Euler integrator does); the F/T reading of a
    static 10 N press (point_tamsi), which must read +10 N less the fingers' weight along the
    tool z (backends/contact_fit.py's press)."""
    from .contact_fit import press
    from .drake.backend import DrakeBackend

    db = DrakeBackend(sc)
    pm = PinocchioModel(db.robot, sc.gravity)
    lo, hi = db.joint_limits
    rng = np.random.default_rng(seed)
    worst = dict.fromkeys(QUANTITIES, 0.0)
    for _ in range(n):
        q, qd = rng.uniform(lo, hi), rng.uniform(-2.0, 2.0, len(lo))
        db.plant.SetPositions(db.ctx, q)
        db.plant.SetVelocities(db.ctx, qd)
        s = db._snapshot()
        for key, a, b in zip(
            QUANTITIES, (s.p, s.R, s.J_b, s.M, s.bias), pm.compute(q, qd), strict=True
        ):
            worst[key] = max(worst[key], _rel(a, b))
    rows = [Row("Drake vs Pinocchio", k, v, TOL_MUJOCO) for k, v in worst.items()]
    if not rollout:
        return rows
    mb, dk = MujocoBackend(sc), DrakeBackend(sc, "point_sap")
    q0 = rollout_q0(mb.robot)
    s_mj, s_dk = mb.reset(q0), dk.reset(q0)
    for k in range(round(1.0 / sc.dt)):
        s_mj = mb.step(s_mj.bias + sinusoid(k, sc.dt, len(q0)))
        s_dk = dk.step(s_dk.bias + sinusoid(k, sc.dt, len(q0)))
    check = "rollout 1 s MuJoCo vs Drake"
    rows.append(
        Row(check, "TCP position gap (m)", float(np.linalg.norm(s_mj.p - s_dk.p)), TOL_ROLLOUT)
    )
    rows.append(
        Row(
            check,
            "TCP rotation gap (rad)",
            float(np.linalg.norm(log_so3(s_mj.R.T @ s_dk.R))),
            TOL_ROLLOUT,
        )
    )
    pressed = press(DrakeBackend(sc, "point_tamsi"), sc, 10.0)
    # what the F/T sensor carries besides the contact: from the robot (the Indy7's fingers: 0.02 kg)
    expected = 10.0 - tool_mass(dk.robot) * abs(sc.gravity[2])
    rows.append(Row("Drake F/T sensor sign", "10 N press: F_z reading (N)", pressed.reading, None))
    rows.append(
        Row(
            "Drake F/T sensor sign",
            "|F_z − (10 N − finger weight)| (N)",
            abs(pressed.reading - expected),
            TOL_PRESS,
        )
    )
    return rows


def format_table(rows: Sequence[Row]) -> str:
    """The report; the check and quantity columns as wide as their longest text."""
    wc = max([38, *(len(r.check) + 2 for r in rows)])
    wq = max([28, *(len(r.quantity) + 2 for r in rows)])
    lines = [f"{'check':<{wc}}{'quantity':<{wq}}{'value':>12}{'tolerance':>12}  status"]
    for r in rows:
        tol = f"{r.tol:.0e}" if r.tol is not None else "-"
        status = "info" if r.tol is None else ("ok" if r.ok else "FAIL")
        lines.append(f"{r.check:<{wc}}{r.quantity:<{wq}}{r.value:>12.3e}{tol:>12}  {status}")
    return "\n".join(lines)


def _drake_version() -> dict[str, str]:
    from .drake.backend import DrakeBackend

    return DrakeBackend.versions()


#: The most random joint states ``--n`` takes (default 200).
MAX_STATES = 100_000


def main(argv: Sequence[str] | None = None) -> int:
    """Run every check, print the table; 0 when all tolerances hold, 1 otherwise."""
    ap = argparse.ArgumentParser(
        prog="python -m gufic_bench equivalence",
        description="Same robot and same surfaces in every engine: MuJoCo, Pinocchio and PyBullet "
        "compared quantity by quantity; exits 1 when a tolerance fails.",
    )
    ap.add_argument("--n", type=int, default=200, help="random joint states (default 200)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--scenario", default="plane_circle", help="scenario name or path")
    ap.add_argument(
        "--robot",
        default=None,
        help="robot name or folder with a robot.toml (default: the scenario's own robot)",
    )
    ap.add_argument("--quick", action="store_true", help="rigid-body terms only (no rollouts)")
    args = ap.parse_args(argv)
    from gufic_bench.base.errors import BenchError

    if not 1 <= args.n <= MAX_STATES:  # 0 states compare nothing, and would say "ok"
        raise BenchError(
            f"--n {args.n}: expected a number of joint states from 1 to {MAX_STATES:,}"
        )
    if args.seed < 0:
        raise BenchError(f"--seed {args.seed}: expected a non-negative integer")
    sc = load_scenario(args.scenario, args.robot).scene
    from .drake.backend import DrakeBackend

    for cls in (MujocoBackend, PybulletBackend, DrakeBackend):  # every surface builds, or exit 2
        cls.check_scene(sc, None)
    rows = rigid_body_rows(sc, args.n, args.seed)
    if not args.quick:
        rows += rollout_rows(sc) + residual_rows(sc)
    rows += drake_rows(sc, args.n, args.seed, rollout=not args.quick)
    rows += [Row(*r) for r in surface_rows(seed=args.seed, scenario_surfaces=sc.surfaces)]
    print(format_table(rows))
    versions = {
        "mujoco": mujoco.__version__,
        "pybullet": pybullet.getAPIVersion(),
        "pinocchio": pin.__version__,
        **_drake_version(),
    }
    print("versions:", ", ".join(f"{k} {v}" for k, v in versions.items()))
    failed = [r for r in rows if not r.ok]
    if failed:
        print(f"{len(failed)} check(s) failed")
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
