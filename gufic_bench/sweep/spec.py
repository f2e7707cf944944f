"""The sweep file's schema: its axes, its ``[set]`` table, and what a run of it is.

A sweep file (TOML) names one or more scenarios, the backends, contact models and controllers,
and one or more ``[[axis]]`` tables, each a dotted key path into the scenario document
(:mod:`.docpath`) with a list of values; an optional ``[set]`` table fixes keys for every run.
The runs are the product of the axes (axes with the same ``zip`` value, ``true`` or a group
name, vary together instead) x scenarios x backends x contact models x controllers
(:mod:`.variants` builds and checks them).
"""

from __future__ import annotations

import itertools
import json
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

from gufic_bench.base.errors import ScenarioError
from gufic_bench.base.schema import Reader, words
from gufic_bench.sweep import docpath

#: Keys of a sweep file and of its ``[[axis]]`` tables.
SWEEP_KEYS = (
    "name", "description", "scenario", "backends", "contact_models", "controllers", "preset",
    "metrics", "wall_time_figure", "set", "axis", "ensemble", "spread",
)  # fmt: skip
AXIS_KEYS = ("key", "values", "zip")


@dataclass(frozen=True)
class Axis:
    """One ``[[axis]]``: the key as written, the document paths it sets, the values."""

    index: int
    key: str
    paths: tuple[docpath.Path, ...]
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
    preset: str | None
    doc: dict[str, Any] = field(repr=False)
    file: str = ""
    scenario_sha256: str = ""
    #: The ensemble member this run is (gufic_bench/run/ensemble.py); None: the variant's own start.
    member: int | None = None
    #: What produces the run (gufic_bench/run/identity.py): a stored run is reused while it is equal.
    identity: dict[str, str] = field(default_factory=dict, repr=False)
    #: The key paths the sweep sets and their values, its axes' and its ``[set]`` table's: the
    #: RunSpec's variant, which names the run in its id (gufic_bench.run.spec.run_id).
    variant: dict[str, Any] | None = None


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
    #: The presets every run is made under (None: each controller's default).
    presets: tuple[str | None, ...]
    axes: tuple[Axis, ...]
    fixed: dict[str, Any]
    metrics: tuple[str, ...]
    wall_time_figure: bool
    tasks: tuple[RunTask, ...]
    #: What an ensemble's members differ by (gufic_bench/config/tolerances.py, SPREADS).
    spread: str = "numerical"

    @property
    def members(self) -> int:
        """Runs per variant: the ensemble's size (1: no ensemble)."""
        return max((t.member + 1 for t in self.tasks if t.member is not None), default=1)


def _option_owners(controllers: Sequence[str]):
    """name -> the controllers of the sweep that have an option of that name."""
    from gufic_bench.controllers import controller_class

    def owners(option: str) -> list[str]:
        return [c for c in controllers if option in controller_class(c).option_names()]

    return owners


def _paths(file: str, where: str, key: str, controllers: Sequence[str]) -> tuple[docpath.Path, ...]:
    try:
        return docpath.expand(key, _option_owners(controllers))
    except ValueError:
        raise ScenarioError(
            file, where, "a dotted key path such as 'dt' or 'surface.center[2]'", key
        ) from None
    except LookupError:
        raise ScenarioError(
            file, where, f"an option of one of the sweep's controllers ({words(controllers)})", key
        ) from None


def axes_of(file: str, raw: Any, controllers: Sequence[str]) -> tuple[Axis, ...]:
    if raw is None:
        raise ScenarioError(file, "axis", "at least one [[axis]] table (key, values)")
    if not isinstance(raw, list) or not raw or not all(isinstance(a, dict) for a in raw):
        raise ScenarioError(file, "axis", "one or more [[axis]] tables (key, values)", raw)
    axes: list[Axis] = []
    for i, a in enumerate(raw):
        r = Reader(file, a, f"axis[{i}]")
        r.done(AXIS_KEYS)
        key = r.string("key")
        if not key:
            raise r.fail("key", "a dotted key path into the scenario", key)
        paths = _paths(file, r.key("key"), key, controllers)
        values = r.get("values")
        if not isinstance(values, list) or not values:
            raise r.fail("values", "a non-empty list of values", values)
        texts = [json.dumps(v, sort_keys=True, default=str) for v in values]
        if len(set(texts)) != len(texts):
            raise r.fail("values", "values without repetition", values)
        z = r.get("zip", False)
        if not isinstance(z, bool | str):
            raise r.fail("zip", "true, false or a group name", z)
        group = "" if z is True else (z or None)
        if any(set(b.paths) & set(paths) for b in axes):
            raise r.fail("key", "a key no other axis sweeps", key)
        axes.append(Axis(i, key, paths, tuple(values), group))
    groups: dict[str, list[Axis]] = {}
    for ax in axes:
        if ax.zip is not None:
            groups.setdefault(ax.zip, []).append(ax)
    for name, members in groups.items():
        n = len(members[0].values)
        for ax in members[1:]:
            if len(ax.values) != n:
                raise ScenarioError(
                    file,
                    f"axis[{ax.index}].values",
                    f"as many values as axis[{members[0].index}] of zip group '{name}' ({n})",
                    len(ax.values),
                )
    return tuple(axes)


def fixed_of(
    file: str, raw: Any, controllers: Sequence[str]
) -> dict[str, tuple[tuple[docpath.Path, ...], Any]]:
    """``[set]``: overrides applied to every variant (key -> (paths, value); nested tables are
    flattened, so ``start.seed = 3`` and ``"start.seed" = 3`` are the same)."""
    if not isinstance(raw, dict):
        raise ScenarioError(file, "set", "a table of key paths and values", raw)
    flat: dict[str, Any] = {}

    def walk(prefix: str, node: dict) -> None:
        for k, v in node.items():
            key = f"{prefix}.{k}" if prefix else k
            if isinstance(v, dict):
                walk(key, v)
            else:
                flat[key] = v

    walk("", raw)
    return {key: (_paths(file, f"set.{key}", key, controllers), v) for key, v in flat.items()}


#: The most runs one sweep file may ask for: every run is validated and listed before the
#: first starts (about 10 kB each), so a larger study is several sweep files.
MAX_RUNS = 10_000


def combination_count(axes: Sequence[Axis]) -> int:
    """How many variants :func:`combinations` makes, without making them."""
    seen: set[str] = set()
    n = 1
    for ax in axes:
        if ax.zip is None:
            n *= len(ax.values)
        elif ax.zip not in seen:
            seen.add(ax.zip)
            n *= len(ax.values)
    return n


def combinations(axes: Sequence[Axis]) -> list[dict[str, Any]]:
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
