"""The press that measures a contact model, and the fits that translate one physical contact
into each engine's parameters.

``python -m gufic_bench contact-fit`` (docs/engines.md records its output) presses the tool onto
the plane in each engine and compares what it measures with a specification:

* **the press**: the tool held with its pads just touching the plane's centre, tool z down, by a
  task-space PD in x, y and rotation, the joint damping cancelled, gravity compensated; at t = 0
  a constant force F along the tool z axis (τ = bias + D q̇ + J_bᵀW), for 0.6 s. The
  penetration δ(t) is how far the TCP has moved into the surface from where the pads touch (the
  same measure in every engine; the engine's own deepest point, from its contact data, is
  reported beside it); the steady figures are means over the last 0.2 s; the settling time is when δ last leaves a ±5%
  band about its steady value;
* **a physical specification** ``[physical.<name>]`` of the contact-model library (normal
  stiffness K at the tool, damping ratio ζ, friction μ) predicts, with the mass m that moves in
  the press (:func:`pressing_mass`), the response of m δ̈ + c δ̇ + K δ = F with
  c = 2ζ√(Km): penetration F/K at 5, 10 and 20 N, and the settling time of the 10 N press.
  Every engine model that names the specification (``physical = "<name>"``) must meet both
  within :data:`TOLERANCE`; ``contact-fit`` exits 1 when one does not.

``contact-fit --fit`` finds the parameters: stiffness-like and damping-like parameters of each
engine's model are iterated on the measured press, by secant steps in log-log coordinates
(the measured curve, not an assumed power law: a hydroelastic pad's force need not scale with
its modulus as a point spring's does), until penetration and overshoot match.
"""

from __future__ import annotations

import argparse
import math
import sys
import xml.etree.ElementTree as ET
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from tempfile import TemporaryDirectory

import numpy as np

from gufic_bench.base.paths import SCENARIO_DIR
from gufic_bench.config.contact import PhysicalContact, load_physical
from gufic_bench.config.scenario import load_scenario
from gufic_bench.maths.se3 import log_so3
from gufic_bench.seam.backend import load_backend
from gufic_bench.seam.contact_summary import DEPTH, FN

from .contact_knobs import KNOBS, REFERENCE_FORCE, Knobs
from .pybullet.armature import press_start
from .robot_model import load_robot

#: The forces of the press curve (N), and the one whose settling is compared.
FORCES = (5.0, 10.0, 20.0)
SETTLING_FORCE = REFERENCE_FORCE
#: Settling band about the steady penetration, and the agreement every engine must reach.
BAND = 0.05
TOLERANCE = 0.10
#: The settling time is checked where the time step resolves the contact, ω·dt at most this
#: (20 steps per period); a stiffer specification is checked on its penetration only, and the
#: report shows its settling error (what the time step does to it).
RESOLVED_W_DT = 0.3
PRESS_S = 0.6
STEADY_S = 0.2
SCENARIO = "plane_regulation"
R_DOWN = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])


@dataclass(frozen=True)
class Press:
    """What a press of ``force`` measured (steady values: means over the last STEADY_S)."""

    force: float  # N, the contact-only normal force (the contact record's)
    penetration: float  # m, how far the TCP moved into the surface from where the pads touch
    settling_s: float  # s, last exit from the ±BAND band about the steady penetration
    overshoot: float  # largest penetration over the steady one, minus 1
    effective_mass: float  # kg, that moves along the tool z (pressing_mass) at the start
    decay: float  # 1/s, σ of the step response fitted as a damped oscillation (ring)
    frequency: float  # rad/s, ω_d of that fit
    reading: float  # N, the raw F/T reading along the tool z (the fingers' weight included)
    touching: float  # share of the steady steps in contact
    deepest: float  # m, the deepest penetration the engine's contact data reports (steady)


@dataclass(frozen=True)
class Expected:
    """The specification's prediction for a press of ``force`` with mass m."""

    penetration: float
    settling_s: float
    overshoot: float
    decay: float  # σ = ζω (1/s)


