"""Every run a sweep file asks for, each variant validated before the first run starts.

For each scenario of the sweep: the ``[set]`` overrides, then each axis value on its own (so an
error names exactly one axis and value), then every combination of the axes (so a combination
the scenario refuses is named), and one start-pose check per distinct start. Every check is the
one a run makes: the scenario loader, each engine's scene check, each controller.
"""

from __future__ import annotations

import copy
from collections.abc import Mapping, Sequence
from pathlib import Path

from gufic_bench.base.errors import BenchError, ScenarioError
from gufic_bench.base.notes import note
from gufic_bench.base.schema import SAFE_NAME, SAFE_NAME_TEXT, Reader, parse_toml, words
from gufic_bench.config.contact import select
from gufic_bench.config.scenario import (
    Scenario,
    load_scenario,
    parse_scenario,
    resolve_scenario_path,
)
from gufic_bench.config.tolerances import SPREADS, member_scenario
from gufic_bench.controllers.base import plain
from gufic_bench.run.identity import sha
from gufic_bench.run.spec import run_id
from gufic_bench.store.columns import METRIC_COLUMNS, default_figure_metrics
from gufic_bench.sweep import docpath
from gufic_bench.sweep.docpath import Missing, set_path
from gufic_bench.sweep.spec import (
    MAX_RUNS,
    SWEEP_KEYS,
    RunTask,
    Sweep,
    axes_of,
    combination_count,
    combinations,
    fixed_of,
)

