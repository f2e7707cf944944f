"""The contracts every registered plug-in keeps, as plain functions that raise AssertionError
(written once; :mod:`gufic_bench.testing.test_contracts` runs them over the registries, and a
plug-in author may call them from a test file of their own):

* a controller (:func:`check_controller`): every preset builds from a scenario's table or the
  controller's defaults, gives a finite torque for each of a set of synthetic snapshots, logs
  exactly the channels it declares, and its record is JSON; unknown keys of its table are
  refused naming file and key (:func:`check_refuses_unknown_keys`); if it claims left invariance,
  moving the world frame does not change its torque (:func:`check_left_invariance`);
* a surface kind (:func:`check_surface_kind`): the example's signed distance is negative inside
  (at the centroid of a convex piece, or at the frame's origin), zero at the closest point of an outside point, grows by t along the outward normal and
  moves with the pose; its convex pieces, if it gives them, are the same solid
  (:func:`check_surface_geometry`); and each engine builds it at the same pose with the same
  signed distance (:func:`check_surface_on_engine`, the equivalence report's rows);
* a metric (:func:`check_metric`): a name, unit and description, a float on a synthetic run,
  NaN on an empty one;
* a trajectory kind (:func:`check_trajectory`): V_d^b and V̇_d^b equal central differences of
  g_d(t), and R_d is a rotation;
* an engine (:func:`check_engine`): builds a built-in scene, and its snapshots have the seam's
  shapes, are finite, advance by dt, with M symmetric positive definite.
"""

from __future__ import annotations

import copy
import json
import math
import tomllib
from collections.abc import Iterator
from dataclasses import replace

import numpy as np

from gufic_bench.base.errors import ScenarioError
from gufic_bench.base.paths import SCENARIO_DIR
from gufic_bench.base.registry import BACKENDS, METRICS, SURFACES, TRAJECTORIES
from gufic_bench.config.scenario import Scenario, load_scenario, parse_scenario
from gufic_bench.maths.linalg import TWIST
from gufic_bench.maths.se3 import exp_so3, log_se3, relative
from gufic_bench.seam.runlog import RunLog
from gufic_bench.seam.snapshot import RobotState
from gufic_bench.surfaces.geometry import checked_pieces, inside_pieces
from gufic_bench.trajectories import DesiredState

# --- controllers --------------------------------------------------------------------------------


def robot_joints(sc: Scenario) -> int:
    """The number of joints of the scenario's robot (its robot.toml)."""
    from gufic_bench.backends.robot_model import load_robot

    return load_robot(sc.scene.robot_dir).nq


def snapshots(sc: Scenario, n: int, seed: int, nq: int | None = None) -> Iterator[RobotState]:
    """Synthetic snapshots near the scenario's desired trajectory, with contact-like wrenches
    (and a Coriolis matrix and J̇_b, for laws that read them), for an arm of ``nq`` joints
    (default: the scenario's robot's): J_b (6, nq) near [I 0], M (nq, nq) positive definite."""
    nq = robot_joints(sc) if nq is None else nq
    rng = np.random.default_rng(seed)
    for k in range(n):
        t = k * sc.dt * 50
        des = sc.task.trajectory(t)
        R = des.R @ exp_so3(rng.normal(0, 0.05, 3))
        p = des.p + rng.normal(0, 0.02, 3)
        J = np.eye(TWIST, nq) + 0.3 * rng.normal(size=(TWIST, nq))
        A = rng.normal(size=(nq, nq))
        M = A @ A.T + nq * np.eye(nq)
        wrench = np.array([0, 0, 10, 0, 0, 0]) + rng.normal(0, 3, TWIST)
        yield RobotState(t, rng.normal(size=nq), rng.normal(0, 0.2, nq), p, R, J, M,
                         rng.normal(size=nq), wrench, True, None, rng.normal(size=(nq, nq)),
                         0.3 * rng.normal(size=(TWIST, nq)))  # fmt: skip


