"""Ensembles and attribution: the interval of an ensemble, the variance split against an
independent computation from group means, and the verdicts on synthetic effects."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pandas as pd
import pytest

from gufic_bench.analysis.attribution import Effect, claims, variance_split, verdicts
from gufic_bench.run import ensemble


def test_a_members_perturbation_is_seeded_and_micro():
    dp, dth = ensemble.perturbation(3)
    dp2, dth2 = ensemble.perturbation(3)
    assert np.array_equal(dp, dp2) and np.array_equal(dth, dth2)
    assert not np.array_equal(dp, ensemble.perturbation(4)[0])
    assert np.all(np.abs(dp) < 6e-6) and np.all(np.abs(dth) < 6e-5)
    p, R = np.zeros(3), np.eye(3)
    q, S = ensemble.perturb(p, R, 3)
    assert np.allclose(q, dp) and np.allclose(S.T @ S, np.eye(3)) and not np.allclose(S, R)
    assert ensemble.perturb(p, R, None) == (p, R)


def test_the_interval_is_students_t_of_the_mean():
    x = np.array([1.0, 2.0, 3.0, 4.0])
    mean, sd, lo, hi = ensemble.interval(x)
    half = 3.182446305284263 * sd / 2.0  # t(0.975, 3)
    assert mean == 2.5 and sd == pytest.approx(np.std(x, ddof=1))
    assert (lo, hi) == pytest.approx((2.5 - half, 2.5 + half))
    assert math.isnan(ensemble.interval(np.array([1.0]))[1])


def _design(seed: int = 0) -> pd.DataFrame:
    """A balanced design: 2 engines x 2 models each x 2 controllers x 5 members."""
    rng = np.random.default_rng(seed)
    eng = {"e1": 0.0, "e2": 1.0}
    mod = {("e1", "a"): 0.3, ("e1", "b"): -0.3, ("e2", "a"): 0.6, ("e2", "b"): -0.6}
    ctrl = {"gufic": -0.5, "gic": 0.5}
    rows = []
    for (e, m), c, k in itertools.product(mod, ctrl, range(5)):
        inter = 0.4 if (c == "gic" and m == "b") else 0.0
        y = 5 + eng[e] + mod[(e, m)] + ctrl[c] + inter + rng.normal(0, 0.1)
        rows.append({"scenario": "s", "backend": e, "contact_model": m, "controller": c,
                     "member": k, "status": "ok", "force_rmse_n": y})  # fmt: skip
    return pd.DataFrame(rows)


def test_the_variance_split_agrees_with_group_means():
    df = _design()
    split = variance_split(df, ("force_rmse_n",)).set_index("factor")["share"]
    y = df["force_rmse_n"]
    total = float(((y - y.mean()) ** 2).sum())
    g = df.groupby
    e_mean = g("backend")["force_rmse_n"].transform("mean")
    em_mean = g(["backend", "contact_model"])["force_rmse_n"].transform("mean")
    c_mean = g("controller")["force_rmse_n"].transform("mean")
    cell = g(["controller", "backend", "contact_model"])["force_rmse_n"].transform("mean")
    independent = {
        "engine": ((e_mean - y.mean()) ** 2).sum() / total,
        "contact model within engine": ((em_mean - e_mean) ** 2).sum() / total,
        "controller": ((c_mean - y.mean()) ** 2).sum() / total,
        "controller x contact model": ((cell - em_mean - c_mean + y.mean()) ** 2).sum() / total,
        "members": ((y - cell) ** 2).sum() / total,
    }
    for factor, share in independent.items():
        assert split[factor] == pytest.approx(share, abs=1e-9), factor
    assert split.sum() == pytest.approx(1.0)


def test_verdicts_controller_simulator_and_unresolved():
    def eff(model, lo, hi):
        return Effect("s", "c", "e", model, (lo + hi) / 2, lo, hi, math.nan)

    v = verdicts([eff("a", 0.1, 0.3), eff("b", 0.2, 0.5)])
    assert v.iloc[0].verdict == "controller: holds"
    v = verdicts([eff("a", 0.1, 0.3), eff("b", -0.5, -0.2)])
    assert v.iloc[0].verdict == "simulator"
    v = verdicts([eff("a", 0.1, 0.3), eff("b", -0.1, 0.2)])
    assert v.iloc[0].verdict == "not resolved"


def test_claims_leave_out_models_that_are_declared_or_suspect():
    df = _design()
    df.loc[(df.backend == "e2") & (df.contact_model == "b") & (df.member == 0), "status"] = "suspect"
    effects = claims(df, {("e1", "b"): {"signorini": "margin"}}, {"tank_f": 0.5})
    models = {(e.backend, e.contact_model) for e in effects}
    assert models == {("e1", "a"), ("e2", "a")}
    # GIC's force is 1 N above GUFIC's in every valid model: the controller's, and it holds
    v = verdicts(effects)
    assert v.iloc[0].verdict == "controller: holds" and v.iloc[0].models == 2


def test_each_preset_is_judged_on_its_own_with_its_own_time_step_error():
    """Two laws in one directory (results/paper_law): a suspect run of the printed law takes
    its model out of that law's claims only, and a convergence study of the published law
    widens only the published law's intervals."""
    pub = _design().assign(preset="published", dt=0.001)
    pap = _design(1).assign(preset="paper", dt=0.001)
    pap.loc[(pap.backend == "e1") & (pap.contact_model == "a") & (pap.member == 0), "status"] = (
        "suspect"
    )
    # time-step errors are keyed by the time step they were estimated at (here the runs')
    dt = {("s", c, "published", "e2", "a", "force_rmse_n", 0.001): 0.2 for c in ("gic", "gufic")}
    effects = claims(pd.concat([pub, pap]), {}, {"tank_f": 0.5}, dt)
    by = {(e.where, e.backend, e.contact_model): e for e in effects}
    assert {w for w, _, _ in by} == {"preset=published", "preset=paper"}
    assert ("preset=paper", "e1", "a") not in by and ("preset=published", "e1", "a") in by
    assert by[("preset=published", "e2", "a")].dt_error == pytest.approx(0.4)
    assert math.isnan(by[("preset=paper", "e2", "a")].dt_error)


# --- time-step convergence ---------------------------------------------------------------------


def test_richardson_recovers_a_second_order_error():
    from gufic_bench.analysis.convergence import estimate

    h = np.array([1e-3, 5e-4, 2.5e-4, 1.25e-4])
    f = 2.0 + 3e5 * h**2  # f(1 ms) = 2.3: 15% off the limit 2
    got = estimate(h, f, np.zeros(4))
    assert got["order"] == pytest.approx(2.0, abs=1e-9)
    assert got["converged_estimate"] == pytest.approx(2.0, rel=1e-9)
    assert got["relative_error"] == pytest.approx(0.15, rel=1e-9) and not got["converged"]


def test_differences_inside_the_noise_are_not_an_order():
    from gufic_bench.analysis.convergence import estimate

    h = np.array([1e-3, 5e-4, 2.5e-4])
    f = np.array([1.00, 1.01, 1.005])
    got = estimate(h, f, np.full(3, 0.01))
    assert math.isnan(got["order"]) and "noise" in got["note"]
    assert got["converged_estimate"] == 1.005 and got["converged"]
