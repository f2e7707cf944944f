"""Is the time step converged? The error of each cell's value at its nominal time step, from a
sweep that halves it.

``python -m gufic_bench converge DIR`` reads a sweep directory whose axis is ``dt`` (for
example ``sweeps/convergence.toml``: dt, dt/2, dt/4 and, where affordable, dt/8, each an
ensemble) and, per cell and metric, takes the ensemble mean f_k at each level h_k = h_0/2^k:

* with three or more levels, the observed order from the three finest,
  p = log2(|f_{n−2} − f_{n−1}| / |f_{n−1} − f_n|), where both differences have the same sign,
  shrink, and stand out of the ensemble's noise (each larger than twice the standard error of
  a difference of two means); the converged estimate is then Richardson's,
  f* = f_n + (f_n − f_{n−1}) / (2^p − 1);
* otherwise (two levels, differences inside the noise, or a non-monotone sequence) f* = f_n,
  the finest, and the note says why.

The time-step error of the nominal value is f_0 − f*; a cell whose nominal value is more than
:data:`TOLERANCE` away from f* (relative, and beyond the noise) is *not converged*. The study
writes ``convergence.csv`` into the directory and prints the cells that are not converged.
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import numpy as np
import pandas as pd

from gufic_bench.atomic import atomic_write
from gufic_bench.errors import BenchError
from gufic_bench.readers import numeric, read_csv

#: A nominal value farther than this (relative) from the converged estimate is not converged.
TOLERANCE = 0.05
#: Metrics judged by default.
METRICS = ("trans_rmse_m", "rot_rmse", "force_rmse_n", "force_rmse_contact_n",
           "force_normal_rmse_contact_n", "force_tangential_rmse_contact_n", "impact_impulse_ns",
           "peak_force_n", "tank_f_min_j", "tank_i_min_j")  # fmt: skip
CELL = ("scenario", "controller", "preset", "backend", "contact_model")


def estimate(h: np.ndarray, mean: np.ndarray, sem: np.ndarray) -> dict:
    """The converged estimate of one cell and metric from its levels (time steps ``h``, the
    ensemble means and their standard errors): module docstring."""
    order = np.argsort(-h)  # coarsest (nominal) first
    h, f, s = h[order], mean[order], np.nan_to_num(sem[order])
    out = {"levels": len(h), "nominal_dt": float(h[0]), "nominal": float(f[0]),
           "finest_dt": float(h[-1]), "finest": float(f[-1]), "order": math.nan}  # fmt: skip
    est, note = float(f[-1]), "finest step"
    if len(f) >= 3:
        d1, d2 = f[-2] - f[-3], f[-1] - f[-2]
        noise1 = 2.0 * math.hypot(s[-2], s[-3])
        noise2 = 2.0 * math.hypot(s[-1], s[-2])
        if abs(d2) <= noise2:
            note = "finest steps agree within the ensemble's noise"
        elif abs(d1) <= noise1 or d1 * d2 <= 0 or abs(d2) >= abs(d1):
            note = "no order observed (differences not shrinking monotonically)"
        else:
            p = math.log2(abs(d1) / abs(d2))
            out["order"] = p
            est = float(f[-1] + d2 / (2.0**p - 1.0))
            note = f"Richardson, observed order {p:.2f}"
    elif len(f) == 2:
        note = "two levels: the finer one"
    noise0 = 2.0 * math.hypot(s[0], s[-1])
    err = float(f[0] - est)
    rel = err / abs(est) if est != 0 else math.inf if err else 0.0
    out |= {"converged_estimate": est, "error": err, "relative_error": rel, "note": note,
            "converged": bool(abs(rel) <= TOLERANCE or abs(err) <= noise0)}  # fmt: skip
    return out


def study(df: pd.DataFrame, metrics=METRICS) -> pd.DataFrame:
    """Per cell and metric of a sweep over ``dt`` (the runs that finished ok): module docstring."""
    ok = df[df["status"] == "ok"]
    keys = [c for c in CELL if c in ok]
    extra = [c for c in ok.columns if c not in keys and c not in metrics and c not in (
        "dt", "member", "status", "reason", "engine_versions", "run_id") and not _is_metric(c)]
    keys += extra
    rows = []
    for cell, g in ok.groupby(keys, dropna=False, sort=False):
        base = dict(zip(keys, cell if isinstance(cell, tuple) else (cell,), strict=True))
        for m in (x for x in metrics if x in g):
            lv = g.groupby("dt")[m].agg(["mean", "std", "count"]).dropna(subset=["mean"])
            if len(lv) < 2:
                continue
            sem = (lv["std"] / np.sqrt(lv["count"])).to_numpy()
            rows.append(base | {"metric": m} | estimate(lv.index.to_numpy(float),
                                                       lv["mean"].to_numpy(float), sem))  # fmt: skip
    return pd.DataFrame(rows)


def _is_metric(column: str) -> bool:
    from gufic_bench.sweep.columns import METRIC_COLUMNS

    return column in METRIC_COLUMNS()


def time_step_errors(result_dir: Path) -> dict:
    """(scenario, controller, preset, backend, contact model, metric) -> the time-step error of
    the nominal value, from a convergence study's ``convergence.csv``."""
    path = Path(result_dir) / "convergence.csv"
    if not path.is_file():
        raise BenchError(f"{path}: expected a convergence study (python -m gufic_bench converge DIR)")
    c = read_csv(path, (*CELL, "metric", "error"), "a convergence study (python -m gufic_bench converge DIR)")
    numeric(path, c, ["error"])
    return {(r.scenario, r.controller, r.preset, r.backend, r.contact_model, r.metric):
            float(r.error) for r in c.itertuples()}  # fmt: skip


