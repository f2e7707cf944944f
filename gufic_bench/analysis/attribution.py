"""Is a difference the controller's or the simulator's? The variance split of each metric over
what a result directory varies, and a verdict on each of the paper's claims.

**Variance split** (:func:`variance_split`): per scenario and metric, the runs that finished ok
are fitted by least squares with categorical factors, in this order — engine, contact model
within engine, controller, controller × contact model, time step, any other axis of a sweep —
and each factor's share is its sequential (type I) sum of squares over the total
(statsmodels' ``anova_lm`` over the nested least-squares fits); what no factor explains is the members' spread (ensemble members,
or whatever else differs between runs of one cell). For a balanced design (every controller
on every model with as many members) the shares do not depend on the order.

**Claims** (:func:`claims`): for each contact model that is physically valid — every member ok,
no contact-audit criterion broken, none declared non-physical by the model — the controller
effect with its 95% interval (Welch's t interval of the difference of means, scipy), widened by
the time-step error of that difference where a convergence study gives one:

* *GUFIC's force error below GIC's*: Δ = GIC − GUFIC of the force RMSE (the paper's whole-run
  figure, and per phase: approach and steady contact);
* *the tanks above their bounds*: the margin of GUFIC's lowest force- and impedance-tank energy
  over the tank's lower bound.

The verdict over the valid models: **controller** where every interval excludes zero with the
same sign (the sign says whether the claim holds), **simulator** where intervals that exclude
zero have opposite signs in different models, **not resolved** otherwise (some interval holds
zero), and **no valid model** when none is.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass

import numpy as np
import pandas as pd

#: The factors of the split, in their order, with how they read in a table.
FACTORS = {
    "engine": "engine",
    "model": "contact model within engine",
    "controller": "controller",
    "controller_model": "controller x contact model",
    "dt": "time step",
}
#: Metrics the command splits by default.
METRICS = ("trans_rmse_m", "force_rmse_n", "force_rmse_approach_n", "force_rmse_contact_n",
           "force_normal_rmse_contact_n", "tank_f_min_j", "tank_i_min_j")  # fmt: skip
#: The force metrics a force claim is judged on: the paper's, and per phase.
FORCE_CLAIM = ("force_rmse_n", "force_rmse_approach_n", "force_rmse_contact_n")


def _formula_data(rows: pd.DataFrame, metric: str, axes: list[str]) -> tuple[list[str], pd.DataFrame]:
    """The terms of the OLS formula, in order, and its data frame for one scenario's rows
    (factors with one level are left out)."""
    d = pd.DataFrame({
        "y": rows[metric].astype(float).to_numpy(),
        "engine": rows["backend"].astype(str).to_numpy(),
        "cm": rows["contact_model"].astype(str).to_numpy(),
        "controller": rows["controller"].astype(str).to_numpy(),
    })  # fmt: skip
    d["model"] = d["engine"] + "/" + d["cm"]
    d["controller_model"] = d["controller"] + "@" + d["model"]
    if "dt" in rows:
        d["dt"] = rows["dt"].astype(str).to_numpy()
    for i, a in enumerate(axes):
        d[f"axis{i}"] = rows[a].astype(str).to_numpy()
    # patsy codes each term full-rank given the terms before it: the contact model nested in
    # the engine, the controller x model interaction given both
    terms = []
    if d["engine"].nunique() > 1:
        terms.append("C(engine)")
    if d["model"].nunique() > d["engine"].nunique():
        terms.append("C(engine):C(cm)" if "C(engine)" in terms else "C(cm)")
    if d["controller"].nunique() > 1:
        terms.append("C(controller)")
    if d["controller_model"].nunique() > max(d["model"].nunique(), d["controller"].nunique()):
        terms.append("C(controller):C(engine):C(cm)")
    if "dt" in d and d["dt"].nunique() > 1:
        terms.append("C(dt)")
    terms += [f"C(axis{i})" for i in range(len(axes)) if d[f"axis{i}"].nunique() > 1]
    return terms, d


def _term_name(term: str, axes: list[str]) -> str:
    named = {"C(engine)": "engine", "C(engine):C(cm)": "model", "C(cm)": "model",
             "C(controller)": "controller", "C(controller):C(engine):C(cm)": "controller_model",
             "C(dt)": "dt"}  # fmt: skip
    if term in named:
        return FACTORS[named[term]]
    return axes[int(term[6:-1])]  # C(axisN)


def variance_split(df: pd.DataFrame, metrics=METRICS, axes: list[str] | None = None) -> pd.DataFrame:
    """Per scenario and metric: each factor's share of the variance (module docstring), and
    the members' (the residual). Rows: scenario, metric, factor, share, sum_sq, df, runs."""
    import statsmodels.formula.api as smf
    from statsmodels.stats.anova import anova_lm

    axes = list(axes or [])
    ok = df[df["status"] == "ok"] if "status" in df else df
    out = []
    for scenario, rows in ok.groupby("scenario", sort=False):
        for metric in metrics:
            if metric not in rows:
                continue
            r = rows[np.isfinite(rows[metric].astype(float))]
            if len(r) < 3 or float(r[metric].astype(float).var()) == 0.0:
                continue
            terms, data = _formula_data(r, metric, axes)
            total = float(((data["y"] - data["y"].mean()) ** 2).sum())
            # nested models, one term more each: a term's sum of squares is the residual it
            # removes (robust to the rank deficiency of nested codings)
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                fits = [smf.ols("y ~ " + " + ".join(["1", *terms[:j]]), data).fit()
                        for j in range(len(terms) + 1)]  # fmt: skip
                table = anova_lm(*fits) if len(fits) > 1 else None
            for j, term in enumerate(terms):
                ss = float(table["ss_diff"].iloc[j + 1])
                out.append((scenario, metric, _term_name(term, axes), ss / total, ss,
                            float(table["df_diff"].iloc[j + 1]), len(r)))  # fmt: skip
            resid = float(fits[-1].ssr)
            out.append((scenario, metric, "members", resid / total, resid,
                        float(fits[-1].df_resid), len(r)))  # fmt: skip
    return pd.DataFrame(out, columns=["scenario", "metric", "factor", "share", "sum_sq", "df", "runs"])


