"""Is a difference the controller's or the simulator's? The variance split of each metric over
what a result directory varies, and a verdict on each of the paper's claims.

**Variance split** (:func:`variance_split`): per scenario and metric, the runs that finished ok
are fitted by least squares with categorical factors, in this order — engine, contact model
within engine, controller, controller × contact model, preset, controller × preset, time step,
any other axis of a sweep, and last the interactions of these that no term before names (so
that what is left is only the spread inside a cell) — and each factor's share is its
sequential (type I) sum of squares over the total (statsmodels' ``anova_lm`` over the nested
least-squares fits); what no factor explains is the members' spread (ensemble members, or a
sweep axis ending in ``seed``). A factor with one level is left out. For a balanced design
(every controller on every model with as many members) the shares do not depend on the order.

**Robots**: where the runs hold a ``robot`` column with more than one robot
(gufic_bench/commands/attribute.py gives one to a result directory of several robots), the
robot is the first factor and controller × robot follows controller × contact model; the time
step is a factor only where it varies within a robot (a robot run at its own ``max_dt`` has
that step as part of the robot). The splits pool the robots; a model is valid per robot. The
claims are judged per robot (``where`` starts with ``robot=<name>``). With one robot nothing
changes.

**The headline split** (:func:`headline_split`): the comparison the paper claims, GUFIC against
GIC, over the contact models that are physically valid, per scenario and per value of what a
claim is judged at (time step, preset, sweep axes); the same pair over every model, and every
run of the directory (UFIC and the non-physical models included), are the other comparisons,
shown apart.

**Claims** (:func:`claims`): for each contact model that is physically valid where the claim is
judged — every member there ok, no contact-audit criterion broken, none declared non-physical by
the run's own scenario — the controller effect with its 95% interval (Welch's t interval of the
difference of means, scipy), widened by the time-step error of that difference where a
convergence study gives one at the runs' own time step:

* *GUFIC's force error below GIC's*: Δ = GIC − GUFIC of the force RMSE (the paper's whole-run
  figure, and per phase: approach and steady contact);
* *the tanks above their bounds*: the margin of GUFIC's lowest force- and impedance-tank energy
  over each run's own tank lower bound.

The verdict over the valid models: **controller** where every interval excludes zero with the
same sign (the sign says whether the claim holds), **simulator** where intervals that exclude
zero have opposite signs in different models, **not resolved** otherwise (some interval holds
zero); the effect's range over the models is given with it. Models left out (a run failed or
suspect, a criterion declared) are named with the reason, where they are left out
(:func:`left_out`): a model that diverges at one time step is left out at that step only.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
import pandas as pd

#: The factors of the split, in their order, with how they read in a table.
FACTORS = {
    "robot": "robot",
    "engine": "engine",
    "model": "contact model within engine",
    "controller": "controller",
    "controller_model": "controller x contact model",
    "controller_robot": "controller x robot",
    "preset": "preset",
    "controller_preset": "controller x preset",
    "dt": "time step",
    "cell": "other interactions",
}
#: Metrics the command splits by default.
METRICS = ("trans_rmse_m", "force_rmse_n", "force_rmse_approach_n", "force_rmse_contact_n",
           "force_normal_rmse_contact_n", "tank_f_min_j", "tank_i_min_j")  # fmt: skip
#: The force metrics a force claim is judged on: the paper's, and per phase.
FORCE_CLAIM = ("force_rmse_n", "force_rmse_approach_n", "force_rmse_contact_n")
#: The controllers of the paper's comparison.
CLAIMED = ("gufic", "gic")
#: The comparisons the split is made over: the headline first.
HEADLINE = "GUFIC vs GIC, valid models"
PAIR_ALL = "GUFIC vs GIC, all models"
ALL_RUNS = "all runs"
COMPARISONS = (HEADLINE, PAIR_ALL, ALL_RUNS)
#: The tank claims: (metric, channel).
TANK_CLAIM = (("tank_f_min_j", "tank_f"), ("tank_i_min_j", "tank_i"))
SPLIT_COLUMNS = ["comparison", "where", "scenario", "metric", "factor", "share", "sum_sq", "df",
                 "runs", "models"]  # fmt: skip


def dt_key(x) -> float | None:
    """A time step as a key (9 significant digits: 0.001 read from a CSV is 0.001); None for
    a missing one."""
    try:
        x = float(x)
    except (TypeError, ValueError):
        return None
    return float(f"{x:.9g}") if math.isfinite(x) else None


def _text(col: pd.Series) -> np.ndarray:
    return col.astype(object).where(col.notna(), "").astype(str).to_numpy()


def _formula_data(
    rows: pd.DataFrame, metric: str, axes: list[str]
) -> tuple[list[str], pd.DataFrame]:
    """The terms of the OLS formula, in order, and its data frame for one scenario's rows
    (factors with one level are left out)."""
    d = pd.DataFrame({
        "y": rows[metric].astype(float).to_numpy(),
        "engine": _text(rows["backend"]),
        "cm": _text(rows["contact_model"]),
        "controller": _text(rows["controller"]),
    })  # fmt: skip
    d["model"] = d["engine"] + "/" + d["cm"]
    d["controller_model"] = d["controller"] + "@" + d["model"]
    d["preset"] = _text(rows["preset"]) if "preset" in rows else ""
    d["controller_preset"] = d["controller"] + "@" + d["preset"]
    d["dt"] = _text(rows["dt"]) if "dt" in rows else ""
    d["robot"] = _text(rows["robot"]) if "robot" in rows else ""
    d["controller_robot"] = d["controller"] + "@" + d["robot"]
    d["robot_dt"] = d["robot"] + "@" + d["dt"]
    for i, a in enumerate(axes):
        d[f"axis{i}"] = _text(rows[a])
    robots = d["robot"].nunique() > 1
    d["cell"] = d[["controller_model", "preset", "dt", *(f"axis{i}" for i in range(len(axes))),
                   *(["robot"] if robots else [])]].agg("|".join, axis=1)  # fmt: skip
    # patsy codes each term full-rank given the terms before it: the contact model nested in
    # the engine, the interactions given their factors
    terms = ["C(robot)"] if robots else []
    if d["engine"].nunique() > 1:
        terms.append("C(engine)")
    if d["model"].nunique() > d["engine"].nunique():
        terms.append("C(engine):C(cm)" if "C(engine)" in terms else "C(cm)")
    if d["controller"].nunique() > 1:
        terms.append("C(controller)")
    if d["controller_model"].nunique() > max(d["model"].nunique(), d["controller"].nunique()):
        terms.append("C(controller):C(engine):C(cm)")
    if robots and d["controller_robot"].nunique() > max(
        d["controller"].nunique(), d["robot"].nunique()
    ):
        terms.append("C(controller):C(robot)")
    if d["preset"].nunique() > 1:
        terms.append("C(preset)")
        if d["controller_preset"].nunique() > max(d["controller"].nunique(), d["preset"].nunique()):
            terms.append("C(controller):C(preset)")
    if d["robot_dt"].nunique() > d["robot"].nunique():  # the time step varies within a robot
        terms.append("C(dt)")
    terms += [f"C(axis{i})" for i in range(len(axes)) if d[f"axis{i}"].nunique() > 1]
    if len(terms) > 1:  # what the terms above leave of the cells' differences
        terms.append("C(cell)")
    return terms, d


def _term_name(term: str, axes: list[str]) -> str:
    named = {"C(engine)": "engine", "C(engine):C(cm)": "model", "C(cm)": "model",
             "C(controller)": "controller", "C(controller):C(engine):C(cm)": "controller_model",
             "C(preset)": "preset", "C(controller):C(preset)": "controller_preset",
             "C(dt)": "dt", "C(cell)": "cell", "C(robot)": "robot",
             "C(controller):C(robot)": "controller_robot"}  # fmt: skip
    if term in named:
        return FACTORS[named[term]]
    return axes[int(term[6:-1])]  # C(axisN)


def variance_split(
    df: pd.DataFrame, metrics=METRICS, axes: list[str] | None = None
) -> pd.DataFrame:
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
                dof = float(table["df_diff"].iloc[j + 1])
                if term == "C(cell)" and dof < 0.5:  # the terms before name every cell
                    continue
                ss = float(table["ss_diff"].iloc[j + 1])
                out.append((scenario, metric, _term_name(term, axes), ss / total, ss, dof,
                            len(r)))  # fmt: skip
            resid = float(fits[-1].ssr)
            out.append((scenario, metric, "members", resid / total, resid,
                        float(fits[-1].df_resid), len(r)))  # fmt: skip
    return pd.DataFrame(
        out, columns=["scenario", "metric", "factor", "share", "sum_sq", "df", "runs"]
    )


# --- what each run says of itself: declared criteria, tank bounds --------------------------------


def run_declared(df: pd.DataFrame, declared: Mapping | None = None) -> pd.Series:
    """Per row: the contact-audit criteria its contact model declares it breaks ("" for none),
    from the row's own ``declared`` column (gufic_bench/commands/attribute.py reads it from each run's
    scenario), else from ``declared``: (scenario, backend, model) or (backend, model) ->
    criteria."""
    if "declared" in df:
        return df["declared"].astype(object).where(df["declared"].notna(), "").astype(str)
    declared = declared or {}

    def one(r) -> str:
        got = declared.get((r.scenario, r.backend, r.contact_model))
        if got is None:
            got = declared.get((r.backend, r.contact_model)) or {}
        return ", ".join(sorted(got)) if isinstance(got, Mapping) else str(got or "")

    return pd.Series([one(r) for r in df.itertuples()], index=df.index, dtype=object)


def run_lower(df: pd.DataFrame, channel: str, bounds: Mapping | None = None) -> pd.Series:
    """Per row: the lower bound (J) of its tank ``channel``, from the row's own ``lower_<channel>``
    column, else from ``bounds``: channel -> bound, or scenario -> {channel -> bound}; NaN where
    none is known."""
    col = f"lower_{channel}"
    if col in df:
        return pd.to_numeric(df[col], errors="coerce")
    bounds = bounds or {}

    def one(sc) -> float:
        per = bounds.get(sc)
        if isinstance(per, Mapping):
            return float(per.get(channel, math.nan))
        got = bounds.get(channel)
        return float(got) if got is not None and not isinstance(got, Mapping) else math.nan

    return pd.Series([one(sc) for sc in df["scenario"]], index=df.index, dtype=float)


def several_robots(df: pd.DataFrame) -> bool:
    """Whether ``df`` holds runs of more than one robot (its ``robot`` column)."""
    return "robot" in df and df["robot"].nunique() > 1


def _varies(df: pd.DataFrame, c: str) -> bool:
    """Whether column ``c`` takes more than one value; the time step: within one robot (each
    robot may run at its own step, which is then part of the robot)."""
    if c == "dt" and several_robots(df):
        return bool(df.groupby("robot")["dt"].nunique().max() > 1)
    return df[c].nunique() > 1


def judged_at(df: pd.DataFrame, axes: list[str] | None = None, robots: bool = True) -> list[str]:
    """The columns a claim is judged at, each value apart: the robot (where ``df`` holds more
    than one and ``robots``), the time step (where it varies within a robot), the preset and
    the sweep's axes, where they take more than one value."""
    lead = ["robot"] if robots and several_robots(df) else []
    return lead + [c for c in ["dt", "preset", *(axes or [])] if c in df and _varies(df, c)]