def main_converge(argv: list[str]) -> int:
    ap = argparse.ArgumentParser(
        prog="python -m gufic_bench converge",
        description="Estimate the time-step error of every cell of a sweep over dt "
        "(e.g. sweeps/convergence.toml) and name the cells not converged at the nominal step.",
    )
    ap.add_argument("dir", type=Path, help="the sweep's directory (its sweep.csv)")
    ap.add_argument("--metric", action="append", help=f"metrics (default: {', '.join(METRICS)})")
    args = ap.parse_args(argv)
    from gufic_bench.attribute import _check_metrics

    _check_metrics(args.metric)
    table = args.dir / "sweep.csv"
    if not table.is_file():
        raise BenchError(f"{table}: expected a sweep directory with a sweep.csv")
    df = read_csv(table, ("dt", "status"), "the runs of a sweep over dt")
    numeric(table, df, ["dt", *(m for m in (args.metric or METRICS) if m in df)])
    if "dt" not in df or df["dt"].nunique() < 2:
        raise BenchError(f"{table}: expected runs at two or more time steps (an axis 'dt')")
    res = study(df, tuple(args.metric or METRICS))
    atomic_write(args.dir / "convergence.csv", lambda p: res.to_csv(p, index=False))
    bad = res[~res["converged"]]
    nominal = res["nominal_dt"].max() if len(res) else math.nan
    print(f"{len(res)} cell-metrics at {res['levels'].max() if len(res) else 0} levels at most; "
          f"not converged at dt = {nominal * 1e3:g} ms (more than {TOLERANCE:.0%} from the "
          f"converged estimate, beyond the ensembles' noise): {len(bad)}")  # fmt: skip
    for r in bad.itertuples():
        print(f"  {r.scenario} {r.controller} {r.backend} {r.contact_model} {r.metric}: "
              f"{r.nominal:.5g} at {r.nominal_dt * 1e3:g} ms against {r.converged_estimate:.5g} "
              f"({r.relative_error:+.1%}; {r.note})")
    print(f"written: {args.dir / 'convergence.csv'}")
    return 0
