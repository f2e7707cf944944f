"""Text tables for the terminal and README: the run summary and the comparison with Table 1."""

from __future__ import annotations

import math

import pandas as pd

from gufic_bench.reference import PAPER_TABLE1


def _fmt(x: float, spec: str) -> str:
    return "-" if x is None or (isinstance(x, float) and math.isnan(x)) else format(x, spec)


def summary_table(df: pd.DataFrame) -> str:
    """A Table-1-style table with tanks, contact and speed, one row per run."""
    head = (
        f"{'scenario':<17}{'ctrl':<6}{'backend':<9}{'contact':<10}{'status':<7}"
        f"{'trans[m]':>9}{'rot':>9}{'force[N]':>9}{'F@cont[N]':>10}{'peak[N]':>9}"
        f"{'Tf_min':>8}{'Ti_min':>8}{'loss':>6}{'Pres[J]':>9}{'Emade[J]':>9}{'steps/s':>9}"
    )
    lines = [head, "-" * len(head)]
    for r in df.itertuples():
        lines.append(
            f"{r.scenario:<17}{r.controller:<6}{r.backend:<9}{r.contact_model:<10}{r.status:<7}"
            f"{_fmt(r.trans_rmse_m, '.5f'):>9}{_fmt(r.rot_rmse, '.5f'):>9}"
            f"{_fmt(r.force_rmse_n, '.4f'):>9}{_fmt(r.force_rmse_contact_n, '.4f'):>10}"
            f"{_fmt(r.peak_force_n, '.1f'):>9}{_fmt(r.tank_f_min_j, '.2f'):>8}"
            f"{_fmt(r.tank_i_min_j, '.2f'):>8}{_fmt(r.contact_loss_frac, '.2f'):>6}"
            f"{_fmt(r.passivity_residual_j, '.3f'):>9}{_fmt(r.energy_created_j, '.3f'):>9}"
            f"{_fmt(r.steps_per_s, ',.0f'):>9}"
        )
        if r.status != "ok":
            lines.append(f"    reason: {r.reason}")
    return "\n".join(lines)


def paper_comparison(df: pd.DataFrame) -> str:
    """Our figures beside the paper's Table 1, with the relative difference."""
    rows = [r for r in df.itertuples() if (r.scenario, r.controller) in PAPER_TABLE1]
    if not rows:
        return ""
    head = (
        f"{'scenario':<14}{'ctrl':<6}{'backend':<9}{'contact':<10}"
        f"{'trans ours/paper':>22}{'rot ours/paper':>22}{'force ours/paper':>22}"
    )
    lines = ["vs paper Table 1 (relative difference in brackets)", head, "-" * len(head)]
    for r in rows:
        ref = PAPER_TABLE1[(r.scenario, r.controller)]
        cells = []
        for ours, paper in zip((r.trans_rmse_m, r.rot_rmse, r.force_rmse_n), ref, strict=True):
            d = (ours - paper) / paper * 100 if math.isfinite(ours) else math.nan
            cells.append(f"{_fmt(ours, '.4f')}/{paper:.4f} ({_fmt(d, '+.0f')}%)")
        lines.append(
            f"{r.scenario:<14}{r.controller:<6}{r.backend:<9}{r.contact_model:<10}"
            + "".join(f"{c:>22}" for c in cells)
        )
    return "\n".join(lines)
