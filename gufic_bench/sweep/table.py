"""sweep.csv: one tidy row per run (the axes, the identity columns, every metric, the reason)."""

from __future__ import annotations

from collections.abc import Sequence

from gufic_bench.store.columns import METRIC_COLUMNS, cell_value

#: Columns that say which run a row is (after the axis columns).
IDENTITY_COLUMNS = ["scenario", "backend", "contact_model", "controller", "preset", "status"]


def sweep_frame(axes: Sequence, tasks: Sequence, records: dict[str, dict]):
    """One tidy row per run (in the order of ``tasks``): the ``axes``' values, identity
    columns, every metric, reason."""
    import pandas as pd

    metric_columns = METRIC_COLUMNS()
    rows = []
    for t in tasks:
        rec = records.get(t.run_id)
        if rec is None:
            continue
        s = rec["summary"]
        row = {ax.key: cell_value(rec["axes"].get(ax.key)) for ax in axes}
        row |= {
            "scenario": t.scenario, "backend": t.backend, "contact_model": t.contact_model,
            "controller": t.controller, "preset": s.get("preset") or t.preset,
            "status": s.get("status"),
        }  # fmt: skip
        row |= {m: s.get(m) for m in metric_columns}
        row |= {
            "member": getattr(t, "member", None),
            "reason": s.get("reason") or "",
            "engine_versions": s.get("engine_versions") or "",
            "run_id": t.run_id,
        }
        if "dt" not in row:  # the time step of every run, swept or not
            row["dt"] = s.get("dt")
        rows.append(row)
    columns = [ax.key for ax in axes] + IDENTITY_COLUMNS + metric_columns
    columns += ["member"] + ([] if "dt" in columns else ["dt"])
    columns += ["reason", "engine_versions", "run_id"]
    df = pd.DataFrame(rows, columns=columns)
    for m in metric_columns:
        df[m] = pd.to_numeric(df[m], errors="coerce")
    return df
