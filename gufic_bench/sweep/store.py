"""The per-run store of a sweep: ``DIR/runs/<id>.json`` (the id is the task's run id,
gufic_bench.run.spec.run_id), written atomically, read back on resume (a stored run whose
identity changed, or that raised, runs again; a record stored under an id of an older scheme
is adopted under its task's id, :func:`adopt`)."""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path

from gufic_bench.base.atomic import atomic_write
from gufic_bench.run.identity import changed, sha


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


def _key(scenario, controller, backend, contact_model, preset, axes, member) -> tuple:
    """What names one run of a sweep, whatever its id: (...; the axis values as their hash)."""
    return (scenario, controller, backend, contact_model, preset, sha(axes), member)


def _record_key(rec: dict) -> tuple | None:
    if not (isinstance(rec, dict) and isinstance(rec.get("summary"), dict)
            and isinstance(rec.get("axes"), dict)):  # fmt: skip
        return None
    member = rec["member"] if "member" in rec else rec["summary"].get("member")
    return _key(rec.get("scenario"), rec.get("controller"), rec.get("backend"),
                rec.get("contact_model"), rec.get("preset"), rec["axes"], member)  # fmt: skip


def adopt(runs_dir: Path, tasks: Sequence) -> tuple[int, list[str]]:
    """Re-store under its task's run id each record of ``runs_dir`` stored under another id (an
    older scheme's: a hash of the run's parameters) that is a task's run: the same scenario,
    controller, backend, contact model, preset, axis values and member, no error, and the
    task's identity (its old file is removed). A task whose own id has a file keeps it.
    Returns (how many were adopted, "<id> (why it runs again)" of each that is a task's run
    but not its identity)."""
    ids = {t.run_id for t in tasks}
    by_key = {_key(t.scenario, t.controller, t.backend, t.contact_model, t.preset, t.axes,
                   t.member): t for t in tasks}  # fmt: skip
    try:
        others = sorted(p for p in runs_dir.glob("*.json") if p.stem not in ids)
    except OSError:
        return 0, []
    adopted, stale = 0, []
    for p in others:
        try:
            rec = json.loads(p.read_text())
        except (OSError, ValueError):
            continue  # not a record this sweep can read: as before, left alone
        key = _record_key(rec)
        task = by_key.get(key) if key is not None else None
        if task is None or (runs_dir / f"{task.run_id}.json").exists():
            continue
        stored = rec.get("identity")
        if rec.get("error"):
            stale.append(f"{task.run_id} (it raised an error last time)")
        elif not isinstance(stored, dict) or stored.get("sha256") != task.identity.get("sha256"):
            stale.append(f"{task.run_id} ({changed(stored, task.identity)})")
        else:
            store_record(runs_dir, rec | {"run_id": task.run_id, "member": task.member})
            p.unlink()
            adopted += 1
    return adopted, stale
