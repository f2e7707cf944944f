"""Plug-in registries: engines, controllers, surface kinds, trajectory kinds and metrics.

Each registry is an entry-point group. The benchmark registers its own entries in its
``pyproject.toml``; a third-party package registers more in its own, the same way, and the
benchmark finds them without any change to its code::

    [project.entry-points."gufic_bench.controllers"]
    my_controller = "my_package.my_module:MyController"

Entries are loaded on first use only (an engine's Python package is imported only when that
engine is asked for). The installed entry points are read once per state of ``sys.path``: a
package installed (or a distribution directory put on ``sys.path``) during a session changes
a ``sys.path`` entry or its directory's modification time, and is seen at the next lookup.
(Reading them costs ~6 ms, and a run looks metrics up some thirty times.)
"""

from __future__ import annotations

import os
import sys
from dataclasses import dataclass
from importlib.metadata import EntryPoint, entry_points
from typing import Any

from gufic_bench.base.errors import DuplicateEntry, EntryUnavailable, UnknownEntry
from gufic_bench.base.schema import words


@dataclass(frozen=True)
class Registry:
    """One entry-point group. ``what`` names an entry in messages ("backend", "controller")."""

    group: str
    what: str
    #: Hints for a missing Python package, by entry name (how to install what it needs).
    install_hints: tuple[tuple[str, str], ...] = ()

    def entries(self) -> dict[str, EntryPoint]:
        """Registered names -> entry points, in name order (nothing is imported)."""
        return _installed(self.group)

    def names(self) -> list[str]:
        return list(self.entries())

    def __contains__(self, name: object) -> bool:
        return isinstance(name, str) and name in self.entries()

    def table_names(self, r) -> list[str]:
        """The keys of the TOML table that reader ``r`` (:class:`gufic_bench.base.schema.Reader`)
        reads, one sub-table per registered entry (``[controllers.<name>]``); a key that names
        no registered entry is refused naming the file and the key."""
        registered = self.names()
        for name in r.data:
            if name not in registered:
                raise r.fail(
                    name,
                    f"a table of a registered {self.what} ({words(registered)}; is the package that "
                    f"provides '{name}' installed?)",
                    None,
                )
        return list(r.data)

    def load(self, name: str) -> Any:
        """The object registered as ``name``; a :class:`BenchError` that says what to do when
        the name is unknown or its code cannot be imported."""
        eps = self.entries()
        if name not in eps:
            known = ", ".join(eps) or "none (is gufic_bench installed? pip install gufic_bench)"
            raise UnknownEntry(f"unknown {self.what} '{name}'; registered {self.what}s: {known}")
        ep = eps[name]
        try:
            return ep.load()
        except ModuleNotFoundError as exc:
            hint = dict(self.install_hints).get(
                name, f"install the package that provides '{exc.name}'"
            )
            raise EntryUnavailable(
                f"{self.what} '{name}' needs the Python package '{exc.name}', which is not "
                f"installed: {hint}"
            ) from exc
        except Exception as exc:  # the plug-in's own code fails on import: its author's bug
            raise EntryUnavailable(
                f"{self.what} '{name}' ({ep.value}, from {distribution(ep)}) cannot be "
                f"imported: {type(exc).__name__}: {one_line(exc)}"
            ) from exc

    def install_hint(self, name: str) -> str:
        """How to install what entry ``name`` needs (empty: nothing known)."""
        return dict(self.install_hints).get(name, "")


_cache: dict[str, tuple[tuple, dict[str, EntryPoint]]] = {}


def _path_state() -> tuple:
    """``sys.path`` with each entry's modification time (None: not a directory), and the
    function that reads the entry points (tests replace it)."""
    out: list = [id(entry_points)]
    for p in sys.path:
        try:
            out.append((p, os.stat(p or ".").st_mtime_ns))
        except OSError:
            out.append((p, None))
    return tuple(out)


def _installed(group: str) -> dict[str, EntryPoint]:
    """The installed entry points of ``group`` by name, in name order; read again whenever
    :func:`_path_state` changed."""
    key = _path_state()
    hit = _cache.get(group)
    if hit is None or hit[0] != key:
        eps: dict[str, EntryPoint] = {}
        for ep in entry_points(group=group):
            other = eps.get(ep.name)
            if other is not None and other.value != ep.value:
                raise DuplicateEntry(
                    f"{group}: '{ep.name}' is registered by two distributions, "
                    f"{distribution(other)} ({other.value}) and {distribution(ep)} ({ep.value}); "
                    "a plug-in cannot replace another's entry: rename it, or uninstall one"
                )
            eps[ep.name] = ep
        hit = _cache[group] = (key, dict(sorted(eps.items())))
    return dict(hit[1])


def distribution(ep: EntryPoint) -> str:
    """The name of the distribution that registers ``ep`` ('an unknown distribution' if none)."""
    dist = getattr(ep, "dist", None)
    return f"'{dist.name}'" if dist is not None else "an unknown distribution"


def one_line(exc: BaseException) -> str:
    """An exception's message on one line (at most 300 characters)."""
    text = " ".join(str(exc).split())
    return text if len(text) <= 300 else text[:297] + "..."


BACKENDS = Registry(
    "gufic_bench.backends",
    "backend",
    (
        ("mujoco", "pip install mujoco"),
        ("pybullet", "pip install 'gufic_bench[pybullet]'  (pybullet and pin)"),
        ("drake", "pip install 'gufic_bench[drake]'"),
    ),
)
CONTROLLERS = Registry("gufic_bench.controllers", "controller")
SURFACES = Registry("gufic_bench.surfaces", "surface kind")
TRAJECTORIES = Registry("gufic_bench.trajectories", "trajectory kind")
METRICS = Registry("gufic_bench.metrics", "metric")
