"""The physical contact specifications and their translations: every engine model fitted to a
specification presses within 10% of it (the force–penetration curve at 5, 10 and 20 N and the
settling time of the 10 N press), as `python -m gufic_bench contact-fit` prints; the spring the
specification predicts is checked in closed form."""

from __future__ import annotations

import math

import numpy as np
import pytest
from gufic_bench.backends import contact_fit

from gufic_bench.config.contact import PhysicalContact, load_physical


def test_the_specifications_name_tool_plate_and_three_numbers():
    specs = load_physical()
    assert {"matched", "stiff"} <= set(specs)
    for s in specs.values():
        assert s.description and s.stiffness > 0 and s.damping_ratio > 0 and s.friction > 0


def test_the_expected_press_is_the_spring_damper_step_response():
    spec = PhysicalContact("x", 4.0e5, 0.35, 0.3, "")
    m = 20.0
    e = contact_fit.expected(spec, m, 10.0)
    w = math.sqrt(spec.stiffness / m)
    assert e.penetration == pytest.approx(10.0 / 4.0e5)
    assert e.overshoot == pytest.approx(
        math.exp(-math.pi * 0.35 / math.sqrt(1 - 0.35**2)), rel=1e-4
    )
    assert e.decay == pytest.approx(0.35 * w)
    # the last exit from the ±5% band lies between the second extremum (9.6%) and the third (2.9%)
    wd = w * math.sqrt(1 - 0.35**2)
    assert 2 * math.pi / wd < e.settling_s < 3 * math.pi / wd
    crit = contact_fit.expected(PhysicalContact("c", 4.0e5, 1.0, 0.3, ""), m, 10.0)
    assert crit.overshoot == pytest.approx(0.0, abs=1e-9)
    assert crit.settling_s == pytest.approx(4.744 / w, rel=2e-3)  # critically damped, 5% band


def test_ring_recovers_a_damped_oscillation():
    t = np.arange(1, 601) * 1e-3
    x = 2e-5 * (1 - np.exp(-50 * t) * (np.cos(140 * t) + 50 / 140 * np.sin(140 * t)))
    sigma, wd = contact_fit.ring(t, x, 2e-5)
    assert sigma == pytest.approx(50, rel=1e-3) and wd == pytest.approx(140, rel=1e-3)


@pytest.mark.parametrize("spec", ["matched", "stiff"])
def test_every_fitted_model_presses_within_ten_percent(spec):
    physical = load_physical()[spec]
    models = contact_fit.models_of(spec)
    engines = {e for e, _ in models}
    assert {"drake"} <= engines if spec == "stiff" else {"mujoco", "pybullet", "drake"} <= engines
    for engine, model in models:
        c = contact_fit.check(physical, engine, model)
        assert c.ok, "\n".join(contact_fit.report(c))
        # the matched contact is resolved at 1 ms and its settling checked; the stiff one is not
        assert c.settling_checked == (spec == "matched")
        for p, f in zip(c.presses, contact_fit.FORCES, strict=True):
            assert p.force == pytest.approx(f, rel=0.01)  # the press pushed what it was asked
