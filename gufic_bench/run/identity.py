"""What produced a run, as a content hash: a stored run is reused only while its hash is the
one the same run would have now.

A run's identity has named parts, each hashed on its own so that a mismatch can say what
changed: the scenario document as parsed, the contact model's resolved parameters, the robot
description's files, the controller's resolved configuration and preset, every other field of
the :class:`~gufic_bench.run.spec.RunSpec` (read generically, so a field added to it is covered
without a change here; not a sweep's ``variant``, whose values the scenario document already
holds and which only names the run), the package version, and the source of every plug-in module the run
uses that is not part of gufic_bench (its controller, metrics, surface kinds, trajectory kind
and engine). Built-in code is covered by the package version.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import sys
from functools import lru_cache
from pathlib import Path
from typing import Any

from gufic_bench import __version__

#: A :class:`gufic_bench.run.spec.RunSpec` (not imported: the spec module imports this one).
RunSpec = Any

#: What each part of an identity is, as a message names it when the part changed.
PARTS = {
    "scenario": "the scenario document",
    "contact": "the contact model's parameters",
    "robot": "the robot description",
    "controller": "the controller's configuration or preset",
    "spec": "the run's options",
    "version": "the gufic_bench version",
    "code": "a plug-in's code",
}


def json_safe(x):
    """NaN and infinities -> None, numpy scalars -> Python numbers, tuples -> lists."""
    if isinstance(x, dict):
        return {str(k): json_safe(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [json_safe(v) for v in x]
    if hasattr(x, "item") and not isinstance(x, str | bytes):
        x = x.item()
    if isinstance(x, float) and not math.isfinite(x):
        return None
    if x is None or isinstance(x, bool | int | float | str):
        return x
    return str(x)


def sha(obj: Any) -> str:
    """SHA-256 of the canonical JSON text of ``obj``."""
    text = json.dumps(json_safe(obj), sort_keys=True, default=str, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()


@lru_cache(maxsize=256)
def _file_sha(path: str, mtime_ns: int, size: int) -> str:
    del mtime_ns, size  # part of the cache key only: an edited file is read again
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def file_sha(path: str | Path) -> str:
    """SHA-256 of a file's bytes ('missing' when it cannot be read)."""
    try:
        st = Path(path).stat()
        return _file_sha(str(path), st.st_mtime_ns, st.st_size)
    except OSError:
        return "missing"


def module_sha(module: str) -> str | None:
    """SHA-256 of the source of ``module`` (imported): every ``.py`` file of the package it
    belongs to (its top-level package: a plug-in's law may live in a module beside the one it
    registers), or its own file; None when it is part of gufic_bench (the package version
    covers it) or has no file."""
    top = module.split(".")[0]
    if top == "gufic_bench":
        return None
    pkg = sys.modules.get(top)
    roots = list(getattr(pkg, "__path__", []) or [])
    if roots:
        files = sorted(str(f) for r in roots for f in Path(r).rglob("*.py"))
        return sha({f: file_sha(f) for f in files})
    path = getattr(sys.modules.get(module), "__file__", None)
    return file_sha(path) if path else None


def plugin_modules(spec: RunSpec) -> list[str]:
    """The modules of the plug-ins a run uses: engine, controller, surface kinds, trajectory
    kind and metrics."""
    from gufic_bench.controllers import controller_class
    from gufic_bench.metrics import all_metrics
    from gufic_bench.seam.backend import load_backend

    sc = spec.scenario
    mods = [load_backend(spec.backend).__module__, controller_class(spec.controller).__module__]
    mods += [type(s).__module__ for s in sc.scene.surfaces]
    mods.append(type(sc.task.trajectory).__module__)
    mods += [m.fn.__module__ for m in all_metrics()]
    return sorted(set(mods))


def identity(spec: RunSpec) -> dict[str, str]:
    """The hash of each part of what produces ``spec``'s run, and ``"sha256"``, the hash of
    them all: computed once per spec and kept on it (the command's resume check and the run's
    record read the same dictionary; a spec sent to a worker process carries it along)."""
    kept = spec.__dict__.get(_KEPT)
    if kept is None:
        kept = _identity(spec)
        object.__setattr__(spec, _KEPT, kept)  # not a field: equality and replace ignore it
    return dict(kept)


#: The attribute of a RunSpec that keeps its identity (:func:`identity`).
_KEPT = "_identity"


def _identity(spec: RunSpec) -> dict[str, str]:
    sc = spec.scenario
    name, params = sc.scene.contact_params(spec.backend, spec.contact_model)
    robot = sorted(p for p in Path(sc.scene.robot_dir).iterdir() if p.suffix in (".toml", ".urdf"))
    record = controller_record(spec)
    fields = {f.name: getattr(spec, f.name) for f in dataclasses.fields(spec)
              if f.init and f.name not in ("scenario", "variant")}  # fmt: skip
    # as resolved: None is the default
    fields |= {"contact_model": name, "preset": record["preset"]}
    code = {m: h for m in plugin_modules(spec) if (h := module_sha(m)) is not None}
    parts = {
        "scenario": sha(_plain(dict(sc.raw))),
        "contact": sha({"model": name, "params": _plain(dict(params))}),
        "robot": sha({p.name: file_sha(p) for p in robot}),
        "controller": sha(record),
        "spec": sha(_plain(fields)),
        "version": sha(__version__),
        "code": sha(code),
    }
    return parts | {"sha256": sha(parts)}


def controller_record(spec: RunSpec) -> dict:
    """What the run's controller records of itself (Controller.describe), without building it
    (a plug-in that overrides ``record`` instead is built for it)."""
    from gufic_bench.controllers import Controller, controller_class, make_controller

    cls = controller_class(spec.controller)
    sc = spec.scenario
    if cls.record is not Controller.record:
        return make_controller(spec.controller, sc, spec.preset).record()
    preset = spec.preset or cls.presets[0]
    if preset not in cls.presets:  # refused as make_controller refuses it
        make_controller(spec.controller, sc, spec.preset)
    return cls.describe(sc.task, sc.controller_config(spec.controller), preset)


def changed(old: dict | None, new: dict[str, str]) -> str:
    """What differs between a stored identity and the current one, in words."""
    if not isinstance(old, dict) or "sha256" not in old:
        return "it was stored without an identity (an older gufic_bench)"
    what = [PARTS.get(k, k) for k in new if k != "sha256" and old.get(k) != new[k]]
    return ", ".join(what) + " changed" if what else "its identity changed"


def _plain(x: Any) -> Any:
    from gufic_bench.controllers.base import plain

    return plain(x)