def joint_damping(robot_dir: Path) -> np.ndarray:
    """The URDF's joint damping of the robot's joints (N·m·s/rad)."""
    robot = load_robot(robot_dir)
    root = ET.parse(robot.urdf_path).getroot()
    found = {}
    for j in root.findall("joint"):
        dyn = j.find("dynamics")
        found[j.get("name")] = float(dyn.get("damping", 0.0)) if dyn is not None else 0.0
    return np.array([found.get(n, 0.0) for n in robot.joints])


def press(backend, scene, force: float, seconds: float = PRESS_S) -> Press:
    """Press ``backend``'s tool onto the scene's first surface (module docstring)."""
    q = press_start(backend, scene, 0.0)
    s = backend.reset(q)
    p0, touch = s.p.copy(), s.p[2]
    D = joint_damping(scene.robot_dir)
    K = np.array([500.0, 500.0, 0.0, 50.0, 50.0, 50.0])
    C = np.array([50.0, 50.0, 0.0, 5.0, 5.0, 5.0])
    F = np.array([0.0, 0.0, force, 0.0, 0.0, 0.0])
    m = pressing_mass(s.J_b, s.M)
    n = round(seconds / scene.dt)
    depth, fn, reading, touching, deepest = (np.empty(n) for _ in range(5))
    for k in range(n):
        e = np.concatenate((s.R.T @ (s.p - p0), log_so3(R_DOWN.T @ s.R)))
        W = F - K * e - C * (s.J_b @ s.qd)
        s = backend.step(s.bias + D * s.qd + s.J_b.T @ W)
        depth[k] = touch - s.p[2]
        fn[k] = np.nan if s.contact is None else s.contact[FN]
        deepest[k] = np.nan if s.contact is None else s.contact[DEPTH]
        reading[k], touching[k] = s.wrench[2], s.in_contact
    last = slice(n - round(STEADY_S / scene.dt), None)
    steady = float(np.mean(depth[last]))
    t = (np.arange(n) + 1) * scene.dt
    sigma, wd = ring(t, depth, steady)
    return Press(float(np.mean(fn[last])), steady, settling(t, depth, steady),
                 float(depth.max() / steady - 1.0), m, sigma, wd, float(np.mean(reading[last])),
                 float(np.mean(touching[last])), float(np.mean(deepest[last])))  # fmt: skip


def ring(t: np.ndarray, x: np.ndarray, steady: float) -> tuple[float, float]:
    """(σ, ω_d) of the step response x(t) ≈ x∞(1 − e^{−σt}(cos ω_d t + σ/ω_d sin ω_d t)),
    fitted by least squares over the first 0.3 s (the damped oscillation of a mass-spring-
    damper; an overdamped response fits with a small ω_d)."""
    from scipy.optimize import least_squares

    keep = t <= 0.3

    def model(v):
        sg, wd = v
        return steady * (1.0 - np.exp(-sg * t[keep]) * (np.cos(wd * t[keep])
                         + sg / wd * np.sin(wd * t[keep])))  # fmt: skip

    best = None
    for wd0 in (30.0, 100.0, 300.0, 1000.0):
        r = least_squares(lambda v: (model(v) - x[keep]) / steady, [wd0 / 3.0, wd0],
                          bounds=([1e-3, 1e-3], [1e5, 1e5]))  # fmt: skip
        if best is None or r.cost < best.cost:
            best = r
    return float(best.x[0]), float(best.x[1])


def pressing_mass(J_b: np.ndarray, M: np.ndarray) -> float:
    """The mass that moves in a press (kg): the operational-space inertia Λ = (J_b M⁻¹ J_bᵀ)⁻¹
    along the tool z with the tool's other motions held — two pads pressing and sticking hold
    its tilt and slide — Λ_zz (19.7 kg at the plane's centre; with the other motions free,
    1/(Λ⁻¹)_zz is 11.7 kg, and the presses of every engine ring at the period of the first)."""
    return float(np.linalg.inv(J_b @ np.linalg.solve(M, J_b.T))[2, 2])


def settling(t: np.ndarray, x: np.ndarray, steady: float) -> float:
    """The time after which ``x`` stays within ±BAND of ``steady``."""
    out = np.flatnonzero(np.abs(x - steady) > BAND * abs(steady))
    return 0.0 if not out.size else float(t[min(out[-1] + 1, len(t) - 1)])


