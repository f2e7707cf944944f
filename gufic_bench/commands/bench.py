"""``python -m gufic_bench bench``: how fast the closed loop runs, and where the time goes.

For each backend and controller, on one scenario (plane_circle by default):

* closed loop — full runs through :func:`gufic_bench.run.runner.run` (IK, control, physics and
  logging, exactly what a user's run costs), in control steps per wall second: the best of
  ``--repeat`` runs (the machine's noise only ever slows a run down) and their median;
* controller — the control law's own cost per step (µs), timed call by call in a second
  closed loop that does no logging;
* adapter — the backend's ``step`` (torque in, engine step, snapshot out) per step (µs), and the
  part of it spent inside the engine's own stepping calls (the backend's engine clock; the rest
  is the adapter's own work);
* compile — the wall time of a first short run after an install (numba's cache empty) and of
  the same run with the cache filled, each in a fresh interpreter
  (:mod:`gufic_bench.commands.compile_time`); ``--no-compile-time`` skips it;
* engine — bare engine stepping of the same scene with zero torque (µs per step, timed beside
  each closed-loop run, the best of those), and the ratio of closed-loop to bare-engine cost;
* fused — where the run goes through the fused loop (gufic_bench/run/fused.py), its cost per step
  and the engine's share of it; the ratio lines print, per row, bare/closed against the
  target of issue 23 and where the step goes

The figures depend on the machine: the command prints the Python, numpy and engine versions and
the CPU count beside them.
"""

from __future__ import annotations

import argparse
import math
import os
import platform
import sys
import time
from dataclasses import dataclass

import numpy as np

from gufic_bench.base.errors import BenchError
from gufic_bench.base.registry import CONTROLLERS
from gufic_bench.base.schema import words
from gufic_bench.commands.compile_time import SHORT_RUN_S, measure_compile_time
from gufic_bench.config.scenario import Scenario, load_scenario
from gufic_bench.config.start import start_configuration
from gufic_bench.controllers import make_controller
from gufic_bench.controllers.compiled import CompiledController
from gufic_bench.maths import jit
from gufic_bench.run.runner import run
from gufic_bench.run.spec import RunSpec
from gufic_bench.seam.backend import load_backend
from gufic_bench.store.machine import machine_reference, parallel_scaling
from gufic_bench.store.results import package_versions

#: Steps of the timed loop for the per-step split (the full run is the scenario's length).
SPLIT_STEPS = 5000
BARE_STEPS = 20000


@dataclass(frozen=True)
class BenchRow:
    """One backend x controller measurement."""

    backend: str
    controller: str
    closed_loop_steps_per_s: float  # best of the repeats
    closed_loop_median: float
    controller_us: float
    adapter_us: float
    engine_in_loop_us: float  # the engine's share of adapter_us (NaN: the backend cannot say)
    engine_us: float
    #: The fused loop's cost per step and the engine's share of it (NaN: the run is not fused).
    fused_us: float = float("nan")
    fused_engine_us: float = float("nan")
    #: Where the run is fused: the closed loop stepped through Backend.step instead (best).
    stepped_steps_per_s: float = float("nan")

    @property
    def ratio(self) -> float:
        """Closed-loop speed as a fraction of bare engine speed."""
        return (1e6 / self.engine_us) / self.closed_loop_steps_per_s


def split_timing(
    scenario: Scenario, backend_name: str, controller: str, steps: int,
    contact_model: str | None = None,
) -> tuple[float, float, float]:  # fmt: skip
    """(controller, adapter, engine within the adapter) in µs per step, over ``steps``
    closed-loop steps without logging (engine NaN if the backend has no engine clock)."""
    backend = load_backend(backend_name)(scenario.scene, contact_model)
    try:
        try:
            backend.enable_engine_clock()
        except NotImplementedError:
            pass
        ctrl = make_controller(controller, scenario)
        s = backend.reset(start_configuration(scenario, backend.kinematics, backend.joint_limits).q0)
        ctrl.reset(s)
        clock = time.perf_counter
        t_ctrl = t_step = 0.0
        for _ in range(steps):
            t0 = clock()
            tau = ctrl(s)
            t1 = clock()
            s = backend.step(tau)
            t_step += clock() - t1
            t_ctrl += t1 - t0
        return 1e6 * t_ctrl / steps, 1e6 * t_step / steps, 1e6 * backend.engine_seconds / steps
    finally:
        backend.close()


