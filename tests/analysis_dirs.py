"""Small result and sweep directories written by hand, for the analysis commands (attribute,
converge, check DIR, plot): no engine runs."""

from __future__ import annotations

import hashlib
import itertools
import json
from pathlib import Path

import numpy as np
import pandas as pd

TANKS = ("tank_f", "tank_i")


def channels(lower: float) -> dict:
    return {ch: {"columns": [ch], "unit": "J", "description": ch, "kind": "tank",
                 "lower": lower, "upper": 20.0} for ch in TANKS}  # fmt: skip


def cells(models=(("e1", "a"), ("e1", "b"), ("e2", "a")), members: int = 4, seed: int = 0,
          scenario: str = "s", gic_above: float = 1.0, tank: float = 3.0) -> pd.DataFrame:  # fmt: skip
    """Runs of GUFIC and GIC on ``models``, ``members`` each: GIC's force RMSE ``gic_above``
    above GUFIC's, GUFIC's tank minima at ``tank`` J (plus a model effect and noise)."""
    rng = np.random.default_rng(seed)
    rows = []
    for (i, (b, m)), c, k in itertools.product(enumerate(models), ("gufic", "gic"), range(members)):
        f = 4.0 + 0.1 * i + (gic_above if c == "gic" else 0.0) + rng.normal(0, 0.01)
        row = {"scenario": scenario, "controller": c, "backend": b, "contact_model": m,
               "status": "ok", "trans_rmse_m": 0.02 + 0.001 * (c == "gic") + rng.normal(0, 1e-5),
               "force_rmse_n": f, "force_rmse_contact_n": f - 0.5 + rng.normal(0, 0.01),
               "preset": "published", "member": k, "dt": 0.001}  # fmt: skip
        if c == "gufic":
            row |= {"tank_f_min_j": tank + 0.01 * i + rng.normal(0, 0.001),
                    "tank_i_min_j": tank + 0.02 * i + rng.normal(0, 0.001)}  # fmt: skip
        rows.append(row)
    return pd.DataFrame(rows)


def result_dir(path: Path, df: pd.DataFrame, lower: dict | float = 0.5,
               declared: dict | None = None, configs: dict | None = None) -> Path:  # fmt: skip
    """A result directory of ``df``'s rows: summary.csv and a manifest with one run per row
    (its tank bounds ``lower``, per scenario or for all; ``declared``: (scenario, backend,
    model) -> criteria; ``configs``: scenario -> its document)."""
    path.mkdir(parents=True, exist_ok=True)
    df.to_csv(path / "summary.csv", index=False)
    data = (path / "summary.csv").read_bytes()
    runs = []
    for r in df.to_dict("records"):
        lo = lower.get(r["scenario"], 0.5) if isinstance(lower, dict) else lower
        run = {"scenario": r["scenario"], "backend": r["backend"],
               "contact_model": r["contact_model"], "preset": r.get("preset", "published"),
               "controller": {"controller": r["controller"], "preset": r.get("preset")},
               "member": r.get("member"), "status": r["status"],
               "contact_declared": (declared or {}).get(
                   (r["scenario"], r["backend"], r["contact_model"]), {}),
               "channels": channels(lo) if r["controller"] == "gufic" else {}}  # fmt: skip
        if configs and r["scenario"] in configs:
            run["scenario_config"] = configs[r["scenario"]]
        runs.append(run)
    manifest = {"partial": False, "missing": [], "versions": {},
                "summary": {"rows": len(df), "sha256": hashlib.sha256(data).hexdigest()},
                "runs": runs}  # fmt: skip
    (path / "manifest.json").write_text(json.dumps(manifest, default=str))
    return path


def sweep_dir(path: Path, df: pd.DataFrame, axes: list[dict], scenario_configs: dict,
              extra: dict | None = None) -> Path:  # fmt: skip
    """A sweep directory of ``df``'s rows: sweep.csv and a manifest naming the axes and each
    scenario's document."""
    path.mkdir(parents=True, exist_ok=True)
    df.to_csv(path / "sweep.csv", index=False)
    manifest = {"sweep_file": str(path / "sweep.toml"),
                "sweep": {"axis": axes, "controllers": sorted(set(df["controller"]))},
                "scenarios": {s: f"{path}/missing/{s}.toml" for s in scenario_configs},
                "scenario_configs": scenario_configs, "axes": axes, "set": {},
                "counts": {"runs": len(df), "stored": len(df)}} | (extra or {})  # fmt: skip
    (path / "manifest.json").write_text(json.dumps(manifest, default=str))
    return path


def plane_doc() -> dict:
    """plane_circle's document as a manifest records it."""
    from gufic_bench.config.scenario import load_scenario
    from gufic_bench.controllers.base import plain

    return plain(dict(load_scenario("plane_circle").raw))
