"""gufic_bench imported straight from a source checkout (the repository's root on ``sys.path``:
``python`` started in the clone, or pytest's rootdir insertion when a clone's tests are collected
beside an installed wheel) finds its engine adapters and package data where the repository keeps
them: the folders pyproject.toml's ``package-dir`` maps into the package at install time
(backends/, scenarios/, robots/, results/) are mapped the same way here. An install (a wheel, or
an editable install with its own finder, which comes first) is left alone."""

from __future__ import annotations

import importlib.abc
import importlib.machinery
import importlib.util
import sys
from pathlib import Path

#: Subpackage -> repository folder, as pyproject.toml's [tool.setuptools] package-dir.
MAPPED = {
    "gufic_bench.backends": "backends",
    "gufic_bench.scenarios": "scenarios",
    "gufic_bench.robots": "robots",
    "gufic_bench.reference_results": "results",
}


class CheckoutFinder(importlib.abc.MetaPathFinder):
    """Finds the mapped subpackages in the checkout ``root``."""

    def __init__(self, root: Path) -> None:
        self.root = root

    def find_spec(self, fullname, path=None, target=None) -> importlib.machinery.ModuleSpec | None:
        folder = MAPPED.get(fullname)
        if folder is None:
            return None
        init = self.root / folder / "__init__.py"
        if not init.is_file():
            return None
        return importlib.util.spec_from_file_location(
            fullname, init, submodule_search_locations=[str(self.root / folder)]
        )


def install() -> None:
    """Map the checkout's folders if gufic_bench runs from a checkout (a pyproject.toml and a
    backends/ folder beside the package), once; a finder placed earlier (an install) wins."""
    root = Path(__file__).resolve().parents[1]
    if not ((root / "pyproject.toml").is_file() and (root / "backends" / "__init__.py").is_file()):
        return
    if not any(isinstance(f, CheckoutFinder) for f in sys.meta_path):
        sys.meta_path.append(CheckoutFinder(root))