def _closed_loop(spec: RunSpec, fused: bool = True) -> float:
    """Steps per second of one full run (``fused=False``: stepped through Backend.step)."""
    from gufic_bench.run import fused as f

    was, f.ENABLED = f.ENABLED, f.ENABLED and fused
    try:
        r = run(spec)
    finally:
        f.ENABLED = was
    if r.status != "ok":
        raise BenchError(f"bench run {r.spec.run_id} failed: {r.reason}")
    return r.steps_per_s


def fused_timing(
    scenario: Scenario, backend_name: str, controller: str, contact_model: str | None = None
) -> tuple[float, float]:
    """(the fused loop per step, the engine's share of it) in µs over a whole run of the
    scenario, recorded as a user's run is (NaN, NaN: the run would not be fused)."""
    from gufic_bench.run import fused
    from gufic_bench.run.runner import prepare

    backend = load_backend(backend_name)(scenario.scene, contact_model)
    try:
        w = prepare(RunSpec(scenario, controller, backend_name, contact_model), backend)
        s = backend.reset(w.q0)
        w.ctrl.reset(s)
        t0 = time.perf_counter()
        out = fused.run_fused(w, backend, s, timed=True)
        wall = time.perf_counter() - t0
        if out is None:
            return float("nan"), float("nan")
        return 1e6 * wall / out.steps, 1e6 * out.engine_s / out.steps
    finally:
        backend.close()


def bare_engine_us(
    scenario: Scenario, backend_name: str, steps: int, contact_model: str | None = None
) -> float:
    """µs per bare engine step of the scenario's scene, from the IK start pose."""
    backend = load_backend(backend_name)(scenario.scene, contact_model)
    try:
        backend.reset(start_configuration(scenario, backend.kinematics, backend.joint_limits).q0)
        try:
            return 1e6 * backend.bare_step_seconds(steps) / steps
        except NotImplementedError:
            return float("nan")
    finally:
        backend.close()


def measure(
    scenario: Scenario, backends: list[str], controllers: list[str], repeat: int, quiet: bool,
    contact_models: dict[str, list[str | None]] | None = None,
) -> list[BenchRow]:  # fmt: skip
    """Every figure of the table, for each backend x contact model x controller
    (``contact_models``: backend -> its models; default: the scenario's default model).

    The bare engine is timed beside every closed-loop run (before it, the same number of
    times) and the best of those is each row's: on a shared machine whose speed drifts, the
    ratio then compares figures taken in the same minutes."""
    rows = []
    for b in backends:
        for cm in (contact_models or {}).get(b, [None]):
            for c in controllers:
                if not quiet:
                    print(f"bench: {b} {cm or 'default'} {c} ...", file=sys.stderr, flush=True)
                speeds, bare, stepped = [], [], []
                fused = [fused_timing(scenario, b, c, cm) for _ in range(min(repeat, 2))]
                f_us, f_engine = min(fused)
                for _ in range(repeat):
                    bare.append(bare_engine_us(scenario, b, BARE_STEPS, cm))
                    speeds.append(_closed_loop(RunSpec(scenario, c, b, cm)))
                    if f_us == f_us:  # fused: the same run step by step, for comparison
                        stepped.append(_closed_loop(RunSpec(scenario, c, b, cm), fused=False))
                ctrl_us, step_us, in_loop = split_timing(scenario, b, c, SPLIT_STEPS, cm)
                best, median = max(speeds), float(np.median(speeds))
                name = b if cm is None else f"{b}/{cm}"
                rows.append(BenchRow(name, c, best, median, ctrl_us, step_us, in_loop,
                                     min((x for x in bare if x == x), default=math.nan), f_us,
                                     f_engine, max(stepped, default=math.nan)))  # fmt: skip
    return rows


def format_rows(rows: list[BenchRow]) -> str:
    """The bench table; the backend and controller columns as wide as their longest name."""
    width = max([10, *(len(r.backend) + 2 for r in rows)])
    cw = max([11, *(len(r.controller) + 2 for r in rows)])
    head = (
        f"{'backend':<{width}}{'controller':<{cw}}{'closed loop [steps/s]':>22}{'median':>9}"
        f"{'controller [µs]':>16}"
        f"{'adapter step [µs]':>19}{'of it engine':>14}{'bare engine [µs]':>18}"
        f"{'bare/closed':>12}"
    )
    lines = [head, "-" * len(head)]
    for r in rows:
        lines.append(
            f"{r.backend:<{width}}{r.controller:<{cw}}{r.closed_loop_steps_per_s:>22,.0f}"
            f"{r.closed_loop_median:>9,.0f}"
            f"{r.controller_us:>16.1f}{r.adapter_us:>19.1f}{r.engine_in_loop_us:>14.1f}"
            f"{r.engine_us:>18.1f}{r.ratio:>12.1f}"
        )
    return "\n".join(lines)


