"""Run one (scenario, controller, backend, contact model) combination and log every step."""

from __future__ import annotations

import dataclasses
import gc
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from gufic_bench.backend import load_backend
from gufic_bench.controllers import make_controller
from gufic_bench.errors import BenchError
from gufic_bench.ik import solve_ik, start_pose
from gufic_bench.metrics import Metrics, compute_metrics
from gufic_bench.passivity import audit
from gufic_bench.scenario import Scenario

#: A joint faster than this (rad/s) counts as a runaway: the run is stopped as diverged.
MAX_JOINT_SPEED = 20.0
#: Steps between calls of a run's progress callback.
PROGRESS_EVERY = 500


@dataclass(frozen=True)
class RunSpec:
    """What to run."""

    scenario: Scenario
    controller: str
    backend: str
    contact_model: str | None = None
    preset: str = "published"

    @property
    def run_id(self) -> str:
        """A file-name-safe identifier: scenario__controller__backend__contact[__preset]."""
        spec = self.scenario.contact.get(self.backend)
        cm = self.contact_model or (spec.default if spec else "default")
        suffix = "" if self.preset == "published" else f"__{self.preset}"
        return f"{self.scenario.name}__{self.controller}__{self.backend}__{cm}{suffix}"


@dataclass(frozen=True)
class RunResult:
    """Outcome of one run: status, metrics, the per-step time series and its configuration."""

    spec: RunSpec
    status: str  # "ok" | "failed"
    reason: str
    metrics: Metrics
    steps: int
    sim_time_s: float
    wall_time_s: float
    timeseries: pd.DataFrame = field(repr=False)
    config: dict = field(repr=False)
    contact_model: str = ""
    #: max_t [S(t) − S(0) − ∫V^bᵀF_e dt] (J), gufic_bench.passivity.
    passivity_residual_j: float = float("nan")
    #: max over t1 ≤ t2 of the same gap's increase (J).
    energy_created_j: float = float("nan")
    #: Engine and helper-package versions of the backend that produced this run.
    engine_versions: dict = field(default_factory=dict)

    @property
    def steps_per_s(self) -> float:
        return self.steps / self.wall_time_s if self.wall_time_s > 0 else math.nan

    def summary_row(self) -> dict:
        row = {
            "scenario": self.spec.scenario.name,
            "controller": self.spec.controller,
            "backend": self.spec.backend,
            "contact_model": self.contact_model,
            "preset": self.spec.preset,
            "status": self.status,
            "reason": self.reason,
            "engine_versions": ";".join(f"{k}={v}" for k, v in self.engine_versions.items()),
        }
        m = dataclasses.asdict(self.metrics)
        row |= {k: v for k, v in m.items() if k != "first_contact_s"}
        row |= {
            "passivity_residual_j": self.passivity_residual_j,
            "energy_created_j": self.energy_created_j,
            "first_contact_s": m["first_contact_s"],
            "steps": self.steps,
            "sim_time_s": self.sim_time_s,
            "wall_time_s": self.wall_time_s,
            "steps_per_s": self.steps_per_s,
        }
        return row


def preflight(spec: RunSpec) -> None:
    """Build the scene and solve the start pose, then throw them away: a start pose out of reach
    (or any scene error) surfaces as a :class:`BenchError` before the first run starts."""
    backend = load_backend(spec.backend)(spec.scenario, spec.contact_model)
    try:
        _start_configuration(spec.scenario, backend)
    finally:
        backend.close()


def _start_configuration(sc: Scenario, backend) -> tuple[np.ndarray, float, np.ndarray, np.ndarray]:
    """(q0, IK residual, p0, R0) of the scenario's start pose on this backend."""
    lo, hi = backend.joint_limits
    p0, R0 = start_pose(sc)
    try:
        q0, ik_res = solve_ik(backend.kinematics, p0, R0, np.array(sc.start.q_guess), (lo, hi))
    except BenchError as exc:
        raise BenchError(f"{sc.file}: key 'start': {exc}") from exc
    return q0, ik_res, p0, R0


