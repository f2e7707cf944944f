"""Parameter sweeps: ``python -m gufic_bench sweep FILE [--out DIR] [--jobs N] [--scheduler ADDRESS] [--quiet]``.

A sweep file (TOML) names one or more scenarios, the backends, contact models and controllers,
and one or more ``[[axis]]`` tables, each a dotted key path into the scenario document
(``"dt"``, ``"start.seed"``, ``"surface.center[2]"``; ``"options.<name>"`` is short for
``"controllers.gufic.options.<name>"``) with a list of values::

    name = "timestep"
    scenario = "plane_circle"              # a name under scenarios/, a path, or a list of them
    backends = ["mujoco", "pybullet"]      # or ["all"]
    contact_models = ["all"]               # "all", "default", or model names
    controllers = ["gufic", "gic"]
    [[axis]]
    key = "dt"
    values = [0.0005, 0.001, 0.002]

An optional ``[set]`` table fixes keys for every run (``start.perturb_position_m = 0.002``).
The runs are the product of the axes (axes with the same ``zip`` value, ``true`` or a group
name, vary together instead) x scenarios x backends x contact models x controllers. Every
variant is built and validated before the first run starts (scenario loader, each engine's
contact check, each controller's options, the start pose); a bad sweep file, an axis key the
scenario does not have, or a value the scenario refuses stops with one line naming the sweep
file, the axis and the value (exit 2).

Each run has a stable id (a hash of its axis values, scenario, backend, contact model,
controller and preset) and is stored as soon as it finishes in ``DIR/runs/<id>.json`` (its
summary row, axis values and engine versions; no time series), written atomically. A sweep
started again skips the runs already stored: one killed halfway does only what is missing (a
stored run whose scenario document has changed since, or that raised, runs again). At
the end ``DIR/sweep.csv`` (one row per run: the axes, the identity columns, status and every
metric of the summary row), ``DIR/manifest.json`` and ``DIR/figures/<metric>_vs_<axis>.png``
are written. A failed run (diverged, tank violated) is a result: a row with status ``failed``
and its reason, marked in the figures.

Runs go to a local fork process pool (``--jobs``) or, with ``--scheduler ADDRESS``, to an
existing Dask distributed cluster (``pip install "dask[distributed]"``; imported only then).

Exit codes: 0 every run is stored (whatever its status); 1 some runs could not be executed
(a worker was lost; start the same command again to finish them); 2 bad input or interrupted.
"""

from __future__ import annotations

import argparse
import copy
import hashlib
import itertools
import json
import math
import os
import platform
import re
import signal
import sys
import threading
import time
import tomllib
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path
from typing import Any, TextIO

from gufic_bench.errors import BenchError, ScenarioError
from gufic_bench.results import SUMMARY_COLUMNS, _atomic_write, git_commit, package_versions
from gufic_bench.scenario import Scenario, load_scenario, parse_scenario, resolve_scenario_path

#: Keys of a sweep file and of its ``[[axis]]`` tables.
SWEEP_KEYS = (
    "name", "description", "scenario", "backends", "contact_models", "controllers", "preset",
    "metrics", "wall_time_figure", "set", "axis",
)  # fmt: skip
AXIS_KEYS = ("key", "values", "zip")
#: Axis keys starting with this prefix address ``[controllers.gufic.options]``.
OPTIONS_PREFIX = "options."
#: Tables of the scenario document that may be absent (an axis key under them creates them).
OPTIONAL_TABLES = (("sensor",), ("controllers", "gufic", "options"))
#: Columns that say which run a row is (after the axis columns).
IDENTITY_COLUMNS = ["scenario", "backend", "contact_model", "controller", "preset", "status"]
#: Every computed column of the summary row, in summary.csv order.
METRIC_COLUMNS = [
    c for c in SUMMARY_COLUMNS if c not in {*IDENTITY_COLUMNS, "engine_versions", "reason"}
]
#: Metrics drawn by default (``metrics = [...]`` in the sweep file chooses others).
DEFAULT_FIGURE_METRICS = [
    "trans_rmse_m", "rot_rmse", "force_rmse_n", "force_rmse_contact_n", "peak_force_n",
    "tank_f_min_j", "tank_i_min_j", "contact_loss_frac", "wall_time_s", "steps_per_s",
]  # fmt: skip
#: Metrics of the accuracy-against-wall-time figures (``wall_time_figure = true``).
ACCURACY_METRICS = ["trans_rmse_m", "rot_rmse", "force_rmse_n", "force_rmse_contact_n"]
METRIC_LABELS = {
    "trans_rmse_m": "translation RMSE [m]",
    "rot_rmse": "rotation RMSE",
    "force_rmse_n": "force RMSE, whole run [N]",
    "force_rmse_contact_n": "force RMSE after contact [N]",
    "peak_force_n": "peak raw force [N]",
    "tank_f_min_j": "force tank minimum [J]",
    "tank_i_min_j": "impedance tank minimum [J]",
    "tank_f_final_j": "force tank final [J]",
    "tank_i_final_j": "impedance tank final [J]",
    "contact_loss_frac": "contact loss (share of steps)",
    "passivity_residual_j": "passivity residual [J]",
    "energy_created_j": "energy created [J]",
    "steps": "control steps",
    "sim_time_s": "simulated time [s]",
    "wall_time_s": "wall time of the run [s]",
    "steps_per_s": "control steps per wall second",
    "first_contact_s": "first contact [s]",
}
#: Substrings of a loader's "expected" text that mean "this key does not exist here".
_UNKNOWN_KEY_HINTS = ("a known key", "a GUFIC option")
_SEGMENT = re.compile(r"([A-Za-z0-9_-]+)((?:\[\d+\])*)")


