"""Which parameters of each engine's contact model the fit of a physical contact turns
(:mod:`gufic_bench.backends.contact_fit`), and its first guess of them.

Each engine gets a stiffness-like knob k and a damping-like knob c; the fit iterates both on
the measured press. The first guesses come from a single contact point carrying the whole
press, with the effective mass m at the TCP:

* **MuJoCo** — the direct ``solref`` format (−stiffness, −damping) with a constant impedance
  d = ``MUJOCO_IMPEDANCE``: a contact row then follows r̈ = (1 − d)·a_u − k·r − c·ṙ, a
  spring–damper of mass m/(1 − d), so d is kept small for the mass to be the robot's; k ≈ K/m,
  c ≈ 2ζ√(K/m). Elliptic cone, sliding friction only (condim 3), no margin.
* **PyBullet** — the compliant model's per-point ``contact_stiffness`` and ``contact_damping``.
* **Drake** — point contact: ``point_stiffness`` (per pair) with SAP's ``relaxation_time``
  (c = k·τ) or TAMSI's Hunt–Crossley ``hunt_crossley_dissipation`` (c = d·F); hydroelastic:
  the pads' ``hydroelastic_modulus`` (a pad's force is pressure × area, E·δ/h·A with h half
  the pad's smallest side).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

from gufic_bench.config.contact import PhysicalContact

#: The press force (N) the first guesses are made for (the fit's settling press).
REFERENCE_FORCE = 10.0


@dataclass(frozen=True)
class Knobs:
    """How an engine's model is tuned: its parameters as a function of a stiffness-like and a
    damping-like number, and the first guess of both from the specification and the mass."""

    make: Callable[[float, float], dict]
    guess: Callable[[PhysicalContact, float], tuple[float, float]]


#: MuJoCo's constant constraint impedance d of a fitted model (solimp d0 = d_width).
MUJOCO_IMPEDANCE = 0.05
#: A pad's contact face (m²) and half its smallest side (m): the Indy7 fingertip boxes
#: (robots/indy7), 19 x 33.5 mm faces, 19 mm thick.
PAD_FACE_M2 = 0.019 * 0.0335
PAD_HALF_DEPTH_M = 0.0095


def mujoco(base: dict) -> Knobs:
    def make(k: float, c: float) -> dict:
        return base | {"tool_solref": [-k, -c],
                       "tool_solimp": [MUJOCO_IMPEDANCE, MUJOCO_IMPEDANCE, 0.001]}  # fmt: skip

    def guess(spec: PhysicalContact, m: float) -> tuple[float, float]:
        w = math.sqrt(spec.stiffness / m)
        return w * w, 2.0 * spec.damping_ratio * w

    return Knobs(make, guess)


def pybullet(base: dict) -> Knobs:
    def make(k: float, c: float) -> dict:
        return base | {"contact_stiffness": k, "contact_damping": c}

    def guess(spec: PhysicalContact, m: float) -> tuple[float, float]:
        return spec.stiffness / 8.0, 2.0 * spec.damping_ratio * math.sqrt(spec.stiffness * m) / 8.0

    return Knobs(make, guess)


def drake(base: dict) -> Knobs:
    hydro, sap = base["contact"] == "hydroelastic", base["solver"] == "sap"
    stiff = "hydroelastic_modulus" if hydro else "point_stiffness"
    damp = "relaxation_time" if sap else "hunt_crossley_dissipation"

    def make(k: float, c: float) -> dict:
        return base | {stiff: k, damp: c}

    def guess(spec: PhysicalContact, m: float) -> tuple[float, float]:
        K = spec.stiffness / 2.0  # per pad
        c = 2.0 * spec.damping_ratio * math.sqrt(spec.stiffness * m) / 2.0
        k = K * PAD_HALF_DEPTH_M / PAD_FACE_M2 if hydro else K
        return k, (c / K if sap else c / (REFERENCE_FORCE / 2.0))

    return Knobs(make, guess)


KNOBS = {"mujoco": mujoco, "pybullet": pybullet, "drake": drake}