def run(spec: RunSpec, progress: Callable[[float], None] | None = None) -> RunResult:
    """Build the backend, solve the start pose, run the closed loop, compute the metrics.

    A run that diverges (non-finite state, a joint faster than ``MAX_JOINT_SPEED``, a joint at its
    limit) stops early with ``status="failed"`` and a reason; a GUFIC run whose tank falls below
    its lower bound also fails. Bad input raises :class:`BenchError` before anything runs.
    ``progress``, if given, is called with the fraction of simulated time done every
    ``PROGRESS_EVERY`` steps.
    """
    sc = spec.scenario
    backend_cls = load_backend(spec.backend)
    backend = backend_cls(sc, spec.contact_model)
    try:
        return _run(spec, backend, progress)
    finally:
        backend.close()


def _run(spec: RunSpec, backend, progress: Callable[[float], None] | None = None) -> RunResult:
    sc = spec.scenario
    contact_name, contact_params = sc.contact_params(spec.backend, spec.contact_model)
    ctrl = make_controller(spec.controller, sc, spec.preset)
    lo, hi = backend.joint_limits
    q0, ik_res, p0, R0 = _start_configuration(sc, backend)
    if ctrl.needs_coriolis:
        try:
            backend.enable_coriolis()
        except NotImplementedError as exc:
            raise BenchError(f"preset '{spec.preset}': {exc}") from exc

    n = sc.steps
    nq = len(q0)
    # Per-step logs hold references, stacked into arrays after the loop (a list append costs a
    # tenth of a numpy row write): every snapshot and every controller step hands out new
    # arrays and nothing mutates them later (tests/test_suite.py holds the logs bit-identical).
    log_t, log_q, log_tau, log_p, log_R, log_pd, log_Rd = [], [], [], [], [], [], []
    log_pset, log_fm, log_fraw, log_tank_f, log_tank_i, log_contact = [], [], [], [], [], []
    log_qd, log_J, log_M, log_Vref, log_Rset, log_fc = [], [], [], [], [], []

    lo_l, hi_l = lo.tolist(), hi.tolist()
    sn = sc.sensor
    noise = np.random.default_rng(sn.seed) if sn.force_std_n > 0 or sn.torque_std_nm > 0 else None
    noise_std = np.array([sn.force_std_n] * 3 + [sn.torque_std_nm] * 3)
    status, reason = "ok", ""
    wall0 = time.perf_counter()
    # The loop creates no reference cycles: the cyclic collector would only walk the growing
    # logs (about 1.5% of a PyBullet step, perf), so it is off while the loop runs.
    gc_was_enabled = gc.isenabled()
    gc.disable()
    try:
        s = backend.reset(q0)
        ctrl.reset(s)
        k = 0
        for k in range(n):
            if progress is not None and k % PROGRESS_EVERY == 0:
                progress(k / n)
            if noise is not None:
                s = dataclasses.replace(s, wrench=s.wrench + noise.normal(0.0, noise_std))
            tau = ctrl(s)
            des = ctrl.des
            log_t.append(s.t)
            log_q.append(s.q)
            log_tau.append(tau)
            log_p.append(s.p)
            log_R.append(s.R)
            log_pd.append(des.p)
            log_Rd.append(des.R)
            log_pset.append(ctrl.p_set)
            log_fm.append(ctrl.f_m)
            log_fraw.append(s.wrench)
            log_tank_f.append(ctrl.tank_f)
            log_tank_i.append(ctrl.tank_i)
            log_contact.append(s.in_contact)
            log_qd.append(s.qd)
            log_J.append(s.J_b)
            log_M.append(s.M)
            log_Vref.append(ctrl.V_ref)
            log_Rset.append(ctrl.R_set)
            log_fc.append(s.contact_wrench)
            s = backend.step(tau)
            # Safe-set checks on Python floats (numpy's reductions cost ~10x more on 6-vectors).
            speed = max(map(abs, s.qd.tolist()))
            if not speed < MAX_JOINT_SPEED:  # also catches NaN
                status = "failed"
                reason = (
                    f"diverged at t={s.t:.3f} s: non-finite state"
                    if not math.isfinite(speed)
                    else f"diverged at t={s.t:.3f} s: joint speed {speed:.1f} rad/s > {MAX_JOINT_SPEED}"
                )
                break
            if not all(a < x < b for x, a, b in zip(s.q.tolist(), lo_l, hi_l, strict=True)):
                status, reason = "failed", f"diverged at t={s.t:.3f} s: joint limit reached"
                break
    finally:
        if gc_was_enabled:
            gc.enable()
    m = k + 1
    log_t, log_q, log_tau = np.array(log_t), np.array(log_q), np.array(log_tau)
    log_p, log_R, log_pd, log_Rd = (np.array(x) for x in (log_p, log_R, log_pd, log_Rd))
    log_pset, log_fm, log_fraw = np.array(log_pset), np.array(log_fm), np.array(log_fraw)
    log_tank = np.array((log_tank_f, log_tank_i), dtype=float).T
    log_contact = np.array(log_contact, dtype=bool)
    wall = time.perf_counter() - wall0  # the loop and its logs, stacked
    metrics = compute_metrics(
        log_t, log_p, log_pd, log_R, log_Rd, log_fm, log_fraw,
        ctrl.F_d, log_contact, log_tank[:, 0], log_tank[:, 1],
    )  # fmt: skip
    if status == "ok" and spec.controller == "gufic":
        g = sc.gufic
        for label, tmin, spec_t in (
            ("force", metrics.tank_f_min_j, g.force_tank),
            ("impedance", metrics.tank_i_min_j, g.impedance_tank),
        ):
            if tmin < spec_t.lower:
                status = "failed"
                reason = (
                    f"{label} tank fell to {tmin:.4g} J, below its lower bound {spec_t.lower} J"
                )
                break

    gains = sc.gufic if spec.controller == "gufic" else sc.gic
    passivity = audit(
        sc.dt, np.array(log_J), np.array(log_M), np.array(log_qd), np.array(log_Vref, dtype=float),
        log_R, log_p, np.array(log_Rset), log_pset, np.array(gains.K_p),
        np.array(gains.K_R), _port_wrench(log_fc, log_fraw),
        log_tank if spec.controller == "gufic" else None,
    )  # fmt: skip
    rot_err = 3.0 - np.einsum("nij,nij->n", log_Rd, log_R)
    cols: dict[str, np.ndarray] = {"t": log_t}
    for i, a in enumerate("xyz"):
        cols[f"p_{a}"] = log_p[:, i]
        cols[f"pd_{a}"] = log_pd[:, i]
        cols[f"pset_{a}"] = log_pset[:, i]
    cols["rot_err"] = rot_err
    for i, a in enumerate(("fx", "fy", "fz", "mx", "my", "mz")):
        cols[f"{a}_filt"] = log_fm[:, i]
        cols[f"{a}_raw"] = log_fraw[:, i]
    cols["tank_f"] = log_tank[:, 0]
    cols["tank_i"] = log_tank[:, 1]
    cols["storage_j"] = passivity.storage
    cols["port_energy_j"] = passivity.supplied
    cols["passivity_gap_j"] = passivity.gap
    cols["contact"] = log_contact
    for i in range(nq):
        cols[f"q{i + 1}"] = log_q[:, i]
        cols[f"tau{i + 1}"] = log_tau[:, i]
    ts = pd.DataFrame(cols)

    config = {
        "run_id": spec.run_id,
        "scenario": sc.name,
        "scenario_file": sc.file,
        "scenario_config": _plain(dict(sc.raw)),
        "backend": spec.backend,
        "contact_model": contact_name,
        "contact_params": _plain(dict(contact_params)),
        "preset": spec.preset,
        "controller": _plain(ctrl.config()),
        "start": {"q0": q0.tolist(), "ik_residual": ik_res, "p0": p0.tolist(), "R0": R0.tolist()},
    }
    return RunResult(
        spec=spec,
        status=status,
        reason=reason,
        metrics=metrics,
        steps=m,
        sim_time_s=m * sc.dt,
        wall_time_s=wall,
        timeseries=ts,
        config=config,
        contact_model=contact_name,
        engine_versions=type(backend).versions(),
        passivity_residual_j=passivity.residual,
        energy_created_j=passivity.created,
    )


def _port_wrench(contact: list, sensor: np.ndarray) -> np.ndarray:
    """The port wrench of the passivity audit: the backend's contact-only wrench when it gives
    one (the sensor also carries the fingers' weight and inertia, which are not external)."""
    if contact and all(c is not None for c in contact):
        return np.array(contact)
    return sensor


def _plain(x):
    """Mappings, dataclasses and tuples -> JSON-friendly dicts and lists."""
    if dataclasses.is_dataclass(x) and not isinstance(x, type):
        return {f.name: _plain(getattr(x, f.name)) for f in dataclasses.fields(x)}
    if isinstance(x, dict) or hasattr(x, "items"):
        return {k: _plain(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [_plain(v) for v in x]
    if isinstance(x, np.ndarray):
        return x.tolist()
    return x