# --- the sweep file --------------------------------------------------------------------------


@dataclass(frozen=True)
class Axis:
    """One ``[[axis]]``: the key as written, its path into the scenario document, the values."""

    index: int
    key: str
    path: tuple[str | int, ...]
    values: tuple[Any, ...]
    zip: str | None = None

    @property
    def where(self) -> str:
        """The axis as an error message names it."""
        return f"axis[{self.index}] ({self.key})"


@dataclass(frozen=True)
class RunTask:
    """One run of a sweep: plain data, cheap to ship to a worker process or a Dask cluster."""

    run_id: str
    scenario: str
    axes: dict[str, Any]
    backend: str
    contact_model: str
    controller: str
    preset: str
    doc: dict[str, Any] = field(repr=False)
    file: str = ""
    scenario_sha256: str = ""


@dataclass(frozen=True)
class Sweep:
    """A validated sweep file and every run it asks for, in a fixed order."""

    file: str
    name: str
    description: str
    text: str
    data: dict[str, Any]
    scenarios: dict[str, str]  # name -> file
    backends: tuple[str, ...]
    controllers: tuple[str, ...]
    preset: str
    axes: tuple[Axis, ...]
    fixed: dict[str, Any]
    metrics: tuple[str, ...]
    wall_time_figure: bool
    tasks: tuple[RunTask, ...]


def _fail(file: str, key: str, expected: str, got: Any = None) -> ScenarioError:
    return ScenarioError(file, key, expected, got)


def _string_list(file: str, data: dict, key: str, default: list[str] | None) -> list[str]:
    v = data.get(key, default)
    if v is None:
        raise _fail(file, key, "this key (it is required)")
    if isinstance(v, str):
        v = [v]
    if not (isinstance(v, list) and v and all(isinstance(x, str) and x for x in v)):
        raise _fail(file, key, "a non-empty list of names", v)
    if len(set(v)) != len(v):
        raise _fail(file, key, "names without repetition", v)
    return v


def parse_axis_key(key: str) -> tuple[str | int, ...]:
    """``"surface.center[2]"`` -> ``("surface", "center", 2)``; ``options.x`` -> the GUFIC
    options table. ValueError when the text is not a dotted key path."""
    if key.startswith(OPTIONS_PREFIX):
        key = "controllers.gufic.options." + key[len(OPTIONS_PREFIX) :]
    path: list[str | int] = []
    for seg in key.split("."):
        m = _SEGMENT.fullmatch(seg)
        if m is None:
            raise ValueError(key)
        path.append(m.group(1))
        path.extend(int(i) for i in re.findall(r"\[(\d+)\]", m.group(2)))
    return tuple(path)


def _dotted(path: Sequence[str | int]) -> str:
    out = ""
    for p in path:
        out += f"[{p}]" if isinstance(p, int) else (f".{p}" if out else p)
    return out


class _Missing(Exception):
    """The scenario document has no node at this path."""


def set_path(doc: dict, path: Sequence[str | int], value: Any) -> bool:
    """Set ``doc[path] = value`` in place. Tables in :data:`OPTIONAL_TABLES` are created when
    absent; any other missing table or list element raises :class:`_Missing`. Returns whether
    the leaf existed before."""
    node: Any = doc
    for i, p in enumerate(path[:-1]):
        if isinstance(p, int):
            if not isinstance(node, list) or p >= len(node):
                raise _Missing(_dotted(path[: i + 1]))
        elif not isinstance(node, dict):
            raise _Missing(_dotted(path[: i + 1]))
        elif p not in node:
            if tuple(path[: i + 1]) in OPTIONAL_TABLES:
                node[p] = {}
            else:
                raise _Missing(_dotted(path[: i + 1]))
        node = node[p]
    last = path[-1]
    if isinstance(last, int):
        if not isinstance(node, list) or last >= len(node):
            raise _Missing(_dotted(path))
        node[last] = value
        return True
    if not isinstance(node, dict):
        raise _Missing(_dotted(path))
    existed = last in node
    node[last] = value
    return existed


