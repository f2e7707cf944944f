"""The testing kit: the contract every plug-in keeps, parametrised over whatever is registered,
runnable from an installed gufic_bench in a plug-in author's own repository (docs/plugins.md,
"The testing kit")::

    pip install "gufic_bench[testing]"          # pytest; the engines' extras for their rows
    python -m pytest --pyargs gufic_bench.testing
    GUFIC_BENCH_TEST_ONLY=my-plugin-dist python -m pytest --pyargs gufic_bench.testing

:mod:`gufic_bench.testing.contracts` holds the checks as plain functions (``check_controller``,
``check_surface_kind``, ...) for a test file of one's own; :mod:`gufic_bench.testing.test_contracts`
runs them over every registered entry, or over the entries of the distributions named in
``GUFIC_BENCH_TEST_ONLY`` (a comma list of distribution names; a name with no entries fails, so
a typo is not a green run).
"""

from __future__ import annotations

import os
import re
from importlib.metadata import EntryPoint

from gufic_bench.base.registry import Registry

#: The environment variable that restricts the kit to some distributions' entries.
ONLY = "GUFIC_BENCH_TEST_ONLY"


def _normal(name: str) -> str:
    return re.sub(r"[-_.]+", "-", name).lower()


def _dist(ep: EntryPoint) -> str:
    dist = getattr(ep, "dist", None)
    return _normal(dist.metadata["Name"]) if dist is not None else ""


def wanted_distributions() -> list[str] | None:
    """The distributions ``GUFIC_BENCH_TEST_ONLY`` names (normalised), or None: all."""
    text = os.environ.get(ONLY, "").strip()
    return [_normal(x) for x in text.split(",") if x.strip()] or None


def entries(registry: Registry) -> list[str]:
    """The names of ``registry`` the kit tests: every registered one, or those of the wanted
    distributions."""
    wanted = wanted_distributions()
    eps = registry.entries()
    return [n for n, ep in eps.items() if wanted is None or _dist(ep) in wanted]


def distributions_seen(registries: list[Registry]) -> set[str]:
    """The (normalised) distributions that declare an entry in any of ``registries``."""
    return {_dist(ep) for r in registries for ep in r.entries().values()}