def _where(at: list[str], values) -> str:
    return ", ".join(f"{c}={v}" for c, v in zip(at, values, strict=True))


def _groups(df: pd.DataFrame, axes: list[str] | None, robots: bool = True):
    """(scenario, where, rows) per scenario and value of what claims are judged at (each
    robot apart unless not ``robots``)."""
    at = judged_at(df, axes, robots)
    for key, g in df.groupby(["scenario", *at], sort=False, dropna=False):
        key = key if isinstance(key, tuple) else (key,)
        yield key[0], _where(at, key[1:]), g


def model_reasons(g: pd.DataFrame, declared: Mapping | None = None) -> dict[tuple[str, str], str]:
    """(backend, contact model) -> why it is not physically valid in the runs ``g`` ("" if it
    is): runs failed or suspect, criteria its scenario declares it breaks."""
    decl = run_declared(g, declared)
    out = {}
    for (b, m), x in g.groupby(["backend", "contact_model"], sort=False):
        why = []
        status = x["status"].astype(str)
        for s in sorted(set(status) - {"ok"}):
            why.append(f"{int((status == s).sum())} of {len(x)} runs {s}")
        crit = sorted({c for c in decl.loc[x.index] if c})
        if crit:
            why.append(f"declared non-physical ({'; '.join(crit)})")
        out[(str(b), str(m))] = ", ".join(why)
    return out