#: The issue-23 targets the ratio lines read: bare/closed at most this, per engine.
TARGETS = {"mujoco": 2.0, "pybullet": 3.0, "drake": 3.0}


def format_ratios(rows: list[BenchRow]) -> str:
    """One line per row: the closed loop's cost per step against the bare engine's
    (bare/closed: how many bare engine steps one closed-loop step costs), the target where one
    is set, and where the step goes — the fused loop and its engine share where the run is
    fused, else the controller, the adapter and its engine share."""
    lines = ["ratios (closed-loop cost per step / bare engine step; target in brackets):"]
    gic_rows = {r.backend: r for r in rows if r.controller == "gic"}
    for r in rows:
        engine = r.backend.partition("/")[0]
        target = TARGETS.get(engine)
        goal = (
            ""
            if target is None
            else f" [≤ {target:.1f}: {'met' if r.ratio <= target else 'missed'}]"
        )
        closed = 1e6 / r.closed_loop_steps_per_s
        if r.fused_us == r.fused_us:  # a fused run
            split = (f"fused loop {r.fused_us:.1f} µs of which engine {r.fused_engine_us:.1f}, "
                     f"the rest of the run (log, audit, metrics) {max(0.0, closed - r.fused_us):.1f}")  # fmt: skip
        else:
            split = (f"controller {r.controller_us:.1f} µs, adapter {r.adapter_us:.1f} of which "
                     f"engine {r.engine_in_loop_us:.1f}")  # fmt: skip
        lines.append(f"  {r.backend} {r.controller}: bare/closed {r.ratio:.2f}{goal}; closed "
                     f"{closed:.1f} µs/step ({split}); bare engine {r.engine_us:.1f} µs")  # fmt: skip
        if r.stepped_steps_per_s == r.stepped_steps_per_s:
            stepped = 1e6 / r.stepped_steps_per_s
            lines.append(f"    step by step instead (Backend.step, RobotState): bare/closed "
                         f"{stepped / r.engine_us:.2f}, {stepped:.1f} µs/step")  # fmt: skip
        gic = gic_rows.get(r.backend)
        if gic is not None and r is not gic:
            x = gic.closed_loop_steps_per_s / r.closed_loop_steps_per_s
            goal = ""
            if _is_compiled_plugin(r.controller):
                goal = f" [≤ {PLUGIN_TARGET:.1f} for a CompiledController: {'met' if x <= PLUGIN_TARGET else 'missed'}]"
            lines.append(
                f"    against gic in this run: {x:.2f}x its closed-loop cost per step{goal}"
            )
    return "\n".join(lines)


#: A CompiledController plug-in's closed-loop cost per step at most this many times GIC's.
PLUGIN_TARGET = 1.2


def _is_compiled_plugin(name: str) -> bool:
    """Whether controller ``name`` is a plug-in (or a shipped example) written on the public
    CompiledController path; the paper's laws in gufic_bench.controllers are written on it too,
    but carry no target against GIC."""
    try:
        cls = CONTROLLERS.load(name)
        builtin = cls.__module__.startswith("gufic_bench.controllers.")
        return issubclass(cls, CompiledController) and not builtin
    except Exception:
        return False


