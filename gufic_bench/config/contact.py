"""Contact models: named per engine in one library file, chosen and adjusted by scenarios.

The library (``scenarios/contact_models.toml``) holds, per engine, the named models and the
engine's default::

    [mujoco]
    default = "published"
    [mujoco.models.published]
    solver = "newton"
    ...

A scenario's optional ``[contact.<engine>]`` table may name another default and may override
single keys of a library model, or define a new model, under ``[contact.<engine>.models.<name>]``
(its keys are laid over the library's model of the same name, if there is one). Each engine's
adapter validates the merged parameters of the model it builds; errors name the file the bad
key came from.

Two keys of a model belong to the core, not to the engine: ``physical`` names the physical
contact specification (a ``[physical.<name>]`` table of the library: normal stiffness at the
tool, damping ratio, friction) that the model's numbers were fitted to
(``python -m gufic_bench contact-fit``), and ``nonphysical`` declares which contact-audit
criteria the model breaks on purpose, each with its reason (``nonphysical.signorini = "..."``):
such a breach is reported but does not make a run suspect (gufic_bench/run/plausibility.py).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from types import MappingProxyType
from typing import Any

from gufic_bench.base.errors import ScenarioError
from gufic_bench.base.notes import note
from gufic_bench.base.paths import CONTACT_LIBRARY
from gufic_bench.base.schema import SAFE_NAME, SAFE_NAME_TEXT, Reader, read_toml, words

#: The contact-audit criteria a model may declare it breaks on purpose (``nonphysical``):
#: Coulomb's cone, Signorini's conditions (force at a distance, penetration), maximum
#: dissipation (gufic_bench/metrics/audit.py).
CRITERIA = ("cone", "signorini", "dissipation")
#: Keys of a model that the core reads (the engine's adapter never sees them).
CORE_KEYS = ("physical", "nonphysical")


@dataclass(frozen=True)
class PhysicalContact:
    """A physical contact, written once and translated into each engine's parameters by a fit
    that checks itself (backends/contact_fit.py): the normal stiffness at the tool (N/m, both
    pads together), the damping ratio of that spring with the robot's effective mass at the
    tool, and the Coulomb friction coefficient."""

    name: str
    stiffness: float
    damping_ratio: float
    friction: float
    description: str


@dataclass(frozen=True)
class ContactModels:
    """One engine's contact models (name -> parameters) and the default's name. ``sources``
    says, per model, which file and key path its parameters are validated under."""

    default: str
    models: Mapping[str, Mapping[str, Any]]
    sources: Mapping[str, tuple[str, str]]

    def reader(self, name: str) -> Reader:
        """A reader over model ``name``'s engine parameters, naming its file and key path (the
        core's keys, :data:`CORE_KEYS`, count as read)."""
        file, path = self.sources[name]
        r = Reader(file, self.models[name], path)
        r.used.update(CORE_KEYS)
        return r

    def declared(self, name: str) -> dict[str, str]:
        """The criteria model ``name`` breaks on purpose, criterion -> reason."""
        file, path = self.sources[name]
        r = Reader(file, self.models[name], path).table("nonphysical", {})
        out = {k: r.string(k) for k in list(r.data)}
        for k in out:
            if k not in CRITERIA:
                raise r.fail(k, f"a contact-audit criterion ({words(CRITERIA)})", k)
        return out

    def physical(self, name: str) -> str | None:
        """The physical specification model ``name`` was fitted to, if any."""
        file, path = self.sources[name]
        r = Reader(file, self.models[name], path)
        return r.string("physical") if r.has("physical") else None


def _model_name(r: Reader, name: str) -> None:
    """Contact-model names become part of file names: letters, digits, '_', '.', '-'; "default"
    and "all" are words of a selection (each scenario's default, every model)."""
    if not SAFE_NAME.fullmatch(name):
        raise r.fail(name, f"a model name: {SAFE_NAME_TEXT}", None)
    if name in (ALL, DEFAULT):
        hint = (
            f" (MuJoCo's own defaults are the model '{RENAMED[name]}')" if name in RENAMED else ""
        )
        raise r.fail(name, f"a model name other than 'default' and 'all'{hint}", None)


@lru_cache(maxsize=8)
def _library(path: str, mtime: float) -> dict[str, Any]:
    del mtime  # part of the cache key only: an edited library is read again
    return read_toml(path, "contact-model library")


def load_library(path: Path = CONTACT_LIBRARY) -> dict[str, ContactModels]:
    """Engine -> its library models. Errors name the library file and the key."""
    file = str(path)
    if not path.is_file():
        raise ScenarioError(file, "<file>", "the contact-model library file")
    top = Reader(file, _library(file, path.stat().st_mtime))
    out = {}
    for engine in list(top.data):
        if engine == PHYSICAL:
            continue
        e = top.table(engine)
        models_r = e.table("models")
        for n in list(models_r.data):
            _model_name(models_r, n)
        models = {n: MappingProxyType(dict(models_r.table(n).data)) for n in list(models_r.data)}
        if not models:
            raise models_r.fail("models", "at least one contact model", {})
        default = e.string("default", choices=tuple(models))
        e.done()
        sources = {n: (file, f"{engine}.models.{n}") for n in models}
        out[engine] = ContactModels(default, MappingProxyType(models), MappingProxyType(sources))
    return out


