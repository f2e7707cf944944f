"""Run identities and the per-run store of a sweep: ``DIR/runs/<id>.json``, written atomically,
read back on resume (a stored run whose scenario document changed, or that raised, runs again)."""

from __future__ import annotations

import hashlib
import json
import re
from pathlib import Path
from typing import Any

from gufic_bench.base.atomic import atomic_write
from gufic_bench.run.identity import changed


def sha(obj: Any) -> str:
    """SHA-256 of the canonical JSON text of ``obj``."""
    return hashlib.sha256(json.dumps(obj, sort_keys=True, default=str).encode()).hexdigest()


def run_id(
    scenario: str,
    axes: dict,
    backend: str,
    contact_model: str,
    controller: str,
    preset: str,
    fixed: dict | None = None,
) -> str:
    """Stable, file-name-safe id of one run of a sweep: a hash of its parameters."""
    params = {
        "scenario": scenario, "axes": axes, "backend": backend,
        "contact_model": contact_model, "controller": controller, "preset": preset,
    }  # fmt: skip
    if fixed:
        params["set"] = fixed
    h = sha(params)[:12]
    safe = re.sub(r"[^A-Za-z0-9_.-]", "_", f"{scenario}__{controller}__{backend}__{contact_model}")
    return f"{safe}__{h}"


def stored_record(runs_dir: Path, task) -> dict | None:
    """The stored record of ``task``, or None if missing, unreadable, stale or an error."""
    return lookup(runs_dir, task)[0]


def lookup(runs_dir: Path, task) -> tuple[dict | None, str]:
    """(the stored record of ``task``, "") if it can be reused, else (None, why it runs again;
    empty when there is simply none). A record is reused while its identity
    (gufic_bench/run/identity.py) is the task's: a change of the scenario, the controller's
    configuration or defaults, the package version or a plug-in's code runs it again."""
    p = runs_dir / f"{task.run_id}.json"
    try:
        rec = json.loads(p.read_text())
    except FileNotFoundError:
        return None, ""
    except (OSError, ValueError):
        return None, "its stored record cannot be read"
    if not (isinstance(rec, dict) and rec.get("run_id") == task.run_id
            and isinstance(rec.get("summary"), dict)):  # fmt: skip
        return None, "its stored record is not a run record"
    if rec.get("error"):
        return None, "it raised an error last time"
    stored = rec.get("identity")
    if not isinstance(stored, dict) or stored.get("sha256") != task.identity.get("sha256"):
        return None, changed(stored, task.identity)
    return rec, ""


def store_record(runs_dir: Path, rec: dict) -> None:
    atomic_write(
        runs_dir / f"{rec['run_id']}.json",
        lambda p: p.write_text(json.dumps(rec, indent=1, sort_keys=True) + "\n"),
    )
