"""Surface kinds (a registry: entry-point group ``gufic_bench.surfaces``) and the reader of a
scene's ``[surface]`` / ``[[surface]]`` tables."""

from __future__ import annotations

from typing import Any

from gufic_bench.base.registry import SURFACES
from gufic_bench.base.schema import Reader, words
from gufic_bench.surfaces.base import Surface, read_pose, unique_names

__all__ = ["Surface", "read_surfaces"]


def read_surfaces(file: str, raw: Any) -> tuple[Surface, ...]:
    """``[surface]`` (one table) or ``[[surface]]`` (a list of tables): each has ``kind``, a pose
    and its kind's size keys, and optionally a ``name`` (default ``surface``, then ``surface1``,
    ``surface2``, ... for a list)."""
    tables = raw if isinstance(raw, list) else [raw]
    single = not isinstance(raw, list)
    if not tables:
        raise Reader(file, {}, "surface").fail("kind", "at least one [[surface]] table", raw)
    out: list[Surface] = []
    kinds = SURFACES.names()
    for i, t in enumerate(tables):
        r = Reader(file, t, "surface" if single else f"surface[{i}]")
        kind = r.string("kind")
        if kind not in kinds:
            raise r.fail("kind", f"one of {words(kinds)} (registered surface kinds)", kind)
        cls: type[Surface] = SURFACES.load(kind)
        name = r.string("name", "surface" if i == 0 else f"surface{i}")
        center, R = read_pose(r)
        surface = cls.read(r, name, center, R)
        r.done()
        out.append(surface)
    unique_names(file, out)
    return tuple(out)
