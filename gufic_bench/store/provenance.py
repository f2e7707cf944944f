"""Which plug-in distributions produced a result: name, version, location, VCS commit and a
hash of their code, for result and sweep manifests (and for anything else that must know when
a plug-in's code changed: :func:`code_sha256`).

A plug-in is an entry point of a registry (gufic_bench/base/registry.py); its distribution is the
installed package that declares it (``EntryPoint.dist``). What a run uses: its controller, its
engine, the kinds of its surfaces and trajectory, and every registered metric (each is a column
of every run). gufic_bench's own entries are left out: its version and git commit are recorded
beside them already.

The code hash is a SHA-256 over the Python files of the top-level package (or module) the entry
point's module belongs to, in path order, each as its path relative to the package's folder and
its bytes: a change to any module of the plug-in's package changes it, its compiled caches and
data files do not.
"""

from __future__ import annotations

import hashlib
import importlib.util
import json
import subprocess
from collections.abc import Iterable, Mapping
from functools import lru_cache
from importlib.metadata import Distribution, EntryPoint
from pathlib import Path
from typing import Any

from gufic_bench.base.registry import (
    BACKENDS,
    CONTROLLERS,
    METRICS,
    SURFACES,
    TRAJECTORIES,
    Registry,
)

#: The distribution whose own entries are not plug-ins.
OWN_DISTRIBUTION = "gufic_bench"


def _normal(name: str) -> str:
    return name.lower().replace("-", "_").replace(".", "_")


def code_files(module: str) -> tuple[Path, list[Path]]:
    """(the folder the code lives in, the Python files hashed) of the top-level package or module
    that ``module`` (a dotted name) belongs to; found without importing it."""
    top = module.split(".")[0]
    spec = importlib.util.find_spec(top)
    if spec is None:
        raise ModuleNotFoundError(top)
    if spec.submodule_search_locations:  # a package: every .py file below its folder(s)
        roots = [Path(p) for p in spec.submodule_search_locations]
        files = sorted({f for r in roots for f in r.rglob("*.py") if "__pycache__" not in f.parts})
        return roots[0], files
    if spec.origin is None:
        raise ModuleNotFoundError(top)
    origin = Path(spec.origin)
    return origin.parent, [origin]


def code_sha256(*modules: str) -> str:
    """SHA-256 of the Python files of the top-level packages of ``modules`` (dotted names), each
    package once, in name order (module docstring)."""
    h = hashlib.sha256()
    for top in sorted({m.split(".")[0] for m in modules}):
        root, files = code_files(top)
        h.update(top.encode() + b"\0")
        for f in files:
            try:
                rel = f.relative_to(root)
            except ValueError:  # a namespace package's second folder
                rel = Path(f.name)
            h.update(rel.as_posix().encode() + b"\0")
            h.update(f.read_bytes())
            h.update(b"\0")
    return h.hexdigest()


@lru_cache(maxsize=64)
def _git(folder: str) -> tuple[str, bool] | None:
    """(commit, dirty) of the git checkout ``folder`` is in, or None (not one, no git)."""

    def git(*args: str) -> str:
        return subprocess.run(["git", "-C", folder, *args], capture_output=True, text=True,
                              check=True, timeout=10).stdout.strip()  # fmt: skip

    try:
        commit = git("rev-parse", "HEAD")
        dirty = bool(git("status", "--porcelain", "--", "."))
    except (OSError, subprocess.SubprocessError):
        return None
    return commit, dirty


def vcs(dist: Distribution | None, folder: Path) -> dict[str, Any] | None:
    """The VCS commit of a distribution: from its ``direct_url.json`` (PEP 610: installed from a
    repository), else the git checkout its code lives in (an editable or path install, or code
    on ``sys.path``) with whether that tree has uncommitted changes; None when there is none."""
    if dist is not None:
        try:
            direct = json.loads(dist.read_text("direct_url.json") or "null")
        except (OSError, ValueError):
            direct = None
        info = direct.get("vcs_info") if isinstance(direct, dict) else None
        if isinstance(info, dict) and info.get("commit_id"):
            return {"vcs": info.get("vcs", "git"), "commit": info["commit_id"],
                    "url": direct.get("url"), "from": "direct_url.json"}  # fmt: skip
    found = _git(str(folder))
    if found is None:
        return None
    return {"vcs": "git", "commit": found[0], "dirty": found[1], "from": "checkout"}


def distribution_record(eps: Iterable[EntryPoint]) -> dict[str, Any]:
    """What a manifest records of the distribution that declares the entry points ``eps``:
    name, version, location (the folder of its code), VCS commit when there is one, the hash of
    the code of their top-level packages and how many files it covers."""
    eps = list(eps)
    dist = getattr(eps[0], "dist", None)
    out: dict[str, Any] = {
        "name": dist.metadata["Name"] if dist is not None else None,
        "version": dist.version if dist is not None else None,
    }
    modules = [ep.module for ep in eps]
    try:
        folder, _ = code_files(modules[0])
        files = sum(len(code_files(top)[1]) for top in {m.split(".")[0] for m in modules})
        out |= {"location": str(folder), "code_sha256": code_sha256(*modules),
                "code_files": files}  # fmt: skip
        out["vcs"] = vcs(dist, folder)
    except (ModuleNotFoundError, ValueError, OSError) as exc:
        out |= {"location": None, "code_sha256": None, "vcs": None, "error": str(exc)}
    return out


REGISTRIES: Mapping[str, Registry] = {
    "backends": BACKENDS, "controllers": CONTROLLERS, "surfaces": SURFACES,
    "trajectories": TRAJECTORIES, "metrics": METRICS,
}  # fmt: skip


def entries_used(document: Mapping, controller: str, backend: str) -> list[tuple[str, str]]:
    """(registry, entry name) of every entry a run of the scenario ``document`` (a scenario
    file's table) with ``controller`` on ``backend`` uses, every registered metric included."""
    out = [("backends", backend), ("controllers", controller)]
    surfaces = document.get("surface", [])
    for s in surfaces if isinstance(surfaces, list) else [surfaces]:
        if isinstance(s, Mapping) and isinstance(s.get("kind"), str):
            out.append(("surfaces", s["kind"]))
    traj = document.get("trajectory")
    if isinstance(traj, Mapping) and isinstance(traj.get("kind"), str):
        out.append(("trajectories", traj["kind"]))
    out += [("metrics", m) for m in METRICS.names()]
    return out


def plugins_used(entries: Iterable[tuple[str, str]]) -> list[dict[str, Any]]:
    """One record per third-party distribution among ``entries`` ((registry, name) pairs), with
    the entries of it that were used, in name order; gufic_bench's own entries are left out."""
    by_dist: dict[str, list[tuple[str, str, EntryPoint]]] = {}
    for group, name in dict.fromkeys(entries):
        ep = REGISTRIES[group].entries().get(name)
        if ep is None:
            continue
        dist = getattr(ep, "dist", None)
        dname = dist.metadata["Name"] if dist is not None else f"(no distribution: {ep.module})"
        if _normal(dname) != OWN_DISTRIBUTION:
            by_dist.setdefault(dname, []).append((group, name, ep))
    out = []
    for dname in sorted(by_dist):
        used = by_dist[dname]
        rec = distribution_record(ep for _, _, ep in used)
        rec["entries"] = {}
        for group, name, ep in used:
            rec["entries"].setdefault(group, []).append(f"{name} = {ep.value}")
        out.append(rec)
    return out
