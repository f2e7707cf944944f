"""Text tables for the terminal and README: the run summary and the comparison with Table 1."""

from __future__ import annotations

import math

import pandas as pd

from gufic_bench.controllers import is_default_preset
from gufic_bench.metrics import all_metrics
from gufic_bench.reference import PAPER_TABLE1


def _fmt(x: float | None, spec: str) -> str:
    return "-" if x is None or (isinstance(x, float) and math.isnan(x)) else format(x, spec)


def presets_differ(df: pd.DataFrame) -> bool:
    """Whether some row ran a preset other than its controller's default (then the tables show
    a preset column)."""
    return "preset" in df and not all(
        is_default_preset(c, p) for c, p in zip(df["controller"], df["preset"], strict=True)
    )


def summary_table(df: pd.DataFrame) -> str:
    """A Table-1-style table, one row per run: identity (the preset too when the rows have
    several), every metric with a table header (gufic_bench.metrics), and steps per second."""
    metrics = [m for m in all_metrics() if m.header]
    widths = [max(len(m.header) + 1, 9) for m in metrics]
    w = max([17, *(len(str(x)) + 1 for x in df["scenario"])]) if len(df) else 17
    presets = presets_differ(df)
    head = f"{'scenario':<{w}}{'ctrl':<6}{'backend':<9}{'contact':<10}"
    head += f"{'preset':<10}" if presets else ""
    head += f"{'status':<7}"
    head += "".join(f"{m.header:>{w}}" for m, w in zip(metrics, widths, strict=True))
    head += f"{'steps/s':>9}"
    lines = [head, "-" * len(head)]
    for r in df.to_dict("records"):
        line = f"{r['scenario']:<{w}}{r['controller']:<6}{r['backend']:<9}{r['contact_model']:<10}"
        line += f"{_preset(r):<10}" if presets else ""
        line += f"{r['status']:<7}"
        line += "".join(
            f"{_fmt(r.get(m.name), m.fmt):>{w}}" for m, w in zip(metrics, widths, strict=True)
        )
        line += f"{_fmt(r.get('steps_per_s'), ',.0f'):>9}"
        lines.append(line)
        if r["status"] != "ok":
            lines.append(f"    reason: {r['reason']}")
    return "\n".join(lines)


def _preset(r) -> str:
    x = r.get("preset") if isinstance(r, dict) else getattr(r, "preset", None)
    return "published" if x is None or (isinstance(x, float) and math.isnan(x)) else str(x)


def paper_comparison(df: pd.DataFrame) -> str:
    """Our figures beside the paper's Table 1, with the relative difference (a preset column
    when the rows hold several presets)."""
    rows = [r for r in df.itertuples() if (r.scenario, r.controller) in PAPER_TABLE1]
    if not rows:
        return ""
    presets = presets_differ(df)
    head = f"{'scenario':<14}{'ctrl':<6}{'backend':<9}{'contact':<10}"
    head += f"{'preset':<10}" if presets else ""
    head += f"{'trans ours/paper':>22}{'rot ours/paper':>22}{'force ours/paper':>22}"
    lines = ["vs paper Table 1 (relative difference in brackets)", head, "-" * len(head)]
    for r in rows:
        ref = PAPER_TABLE1[(r.scenario, r.controller)]
        cells = []
        for ours, paper in zip((r.trans_rmse_m, r.rot_rmse, r.force_rmse_n), ref, strict=True):
            d = (ours - paper) / paper * 100 if math.isfinite(ours) else math.nan
            cells.append(f"{_fmt(ours, '.4f')}/{paper:.4f} ({_fmt(d, '+.0f')}%)")
        line = f"{r.scenario:<14}{r.controller:<6}{r.backend:<9}{r.contact_model:<10}"
        line += f"{_preset(r):<10}" if presets else ""
        lines.append(line + "".join(f"{c:>22}" for c in cells))
    return "\n".join(lines)


def preset_comparison(df: pd.DataFrame, base: str = "published", other: str = "paper") -> str:
    """A Markdown table of Table 1's figures under two presets side by side, per scenario,
    controller, backend and contact model, with the energy created per second (booked audit)
    and whether the paper's two claims hold under each: GUFIC's force RMSE below GIC's, and
    GUFIC's tanks above their lower bounds (ok status). Empty if the rows lack either preset."""
    d = df.assign(preset=[_preset(r) for r in df.to_dict("records")])
    if not {base, other} <= set(d["preset"]):
        return ""
    key = ["scenario", "controller", "backend", "contact_model"]
    a = d[d.preset == base].set_index(key)
    b = d[d.preset == other].set_index(key)
    both = a.join(b, lsuffix="_a", rsuffix="_b", how="inner")
    cols = [("trans_rmse_m", ".4f"), ("rot_rmse", ".4f"), ("force_rmse_n", ".3f"),
            ("force_normal_rmse_contact_n", ".3f"), ("created_w", ".3f"),
            ("created_steady_w", ".3f")]  # fmt: skip
    head = (
        "| scenario | ctrl | backend | contact | "
        + " | ".join(f"{c} {base} / {other}" for c, _ in cols)
        + " |"
    )
    lines = [head, "|" + ":---|" * 4 + "---:|" * len(cols)]
    for idx, r in both.iterrows():
        cells = [f"{_fmt(r[c + '_a'], f)} / {_fmt(r[c + '_b'], f)}" for c, f in cols]
        lines.append("| " + " | ".join([*map(str, idx), *cells]) + " |")
    claims = []
    for (sc, be, cm), grp in both.reset_index().groupby(["scenario", "backend", "contact_model"]):
        by = grp.set_index("controller")
        if not {"gufic", "gic"} <= set(by.index):
            continue
        for suffix, name in (("_a", base), ("_b", other)):
            lower = (
                by.loc["gufic", f"force_rmse_n{suffix}"] < by.loc["gic", f"force_rmse_n{suffix}"]
            )
            tanks = by.loc["gufic", f"status{suffix}"] == "ok"
            claims.append(f"| {sc} | {be} | {cm} | {name} | {'yes' if lower else 'no'} | "
                          f"{'yes' if tanks else 'no'} |")  # fmt: skip
    if claims:
        lines += ["", "| scenario | backend | contact | preset | GUFIC force RMSE < GIC's | "
                  "GUFIC tanks above bounds |", "|:---|:---|:---|:---|:---:|:---:|", *claims]  # fmt: skip
    return "\n".join(lines)