def main_bench(argv: list[str]) -> int:
    ap = argparse.ArgumentParser(
        prog="python -m gufic_bench bench",
        description="How fast the closed loop runs, and where the time goes: closed-loop and "
        "bare-engine steps per second, and the controller's, the adapter's and the engine's share "
        "of a step.",
    )
    ap.add_argument(
        "--backend", default="mujoco", help="engine name or comma list (default mujoco)"
    )
    ap.add_argument("--scenario", default="plane_circle", help="scenario name or path")
    ap.add_argument(
        "--controller", default=None,
        help="comma list of registered controllers (default: every controller the scenario configures)",
    )  # fmt: skip
    ap.add_argument(
        "--repeat", type=int, default=3, help="closed-loop runs per row (best is shown)"
    )
    ap.add_argument(
        "--no-compile-time", action="store_true",
        help="skip timing a first run with numba's cache empty (~15 s)",
    )  # fmt: skip
    ap.add_argument(
        "--batch", action="store_true",
        help="also runs in lockstep: world-steps/s for batches of 1, 16, 64 and 256 worlds",
    )  # fmt: skip
    ap.add_argument(
        "--contact-model", default=None,
        help="comma list of contact model names, 'default' or 'all' (default: each engine's "
        "default model for the scenario); the backend column then reads engine/model",
    )  # fmt: skip
    ap.add_argument("--quiet", action="store_true")
    args = ap.parse_args(argv)
    backends = [b.strip() for b in args.backend.split(",") if b.strip()]
    versions: dict[str, str] = {}
    for b in backends:
        versions |= load_backend(b).versions()
    scenario = load_scenario(args.scenario)
    if args.controller is None:
        controllers = list(scenario.controllers)
    else:
        controllers = [c.strip() for c in args.controller.split(",") if c.strip()]
    registered = CONTROLLERS.names()
    for c in controllers:
        if c not in registered:
            raise BenchError(
                f"--controller: unknown '{c}'; registered controllers: {words(registered)}"
            )
        scenario.controller_config(c)
    if args.repeat < 1:
        raise BenchError("--repeat: expected a positive integer")
    models = None
    if args.contact_model is not None:
        from gufic_bench.config.contact import select

        wanted = [m.strip() for m in args.contact_model.split(",") if m.strip()]
        try:
            models = select(scenario.scene, backends, wanted)
        except BenchError as exc:
            raise BenchError(f"--contact-model {args.contact_model}: {exc}") from exc
    rows = measure(scenario, backends, controllers, args.repeat, args.quiet, models)
    print(f"speed on {scenario.name} ({scenario.steps} control steps, dt = {scenario.dt} s)")
    print(format_rows(rows))
    print(format_ratios(rows))
    if args.batch:
        _print_batches(scenario, rows, args.quiet)
    if not args.no_compile_time:
        if not args.quiet:
            print("bench: a first run with numba's cache empty ...", file=sys.stderr, flush=True)
        ct = measure_compile_time(args.scenario, backends[0], controllers[0])
        if ct is None:
            print(f"compile: none (the laws run uncompiled; numba {jit.version()})")
        else:
            print(
                f"compile: a first {SHORT_RUN_S:g} s run of {backends[0]} {controllers[0]} after "
                f"an install takes {ct.first_run_s:.1f} s ({ct.compile_s:.1f} s compiling the "
                f"law); with numba's cache filled {ct.cached_run_s:.1f} s "
                f"({ct.cache_load_s:.2f} s loading it)"
            )
            parts = sorted(ct.split.items(), key=lambda kv: -kv[1])
            print("compile split (the first run's compiling in CPU seconds, by what was compiled): "
                  + ", ".join(f"{name} {sec:.1f} s" for name, sec in parts if sec >= 0.05))  # fmt: skip
    print(
        f"machine speed at the time: {machine_reference()}; two processes on two cores run "
        f"{parallel_scaling():.2f}x faster than one (2.00 on free cores)"
    )
    info = package_versions(versions)
    print(
        f"machine: {platform.machine()}, {os.cpu_count()} CPUs; "
        + ", ".join(f"{k} {v}" for k, v in info.items()),
        flush=True,
    )
    return 0


def _print_batches(scenario: Scenario, rows: list[BenchRow], quiet: bool) -> None:
    """The lockstep table for each measured engine that steps worlds in lockstep and each of
    its controllers, beside that row's serial closed-loop figure."""
    from gufic_bench.commands.bench_batch import format_batch_rows, measure_batches

    for r in rows:
        engine, _, model = r.backend.partition("/")
        if not load_backend(engine).batched:
            print(f"lockstep: {engine} steps one world at a time")
            continue
        if not quiet:
            print(f"bench: lockstep {r.backend} {r.controller} ...", file=sys.stderr, flush=True)
        batch = measure_batches(scenario, engine, r.controller, processes=max(2, os.cpu_count() or 2),
                                contact_model=model or None)  # fmt: skip
        print(format_batch_rows(batch, r.closed_loop_steps_per_s, r.backend, r.controller))