#: The library's table of physical contact specifications.
PHYSICAL = "physical"


def load_physical(path: Path = CONTACT_LIBRARY) -> dict[str, PhysicalContact]:
    """The library's physical contact specifications, ``[physical.<name>]``."""
    file = str(path)
    top = Reader(file, _library(file, path.stat().st_mtime))
    specs = top.table(PHYSICAL, {})
    out = {}
    for name in list(specs.data):
        r = specs.table(name)
        out[name] = PhysicalContact(
            name, r.number("stiffness", positive=True), r.number("damping_ratio", nonneg=True),
            r.number("friction", nonneg=True), r.string("description", ""),
        )  # fmt: skip
        r.done()
    return out


def merge_contact(
    file: str, table: Reader, library: Mapping[str, ContactModels]
) -> dict[str, ContactModels]:
    """A scenario's ``[contact]`` table (``table``) laid over the library: per engine, the
    library's models with the scenario's overrides and additions, and the default the scenario
    names (else the library's)."""
    out = dict(library)
    from gufic_bench.base.registry import BACKENDS

    engines = sorted(set(library) | set(BACKENDS.names()))
    for engine in list(table.data):
        if engine not in engines:
            raise table.fail(engine, f"a table of an engine ({words(engines)})", None)
        e = table.table(engine)
        base = library.get(engine)
        models = dict(base.models) if base else {}
        sources = dict(base.sources) if base else {}
        own = e.table("models", {})
        for name in list(own.data):
            t = own.table(name)
            if engine == RENAMED_ENGINE and name in RENAMED and RENAMED[name] not in own.data:
                name = _renamed(file, t.path, name)
            else:
                _model_name(own, name)
            models[name] = MappingProxyType({**models.get(name, {}), **t.data})
            sources[name] = (file, t.path)
        if not models:
            raise e.fail(
                "models", f"a contact model for engine '{engine}' (none in the library)", {}
            )
        named = e.data.get("default")
        if engine == RENAMED_ENGINE and isinstance(named, str) and named in RENAMED:
            named = _renamed(file, e.key("default"), named)
        default = (
            _choice(e, named, models)
            if named is not None
            else (base.default if base else next(iter(models)))
        )
        e.used.add("default")
        e.done()
        out[engine] = ContactModels(default, MappingProxyType(models), MappingProxyType(sources))
    return out


#: Words of a contact-model selection that are not model names.
ALL, DEFAULT = "all", "default"
#: The MuJoCo model of MuJoCo's own defaults was called "default" before "default" came to mean
#: each scenario's default model everywhere; it is "stock" now. Files written before read the
#: old name as the new one, with a notice.
RENAMED = {"default": "stock"}
#: The engine whose model was renamed.
RENAMED_ENGINE = "mujoco"


def _renamed(file: str, key: str, old: str) -> str:
    """The new name of a renamed MuJoCo model, said once per file and key."""
    new = RENAMED[old]
    note(f"{file}: key '{key}': the MuJoCo model '{old}' is now called '{new}'; read as '{new}'")
    return new


def _choice(e: Reader, named: object, models: dict) -> str:
    """The ``default`` key of an engine table: one of its models."""
    if not isinstance(named, str) or named not in models:
        raise e.fail("default", f"one of {words(models)}", named)
    return named


def select(scene, backends, wanted) -> dict[str, list[str]]:
    """Backend -> the models of ``scene`` a selection asks for: ``wanted`` holds model names,
    ``"default"`` (each engine's default model for this scene) and ``"all"`` (every model). A
    backend takes the names it defines; a name no backend defines is an error (a BenchError
    whose text the caller prefixes with the file or option it came from)."""
    from gufic_bench.base.errors import BenchError

    out: dict[str, list[str]] = {}
    used: set[str] = set()
    for b in backends:
        spec = scene.contact_models(b)
        names: list[str] = []
        for w in wanted:
            if w == ALL:
                names += list(spec.models)
            elif w == DEFAULT:
                names.append(spec.default)
            elif w in spec.models:
                names.append(w)
            else:
                continue
            used.add(w)
        if not names:
            raise BenchError(
                f"no contact model of {words(wanted)} for {b} in scenario '{scene.name}' "
                f"(it has {', '.join(spec.models)}; or 'default', 'all')"
            )
        out[b] = list(dict.fromkeys(names))
    for w in wanted:
        if w not in used:
            hint = (
                f" (the MuJoCo model once named '{w}' is now '{RENAMED[w]}')"
                if w in RENAMED
                else ""
            )
            raise BenchError(
                f"'{w}' is a contact model no engine of scenario '{scene.name}' has{hint}; "
                "expected model names, 'default' or 'all'"
            )
    return out
