"""Result directories (docs/design.md, "Output contract"): summary.csv, manifest.json, one time
series per run.

Files are written under a temporary name and renamed, so an interrupted run never leaves a
half-written file behind.
"""

from __future__ import annotations

import hashlib
import json
import os
import platform
import subprocess
import sys
from collections.abc import Sequence
from datetime import UTC, datetime
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path
from typing import TYPE_CHECKING, Any

import pandas as pd

from gufic_bench import __version__
from gufic_bench.base.atomic import atomic_write
from gufic_bench.base.paths import REPO_ROOT
from gufic_bench.metrics import all_metrics
from gufic_bench.metrics.base import unavailable_metrics
from gufic_bench.run.identity import json_safe
from gufic_bench.store.machine import cpu_identity, machine_reference

if TYPE_CHECKING:
    from gufic_bench.run.spec import RunResult

#: The columns that say which run a row is.
IDENTITY_COLUMNS = ["scenario", "controller", "backend", "contact_model", "status"]
#: What the runner measures of every run besides the metrics: column -> label.
RUN_COLUMNS = {
    "steps": "control steps",
    "sim_time_s": "simulated time [s]",
    "wall_time_s": "wall time of the run [s]",
    "steps_per_s": "control steps per wall second",
    "compile_s": "numba compiling (or loading) the laws during the run [s], not in the wall time",
}
#: The provenance columns at the end of a row: the preset, the ensemble member (empty: the
#: cell's own start), the time step, the engines' versions, the reason of a failure.
TRAILING_COLUMNS = ["preset", "member", "dt", "engine_versions", "reason"]


def cell_value(v: Any) -> Any:
    """A table cell of a run's value: a list or table (a sweep's axis value) as its JSON text."""
    return json.dumps(v) if isinstance(v, list | dict) else v


def summary_columns() -> list[str]:
    """Columns of summary.csv, in order: identity, every registered metric, run figures,
    provenance."""
    return [*IDENTITY_COLUMNS, *(m.name for m in all_metrics()), *RUN_COLUMNS, *TRAILING_COLUMNS]


def package_versions(extra: dict[str, str] | None = None) -> dict[str, str]:
    """Versions of Python, the benchmark and every package that moves the figures."""
    out = {"python": platform.python_version(), "gufic_bench": __version__}
    for name in ("numpy", "pandas", "pyarrow", "mujoco", "pybullet", "pin", "scipy"):
        try:
            out[name] = version(name)
        except PackageNotFoundError:
            pass
    from gufic_bench.maths import jit

    out["numba"] = jit.version()  # the laws compiled or not ("disabled", "not installed")
    out |= extra or {}
    return out


def git_commit(exclude: Path | list[Path] | None = None) -> dict:
    """The commit of the working tree and whether it had uncommitted changes in what produces a
    result — code, scenarios, sweeps, robots, constraints, the thresholds file — not counting the
    result directory ``exclude`` being written nor the committed result directories under
    ``results/`` (outputs, which a sequence of regenerations changes one after the other) and
    their commands' lock files. When
    dirty, ``changed`` lists the first changed paths."""

    def _git(*args: str) -> str:
        return subprocess.run(
            ["git", *args], cwd=REPO_ROOT, capture_output=True, text=True, check=True, timeout=10
        ).stdout.strip()

    # the result directories and the commands' own lock files beside them (.<name>.lock)
    status = ["status", "--porcelain", "--", ".", ":(glob,exclude)results/*/**",
              ":(glob,exclude)results/.*.lock"]  # fmt: skip
    for path in [exclude] if isinstance(exclude, Path) else (exclude or []):
        try:
            rel = Path(path).resolve().relative_to(REPO_ROOT)
            status.append(f":(exclude){rel.as_posix()}")
        except ValueError:  # outside the repository: nothing to exclude
            pass
    if not (REPO_ROOT / ".git").exists():  # an installed package, not a checkout
        return {"commit": "not a git checkout", "dirty": False}
    try:
        listed = subprocess.run(["git", *status], cwd=REPO_ROOT, capture_output=True, text=True,
                                check=True, timeout=10).stdout  # fmt: skip
        changed = [ln[3:] for ln in listed.splitlines() if ln.strip()]
        out: dict = {"commit": _git("rev-parse", "HEAD"), "dirty": bool(changed)}
        if changed:
            out["changed"] = changed[:20]
        return out
    except (OSError, subprocess.SubprocessError):
        return {"commit": "unknown", "dirty": True}


def summary_frame(
    rows: list[dict], axes: Sequence[str] = (), run_ids: bool = False, numeric: bool = False
) -> pd.DataFrame:
    """One row per run, columns :func:`summary_columns`: summary.csv, and (with its ``axes``)
    sweep.csv. ``axes``: columns put first, each a sweep axis key (an axis that is a summary
    column, as ``dt``, stands there instead of in its place); ``run_ids``: a last column
    ``run_id``; ``numeric``: every metric and run column as numbers (NaN where a row has none)."""
    columns = [*axes, *(c for c in summary_columns() if c not in axes)]
    df = pd.DataFrame(rows).reindex(columns=columns + (["run_id"] if run_ids else []))
    if numeric:
        for m in [*(m.name for m in all_metrics()), *RUN_COLUMNS]:
            if m not in axes:
                df[m] = pd.to_numeric(df[m], errors="coerce")
    return df