def _robot_of(g: pd.DataFrame) -> pd.Series:
    """Per row: its robot ("" where ``g`` has no robot column)."""
    if "robot" in g:
        return g["robot"].astype(str)
    return pd.Series("", index=g.index, dtype=object)


def robot_model_reasons(
    g: pd.DataFrame, declared: Mapping | None = None
) -> dict[tuple[str, str, str], str]:
    """(robot, backend, contact model) -> why it is not physically valid in the runs ``g`` on
    that robot (:func:`model_reasons` per robot; the robot "" where ``g`` names none)."""
    out = {}
    for r, x in g.groupby(_robot_of(g), sort=False):
        out |= {(str(r), b, m): why for (b, m), why in model_reasons(x, declared).items()}
    return out


def valid_models(df: pd.DataFrame, declared: Mapping | None = None) -> set[tuple[str, str]]:
    """(backend, contact model) pairs in which every run is ok (not failed, not suspect) and
    whose model declares no criterion it breaks."""
    return {k for k, why in model_reasons(df, declared).items() if not why}


def left_out(df: pd.DataFrame, declared: Mapping | None = None,
             axes: list[str] | None = None) -> pd.DataFrame:  # fmt: skip
    """The models left out of the claims and the headline split, where, and why."""
    rows = []
    for sc, where, g in _groups(df, axes):
        for (b, m), why in model_reasons(g, declared).items():
            if why:
                rows.append({"scenario": sc, "where": where, "backend": b, "contact_model": m,
                             "reason": why})  # fmt: skip
    return pd.DataFrame(rows, columns=["scenario", "where", "backend", "contact_model", "reason"])