def check_controller(name: str, scenario: str = "plane_circle", nq: int | None = None) -> None:
    """The controller contract (module docstring) on ``scenario``'s task, on synthetic
    snapshots of an arm of ``nq`` joints (default: the scenario's robot's)."""
    from gufic_bench.controllers import controller_class, make_controller

    sc = load_scenario(scenario)
    nq = robot_joints(sc) if nq is None else nq
    cls = controller_class(name)
    assert cls.name == name, f"class {cls.__name__}.name is {cls.name!r}, registered as {name!r}"
    assert cls.presets, f"controller '{name}' has no preset"
    for preset in cls.presets:
        ctrl = make_controller(name, sc, preset)
        assert ctrl.preset == preset
        states = list(snapshots(sc, 40, seed=11, nq=nq))
        ctrl.reset(states[0])
        for s in states:
            tau = ctrl(s)
            assert np.shape(tau) == (nq,), (name, preset, np.shape(tau))
            assert np.all(np.isfinite(tau)), (name, preset, "a non-finite torque")
            values = ctrl.values()
            assert len(values) == len(cls.channels), (name, "values() and channels differ")
            for ch, v in zip(cls.channels, values, strict=True):
                assert np.shape(v) == ch.shape, (name, ch.name, np.shape(v), ch.shape)
        info = ctrl.channel_info()
        for ch in cls.channels:
            assert len(info[ch.name]["columns"]) == max(1, math.prod(ch.shape)), (name, ch.name)
            if ch.kind == "tank":
                assert info[ch.name]["lower"] < info[ch.name]["upper"], (name, ch.name)
        json.dumps(ctrl.record())  # the manifest can hold it


def check_refuses_unknown_keys(name: str, scenario: str = "plane_circle") -> None:
    """An unknown key of the controller's table is refused naming the file and the key."""
    doc = copy.deepcopy(tomllib.loads((SCENARIO_DIR / f"{scenario}.toml").read_text()))
    doc.setdefault("controllers", {}).setdefault(name, {})["no_such_gain"] = 1.0
    try:
        parse_scenario(doc, "mine.toml")
    except ScenarioError as err:
        assert err.file == "mine.toml", err
        assert err.key == f"controllers.{name}.no_such_gain", err
        return
    raise AssertionError(f"controller '{name}' accepted an unknown key 'no_such_gain'")


class _Turned:
    """g_d(t) seen from a world frame moved by g_l = (R_l, p_l), with the same body twists."""

    def __init__(self, traj, R_l, p_l) -> None:
        self.traj, self.R_l, self.p_l = traj, R_l, p_l

    def __call__(self, t: float) -> DesiredState:
        d = self.traj(t)
        return DesiredState(self.R_l @ d.p + self.p_l, self.R_l @ d.R, d.V, d.dV)


def _torques(name: str, sc: Scenario, R_l=None, p_l=None, n: int = 60) -> np.ndarray:
    from gufic_bench.controllers import make_controller

    moved = sc
    if R_l is not None:
        moved = replace(sc, task=replace(sc.task, trajectory=_Turned(sc.task.trajectory, R_l, p_l)))
    ctrl = make_controller(name, moved)
    states = list(snapshots(sc, n, seed=4))
    if R_l is not None:
        states = [replace(s, p=R_l @ s.p + p_l, R=R_l @ s.R) for s in states]
    ctrl.reset(states[0])
    return np.array([ctrl(s) for s in states])


def check_left_invariance(name: str, scenario: str = "sphere_line") -> None:
    """Moving the world frame by g_l (g → g_l g, g_d → g_l g_d; body-frame quantities
    unchanged) leaves the torque of a law that claims left invariance unchanged (paper
    Sec. III-F), for three random g_l."""
    sc = load_scenario(scenario)
    ref = _torques(name, sc)
    rng = np.random.default_rng(9)
    for _ in range(3):
        R_l, p_l = exp_so3(rng.normal(size=3)), rng.normal(size=3)
        moved = _torques(name, sc, R_l, p_l)
        assert np.allclose(moved, ref, rtol=1e-9, atol=1e-7), (name, np.abs(moved - ref).max())


# --- surface kinds ------------------------------------------------------------------------------


