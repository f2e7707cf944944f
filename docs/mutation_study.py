"""The mutation study: does ``check`` catch a small known change?

Each mutation changes one number of the built-in plane_circle scenario by 0.5% (a gain of a
law, the F/T filter's cut-off, the desired force, a contact parameter of each engine's model).
For each, this script writes the mutated scenario (``scenarios/<mutation>.toml``) and a
thresholds file holding the committed limits of plane_circle's runs, pointed at the mutated
file (``thresholds/<mutation>.toml``), and runs ``python -m gufic_bench check`` on it, as a
user would after changing the scenario. It records how far each mutation moves every checked
metric of every cell (against the same cells run unmutated), the cell's ensemble spread (the
members' standard deviation, from the committed ensembles) and its second floating-point path
spread (how far the cell's run on the second path lies from its run on this one,
results/studies/fp_path), and whether ``check`` caught the mutation. Written: ``mutations.csv``
(a row per mutation, cell and metric), ``report.md``; the runs themselves go to ``runs/``
(not committed).

    python docs/mutation_study.py --out results/studies/mutations --jobs 2
"""

from __future__ import annotations

import argparse
import contextlib
import copy
import io
import math
import sys
from dataclasses import dataclass, replace
from pathlib import Path

import pandas as pd
import tomlkit

from gufic_bench.analysis.limits import limited_metrics, load_thresholds, row_id, write_thresholds
from gufic_bench.base.paths import REPO_ROOT, SCENARIO_DIR, THRESHOLDS
from gufic_bench.base.schema import read_toml
from gufic_bench.commands.check import main_check

SCENARIO = "plane_circle"
FACTOR = 1.005
ENSEMBLES = ("results/paper_suite", "results/robots")
FP_PATHS = ("results/studies/fp_path/first", "results/studies/fp_path/second")


@dataclass(frozen=True)
class Mutation:
    """One number of the scenario times FACTOR: ``key`` a dotted path in the scenario file;
    ``library``: the path in scenarios/contact_models.toml the value comes from when the
    scenario does not set it (a contact model's key, set in the scenario's override table);
    ``index``: one entry of a list (None: every entry)."""

    name: str
    what: str
    key: str
    library: str | None = None
    index: int | None = None


MUTATIONS = (
    Mutation("gufic_K_p", "GUFIC's translational stiffness K_p", "controllers.gufic.K_p"),
    Mutation("gufic_K_R", "GUFIC's rotational stiffness K_R", "controllers.gufic.K_R"),
    Mutation("gufic_force_ki", "GUFIC's force-loop integral gain", "controllers.gufic.force_ki"),
    Mutation("gic_K_p", "GIC's translational stiffness K_p", "controllers.gic.K_p"),
    Mutation("filter_cutoff", "the F/T filter's natural frequency", "filter.natural_frequency"),
    Mutation("desired_force", "the desired wrench", "desired_wrench.value"),
    Mutation("mujoco_friction", "MuJoCo published: the pad's sliding friction",
             "contact.mujoco.models.published.tool_friction", "mujoco.models.published.tool_friction", 0),
    Mutation("pybullet_friction", "PyBullet rigid: the lateral friction",
             "contact.pybullet.models.rigid.lateral_friction", "pybullet.models.rigid.lateral_friction"),
    Mutation("drake_stiffness", "Drake point_tamsi: the point stiffness",
             "contact.drake.models.point_tamsi.point_stiffness", "drake.models.point_tamsi.point_stiffness"),
)  # fmt: skip


def _get(doc, dotted: str):
    for part in dotted.split("."):
        doc = doc[part]
    return doc


def _scaled(value, index: int | None):
    if isinstance(value, list):
        return [v * FACTOR if index in (None, i) else v for i, v in enumerate(value)]
    return value * FACTOR


