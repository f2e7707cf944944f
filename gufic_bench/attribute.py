"""``python -m gufic_bench attribute DIR``: the variance split and the claims' verdicts of a
result or sweep directory (gufic_bench/attribution.py), printed and written beside its results
as ``attribution.csv`` (the split) and ``verdicts.csv`` (the claims, each model's effect)."""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

import pandas as pd

from gufic_bench.atomic import atomic_write
from gufic_bench.attribution import METRICS, claims, variance_split, verdicts
from gufic_bench.errors import BenchError
from gufic_bench.readers import RUN_KEYS, numeric, read_csv

#: Default lower bound of a tank (J) when a directory's manifest names none.
TANK_LOWER_J = 0.5


def load(result_dir: Path) -> tuple[pd.DataFrame, dict, list[str]]:
    """(the runs, the manifest, the sweep axes that are factors) of a result or sweep directory.
    A sweep axis whose key ends in ``seed`` indexes replicates: its runs count as members."""
    summary = next((result_dir / f for f in ("summary.csv", "sweep.csv")
                    if (result_dir / f).is_file()), None)  # fmt: skip
    if summary is None:
        raise BenchError(f"{result_dir}: expected a result or sweep directory (summary.csv or sweep.csv)")
    try:
        manifest = json.loads((result_dir / "manifest.json").read_text())
    except (OSError, ValueError) as exc:
        raise BenchError(f"{result_dir / 'manifest.json'}: expected the directory's manifest ({exc})") from exc
    if not isinstance(manifest, dict):
        raise BenchError(f"{result_dir / 'manifest.json'}: expected the directory's manifest (a JSON object)")
    listed = manifest.get("axes", [])
    if not (isinstance(listed, list) and all(isinstance(a, dict) and isinstance(a.get("key"), str)
                                             for a in listed)):  # fmt: skip
        raise BenchError(f"{result_dir / 'manifest.json'}: key 'axes': expected a list of axes with a 'key'")
    df = read_csv(summary, RUN_KEYS, f"the runs of a {'sweep' if summary.name == 'sweep.csv' else 'result'} directory")
    axes = [a["key"] for a in listed if a["key"] != "dt" and not a["key"].endswith("seed")]
    if "dt" not in df:
        dt_axis = [a for a in manifest.get("axes", []) if a["key"] == "dt"]
        if not dt_axis:
            df["dt"] = math.nan
    return df, manifest, [a for a in axes if a in df]


def _check_metrics(names: list[str] | None) -> None:
    """``--metric`` names a metric column (bad input otherwise, before anything is read)."""
    from gufic_bench.sweep.columns import METRIC_COLUMNS

    known = METRIC_COLUMNS()
    for m in names or []:
        if m not in known:
            raise BenchError(f"--metric {m}: not a metric; expected one of {', '.join(known)}")


def _table(result_dir: Path) -> Path:
    return next((result_dir / f for f in ("summary.csv", "sweep.csv")
                 if (result_dir / f).is_file()), result_dir / "summary.csv")  # fmt: skip


def declared_models(manifest: dict) -> dict[tuple[str, str], dict]:
    """(backend, contact model) -> the criteria its library entry declares it breaks."""
    out: dict[tuple[str, str], dict] = {}
    for run in manifest.get("runs", []) or []:
        key = (run.get("backend"), run.get("contact_model"))
        out[key] = out.get(key) or run.get("contact_declared") or {}
    if not out:  # a sweep's manifest keeps no runs: ask the library
        from gufic_bench.scenario import load_scenario

        scene = load_scenario("plane_circle").scene
        for engine, cm in scene.contact.items():
            for name in cm.models:
                out[(engine, name)] = cm.declared(name)
    return out


def tank_bounds(manifest: dict) -> dict[str, float]:
    for run in manifest.get("runs", []) or []:
        chans = run.get("channels") or {}
        got = {k: v["lower"] for k, v in chans.items() if isinstance(v, dict) and "lower" in v}
        if got:
            return got
    return {"tank_f": TANK_LOWER_J, "tank_i": TANK_LOWER_J}