def check_surface_kind(kind: str) -> None:
    """The signed-distance contract of the kind's example (module docstring)."""
    s = SURFACES.load(kind).example()
    assert s.kind == kind, (kind, s.kind)
    pieces = checked_pieces(s)
    # a point inside: the centroid of a piece's vertices, or (no pieces) the frame's origin
    inner = np.mean(pieces[0], axis=0) if pieces else np.zeros(3)
    assert s.local_signed_distance(inner[None])[0] < 0, f"'{kind}': {inner} is not inside"
    rng = np.random.default_rng(0)
    for _ in range(20):
        x = np.asarray(s.center) + rng.normal(size=3) * 0.4
        d = s.signed_distance(x)[0]
        if d < 0.01:
            continue
        c = s.closest_point(x)
        n = s.outward_normal(x)
        assert abs(s.signed_distance(c)[0]) < 1e-6, (kind, "closest point off the surface")
        assert abs(s.signed_distance(c + 0.003 * n)[0] - 0.003) < 1e-6, (kind, "not a distance")
        assert abs(np.linalg.norm(x - c) - d) < 1e-6, (kind, "closest point not at distance d")
    local = rng.normal(size=(5, 3)) * 0.3
    world = local @ s.R.T + np.asarray(s.center)
    assert np.allclose(s.signed_distance(world), s.local_signed_distance(local), atol=1e-12)


def check_surface_geometry(kind: str, n: int = 4000) -> bool:
    """The kind's convex pieces and its signed distance are one solid: every vertex lies in it
    (or on it), and a point is inside a piece iff its signed distance is negative, away from the
    surface by more than the kind's ``geometry_tolerance``. False: the kind gives no pieces."""
    s = SURFACES.load(kind).example()
    pieces = checked_pieces(s)
    if pieces is None:
        return False
    tol = max(1e-9, type(s).geometry_tolerance)
    for i, p in enumerate(pieces):
        worst = float(s.local_signed_distance(p).max())
        assert worst <= tol, f"'{kind}': a vertex of piece {i} is {worst:.3g} m outside the solid"
    allv = np.vstack(pieces)
    lo, hi = allv.min(axis=0), allv.max(axis=0)
    pad = 0.2 * (hi - lo) + 0.01
    x = np.random.default_rng(1).uniform(lo - pad, hi + pad, size=(n, 3))
    d, hull = s.local_signed_distance(x), inside_pieces(pieces, x)
    far = np.abs(d) > tol
    bad = far & ((d < 0) != (hull < 0))
    assert not bad.any(), (
        f"'{kind}': {int(bad.sum())} of {n} points are inside one form and outside the other, "
        f"e.g. {x[bad][0].tolist()} (signed distance {d[bad][0]:.3g})"
    )
    return True


def check_surface_on_engine(kind: str, engine: str, n: int = 60, seed: int = 0) -> list[tuple]:
    """The equivalence report's rows of the kind's example on ``engine`` ("MuJoCo",
    "PyBullet", "Drake"): every checked row within its tolerance; returns the rows."""
    from gufic_bench.backends.surface_equivalence import surface_rows

    rows = [
        r for r in surface_rows(n, seed, engines=(engine,)) if r[0] == f"{engine} surface '{kind}'"
    ]
    assert rows, f"no rows for '{kind}' on {engine}"
    for check, quantity, value, tol in rows:
        assert tol is None or value <= tol, f"{check}: {quantity} = {value:.3g} > {tol:.0e}"
    return rows


# --- metrics ------------------------------------------------------------------------------------


def synthetic_log(n: int = 3000, dt: float = 1e-3, nq: int = TWIST) -> RunLog:
    """A synthetic run of an arm of ``nq`` joints (J_b = [I 0], M = I; by default as many joints
    as twist coordinates, a square J_b): approach, contact from 0.6 s to 2.0 s, then contact
    lost for good."""
    t = np.arange(n) * dt
    contact = (t >= 0.6) & (t < 2.0)
    p = np.zeros((n, 3))
    p[:, 2] = np.where(t < 2.0, 0.0, -0.02 * (1 - np.exp(-(t - 2.0) / 0.1)))
    R = np.tile(np.eye(3), (n, 1, 1))
    f = np.zeros((n, TWIST))
    f[contact, 2] = 10.0
    return RunLog(
        dt=dt, F_d=np.array([0, 0, 10.0, 0, 0, 0]), t=t, q=np.zeros((n, nq)), qd=np.zeros((n, nq)),
        tau=np.zeros((n, nq)), p=p, R=R, pd=np.zeros((n, 3)), Rd=R, f_m=f, wrench=f,
        contact=contact, port_wrench=f, J=np.tile(np.eye(TWIST, nq), (n, 1, 1)),
        M=np.tile(np.eye(nq), (n, 1, 1)),
    )  # fmt: skip