#: Substrings of a loader's "expected" text that mean "this key does not exist here".
_UNKNOWN_KEY_HINTS = ("a known key", "an option of this controller")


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
            raise ScenarioError(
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
    try:
        return select(sc.scene, backends, wanted)
    except ScenarioError:
        raise
    except BenchError as exc:
        raise ScenarioError(
            file, "contact_models", f"a selection scenario '{sc.name}' allows ({exc})", list(wanted)
        ) from exc


def _check_variant(
    doc: dict,
    file: str,
    models: dict[str, list[str]],
    controllers: Sequence[str],
    preset: str | None,
) -> Scenario:
    """Everything a run checks before it starts, without building a scene."""
    from gufic_bench.controllers import make_controller
    from gufic_bench.seam.backend import load_backend

    sc = parse_scenario(doc, file)
    for b, names in models.items():
        cls = load_backend(b)
        for m in names:
            cls.check_scene(sc.scene, m)
    for c in controllers:
        make_controller(c, sc, preset)
    return sc


def _inner(exc: ScenarioError) -> str:
    text = f"key '{exc.key}': expected {exc.expected}"
    if exc.got is not None:
        text += f", got {exc.got!r}"
    return text


def _apply(
    file: str, where: str, key_where: str, doc: dict, paths, value, base_sc: Scenario
) -> bool:
    """Set every path of an axis or ``[set]`` key; whether all leaves existed before."""
    existed = True
    for path in paths:
        try:
            existed &= set_path(doc, path, value)
        except Missing:
            hint = _default_hint(base_sc, path)
            raise ScenarioError(
                file, key_where, f"a key of scenario '{base_sc.name}' ({base_sc.file}){hint}", where
            ) from None
    return existed


def _default_hint(sc: Scenario, path) -> str:
    """For an element of a controller's gain that the scenario file does not hold (it has only
    the controller's default): what to ``[set]`` first, with the default's value."""
    if len(path) < 4 or path[0] != "controllers" or not isinstance(path[2], str):
        return ""
    if not any(isinstance(p, int) for p in path[3:]):
        return ""
    controller, key = str(path[1]), path[2]
    try:
        config = sc.controller_config(controller)
        value = config[key] if isinstance(config, Mapping) else getattr(config, key)
    except (BenchError, KeyError, AttributeError, TypeError):
        return ""
    if isinstance(value, tuple):
        value = list(value)
    shown = docpath.dotted(path[:3])
    return (
        f"; '{shown}' is not in the scenario file, only the controller's default "
        f"{value!r}: set it in the sweep's [set] table first ({shown} = {value!r}), then "
        "vary its elements"
    )


def _explain(
    exc: ScenarioError,
    file: str,
    key_where: str,
    value_where: str,
    key: str,
    value,
    paths,
    existed: bool,
    base_sc: Scenario,
) -> ScenarioError:
    """An error of a variant as the sweep file's: an unknown key names the axis key, anything
    else the value."""
    unknown = any(h in exc.expected for h in _UNKNOWN_KEY_HINTS)
    if not existed and unknown and exc.key in {docpath.dotted(p) for p in paths}:
        return ScenarioError(
            file, key_where, f"a key scenario '{base_sc.name}' knows ({_inner(exc)})", key
        )
    return ScenarioError(
        file, value_where, f"a value scenario '{base_sc.name}' accepts ({_inner(exc)})", value
    )


def load_sweep(path: str | Path) -> Sweep:
    """Read and validate a sweep file and every variant it makes; raise :class:`ScenarioError`
    (naming the sweep file, and the axis and value when a value is refused) or
    :class:`BenchError` (a backend that is not installed)."""
    from gufic_bench.base.registry import CONTROLLERS
    from gufic_bench.controllers import controller_class
    from gufic_bench.run.identity import identity
    from gufic_bench.run.spec import RunSpec
    from gufic_bench.seam.backend import available_backends, installed_backends, load_backend

    path = Path(path)
    file = str(path)
    if not path.is_file():
        raise ScenarioError(file, "<file>", "an existing sweep file (TOML)")
    try:
        text = path.read_bytes().decode("utf-8")
    except UnicodeDecodeError:
        raise ScenarioError(file, "<encoding>", "a UTF-8 text file") from None
    except OSError as exc:
        raise ScenarioError(file, "<file>", f"a readable sweep file ({exc.strerror})") from None
    data = parse_toml(text, file)
    top = Reader(file, data)
    top.done(SWEEP_KEYS)  # unknown keys first: a typo is named before anything else
    name = top.string("name")
    if not SAFE_NAME.fullmatch(name):  # it names runs/sweeps/<name>: never '.' or '..'
        raise top.fail("name", SAFE_NAME_TEXT, name)
    description = top.string("description", "")
    scenario_names = top.names("scenario")
    known = available_backends()
    backends = top.names("backends", ["mujoco"])
    if backends == ["all"]:
        backends = installed_backends(f"{file}: key 'backends' = 'all'")
    for b in backends:
        if b not in known:
            raise top.fail(
                "backends", f"registered backends or 'all' (registered: {words(known)})", b
            )
        load_backend(b)  # EntryUnavailable (exit 2) when its package is missing
    bases = [_load_base(path, s) for s in scenario_names]
    registered = CONTROLLERS.names()
    if top.has("controllers"):
        chosen = top.names("controllers")
        for c in chosen:
            if c not in registered:
                raise top.fail("controllers", f"registered controllers ({words(registered)})", c)
        per_scenario = [list(chosen) for _ in bases]
    else:  # every controller each scenario configures
        per_scenario = [list(sc.controllers) for sc, _ in bases]
    controllers = list(dict.fromkeys(c for cs in per_scenario for c in cs))
    wanted_models = top.names("contact_models", ["default"])
    # ``preset``: one name, or a list of names (every run under each); absent: the default
    presets: list[str | None] = [None]
    if top.has("preset"):
        presets = list(top.names("preset"))
        for preset in presets:
            for c in controllers:
                known = controller_class(c).presets
                if preset not in known:
                    raise top.fail(
                        "preset", f"presets of controller '{c}' ({words(known)})", preset
                    )
    preset = presets[0]  # what the checks below build each variant's controllers with
    metrics = top.names("metrics", default_figure_metrics())
    for m in metrics:
        if m not in METRIC_COLUMNS():
            raise top.fail("metrics", f"summary metrics ({', '.join(METRIC_COLUMNS())})", m)
    wall_fig = top.boolean("wall_time_figure", False)
    # runs per variant (gufic_bench/run/ensemble.py)
    members = top.integer("ensemble", 1, positive=True)
    spread = top.string("spread", "numerical", choices=SPREADS)
    if spread != "numerical" and members < 2:
        raise top.fail("spread", "an ensemble of 2 or more members to draw over the tolerances "
                       "(ensemble = N)", spread)  # fmt: skip
    fixed = fixed_of(file, data.get("set", {}), controllers)
    axes = axes_of(file, data.get("axis"), controllers)
    for ax in axes:
        if any(set(p) & set(ax.paths) for p, _ in fixed.values()):
            raise ScenarioError(
                file, f"axis[{ax.index}].key", "a key that [set] does not fix", ax.key
            )
    models_of = [_contact_models(file, sc, backends, wanted_models) for sc, _ in bases]
    per_combo = sum(len(presets) * len(cs) * sum(len(ms[b]) for b in backends)
                    for cs, ms in zip(per_scenario, models_of, strict=True))  # fmt: skip
    total = combination_count(axes) * per_combo * members
    if total > MAX_RUNS:
        raise ScenarioError(
            file, "axis", f"a sweep of at most {MAX_RUNS:,} runs (split it into several sweep "
            "files, or sweep fewer values)", f"{total:,} runs",
        )  # fmt: skip
    if total > 500:  # validating takes a few ms a variant: say why nothing runs yet
        note(f"sweep {name}: validating {total:,} runs before the first starts")
    combos = combinations(axes)

    fixed_values = {k: v for k, (_, v) in fixed.items()}
    tasks: list[RunTask] = []
    scenarios: dict[str, str] = {}
    for (base_sc, base), ctrls in zip(bases, per_scenario, strict=True):
        if base_sc.name in scenarios:
            raise ScenarioError(file, "scenario", "scenarios with different names", base_sc.name)
        scenarios[base_sc.name] = base_sc.file
        models = _contact_models(file, base_sc, backends, wanted_models)
        check_names(file, base_sc, backends, models, ctrls, presets, members)
        for key, (paths, v) in fixed.items():  # the fixed overrides, one by one
            where = f"set.{key}"
            existed = _apply(file, key, where, base, paths, v, base_sc)
            try:
                _check_variant(copy.deepcopy(base), base_sc.file, models, ctrls, preset)
            except ScenarioError as exc:
                raise _explain(exc, file, where, where, key, v, paths, existed, base_sc) from exc
        # Each axis and value on its own first, so that an error names exactly one of them.
        for ax in axes:
            for v in ax.values:
                doc = copy.deepcopy(base)
                existed = _apply(file, ax.key, f"axis[{ax.index}].key", doc, ax.paths, v, base_sc)
                try:
                    _check_variant(doc, base_sc.file, models, ctrls, preset)
                except ScenarioError as exc:
                    raise _explain(
                        exc,
                        file,
                        f"axis[{ax.index}].key",
                        ax.where,
                        ax.key,
                        v,
                        ax.paths,
                        existed,
                        base_sc,
                    ) from exc
        # Then every combination, and one start-pose check per distinct start.
        starts: set[str] = set()
        for combo in combos:
            doc = copy.deepcopy(base)
            for ax in axes:
                for p in ax.paths:
                    set_path(doc, p, combo[ax.key])
            try:
                sc = _check_variant(doc, base_sc.file, models, ctrls, preset)
            except ScenarioError as exc:
                raise ScenarioError(
                    file,
                    "axis",
                    f"a combination of values scenario '{base_sc.name}' accepts ({_inner(exc)})",
                    combo,
                ) from exc
            start_key = sha([doc.get("robot"), doc.get("start"), doc.get("trajectory")])
            if start_key not in starts:
                starts.add(start_key)
                for b in backends:  # the start pose in each engine's world
                    _preflight(file, sc, b, models[b][0], combo)
            digest = sha(doc)
            # each member's set-up (a tolerance ensemble: its draws are data in its document)
            ks = list(range(members)) if members > 1 else [None]
            set_up = {k: (sc, doc, digest) for k in ks}
            if spread == "tolerances":
                for k in ks:
                    msc = member_scenario(sc, k)
                    mdoc = plain(dict(msc.raw))
                    set_up[k] = (msc, mdoc, sha(mdoc))
            for pr in presets:
                if pr is not preset:
                    _check_variant(doc, base_sc.file, {}, ctrls, pr)
                variant = fixed_values | combo
                for b in backends:
                    for m in models[b]:
                        for c in ctrls:
                            for k in ks:
                                ksc, kdoc, kdigest = set_up[k]
                                spec = RunSpec(ksc, c, b, m, pr, k, variant)
                                tasks.append(RunTask(spec.run_id, base_sc.name, combo, b, m, c, pr,
                                                     kdoc, base_sc.file, kdigest, k, identity(spec),
                                                     variant))  # fmt: skip
    ids = [t.run_id for t in tasks]
    if len(set(ids)) != len(ids):  # pragma: no cover - distinct values make distinct ids
        raise ScenarioError(file, "axis", "combinations that differ")
    return Sweep(
        file, name, description, text, data, scenarios, tuple(backends), tuple(controllers),
        tuple(presets), axes, fixed_values, tuple(metrics), wall_fig, tuple(tasks), spread,
    )  # fmt: skip


def check_names(
    file: str,
    sc: Scenario,
    backends,
    models: dict,
    controllers,
    presets: Sequence[str | None] = (None,),
    members: int = 1,
) -> None:
    """The sweep's run ids of scenario ``sc`` fit in a file name (gufic_bench.run.spec.run_id:
    under each preset, with the last member's suffix, and a variant's 12 hex digits, which
    every variant has the length of)."""
    from gufic_bench.store.outdir import MAX_RUN_ID

    k = members - 1 if members > 1 else None
    for b in backends:
        for m in models[b]:
            for c in controllers:
                for pr in presets:
                    rid = run_id(sc.name, c, b, m, pr, k, {})
                    if len(rid.encode()) > MAX_RUN_ID:
                        raise ScenarioError(file, "scenario", f"names that make run ids of at "
                                            f"most {MAX_RUN_ID} bytes (they name files)",
                                            rid[:60] + "...")  # fmt: skip


def _preflight(file: str, sc: Scenario, backend: str, model: str, combo: dict) -> None:
    """The start pose is reachable and not inside a surface, in ``backend``'s world."""
    from gufic_bench.run.runner import preflight
    from gufic_bench.run.spec import RunSpec

    try:
        preflight(RunSpec(sc, next(iter(sc.controllers)), backend, model))
    except BenchError as exc:
        raise BenchError(f"{file}: axis values {combo}: {exc}") from exc