def mutated_text(m: Mutation) -> str:
    """The scenario file with ``m`` applied (comments and layout kept)."""
    doc = tomlkit.parse((SCENARIO_DIR / f"{SCENARIO}.toml").read_text(encoding="utf-8"))
    *table, last = m.key.split(".")
    try:
        value = _get(doc, m.key)
    except KeyError:
        if m.library is None:
            raise
        value = _get(read_toml(SCENARIO_DIR / "contact_models.toml", "library"), m.library)
    where = doc
    for part in table:
        if part not in where:
            where[part] = tomlkit.table()
        where = where[part]
    where[last] = _scaled(copy.deepcopy(list(value) if isinstance(value, list) else value), m.index)
    return tomlkit.dumps(doc)


def _check(argv: list[str]) -> tuple[int, str]:
    """``check`` run in this process: its exit code and what it printed."""
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf), contextlib.redirect_stderr(buf):
        code = main_check(argv)
    return code, buf.getvalue()


def _values(result_dir: Path) -> dict[tuple[str, str], float]:
    df = pd.read_csv(result_dir / "summary.csv")
    out = {}
    for row in df.to_dict("records"):
        for k in (*limited_metrics("max"), *limited_metrics("min")):
            out[row_id(row), k] = float(row.get(k, math.nan))
    return out


def _spreads() -> tuple[dict, dict]:
    """(run id, metric) -> the members' standard deviation, and -> |second path − first|. A
    cell in more than one ensemble takes the first's (the one its limits were written from:
    results/robots repeats the Indy7's cells with 2 members, the paper suite has 8)."""
    sigma: dict = {}
    for d in ENSEMBLES:
        e = pd.read_csv(REPO_ROOT / d / "ensemble.csv")
        for r in e.to_dict("records"):
            sigma.setdefault((row_id(r), r["metric"]), float(r["std"]))
    first, second = (_values(REPO_ROOT / d) for d in FP_PATHS)
    fp = {k: abs(second[k] - v) for k, v in first.items() if k in second}
    return sigma, fp


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--jobs", default="2")
    args = ap.parse_args()
    out = args.out
    (out / "scenarios").mkdir(parents=True, exist_ok=True)
    (out / "thresholds").mkdir(exist_ok=True)
    (out / "runs").mkdir(exist_ok=True)
    meta, limits = load_thresholds(THRESHOLDS)
    mine = [l for l in limits if l.scenario == SCENARIO and l.scenario_file is None]
    sigma, fp = _spreads()
    base_dir = out / "runs" / "baseline"
    if not (base_dir / "summary.csv").is_file():
        code, text = _check(["--scenario", SCENARIO, "--out", str(base_dir), "--jobs", args.jobs,
                             "--quiet"])  # fmt: skip
        print(f"baseline: check exit {code}: {text.splitlines()[-1]}", file=sys.stderr)
        if code != 0:
            print(text, file=sys.stderr)
            return 1
    base = _values(base_dir)
    # no false alarm: the unmutated cells, and every cell on the second floating-point path
    alarms = [(what, _check([str(d), "--thresholds", str(THRESHOLDS)]))
              for what, d in (("the unmutated cells (runs/baseline)", base_dir),
                              ("every cell on the second floating-point path", REPO_ROOT / FP_PATHS[1]))]  # fmt: skip
    rows, lines = [], []
    for m in MUTATIONS:
        scen = out / "scenarios" / f"{m.name}.toml"
        scen.write_text(mutated_text(m), encoding="utf-8")
        limits_file = out / "thresholds" / f"{m.name}.toml"
        pointed = [replace(l, scenario_file=f"../scenarios/{m.name}.toml") for l in mine]
        write_thresholds(limits_file, pointed, float(meta.get("margin", 0.1)), meta.get("versions", {}))
        run_dir = out / "runs" / m.name
        argv = ["--thresholds", str(limits_file), "--jobs", args.jobs, "--quiet"]
        if (run_dir / "summary.csv").is_file():  # already run: judge what is there
            code, text = _check([str(run_dir), *argv])
        else:
            code, text = _check([*argv, "--out", str(run_dir)])
        breached = sorted({ln.split(": ")[1] for ln in text.splitlines() if ln.startswith("breach: ")})
        outside = {tuple(ln.split()[:2]) for ln in text.splitlines() if ln.endswith(" BREACH")}
        mutated = _values(run_dir)
        for (rid, k), v in sorted(mutated.items()):
            b = base.get((rid, k), math.nan)
            if not (math.isfinite(v) and math.isfinite(b)):
                continue
            s, f = sigma.get((rid, k), math.nan), fp.get((rid, k), math.nan)
            move = v - b
            rows.append({"mutation": m.name, "run": rid, "metric": k, "baseline": b, "mutated": v,
                         "move": move, "rel_move": move / b if b else math.nan,
                         "ensemble_std": s, "fp_path_spread": f,
                         "beyond_3_spreads": abs(move) > 3 * max(s, f),
                         "cell_breached": rid in breached,
                         "outside_its_band": (rid, k) in outside})  # fmt: skip
        moved = [r for r in rows if r["mutation"] == m.name and r["beyond_3_spreads"]]
        seen = sum(r["outside_its_band"] for r in moved)
        lines.append((m, code, breached, len(moved), seen))
        print(f"{m.name}: check exit {code}, {len(breached)} cells breached, {len(moved)} "
              "metrics moved beyond 3 spreads", file=sys.stderr)  # fmt: skip
    df = pd.DataFrame(rows)
    df.to_csv(out / "mutations.csv", index=False)
    _report(out, df, lines, alarms)
    missed = [m.name for m, code, _, n, _ in lines if n and code != 1]
    return 1 if missed else 0