def headline_split(df: pd.DataFrame, metrics=METRICS, declared: Mapping | None = None,
                   axes: list[str] | None = None) -> pd.DataFrame:  # fmt: skip
    """The variance split of the paper's comparison and of the wider ones (module docstring):
    rows of :data:`SPLIT_COLUMNS`, the comparison :data:`HEADLINE` first. Runs of several
    robots are split together, the robot a factor; a model is valid, and counted in
    ``models``, per robot."""
    parts = []
    for _, where, g in _groups(df, axes, robots=False):
        reasons = robot_model_reasons(g, declared)
        pair = g[g["controller"].isin(CLAIMED)]
        robot = _robot_of(pair)
        both = {(str(r), str(b), str(m)) for (r, b, m), x
                in pair.groupby([robot, "backend", "contact_model"])
                if set(x["controller"]) >= set(CLAIMED)}  # fmt: skip
        keys = list(zip(robot, pair["backend"].astype(str), pair["contact_model"].astype(str),
                        strict=True))  # fmt: skip
        for name, chosen in ((HEADLINE, {k for k in both if not reasons.get(k)}),
                             (PAIR_ALL, both)):  # fmt: skip
            rows = pair[[k in chosen for k in keys]]
            split = variance_split(rows, metrics)
            parts.append(split.assign(comparison=name, where=where, models=len(chosen)))
    every = variance_split(df, metrics, axes)
    cells = (
        ["robot", "backend", "contact_model"]
        if several_robots(df)
        else ["backend", "contact_model"]
    )
    n = df.groupby("scenario")[cells].apply(
        lambda x: len(x.drop_duplicates())) if len(df) else pd.Series(dtype=int)  # fmt: skip
    parts.append(every.assign(comparison=ALL_RUNS, where="",
                              models=[int(n.get(s, 0)) for s in every["scenario"]]))  # fmt: skip
    out = pd.concat(parts, ignore_index=True) if parts else pd.DataFrame()
    return out.reindex(columns=SPLIT_COLUMNS)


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


def _mean_interval(a: np.ndarray) -> tuple[float, float, float]:
    from gufic_bench.run.ensemble import interval

    mean, _, lo, hi = interval(a)
    return mean, lo, hi


def _preset(g: pd.DataFrame, controller: str) -> str:
    if "preset" in g and g["preset"].notna().any():
        return str(g["preset"].dropna().iloc[0])
    from gufic_bench.controllers import default_preset

    return default_preset(controller)