def _axes(file: str, raw: Any) -> tuple[Axis, ...]:
    if raw is None:
        raise _fail(file, "axis", "at least one [[axis]] table (key, values)")
    if not isinstance(raw, list) or not raw or not all(isinstance(a, dict) for a in raw):
        raise _fail(file, "axis", "one or more [[axis]] tables (key, values)", raw)
    axes: list[Axis] = []
    for i, a in enumerate(raw):
        where = f"axis[{i}]"
        for k in a:
            if k not in AXIS_KEYS:
                raise _fail(file, f"{where}.{k}", f"a known key (known: {', '.join(AXIS_KEYS)})")
        key = a.get("key")
        if not isinstance(key, str) or not key:
            raise _fail(file, f"{where}.key", "a dotted key path into the scenario", key)
        try:
            path = parse_axis_key(key)
        except ValueError:
            raise _fail(
                file, f"{where}.key", "a dotted key path such as 'dt' or 'surface.center[2]'", key
            ) from None
        values = a.get("values")
        if not isinstance(values, list) or not values:
            raise _fail(file, f"{where}.values", "a non-empty list of values", values)
        texts = [json.dumps(v, sort_keys=True, default=str) for v in values]
        if len(set(texts)) != len(texts):
            raise _fail(file, f"{where}.values", "values without repetition", values)
        z = a.get("zip", False)
        if not isinstance(z, bool | str):
            raise _fail(file, f"{where}.zip", "true, false or a group name", z)
        group = "" if z is True else (z or None)
        if any(b.path == path for b in axes):
            raise _fail(file, f"{where}.key", "a key no other axis sweeps", key)
        axes.append(Axis(i, key, path, tuple(values), group))
    groups: dict[str, list[Axis]] = {}
    for ax in axes:
        if ax.zip is not None:
            groups.setdefault(ax.zip, []).append(ax)
    for name, members in groups.items():
        n = len(members[0].values)
        for ax in members[1:]:
            if len(ax.values) != n:
                raise _fail(
                    file,
                    f"axis[{ax.index}].values",
                    f"as many values as axis[{members[0].index}] of zip group '{name}' ({n})",
                    len(ax.values),
                )
    return tuple(axes)


def _fixed(file: str, raw: Any) -> dict[str, tuple[tuple[str | int, ...], Any]]:
    """``[set]``: overrides applied to every variant (key path -> value; nested tables are
    flattened, so ``start.seed = 3`` and ``"start.seed" = 3`` are the same)."""
    if not isinstance(raw, dict):
        raise _fail(file, "set", "a table of key paths and values", raw)
    flat: dict[str, Any] = {}

    def walk(prefix: str, node: dict) -> None:
        for k, v in node.items():
            key = f"{prefix}.{k}" if prefix else k
            if isinstance(v, dict):
                walk(key, v)
            else:
                flat[key] = v

    walk("", raw)
    out: dict[str, tuple[tuple[str | int, ...], Any]] = {}
    for key, v in flat.items():
        try:
            out[key] = (parse_axis_key(key), v)
        except ValueError:
            raise _fail(file, f"set.{key}", "a dotted key path such as 'start.seed'", key) from None
    return out


def _combinations(axes: Sequence[Axis]) -> list[dict[str, Any]]:
    """Axis values of every variant: the product over single axes and zip groups."""
    dims: list[list[dict[str, Any]]] = []
    seen: set[str] = set()
    for ax in axes:
        if ax.zip is None:
            dims.append([{ax.key: v} for v in ax.values])
        elif ax.zip not in seen:
            seen.add(ax.zip)
            members = [b for b in axes if b.zip == ax.zip]
            dims.append(
                [{b.key: b.values[j] for b in members} for j in range(len(members[0].values))]
            )
    out = []
    for combo in itertools.product(*dims):
        merged: dict[str, Any] = {}
        for part in combo:
            merged |= part
        out.append({ax.key: merged[ax.key] for ax in axes})  # in axis order
    return out


def _scenario_path(sweep_file: Path, name_or_path: str) -> Path:
    """A scenario name (a file under scenarios/) or a path; a relative path is looked up next to
    the sweep file first, then from the working directory."""
    p = Path(name_or_path)
    if p.suffix == ".toml" or "/" in name_or_path:
        near = sweep_file.parent / p
        return near if not p.is_absolute() and near.is_file() else p
    return resolve_scenario_path(name_or_path)


def _load_base(sweep_file: Path, name_or_path: str) -> tuple[Scenario, dict]:
    path = _scenario_path(sweep_file, name_or_path)
    try:
        sc = load_scenario(path)
    except ScenarioError as exc:
        if exc.key == "<file>":
            raise _fail(
                str(sweep_file),
                "scenario",
                f"a scenario name or file ({exc.expected})",
                name_or_path,
            ) from exc
        raise
    return sc, copy.deepcopy(dict(sc.raw))