@dataclass(frozen=True)
class Effect:
    """One claim in one contact model: the effect, its interval, and what the interval holds."""

    scenario: str
    claim: str
    backend: str
    contact_model: str
    estimate: float
    low: float
    high: float
    dt_error: float  # the time-step error of the estimate added to the interval (NaN: unknown)
    #: The other factors' values the claim is judged at (time step, sweep axes), as text.
    where: str = ""

    @property
    def sign(self) -> int:
        """+1: the interval is above zero (the claim holds here), −1: below, 0: holds zero."""
        return 1 if self.low > 0 else -1 if self.high < 0 else 0


def _welch(a: np.ndarray, b: np.ndarray) -> tuple[float, float, float]:
    """(mean(a) − mean(b), low, high) of Welch's 95% interval; one member each: no interval."""
    from scipy import stats

    d = float(np.mean(a) - np.mean(b))
    if len(a) < 2 or len(b) < 2:
        return d, math.nan, math.nan
    with warnings.catch_warnings():  # members equal to ~1e-15: scipy warns, the interval holds
        warnings.simplefilter("ignore", RuntimeWarning)
        ci = stats.ttest_ind(a, b, equal_var=False).confidence_interval(0.95)
    return d, float(ci.low), float(ci.high)


def _mean_interval(a: np.ndarray) -> tuple[float, float, float]:
    from gufic_bench.run.ensemble import interval

    mean, _, lo, hi = interval(a)
    return mean, lo, hi


def valid_models(df: pd.DataFrame, declared: dict[tuple[str, str], dict]) -> set[tuple[str, str]]:
    """(backend, contact model) pairs in which every run is ok (not failed, not suspect) and
    whose model declares no criterion it breaks."""
    out = set()
    for (b, m), g in df.groupby(["backend", "contact_model"]):
        if (g["status"] == "ok").all() and not declared.get((b, m)):
            out.add((b, m))
    return out