def check_metric(name: str) -> None:
    """The metric contract (module docstring)."""
    from gufic_bench.metrics import Metric

    m = METRICS.load(name)
    assert isinstance(m, Metric), f"'{name}' is not a Metric (made with @metric)"
    assert m.name == name and m.unit is not None and m.description, name
    assert m.limit in (None, "max", "min"), (name, m.limit)
    assert isinstance(m(synthetic_log()), float), f"'{name}' did not return a float"
    empty = synthetic_log(1)
    empty.__dict__.update({k: getattr(empty, k)[:0] for k in ("t", "p", "pd", "R", "Rd", "f_m",
                           "wrench", "contact", "q", "qd", "tau", "port_wrench", "J", "M")})  # fmt: skip
    assert math.isnan(m(empty)), f"'{name}' on an empty run: expected NaN"


# --- trajectory kinds ---------------------------------------------------------------------------


def check_trajectory(kind: str, times: tuple[float, ...] = (0.0, 1.3, 7.9)) -> None:
    """V_d^b = (g_d⁻¹ġ_d)^∨ and V̇_d^b against central differences of the kind's example, and
    R_d a rotation, at ``times``."""
    traj, h = TRAJECTORIES.load(kind).example(), 1e-5
    assert traj.kind == kind, (kind, traj.kind)
    for t in times:
        d0, dp, dm = traj(t), traj(t + h), traj(t - h)
        assert d0.p.shape == (3,) and d0.V.shape == (6,) and d0.dV.shape == (6,), kind
        assert np.allclose(d0.R.T @ d0.R, np.eye(3)) and np.isclose(np.linalg.det(d0.R), 1.0)
        R_rel, p_rel = relative(dm.R, dm.p, dp.R, dp.p)
        V_fd = log_se3(R_rel, p_rel) / (2 * h)
        assert np.allclose(d0.V, V_fd, atol=1e-8), (kind, t, d0.V, V_fd)
        assert np.allclose(d0.dV, (dp.V - dm.V) / (2 * h), atol=1e-7), (kind, t)


# --- engines ------------------------------------------------------------------------------------


def check_engine(name: str, scenario: str = "plane_regulation", steps: int = 20) -> None:
    """The engine builds the scenario's scene, and its snapshots keep the seam's definitions
    where they can be checked without a second engine: shapes, finite values, t advancing by
    dt, M symmetric positive definite (the equivalence report checks the values)."""
    from gufic_bench.config.start import start_configuration

    sc = load_scenario(scenario)
    cls = BACKENDS.load(name)
    assert cls.name == name, (cls.name, name)
    cls.check_scene(sc.scene, None)
    versions = cls.versions()
    assert versions and all(isinstance(k, str) and isinstance(v, str) for k, v in versions.items())
    b = cls(sc.scene)
    try:
        lo, hi = b.joint_limits
        assert lo.shape == hi.shape and np.all(lo < hi)
        q0 = start_configuration(sc, b.kinematics, b.joint_limits).q0
        s = b.reset(q0)
        nq = len(q0)
        for k in range(steps + 1):
            assert s.q.shape == s.qd.shape == s.bias.shape == (nq,)
            assert s.p.shape == (3,) and s.R.shape == (3, 3) and s.J_b.shape == (6, nq)
            assert s.M.shape == (nq, nq) and s.wrench.shape == (6,)
            for f in ("q", "qd", "p", "R", "J_b", "M", "bias", "wrench"):
                assert np.all(np.isfinite(getattr(s, f))), (name, f)
            assert np.allclose(s.M, s.M.T) and np.all(np.linalg.eigvalsh(s.M) > 0), name
            assert np.allclose(s.R.T @ s.R, np.eye(3), atol=1e-9), name
            assert math.isclose(s.t, k * sc.dt, rel_tol=1e-9, abs_tol=1e-12), (name, s.t, k)
            s = b.step(s.bias) if k < steps else s
    finally:
        b.close()