def _contact_models(
    file: str, sc: Scenario, backends: Sequence[str], wanted: Sequence[str]
) -> dict[str, list[str]]:
    """Backend -> contact model names of ``sc`` for the sweep's ``contact_models``."""
    out: dict[str, list[str]] = {}
    used: set[str] = set()
    for b in backends:
        spec = sc.contact.get(b)
        if spec is None:
            raise ScenarioError(sc.file, f"contact.{b}", f"a [contact.{b}] table for backend '{b}'")
        names: list[str] = []
        for w in wanted:
            if w == "all":
                names += list(spec.models)
            elif w == "default":
                names.append(spec.default)
            elif w in spec.models:
                names.append(w)
            else:
                continue
            used.add(w)
        out[b] = list(dict.fromkeys(names))
        if not out[b]:
            raise _fail(
                file,
                "contact_models",
                f"a model scenario '{sc.name}' defines for {b} (defined: {', '.join(spec.models)}), "
                "'default' or 'all'",
                wanted,
            )
    for w in wanted:
        if w not in used:
            raise _fail(
                file,
                "contact_models",
                f"model names some backend of scenario '{sc.name}' defines, 'default' or 'all'",
                w,
            )
    return out


def _check_variant(
    doc: dict, file: str, models: dict[str, list[str]], controllers: Sequence[str], preset: str
) -> Scenario:
    """Everything a run checks before it starts, without building a scene."""
    from gufic_bench.backend import load_backend
    from gufic_bench.controllers import make_controller

    sc = parse_scenario(doc, file)
    for b, names in models.items():
        cls = load_backend(b)
        for m in names:
            cls.check_scenario(sc, m)
    for c in controllers:
        make_controller(c, sc, preset)
    return sc


def _inner(exc: ScenarioError) -> str:
    text = f"key '{exc.key}': expected {exc.expected}"
    if exc.got is not None:
        text += f", got {exc.got!r}"
    return text


def _sha(obj: Any) -> str:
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
    h = _sha(params)[:12]
    safe = re.sub(r"[^A-Za-z0-9_.-]", "_", f"{scenario}__{controller}__{backend}__{contact_model}")
    return f"{safe}__{h}"


