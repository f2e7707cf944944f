"""A sweep's manifest.json: the sweep file and its text, the scenarios, axes, versions, git
commit, plug-ins, platform, every invocation, the counts, and every stored run's manifest entry
(``runs``, in the sweep's order; ``unused_runs``: stored runs the sweep file no longer asks for).
``"partial": true`` while runs are missing (``missing``: their ids)."""

from __future__ import annotations

import json
import os
import platform
import sys
from collections.abc import Sequence
from datetime import UTC, datetime
from pathlib import Path

from gufic_bench.run.identity import json_safe
from gufic_bench.store.machine import cpu_identity
from gufic_bench.store.provenance import entries_used, plugins_used
from gufic_bench.store.results import git_commit, package_versions


def _scenario_configs(scenarios: dict[str, str]) -> dict[str, dict]:
    """Scenario name -> its document as parsed (the base every variant of the sweep starts from)."""
    from gufic_bench.config.scenario import load_scenario
    from gufic_bench.controllers.base import plain

    return {name: plain(dict(load_scenario(file).raw)) for name, file in scenarios.items()}


def previous_invocations(out: Path) -> list[dict]:
    """The invocation history of an earlier manifest in ``out`` (a resumed sweep keeps it)."""
    try:
        old = json.loads((out / "manifest.json").read_text())
    except (OSError, ValueError):
        return []
    inv = old.get("invocations") if isinstance(old, dict) else None
    return [i for i in inv if isinstance(i, dict)] if isinstance(inv, list) else []


def engine_versions(records: Sequence[dict]) -> dict[str, str]:
    """The engines' versions the runs of ``records`` report (their summary's
    ``engine_versions``, ``name=version;...``: a run on a Dask worker reports the worker's)."""
    out: dict[str, str] = {}
    for rec in records:
        text = rec["summary"].get("engine_versions") or ""
        out |= dict(kv.split("=", 1) for kv in str(text).split(";") if "=" in kv)
    return out


def manifest_head(sweep, argv: list[str]) -> dict:
    """What every manifest of a sweep directory starts with: when, the command, the sweep file
    and its text (what binds the directory to its sweep: gufic_bench.commands.sweep.check_out)."""
    return {
        "created_utc": datetime.now(UTC).isoformat(timespec="seconds"),
        "command": ["python", "-m", "gufic_bench", "sweep", *argv],
        "sweep_file": sweep.file,
        "sweep_text": sweep.text,
        "sweep": json_safe(sweep.data),
    }


def sweep_manifest(
    sweep, argv: list[str], rd, records: dict[str, dict], unused: list[dict],
    invocation: dict, table: dict | None, extra_versions: dict[str, str],
) -> dict:  # fmt: skip
    """The manifest of sweep ``sweep`` whose stored runs are ``records`` (run id -> entry) in
    result directory ``rd`` (gufic_bench.store.outdir.ResultDir); ``table``: the rows and
    sha256 of its sweep.csv (None: none written, the sweep was interrupted); ``invocation``:
    this invocation, appended to the earlier ones."""
    ordered = [records[t.run_id] for t in sweep.tasks if t.run_id in records]
    missing = [t.run_id for t in sweep.tasks if t.run_id not in records]
    scheduler = invocation.get("scheduler")
    manifest = {
        **manifest_head(sweep, argv),
        "partial": table is None or bool(missing),
        "missing": missing,
        "scenarios": sweep.scenarios,
        # each scenario's document as the sweep read it: what `attribute` reads the declared
        # contact criteria and the tank bounds of every variant from (gufic_bench/commands/attribute.py)
        "scenario_configs": _scenario_configs(sweep.scenarios),
        **({"table": table} if table is not None else {}),
        "axes": [{"key": a.key, "values": json_safe(list(a.values))} for a in sweep.axes],
        # what `attribute` reads the kind of interval from (gufic_bench/run/ensemble.py spread_of)
        **({"ensemble": {"members": sweep.members, "spread": sweep.spread}}
           if sweep.members > 1 else {}),
        "set": json_safe(sweep.fixed),
        "versions": package_versions(engine_versions(ordered) | extra_versions),
        "git": git_commit(exclude=[rd.work, rd.final]),
        "plugins": plugins_used(
            e for t in sweep.tasks for e in entries_used(t.doc, t.controller, t.backend)
        ),
        "execution": {
            "scheduler": scheduler,
            "jobs": invocation.get("jobs"),
            "hosts": sorted({str(r.get("host") or "?") for r in ordered}),
            "run_wall_time_s_sum": round(
                sum(float(r["summary"].get("wall_time_s") or 0.0) for r in ordered), 2
            ),
        },
        "invocations": [*previous_invocations(rd.final), invocation],
        "platform": {
            "machine": platform.machine(),
            "system": platform.system(),
            "cpu_count": os.cpu_count(),
            "cpu": cpu_identity(),
            "python_executable": sys.executable,
        },
        "counts": {
            "runs": len(sweep.tasks),
            "stored": len(ordered),
            "ran_now": invocation["ran"],
            "from_cache": invocation["from_cache"],
            "failed": sum(r["summary"].get("status") != "ok" for r in ordered),
            "lost": invocation["lost"],
        },
        "runs": ordered,
        "unused_runs": unused,
    }
    return manifest
