"""The public module names of 0.2.0 that moved into subpackages (gufic_bench/_moved.py) keep
working: the objects of the new module, under the old name, with one warning naming the new one."""

from __future__ import annotations

import importlib
import subprocess
import sys

import pytest

from gufic_bench._moved import MOVED


@pytest.mark.parametrize("old", sorted(MOVED))
def test_an_old_name_gives_the_new_modules_objects_and_names_it(old):
    code = (
        "import importlib, warnings, sys\n"
        "warnings.simplefilter('always')\n"
        f"old = importlib.import_module({old!r})\n"
        f"new = importlib.import_module({MOVED[old]!r})\n"
        "names = [n for n in vars(new) if not n.startswith('_')]\n"
        "with warnings.catch_warnings(record=True) as w:\n"
        "    warnings.simplefilter('always')\n"
        "    assert all(getattr(old, n) is getattr(new, n) for n in names)\n"
        f"    assert any({MOVED[old]!r} in str(x.message) for x in w), [str(x.message) for x in w]\n"
    )
    subprocess.run([sys.executable, "-c", code], check=True)


def test_from_import_of_an_old_name_works():
    from gufic_bench.controllers.compiled import CompiledController

    new = importlib.import_module("gufic_bench.controllers.compiled")
    assert CompiledController is new.CompiledController


def test_every_new_module_exists():
    for new in MOVED.values():
        importlib.import_module(new)