def load_sweep(path: str | Path) -> Sweep:
    """Read and validate a sweep file and every variant it makes; raise :class:`ScenarioError`
    (naming the sweep file, and the axis and value when a value is refused) or
    :class:`BenchError` (a backend that is not installed)."""
    from gufic_bench.backend import available_backends, load_backend
    from gufic_bench.controllers import CONTROLLERS, PRESETS

    path = Path(path)
    file = str(path)
    if not path.is_file():
        raise _fail(file, "<file>", "an existing sweep file (TOML)")
    try:
        text = path.read_text(encoding="utf-8")
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise _fail(file, "<syntax>", f"valid TOML ({exc})") from exc
    except UnicodeDecodeError as exc:
        raise _fail(file, "<encoding>", "a UTF-8 text file") from exc
    for k in data:
        if k not in SWEEP_KEYS:
            raise _fail(file, k, f"a known key (known: {', '.join(SWEEP_KEYS)})")
    name = data.get("name")
    if not isinstance(name, str) or not re.fullmatch(r"[A-Za-z0-9_.-]+", name):
        raise _fail(file, "name", "a name of letters, digits, '_', '.', '-'", name)
    description = data.get("description", "")
    if not isinstance(description, str):
        raise _fail(file, "description", "a string", description)
    scenario_names = _string_list(file, data, "scenario", None)
    known = available_backends()
    backends = _string_list(file, data, "backends", ["mujoco"])
    if backends == ["all"]:
        backends = sorted(known)
    for b in backends:
        if b not in known:
            raise _fail(
                file,
                "backends",
                f"registered backends or 'all' (registered: {', '.join(known)})",
                b,
            )
        load_backend(b)  # BackendUnavailable (exit 2) when its package is missing
    controllers = _string_list(file, data, "controllers", list(CONTROLLERS))
    for c in controllers:
        if c not in CONTROLLERS:
            raise _fail(file, "controllers", f"names among {', '.join(CONTROLLERS)}", c)
    wanted_models = _string_list(file, data, "contact_models", ["default"])
    preset = data.get("preset", "published")
    if not isinstance(preset, str) or preset not in PRESETS:
        raise _fail(file, "preset", f"one of {', '.join(PRESETS)}", preset)
    metrics = _string_list(file, data, "metrics", DEFAULT_FIGURE_METRICS)
    for m in metrics:
        if m not in METRIC_COLUMNS:
            raise _fail(file, "metrics", f"summary metrics ({', '.join(METRIC_COLUMNS)})", m)
    wall_fig = data.get("wall_time_figure", False)
    if not isinstance(wall_fig, bool):
        raise _fail(file, "wall_time_figure", "true or false", wall_fig)
    fixed = _fixed(file, data.get("set", {}))
    axes = _axes(file, data.get("axis"))
    for ax in axes:
        if any(p == ax.path for p, _ in fixed.values()):
            raise _fail(file, f"axis[{ax.index}].key", "a key that [set] does not fix", ax.key)
    combos = _combinations(axes)

    fixed_values = {k: v for k, (_, v) in fixed.items()}
    tasks: list[RunTask] = []
    scenarios: dict[str, str] = {}
    for sname in scenario_names:
        base_sc, base = _load_base(path, sname)
        if base_sc.name in scenarios:
            raise _fail(file, "scenario", "scenarios with different names", base_sc.name)
        scenarios[base_sc.name] = base_sc.file
        models = _contact_models(file, base_sc, backends, wanted_models)
        for key, (kpath, v) in fixed.items():  # the fixed overrides, one by one
            where = f"set.{key}"
            try:
                existed = set_path(base, kpath, v)
            except _Missing:
                raise _fail(
                    file, where, f"a key of scenario '{base_sc.name}' ({base_sc.file})", key
                ) from None
            try:
                _check_variant(copy.deepcopy(base), base_sc.file, models, controllers, preset)
            except ScenarioError as exc:
                unknown = any(h in exc.expected for h in _UNKNOWN_KEY_HINTS)
                if not existed and unknown and exc.key == _dotted(kpath):
                    raise _fail(
                        file, where, f"a key scenario '{base_sc.name}' knows ({_inner(exc)})", key
                    ) from exc
                raise _fail(
                    file, where, f"a value scenario '{base_sc.name}' accepts ({_inner(exc)})", v
                ) from exc
        # Each axis and value on its own first, so that an error names exactly one of them.
        for ax in axes:
            for v in ax.values:
                doc = copy.deepcopy(base)
                try:
                    existed = set_path(doc, ax.path, v)
                except _Missing:
                    raise _fail(
                        file,
                        f"axis[{ax.index}].key",
                        f"a key of scenario '{base_sc.name}' ({base_sc.file})",
                        ax.key,
                    ) from None
                try:
                    _check_variant(doc, base_sc.file, models, controllers, preset)
                except ScenarioError as exc:
                    unknown = any(h in exc.expected for h in _UNKNOWN_KEY_HINTS)
                    if not existed and unknown and exc.key == _dotted(ax.path):
                        raise _fail(
                            file,
                            f"axis[{ax.index}].key",
                            f"a key scenario '{base_sc.name}' knows ({_inner(exc)})",
                            ax.key,
                        ) from exc
                    raise _fail(
                        file,
                        ax.where,
                        f"a value scenario '{base_sc.name}' accepts ({_inner(exc)})",
                        v,
                    ) from exc
        # Then every combination, and one start-pose check per distinct start.
        starts: set[str] = set()
        for combo in combos:
            doc = copy.deepcopy(base)
            for ax in axes:
                set_path(doc, ax.path, combo[ax.key])
            try:
                sc = _check_variant(doc, base_sc.file, models, controllers, preset)
            except ScenarioError as exc:
                raise _fail(
                    file,
                    "axis",
                    f"a combination of values scenario '{base_sc.name}' accepts ({_inner(exc)})",
                    combo,
                ) from exc
            start_key = _sha([doc.get("robot"), doc.get("start"), doc.get("trajectory")])
            if start_key not in starts:
                starts.add(start_key)
                _preflight(file, sc, backends[0], models[backends[0]][0], combo)
            sha = _sha(doc)
            for b in backends:
                for m in models[b]:
                    for c in controllers:
                        rid = run_id(base_sc.name, combo, b, m, c, preset, fixed_values)
                        tasks.append(
                            RunTask(
                                rid, base_sc.name, combo, b, m, c, preset, doc, base_sc.file, sha
                            )
                        )
    ids = [t.run_id for t in tasks]
    if len(set(ids)) != len(ids):  # pragma: no cover - distinct values make distinct ids
        raise _fail(file, "axis", "combinations that differ")
    return Sweep(
        file, name, description, text, data, scenarios, tuple(backends), tuple(controllers),
        preset, axes, fixed_values, tuple(metrics), wall_fig, tuple(tasks),
    )  # fmt: skip


def _preflight(file: str, sc: Scenario, backend: str, model: str, combo: dict) -> None:
    """The start pose is reachable (one IK solve; the TCP kinematics are the same in every
    engine, so one backend answers for all)."""
    from gufic_bench.runner import RunSpec, preflight

    try:
        preflight(RunSpec(sc, "gic", backend, model))
    except BenchError as exc:
        raise BenchError(f"{file}: axis values {combo}: {exc}") from exc


# --- running ---------------------------------------------------------------------------------