def sweep_frame(axes: Sequence, tasks: Sequence, records: dict[str, dict]) -> pd.DataFrame:
    """sweep.csv: one row per stored run (in the order of ``tasks``; ``records``: run id ->
    its stored record): :func:`summary_frame` of its summary row with the ``axes``' values
    first (a list or table as its JSON) and its run id last; the identity columns and the
    member are the task's."""

    rows = []
    for t in tasks:
        rec = records.get(t.run_id)
        if rec is None:
            continue
        s = rec["summary"]
        row = {k: v for k, v in s.items() if k in RUN_COLUMNS or k == "dt"}
        row |= {m.name: s.get(m.name) for m in all_metrics()}
        row |= {ax.key: cell_value(rec["axes"].get(ax.key)) for ax in axes}
        row |= {
            "scenario": t.scenario, "controller": t.controller, "backend": t.backend,
            "contact_model": t.contact_model, "status": s.get("status"),
            "preset": s.get("preset") or t.preset, "member": t.member,
            "engine_versions": s.get("engine_versions") or "",
            "reason": s.get("reason") or "", "run_id": t.run_id,
        }  # fmt: skip
        rows.append(row)
    return summary_frame(rows, [ax.key for ax in axes], run_ids=True, numeric=True)


def run_record(result: RunResult, timeseries: str | None) -> dict:
    """What the manifest keeps of one run: its resolved configuration, status, reason, its time
    series (a path in the result directory) and its summary row (for ``check DIR`` and resume)."""
    return result.config | {
        "status": result.status,
        "reason": result.reason,
        "timeseries": timeseries,
        "summary": json_safe(result.summary_row()),
    }


def plugins_of_runs(records: list[dict]) -> list[dict]:
    """The third-party plug-in distributions the runs of ``records`` (manifest entries) used
    (gufic_bench.store.provenance)."""
    from gufic_bench.store.provenance import entries_used, plugins_used

    return plugins_used(
        e for r in records
        for e in entries_used(r.get("scenario_config") or {},
                              (r.get("controller") or {}).get("controller", ""), r.get("backend", ""))
    )  # fmt: skip


#: Environment variables that change which floating-point kernels a run uses.
FP_ENV = ("OPENBLAS_CORETYPE", "NUMBA_CPU_NAME", "NUMBA_CPU_FEATURES", "OPENBLAS_NUM_THREADS",
          "OMP_NUM_THREADS")  # fmt: skip


def write_results(
    out: Path,
    records: list[dict],
    engine_versions: dict[str, str],
    argv: list[str],
    diagnostics: dict | None = None,
    missing: list[str] | None = None,
    final: Path | None = None,
    ensemble: dict | None = None,
) -> Path:
    """Write summary.csv and manifest.json into ``out`` (the runs wrote their time series), and
    ensemble.csv when the runs are an ensemble; ``missing``: the run ids an interruption left
    out (the manifest is then marked partial); ``final``: the directory ``out`` will replace
    (left out of the git dirty check, as ``out``); ``ensemble``: what the manifest records of
    the ensemble (members, ``spread``, the tolerances drawn from)."""
    df = summary_frame([r["summary"] for r in records])
    # full precision (shortest round-trip repr): the same run gives the same text, bit for bit
    text = df.to_csv(index=False)
    atomic_write(out / "summary.csv", lambda p: p.write_text(text))
    from gufic_bench.run.ensemble import is_ensemble, summarize

    if is_ensemble(df):
        stats = summarize(df, [m.name for m in all_metrics()], (ensemble or {}).get("spread", "numerical"))
        atomic_write(out / "ensemble.csv", lambda p: stats.to_csv(p, index=False))
    manifest = {
        "created_utc": datetime.now(UTC).isoformat(timespec="seconds"),
        "command": ["python", "-m", "gufic_bench", *argv],
        "partial": bool(missing),
        "missing": missing or [],
        # what `check DIR` verifies the directory by: a summary.csv cut short or edited is refused
        "summary": {"rows": len(df), "sha256": hashlib.sha256(text.encode()).hexdigest()},
        "compile_s": round(sum(r["summary"].get("compile_s") or 0.0 for r in records), 3),
        "unavailable_metrics": unavailable_metrics(),
        "versions": package_versions(engine_versions),
        "git": git_commit(exclude=[out] + ([final] if final is not None else [])),
        "platform": {
            "machine": platform.machine(),
            "system": platform.system(),
            "cpu_count": os.cpu_count(),
            "speed_reference": machine_reference(),
            "cpu": cpu_identity(),
            "python_executable": sys.executable,
            # the settings that pick another floating-point path on the same CPU (docs/design.md,
            # "Regression limits from data"), as they were set for this command
            "floating_point_env": {k: os.environ[k] for k in FP_ENV if k in os.environ},
        },
        "diagnostics": diagnostics or {},
        **({"ensemble": ensemble} if ensemble else {}),
        "plugins": plugins_of_runs(records),
        "runs": records,
    }
    atomic_write(
        out / "manifest.json",
        lambda p: p.write_text(json.dumps(manifest, indent=2, default=str) + "\n"),
    )
    return out