def _dt_error(dt_errors: Mapping, sc, controller, g: pd.DataFrame, b, m, metric) -> float:
    """The time-step error of one cell's value at the runs' own time step; NaN: not known.
    The runs' own scenario name (``run_scenario``, where the rows have one: a scenario put on
    another robot is named ``<scenario>.<robot>``) is the key, so that a study of one robot
    does not widen another robot's intervals."""
    dt = dt_key(g["dt"].dropna().iloc[0]) if "dt" in g and g["dt"].notna().any() else None
    if dt is None:
        return math.nan
    if "run_scenario" in g and len(g):
        sc = str(g["run_scenario"].iloc[0])
    return abs(dt_errors.get((sc, controller, _preset(g, controller), b, m, metric, dt), math.nan))


def claims(
    df: pd.DataFrame, declared: Mapping | None = None, bounds: Mapping | None = None,
    dt_errors: Mapping | None = None, axes: list[str] | None = None,
) -> list[Effect]:  # fmt: skip
    """Every claim's effect in every valid model (module docstring), at each time step, preset
    and value of the sweep ``axes`` the directory holds, each judged on its own. ``declared``
    and ``bounds``: what the rows do not say of themselves (:func:`run_declared`,
    :func:`run_lower`); ``dt_errors``: (scenario, controller, preset, backend, model, metric,
    time step) -> the time-step error of that cell's value at that step, where a convergence
    study gives one (gufic_bench/analysis/convergence.py)."""
    dt_errors = dt_errors or {}
    out = []
    for sc, where, g in _groups(df, axes):
        reasons = model_reasons(g, declared)
        for (b, m), x in g.groupby(["backend", "contact_model"], sort=False):
            if reasons.get((str(b), str(m))):
                continue
            by = {c: y for c, y in x.groupby("controller")}
            if "gufic" in by and "gic" in by:
                for metric in (k for k in FORCE_CLAIM if k in x):
                    a = by["gic"][metric].astype(float).dropna().to_numpy()
                    u = by["gufic"][metric].astype(float).dropna().to_numpy()
                    if not (len(a) and len(u)):
                        continue
                    d, lo, hi = _welch(a, u)
                    err = (_dt_error(dt_errors, sc, "gic", by["gic"], b, m, metric)
                           + _dt_error(dt_errors, sc, "gufic", by["gufic"], b, m, metric))  # fmt: skip
                    if math.isfinite(err):
                        lo, hi = lo - err, hi + err
                    out.append(Effect(sc, f"GIC − GUFIC {metric}", b, m, d, lo, hi, err, where))
            if "gufic" in by:
                u = by["gufic"]
                for metric, channel in TANK_CLAIM:
                    if metric not in u:
                        continue
                    margin = (u[metric].astype(float) - run_lower(u, channel, bounds)).dropna()
                    if not len(margin):
                        continue
                    mean, lo, hi = _mean_interval(margin.to_numpy())
                    err = _dt_error(dt_errors, sc, "gufic", u, b, m, metric)
                    if math.isfinite(err):
                        lo, hi = lo - err, hi + err
                    out.append(Effect(sc, f"GUFIC {metric} − lower bound", b, m, mean, lo, hi,
                                      err, where))  # fmt: skip
    return out


VERDICT_COLUMNS = ["scenario", "where", "claim", "verdict", "models", "holds_in", "fails_in",
                   "unresolved_in", "time_step_assessed", "effect_min", "effect_max",
                   "interval_low", "interval_high"]  # fmt: skip


def verdicts(effects: list[Effect]) -> pd.DataFrame:
    """Per scenario and claim: the verdict over the valid models (module docstring), the
    models' signs, and the effect's range over the models (the estimates' smallest and
    largest, and the hull of their intervals)."""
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
        lows = [e.low for e in es if math.isfinite(e.low)]
        highs = [e.high for e in es if math.isfinite(e.high)]
        rows.append({
            "scenario": sc, "where": where, "claim": claim, "verdict": verdict, "models": len(es),
            "holds_in": sum(e.sign == 1 for e in es), "fails_in": sum(e.sign == -1 for e in es),
            "unresolved_in": sum(e.sign == 0 for e in es),
            "time_step_assessed": all(math.isfinite(e.dt_error) for e in es),
            "effect_min": min(e.estimate for e in es), "effect_max": max(e.estimate for e in es),
            "interval_low": min(lows) if lows else math.nan,
            "interval_high": max(highs) if highs else math.nan,
        })  # fmt: skip
    return pd.DataFrame(rows, columns=VERDICT_COLUMNS)