def expected(spec: PhysicalContact, m: float, force: float) -> Expected:
    """The step response of m δ̈ + 2ζ√(Km) δ̇ + K δ = F from rest at δ = 0, on a fine grid."""
    K, z = spec.stiffness, spec.damping_ratio
    w = math.sqrt(K / m)
    t = np.linspace(0.0, PRESS_S, 600_001)
    if z < 1.0:
        wd = w * math.sqrt(1.0 - z * z)
        x = 1.0 - np.exp(-z * w * t) * (
            np.cos(wd * t) + z / math.sqrt(1.0 - z * z) * np.sin(wd * t)
        )
    else:  # critically damped or over: the slower pole dominates; ζ = 1 in closed form
        x = 1.0 - np.exp(-w * t) * (1.0 + w * t) if z == 1.0 else _overdamped(t, w, z)
    x *= force / K
    return Expected(force / K, settling(t, x, force / K), float(x.max() / (force / K) - 1.0),
                    z * w)  # fmt: skip


def _overdamped(t: np.ndarray, w: float, z: float) -> np.ndarray:
    r = math.sqrt(z * z - 1.0)
    s1, s2 = -w * (z - r), -w * (z + r)
    return 1.0 + (s2 * np.exp(s1 * t) - s1 * np.exp(s2 * t)) / (s1 - s2)


# --- the engine models of a specification --------------------------------------------------


def models_of(spec: str, scenario: str = SCENARIO) -> list[tuple[str, str]]:
    """(engine, model) of every registered engine's library model fitted to ``spec``."""
    from gufic_bench.seam.backend import available_backends

    sc = load_scenario(scenario)
    out = []
    for engine in available_backends():
        if engine not in sc.scene.contact:
            continue
        cm = sc.scene.contact[engine]
        out += [(engine, name) for name in cm.models if cm.physical(name) == spec]
    return out


def scene_with(engine: str, model: str, params: dict | None, scenario: str = SCENARIO):
    """The scenario's scene with ``engine``'s model ``model`` replaced by ``params`` (None: as
    the library has it)."""
    if params is None:
        return load_scenario(scenario).scene
    base = (SCENARIO_DIR / f"{scenario}.toml").read_text()
    body = "\n".join(f"{k} = {_toml(v)}" for k, v in params.items())
    with TemporaryDirectory() as tmp:
        path = Path(tmp) / f"{scenario}.toml"
        path.write_text(f"{base}\n[contact.{engine}.models.{model}]\n{body}\n")
        return load_scenario(path).scene