def _json_safe(x: Any) -> Any:
    """NaN and infinities -> None, numpy scalars -> Python numbers, tuples -> lists."""
    if isinstance(x, dict):
        return {str(k): _json_safe(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [_json_safe(v) for v in x]
    if hasattr(x, "item") and not isinstance(x, str | bytes):
        x = x.item()
    if isinstance(x, float) and not math.isfinite(x):
        return None
    if x is None or isinstance(x, bool | int | float | str):
        return x
    return str(x)


def execute(task: RunTask) -> dict[str, Any]:
    """Run one task (in a worker process or on a Dask worker) and return its record: the summary
    row (no time series), the axis values and the engine versions. An exception inside the run
    becomes a failed row with ``error: true`` (retried when the sweep is started again)."""
    from gufic_bench.runner import RunSpec, run

    t0 = time.perf_counter()
    try:
        sc = parse_scenario(copy.deepcopy(task.doc), task.file)
        result = run(RunSpec(sc, task.controller, task.backend, task.contact_model, task.preset))
        row, versions, error = result.summary_row(), dict(result.engine_versions), False
    except Exception as exc:  # a result, not a crash of the sweep
        row = {
            "scenario": task.scenario, "controller": task.controller, "backend": task.backend,
            "contact_model": task.contact_model, "preset": task.preset, "status": "failed",
            "reason": f"error: {type(exc).__name__}: {exc}",
        }  # fmt: skip
        versions, error = {}, True
    return _json_safe(
        {
            "run_id": task.run_id,
            "scenario": task.scenario,
            "axes": task.axes,
            "backend": task.backend,
            "contact_model": task.contact_model,
            "controller": task.controller,
            "preset": task.preset,
            "scenario_sha256": task.scenario_sha256,
            "summary": row,
            "engine_versions": versions,
            "error": error,
            "host": platform.node(),
            "elapsed_s": time.perf_counter() - t0,
            "finished_utc": datetime.now(UTC).isoformat(timespec="seconds"),
        }
    )


def stored_record(runs_dir: Path, task: RunTask) -> dict | None:
    """The stored record of ``task``, or None if missing, unreadable, stale or an error."""
    p = runs_dir / f"{task.run_id}.json"
    try:
        rec = json.loads(p.read_text())
    except (OSError, ValueError):
        return None
    ok = (
        isinstance(rec, dict)
        and rec.get("run_id") == task.run_id
        and rec.get("scenario_sha256") == task.scenario_sha256
        and not rec.get("error")
        and isinstance(rec.get("summary"), dict)
    )
    return rec if ok else None


def store_record(runs_dir: Path, rec: dict) -> None:
    _atomic_write(
        runs_dir / f"{rec['run_id']}.json",
        lambda p: p.write_text(json.dumps(rec, indent=1, sort_keys=True) + "\n"),
    )


class SweepProgress:
    """One line per finished run on ``stream`` (a terminal), with a count; silent otherwise."""

    def __init__(self, total: int, enabled: bool, stream: TextIO = sys.stderr) -> None:
        self.total, self.enabled, self.stream, self.done = total, enabled, stream, 0

    def note(self, text: str) -> None:
        if self.enabled:
            print(text, file=self.stream, flush=True)

    def finished(self, rec: dict) -> None:
        self.done += 1
        s = rec["summary"]
        axes = " ".join(f"{k}={v}" for k, v in rec["axes"].items())
        what = s.get("status", "?")
        if isinstance(s.get("wall_time_s"), float):
            what += f" in {s['wall_time_s']:.2f} s"
        if s.get("reason"):
            what += f": {s['reason']}"
        self.note(
            f"[{self.done}/{self.total}] {rec['scenario']} {rec['controller']} "
            f"{rec['backend']}/{rec['contact_model']} {axes}: {what}"
        )


def _worker_init(parent: int) -> None:
    """Pool workers: the parent handles Ctrl-C and terminates them; if the parent is killed
    outright, they exit instead of lingering."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)

    def watch() -> None:
        while os.getppid() == parent:
            time.sleep(0.5)
        os._exit(1)

    threading.Thread(target=watch, daemon=True).start()


def _run_local(tasks: Sequence[RunTask], jobs: int, on_record: Callable[[dict], None]) -> list[str]:
    """Run ``tasks`` serially (jobs 1) or on a fork pool; returns the runs that were lost."""
    if jobs <= 1 or len(tasks) <= 1:
        for t in tasks:
            on_record(execute(t))
        return []
    from gufic_bench.suite import _pool_context

    ctx = _pool_context()
    with ctx.Pool(min(jobs, len(tasks)), initializer=_worker_init, initargs=(os.getpid(),)) as pool:
        for rec in pool.imap_unordered(execute, tasks, chunksize=1):
            on_record(rec)
    return []


def _run_dask(
    tasks: Sequence[RunTask], address: str, on_record: Callable[[dict], None]
) -> tuple[list[str], dict[str, str]]:
    """Submit ``tasks`` to the Dask scheduler at ``address``; returns (lost runs, versions)."""
    try:
        import distributed
    except ImportError as exc:
        raise BenchError(
            "--scheduler needs Dask distributed, which is not installed: "
            'pip install "dask[distributed]"'
        ) from exc
    try:
        client = distributed.Client(address, timeout="20s")
    except Exception as exc:  # OSError, TimeoutError, ValueError for a bad address
        raise BenchError(
            f"--scheduler {address}: cannot connect to a Dask scheduler: {exc}"
        ) from exc
    lost: list[str] = []
    with client:
        futures = {
            client.submit(execute, t, key=f"gufic-sweep-{t.run_id}-{t.scenario_sha256[:8]}"): t
            for t in tasks
        }
        for fut in distributed.as_completed(list(futures)):
            task = futures[fut]
            try:
                rec = fut.result()
            except Exception as exc:  # the worker died, or cannot import gufic_bench
                lost.append(f"{task.run_id}: {type(exc).__name__}: {exc}")
                continue
            finally:
                fut.release()
            on_record(rec)
    versions = {"dask": _version("dask"), "distributed": _version("distributed")}
    return lost, versions


def _version(pkg: str) -> str:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version(pkg)
    except PackageNotFoundError:
        return "unknown"


# --- the table -------------------------------------------------------------------------------


def _cell_value(v: Any) -> Any:
    return json.dumps(v) if isinstance(v, list | dict) else v


def sweep_frame(sweep: Sweep, records: dict[str, dict]):
    """One tidy row per run (task order): the axes, identity columns, every metric, reason."""
    import pandas as pd

    rows = []
    for t in sweep.tasks:
        rec = records.get(t.run_id)
        if rec is None:
            continue
        s = rec["summary"]
        row = {ax.key: _cell_value(rec["axes"].get(ax.key)) for ax in sweep.axes}
        row |= {
            "scenario": t.scenario, "backend": t.backend, "contact_model": t.contact_model,
            "controller": t.controller, "preset": t.preset, "status": s.get("status"),
        }  # fmt: skip
        row |= {m: s.get(m) for m in METRIC_COLUMNS}
        row |= {
            "reason": s.get("reason") or "",
            "engine_versions": s.get("engine_versions") or "",
            "run_id": t.run_id,
        }
        rows.append(row)
    columns = [ax.key for ax in sweep.axes] + IDENTITY_COLUMNS + METRIC_COLUMNS
    columns += ["reason", "engine_versions", "run_id"]
    df = pd.DataFrame(rows, columns=columns)
    for m in METRIC_COLUMNS:
        df[m] = pd.to_numeric(df[m], errors="coerce")
    return df


# --- command line ----------------------------------------------------------------------------


def _previous_invocations(out: Path) -> list[dict]:
    """The invocation history of an earlier manifest in ``out`` (a resumed sweep keeps it)."""
    try:
        old = json.loads((out / "manifest.json").read_text())
    except (OSError, ValueError):
        return []
    inv = old.get("invocations") if isinstance(old, dict) else None
    return [i for i in inv if isinstance(i, dict)] if isinstance(inv, list) else []


def sweep_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(
        prog="python -m gufic_bench sweep",
        description="Run a parameter sweep (a TOML sweep file); store each run as it finishes "
        "and resume where a previous invocation stopped; write sweep.csv, manifest.json, figures/.",
    )
    ap.add_argument("file", type=Path, help="sweep file (TOML), e.g. sweeps/timestep.toml")
    ap.add_argument(
        "--out", type=Path, default=None, help="result directory (default: runs/sweeps/<name>)"
    )
    ap.add_argument(
        "--jobs", type=int, default=None, help="local parallel runs (default: the number of cores)"
    )
    ap.add_argument(
        "--scheduler",
        default=None,
        metavar="ADDRESS",
        help="run on an existing Dask distributed cluster, e.g. tcp://127.0.0.1:8786",
    )
    ap.add_argument("--quiet", action="store_true", help="no progress (also off when not a TTY)")
    return ap


def main_sweep(argv: list[str]) -> int:
    """``sweep FILE [--out DIR] [--jobs N] [--scheduler ADDRESS] [--quiet]``; returns the exit
    code (bad input: one line on stderr and 2)."""
    try:
        return _main(argv)
    except BenchError as exc:
        print(f"gufic_bench: error: {exc}", file=sys.stderr)
        return exc.exit_code


def _main(argv: list[str]) -> int:
    from gufic_bench.suite import default_jobs

    args = sweep_parser().parse_args(argv)
    if args.jobs is not None and args.jobs < 1:
        raise BenchError("--jobs: expected a positive integer")
    t_start = time.perf_counter()
    started_utc = datetime.now(UTC).isoformat(timespec="seconds")
    sweep = load_sweep(args.file)
    out = args.out or Path("runs") / "sweeps" / sweep.name
    if out.exists() and not out.is_dir():
        raise BenchError(f"--out {out}: exists and is not a directory")
    runs_dir = out / "runs"
    runs_dir.mkdir(parents=True, exist_ok=True)

    records: dict[str, dict] = {}
    todo: list[RunTask] = []
    for t in sweep.tasks:
        rec = stored_record(runs_dir, t)
        if rec is None:
            todo.append(t)
        else:
            records[t.run_id] = rec
    cached = len(records)
    progress = SweepProgress(len(todo), enabled=not args.quiet and sys.stderr.isatty())
    where = (
        f"Dask scheduler {args.scheduler}"
        if args.scheduler
        else f"{args.jobs or default_jobs()} local jobs"
    )
    progress.note(
        f"sweep {sweep.name}: {len(sweep.tasks)} runs, {cached} already stored in {runs_dir}/, "
        f"{len(todo)} to run on {where}"
    )

    def on_record(rec: dict) -> None:
        store_record(runs_dir, rec)
        records[rec["run_id"]] = rec
        progress.finished(rec)

    def on_term(signum, frame):
        raise KeyboardInterrupt

    previous = None
    if threading.current_thread() is threading.main_thread():
        previous = signal.signal(signal.SIGTERM, on_term)
    extra_versions: dict[str, str] = {}
    t0 = time.perf_counter()
    try:
        if args.scheduler:
            lost, extra_versions = _run_dask(todo, args.scheduler, on_record)
        else:
            lost = _run_local(todo, args.jobs or default_jobs(), on_record)
    except KeyboardInterrupt:
        done = len(records) - cached
        print(
            f"gufic_bench: error: interrupted; {len(records)} of {len(sweep.tasks)} runs are "
            f"stored in {runs_dir}/ ({done} from this invocation): run the same command again "
            "to finish the others",
            file=sys.stderr,
        )
        return 2
    finally:
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)
    t_runs = time.perf_counter() - t0

    df = sweep_frame(sweep, records)
    _atomic_write(out / "sweep.csv", lambda p: df.to_csv(p, index=False))
    engine_versions: dict[str, str] = {}
    for rec in records.values():
        engine_versions |= rec.get("engine_versions") or {}
    failed = df[df["status"] != "ok"]
    invocation = {
        "started_utc": started_utc,
        "ran": len(records) - cached,
        "from_cache": cached,
        "lost": len(lost),
        "scheduler": args.scheduler,
        "jobs": None if args.scheduler else (args.jobs or default_jobs()),
        "execution_wall_time_s": round(t_runs, 2),
    }
    manifest = {
        "created_utc": datetime.now(UTC).isoformat(timespec="seconds"),
        "command": ["python", "-m", "gufic_bench", "sweep", *argv],
        "sweep_file": sweep.file,
        "sweep_text": sweep.text,
        "sweep": _json_safe(sweep.data),
        "scenarios": sweep.scenarios,
        "axes": [{"key": a.key, "values": _json_safe(list(a.values))} for a in sweep.axes],
        "set": _json_safe(sweep.fixed),
        "versions": package_versions(engine_versions | extra_versions),
        "git": git_commit(),
        "execution": {
            "scheduler": args.scheduler,
            "jobs": None if args.scheduler else (args.jobs or default_jobs()),
            "hosts": sorted({r.get("host", "?") for r in records.values()}),
            "run_wall_time_s_sum": round(float(df["wall_time_s"].fillna(0.0).sum()), 2),
        },
        "invocations": [*_previous_invocations(out), invocation],
        "platform": {
            "machine": platform.machine(),
            "system": platform.system(),
            "cpu_count": os.cpu_count(),
            "python_executable": sys.executable,
        },
        "counts": {
            "runs": len(sweep.tasks),
            "stored": len(records),
            "ran_now": len(records) - cached,
            "from_cache": cached,
            "failed": len(failed),
            "lost": len(lost),
        },
    }
    _atomic_write(
        out / "manifest.json",
        lambda p: p.write_text(json.dumps(manifest, indent=2, default=str) + "\n"),
    )
    from gufic_bench.sweep_figures import write_figures  # matplotlib only when drawing

    figures = write_figures(out, df, sweep)
    print(
        f"sweep {sweep.name}: {len(records)}/{len(sweep.tasks)} runs stored "
        f"({len(records) - cached} run now, {cached} from {runs_dir}/), {len(failed)} failed; "
        f"{time.perf_counter() - t_start:.1f} s"
    )
    print(f"results: {out}/ (sweep.csv, manifest.json, figures/ with {len(figures)} PNG)")
    for r in list(failed.itertuples())[:10]:
        print(f"failed: {r.run_id}: {r.reason}", file=sys.stderr)
    if len(failed) > 10:
        print(f"failed: ... and {len(failed) - 10} more (see sweep.csv)", file=sys.stderr)
    for line in lost:
        print(f"lost: {line}", file=sys.stderr)
    if lost:
        print(
            f"gufic_bench: {len(lost)} runs were not executed; run the same command again",
            file=sys.stderr,
        )
        return 1
    return 0


if __name__ == "__main__":
    # python -m gufic_bench.sweep FILE ... works as 'python -m gufic_bench sweep'; run the
    # importable module's main (not this __main__ copy), so workers unpickle gufic_bench.sweep.
    from gufic_bench.sweep import main_sweep as _entry

    sys.exit(_entry(sys.argv[1:]))