def _provenance(out: Path) -> list[str]:
    """Where the runs came from: the baseline's manifest (commit, versions, CPU)."""
    import json

    m = json.loads((out / "runs" / "baseline" / "manifest.json").read_text())
    git, versions = m.get("git", {}), m.get("versions", {})
    cpu = (m.get("platform") or {}).get("cpu", {})
    return [f"Runs at commit `{git.get('commit')}` (dirty: {git.get('dirty')}), "
            + ", ".join(f"{k} {v}" for k, v in versions.items())
            + f"; CPU: {cpu.get('model') if isinstance(cpu, dict) else cpu}.", ""]  # fmt: skip


def _report(out: Path, df: pd.DataFrame, lines: list, alarms: list) -> None:
    text = [
        "# Mutation study: does `check` catch a 0.5% change?", "",
        f"Each mutation multiplies one number of the built-in `{SCENARIO}` by {FACTOR} and runs "
        "`check` on the committed limits of its cells (results/thresholds.toml). \"Moved\" counts "
        "the (cell, metric) pairs that moved by more than three times the larger of the cell's "
        "ensemble spread (members' standard deviation) and its second floating-point path "
        "spread (|second − first|); \"outside their band\" counts those of them `check` flagged "
        "themselves. Regenerate: `python docs/mutation_study.py --out results/studies/mutations "
        "--jobs 2` (mutations.csv holds every pair).", "",
        *_provenance(out),
        "| mutation | what | check | cells breached | moved > 3 spreads | of them outside their band | largest move |",
        "|---|---|---|---:|---:|---:|---|",
    ]  # fmt: skip
    for m, code, breached, n, seen in lines:
        d = df[df.mutation == m.name]
        top = d.loc[d["rel_move"].abs().idxmax()] if len(d) else None
        big = f"{top['metric']} {100 * top['rel_move']:+.2g}% ({top['run']})" if top is not None else ""
        verdict = "caught" if code == 1 else ("passed" if code == 0 else f"exit {code}")
        text.append(f"| {m.name} | {m.what} | {verdict} | {len(breached)} | {n} | {seen} | {big} |")
    text.append("")
    for what, (code, printed) in alarms:
        text.append(f"- `check` on {what}: {printed.strip().splitlines()[-1]} (exit {code}).")
    (out / "report.md").write_text("\n".join(text) + "\n", encoding="utf-8")


if __name__ == "__main__":
    sys.exit(main())
