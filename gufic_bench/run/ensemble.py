"""Ensembles: a cell run N times from micro-perturbed starts, and what its members say together.

A *cell* is one (scenario, controller, preset, engine, contact model, time step, and the axis
values of a sweep); an ensemble runs N *members* of it. Member k starts from the cell's start
pose moved by a seeded micro-perturbation — a position offset drawn N(0, σ_p²) per world axis
and a rotation exp(δθ^) R with δθ drawn N(0, σ_R²) per axis, σ_p = 1 µm and σ_R = 1e-5 rad,
from the seed (ENSEMBLE_SEED, k) — and, where the scenario's sensor is noisy, draws its sensor
noise from the seed ``sensor.seed + k``. Contact makes these runs chaotic: two members differ by
what a different CPU's rounding would make of the same run, so the spread of the members is how
far one run predicts another (docs/design.md, "Ensembles").

Members are plain runs (the runner, lockstep and sweeps do not change); summary.csv keeps every
member with its ``member`` column, and :func:`summarize` gives per cell and metric the number of
members ok and suspect and, over the members that finished (ok or suspect), the mean, the
standard deviation and the 95% confidence interval of the mean (Student's t with n − 1 degrees
of freedom, scipy.stats).
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd

from gufic_bench.config.start import (  # noqa: F401  (the start's perturbation, named here too)
    ENSEMBLE_SEED,
    POSITION_STD_M,
    ROTATION_STD_RAD,
    perturb,
    perturbation,
)

#: Confidence level of the intervals.
CONFIDENCE = 0.95
#: The columns besides the metrics that tell a cell's members apart from other cells (sweeps
#: add their axis columns).
CELL_COLUMNS = ("scenario", "controller", "preset", "backend", "contact_model", "dt")


def cell_columns(df: pd.DataFrame, metrics: list[str] = ()) -> list[str]:
    """The columns of ``df`` that identify a cell: CELL_COLUMNS present, and any other column
    that is neither a metric (registered or in ``metrics``), the member, nor a per-run figure
    (what remains are a sweep's axis columns)."""
    from gufic_bench.metrics import all_metrics

    per_run = {"member", "status", "reason", "steps", "sim_time_s", "wall_time_s", "steps_per_s",
               "engine_versions", "run_id", "compile_s"}  # fmt: skip
    skip = per_run | set(metrics) | {m.name for m in all_metrics()}
    out = [c for c in CELL_COLUMNS if c in df]
    out += [c for c in df.columns if c not in out and c not in skip]
    return out


def interval(x: np.ndarray) -> tuple[float, float, float, float]:
    """(mean, standard deviation, low, high) of the mean's 95% confidence interval of the finite
    values of ``x``; one value: its own, with an unknown spread (NaN)."""
    from scipy import stats

    x = np.asarray(x, dtype=float)
    x = x[np.isfinite(x)]
    n = len(x)
    if n == 0:
        return (math.nan,) * 4
    mean = float(np.mean(x))
    if n == 1:
        return mean, math.nan, math.nan, math.nan
    sd = float(np.std(x, ddof=1))
    half = float(stats.t.ppf(0.5 + CONFIDENCE / 2, n - 1)) * sd / math.sqrt(n)
    return mean, sd, mean - half, mean + half


def summarize(df: pd.DataFrame, metrics: list[str]) -> pd.DataFrame:
    """Per cell and metric of the summary ``df``: the members, those ok, those suspect (they
    finished, and are physically implausible: gufic_bench/run/plausibility.py), and the mean,
    std, the 95% interval of the mean and its half-width over the members that finished (ok and
    suspect; a failed run's figures are not results)."""
    keys = cell_columns(df, metrics)
    rows = []
    for cell, g in df.groupby(keys, dropna=False, sort=False):
        status = g["status"] if "status" in g else pd.Series("ok", index=g.index)
        done = g[status.isin(("ok", "suspect"))]
        ok, suspect = int((status == "ok").sum()), int((status == "suspect").sum())
        base = dict(zip(keys, cell if isinstance(cell, tuple) else (cell,), strict=True))
        for m in metrics:
            if m not in g:
                continue
            mean, sd, lo, hi = interval(done[m].to_numpy(dtype=float))
            rows.append(base | {"metric": m, "members": len(g), "ok": ok, "suspect": suspect,
                                "mean": mean, "std": sd, "ci_low": lo, "ci_high": hi,
                                "half_width": (hi - lo) / 2})  # fmt: skip
    return pd.DataFrame(rows)


def is_ensemble(df: pd.DataFrame) -> bool:
    """Whether the summary holds ensemble members (a ``member`` column with values)."""
    return "member" in df and df["member"].notna().any()


def fmt_interval(mean: float, half: float, spec: str) -> str:
    """``mean±half`` in the metric's format (the half-width with the same decimals)."""
    if not math.isfinite(mean):
        return "-"
    if not math.isfinite(half):
        return format(mean, spec)
    shown = format(half, spec)
    if half > 0 and float(shown.replace(",", "")) == 0.0:  # below the metric's resolution
        shown = f"{half:.1g}"
    return f"{format(mean, spec)}±{shown}"