#: The factors' names as the table's headers print them.
SHORT = {"contact model within engine": "model in engine", "controller x contact model":
         "controller x model"}  # fmt: skip


def split_table(split: pd.DataFrame) -> str:
    """Shares (%) per scenario and metric, one column per factor."""
    if split.empty:
        return "(nothing varies)"
    wide = split.pivot_table(index=["scenario", "metric"], columns="factor", values="share",
                             aggfunc="sum", sort=False).fillna(0.0)  # fmt: skip
    cols = [c for c in ("engine", "contact model within engine", "controller",
                        "controller x contact model", "time step") if c in wide]  # fmt: skip
    cols += [c for c in wide.columns if c not in cols and c != "members"] + ["members"]
    wide = wide.reindex(columns=cols, fill_value=0.0)
    labels = [SHORT.get(c, c) for c in cols]
    widths = [max(len(lab), 7) + 2 for lab in labels]
    head = f"{'scenario':<17}{'metric':<32}" + "".join(
        f"{lab:>{w}}" for lab, w in zip(labels, widths, strict=True)
    )
    lines = ["variance split (% of each metric's variance over the runs that finished ok)", head,
             "-" * len(head)]  # fmt: skip
    for (sc, m), r in wide.iterrows():
        lines.append(f"{sc:<17}{m:<32}" + "".join(
            f"{100 * r[c]:>{w - 1}.1f}%" for c, w in zip(cols, widths, strict=True)))  # fmt: skip
    return "\n".join(lines)


def verdict_table(v: pd.DataFrame) -> str:
    if v.empty:
        return "(no claim can be judged: no physically valid model with both controllers)"
    w = max(6, *(len(str(x)) + 1 for x in v["where"]))
    lines = [f"{'scenario':<17}{'at':<{w}}{'claim':<52}{'verdict':<22}"
             f"{'holds/fails/unresolved in':>27}", "-" * (118 + w)]  # fmt: skip
    for r in v.itertuples():
        n = f"{r.holds_in}/{r.fails_in}/{r.unresolved_in} of {r.models}"
        lines.append(f"{r.scenario:<17}{r.where or '-':<{w}}{r.claim:<52}{r.verdict:<22}{n:>27}")
    if not v["time_step_assessed"].all():
        lines.append("(intervals without a time-step error where no convergence study was given)")
    return "\n".join(lines)


def main_attribute(argv: list[str]) -> int:
    ap = argparse.ArgumentParser(
        prog="python -m gufic_bench attribute",
        description="Split each metric's variance over the factors a result or sweep directory "
        "varies, and judge the paper's claims: controller, simulator or not resolved.",
    )
    ap.add_argument("dir", type=Path, help="a result directory or a sweep directory")
    ap.add_argument("--metric", action="append", help=f"metric to split (default: {', '.join(METRICS)})")
    ap.add_argument("--convergence", type=Path, action="append", default=None,
                    help="a convergence study's directory: its time-step errors widen the "
                    "intervals (repeatable)")  # fmt: skip
    args = ap.parse_args(argv)
    _check_metrics(args.metric)
    df, manifest, axes = load(args.dir)
    numeric(_table(args.dir), df, [m for m in (args.metric or METRICS) if m in df])
    split = variance_split(df, tuple(args.metric or METRICS), axes)
    dt_errors: dict = {}
    for d in args.convergence or []:
        from gufic_bench.convergence import time_step_errors

        dt_errors |= time_step_errors(d)
    effects = claims(df, declared_models(manifest), tank_bounds(manifest), dt_errors, axes)
    v = verdicts(effects)
    print(split_table(split))
    print()
    print(verdict_table(v))
    each = pd.DataFrame([e.__dict__ | {"sign": e.sign} for e in effects])
    atomic_write(args.dir / "attribution.csv", lambda p: split.to_csv(p, index=False))
    joined = v.merge(each, on=["scenario", "where", "claim"], how="left") if len(each) else v
    atomic_write(args.dir / "verdicts.csv", lambda p: joined.to_csv(p, index=False))
    print(f"\nwritten: {args.dir / 'attribution.csv'}, {args.dir / 'verdicts.csv'}")
    return 0