def _toml(v) -> str:
    if isinstance(v, str):
        return f'"{v}"'
    if isinstance(v, list | tuple):
        return "[" + ", ".join(_toml(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{ " + ", ".join(f"{k} = {_toml(x)}" for k, x in v.items()) + " }"
    if isinstance(v, bool):
        return "true" if v else "false"
    return repr(v) if isinstance(v, int) else repr(float(v))


def measure(engine: str, model: str, params: dict | None, force: float) -> Press:
    """One press on ``engine`` with its model ``model`` (parameters ``params`` if given)."""
    scene = scene_with(engine, model, params)
    b = load_backend(engine)(scene, model)
    try:
        return press(b, scene, force)
    finally:
        b.close()


@dataclass(frozen=True)
class Check:
    """One engine model against its specification."""

    engine: str
    model: str
    presses: tuple[Press, ...]
    expect: tuple[Expected, ...]
    #: Whether the settling time is part of the check (the time step resolves the contact).
    settling_checked: bool = True

    def errors(self) -> dict[str, float]:
        """Relative errors: penetration at each force, settling at SETTLING_FORCE."""
        out = {
            f"penetration at {p.force:.0f} N" if math.isfinite(p.force) else f"penetration {i}":
            p.penetration / e.penetration - 1.0
            for i, (p, e) in enumerate(zip(self.presses, self.expect, strict=True))
        }  # fmt: skip
        if self.settling_checked:
            i = FORCES.index(SETTLING_FORCE)
            out["settling"] = self.presses[i].settling_s / self.expect[i].settling_s - 1.0
        return out

    @property
    def ok(self) -> bool:
        return all(abs(v) <= TOLERANCE for v in self.errors().values())


def check(spec: PhysicalContact, engine: str, model: str, params: dict | None = None) -> Check:
    """Press at every force of :data:`FORCES` and compare with the specification."""
    presses = tuple(measure(engine, model, params, f) for f in FORCES)
    expect = tuple(
        expected(spec, p.effective_mass, f) for p, f in zip(presses, FORCES, strict=True)
    )
    w_dt = (
        math.sqrt(spec.stiffness / presses[0].effective_mass) * scene_with(engine, model, params).dt
    )
    return Check(engine, model, presses, expect, w_dt <= RESOLVED_W_DT)


def report(c: Check) -> list[str]:
    lines = []
    for p, e, f in zip(c.presses, c.expect, FORCES, strict=True):
        lines.append(
            f"  {c.engine:9s} {c.model:10s} F {f:4.0f} N: normal force {p.force:7.3f} N, "
            f"penetration {p.penetration:.4e} m (spec {e.penetration:.4e}, "
            f"{p.penetration / e.penetration - 1:+.1%}), settling {p.settling_s * 1e3:6.1f} ms "
            f"(spec {e.settling_s * 1e3:6.1f}, {p.settling_s / e.settling_s - 1:+.1%}), "
            f"overshoot {p.overshoot:+.1%} (spec {e.overshoot:+.1%}), decay {p.decay:.1f}/s "
            f"(spec {e.decay:.1f}), ringing {p.frequency:.0f} rad/s"
        )
    what = (
        ""
        if c.settling_checked
        else (
            f" (penetration only: ω·dt > {RESOLVED_W_DT:g}, the time step does not resolve the settling)"
        )
    )
    lines.append(f"  {c.engine} {c.model}: {'within' if c.ok else 'NOT within'} "
                 f"{TOLERANCE:.0%} of the specification{what}")  # fmt: skip
    return lines


# --- the fit ---------------------------------------------------------------------------------


def fit(
    spec: PhysicalContact, engine: str, model: str, knobs: Knobs, steps: int = 8
) -> tuple[dict, Check]:
    """Secant iteration in log-log coordinates on the measured 10 N press: the stiffness knob
    until the penetration is F/K, the damping knob until the response decays at the
    specification's rate σ = ζω (its settling time follows; where an engine's press moves a
    different mass than the robot's — PyBullet, whose rotor armature is emulated — the
    overshoot then differs, and the report shows it). Where the time step does not resolve the
    contact (ω·dt > RESOLVED_W_DT) the decay of a few steps is no measure, and the damping knob
    keeps its first guess (the specification's damping 2ζ√(Km) shared by the pads). Returns
    the parameters and their check."""
    m0 = measure(engine, model, None, SETTLING_FORCE).effective_mass
    target = expected(spec, m0, SETTLING_FORCE)
    resolved = math.sqrt(spec.stiffness / m0) * scene_with(engine, model, None).dt <= RESOLVED_W_DT
    k, c = knobs.guess(spec, m0)
    hist: list[tuple[float, float, Press]] = []
    for _ in range(steps):
        got = measure(engine, model, knobs.make(k, c), SETTLING_FORCE)
        hist.append((k, c, got))
        pen_err = got.penetration / target.penetration - 1.0
        decay_err = got.decay / target.decay - 1.0
        if abs(pen_err) < 0.005 and (abs(decay_err) < 0.01 or not resolved):
            break
        k = _secant(hist, 0, lambda p: p.penetration, target.penetration, -1.0)
        if resolved:
            c = _secant(hist, 1, lambda p: p.decay, target.decay, 1.0)
    params = knobs.make(k, c)
    return params, check(spec, engine, model, params)


def _secant(hist, i: int, y: Callable[[Press], float], target: float, slope0: float) -> float:
    """The next value of knob ``i`` from the last two (knob, y) pairs in log-log coordinates
    (the first step assumes ``slope0``)."""
    x1, y1 = math.log(hist[-1][i]), math.log(max(y(hist[-1][2]), 1e-300))
    slope = slope0
    if len(hist) > 1:
        x0, y0 = math.log(hist[-2][i]), math.log(max(y(hist[-2][2]), 1e-300))
        if abs(x1 - x0) > 1e-9 and (y1 - y0) / (x1 - x0) * slope0 > 0:
            slope = (y1 - y0) / (x1 - x0)
    step = (math.log(target) - y1) / slope
    return math.exp(x1 + max(-2.3, min(2.3, step)))  # at most a factor of 10 per step


# --- MuJoCo's published contact as the reference of the library's other models ---------------


def mujoco_reference(force: float = SETTLING_FORCE) -> Press:
    """The press on MuJoCo's published model with its margins set to 0 (with its 2 mm margins
    the pads hover 4 mm above the plate and the contact chatters at the margin's edge, which
    gives no steady press to compare with): its static penetration (4e-8 m at 10 N, what the
    constraint's regularisation leaves) and its settling."""
    return measure("mujoco", "published", {**_library_params("mujoco", "published"),
                                           "tool_margin": 0.0}, force)  # fmt: skip


def reference_lines() -> list[str]:
    """Every engine model without a physical specification against MuJoCo's published press:
    penetration and settling (docs/engines.md: Drake's point models match the first, its
    hydroelastic models and PyBullet's compliant one the second)."""
    ref = mujoco_reference()
    lines = [f"MuJoCo published, margins 0, {SETTLING_FORCE:g} N: penetration {ref.penetration:.3e} m "
             f"(contact data: {ref.deepest:.3e} m), settling {ref.settling_s * 1e3:.1f} ms, "
             f"overshoot {ref.overshoot:+.1%}"]  # fmt: skip
    sc = load_scenario(SCENARIO)
    for engine in ("pybullet", "drake"):
        cm = sc.scene.contact.get(engine)
        if cm is None:
            continue
        for name in cm.models:
            if cm.physical(name) is None:
                p = measure(engine, name, None, SETTLING_FORCE)
                lines.append(
                    f"  {engine:9s} {name:17s} penetration {p.penetration:.3e} m (contact data "
                    f"{p.deepest:.3e} m), settling {p.settling_s * 1e3:.1f} ms "
                    f"({p.settling_s / ref.settling_s:.3g}x), overshoot {p.overshoot:+.1%}"
                )
    return lines


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(
        prog="python -m gufic_bench contact-fit",
        description="Check (or with --fit, find) each engine's contact model against the "
        "physical contact specification it names (scenarios/contact_models.toml).",
    )
    ap.add_argument("spec", nargs="?", default="matched", help="the [physical.<name>] table")
    ap.add_argument("--fit", action="store_true", help="iterate the parameters and print them")
    ap.add_argument("--mujoco", action="store_true",
                    help="also press every model without a specification against MuJoCo's published one")  # fmt: skip
    args = ap.parse_args(argv)
    specs = load_physical()
    if args.spec not in specs:
        print(f"contact-fit: no [physical.{args.spec}] in the contact-model library "
              f"(it has {', '.join(specs) or 'none'})", file=sys.stderr)  # fmt: skip
        return 2
    spec = specs[args.spec]
    print(f"[physical.{spec.name}]: K = {spec.stiffness:.4g} N/m, damping ratio "
          f"{spec.damping_ratio:g}, friction {spec.friction:g}; press on {SCENARIO}")  # fmt: skip
    ok = True
    for engine, model in models_of(spec.name):
        if args.fit:
            params, c = fit(spec, engine, model, KNOBS[engine](_library_params(engine, model)))
            print(
                f"  {engine} {model}: fitted "
                + ", ".join(f"{k} = {_toml(v)}" for k, v in params.items())
            )
        else:
            c = check(spec, engine, model)
        print("\n".join(report(c)))
        ok &= c.ok
    if args.mujoco:
        print("\n".join(reference_lines()))
    return 0 if ok else 1


def _library_params(engine: str, model: str) -> dict:
    sc = load_scenario(SCENARIO)
    return dict(sc.scene.contact[engine].models[model])