def claims(
    df: pd.DataFrame, declared: dict[tuple[str, str], dict], bounds: dict[str, float],
    dt_errors: dict | None = None, axes: list[str] | None = None,
) -> list[Effect]:  # fmt: skip
    """Every claim's effect in every valid model (module docstring), at each time step and
    value of the sweep ``axes`` the directory holds. ``bounds``: each tank channel's lower bound
    (J); ``dt_errors``: (scenario, controller, preset, backend, model, metric) -> the time-step error of
    that cell's nominal value, where a convergence study gives one. Where the directory holds
    several presets (the published and the printed law), each is judged on its own."""
    dt_errors = dt_errors or {}
    presets = "preset" in df and df["preset"].nunique() > 1
    at = [c for c in ["dt", *(["preset"] if presets else []), *(axes or [])]
          if c in df and df[c].nunique() > 1]  # fmt: skip
    # a model is valid per preset: one law's suspect runs do not judge the other's
    valid = ({p: valid_models(x, declared) for p, x in df.groupby("preset")} if presets
             else {None: valid_models(df, declared)})  # fmt: skip
    out = []
    for key, g in df.groupby(["scenario", "backend", "contact_model", *at], sort=False):
        sc, b, m = key[:3]
        where = ", ".join(f"{c}={v}" for c, v in zip(at, key[3:], strict=True))
        preset = g["preset"].iloc[0] if "preset" in g else None
        if (b, m) not in valid[preset if presets else None]:
            continue
        by = {c: x for c, x in g.groupby("controller")}
        if "gufic" in by and "gic" in by:
            for metric in (m for m in FORCE_CLAIM if m in g):
                a = by["gic"][metric].astype(float).dropna().to_numpy()
                u = by["gufic"][metric].astype(float).dropna().to_numpy()
                if not (len(a) and len(u)):
                    continue
                d, lo, hi = _welch(a, u)
                err = abs(dt_errors.get((sc, "gic", preset, b, m, metric), math.nan)) + abs(
                    dt_errors.get((sc, "gufic", preset, b, m, metric), math.nan))  # fmt: skip
                if math.isfinite(err):
                    lo, hi = lo - err, hi + err
                out.append(Effect(sc, f"GIC − GUFIC {metric}", b, m, d, lo, hi, err, where))
        if "gufic" in by:
            for metric, channel in (("tank_f_min_j", "tank_f"), ("tank_i_min_j", "tank_i")):
                if metric not in g:
                    continue
                x = by["gufic"][metric].astype(float).dropna().to_numpy()
                if not len(x) or channel not in bounds:
                    continue
                mean, lo, hi = _mean_interval(x - bounds[channel])
                err = abs(dt_errors.get((sc, "gufic", preset, b, m, metric), math.nan))
                if math.isfinite(err):
                    lo, hi = lo - err, hi + err
                out.append(Effect(sc, f"GUFIC {metric} − lower bound", b, m, mean, lo, hi, err,
                                  where))  # fmt: skip
    return out


VERDICT_COLUMNS = ["scenario", "where", "claim", "verdict", "models", "holds_in", "fails_in",
                   "unresolved_in", "time_step_assessed"]  # fmt: skip


def verdicts(effects: list[Effect]) -> pd.DataFrame:
    """Per scenario and claim: the verdict over the valid models (module docstring) and the
    models' signs."""
    rows = []
    keyed: dict[tuple[str, str, str], list[Effect]] = {}
    for e in effects:
        keyed.setdefault((e.scenario, e.where, e.claim), []).append(e)
    for (sc, where, claim), es in keyed.items():
        signs = {e.sign for e in es}
        if not es:
            verdict = "no valid model"
        elif signs == {1}:
            verdict = "controller: holds"
        elif signs == {-1}:
            verdict = "controller: fails"
        elif {1, -1} <= signs:
            verdict = "simulator"
        else:
            verdict = "not resolved"
        rows.append({
            "scenario": sc, "where": where, "claim": claim, "verdict": verdict, "models": len(es),
            "holds_in": sum(e.sign == 1 for e in es), "fails_in": sum(e.sign == -1 for e in es),
            "unresolved_in": sum(e.sign == 0 for e in es),
            "time_step_assessed": all(math.isfinite(e.dt_error) for e in es),
        })  # fmt: skip
    return pd.DataFrame(rows, columns=VERDICT_COLUMNS)
