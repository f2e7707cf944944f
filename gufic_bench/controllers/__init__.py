"""Controllers: GUFIC and its baseline GIC. Both are engine-free."""

from __future__ import annotations

from gufic_bench.controllers.base import Controller
from gufic_bench.controllers.gic import GIC
from gufic_bench.controllers.gufic import GUFIC
from gufic_bench.controllers.options import PRESETS, GUFICOptions
from gufic_bench.errors import BenchError
from gufic_bench.scenario import Scenario

CONTROLLERS = ("gufic", "gic")


def make_controller(name: str, scenario: Scenario, preset: str = "published") -> Controller:
    """Build controller ``name`` ("gufic" or "gic") for ``scenario`` with the options ``preset``."""
    if preset not in PRESETS:
        raise BenchError(f"unknown preset '{preset}': expected one of {', '.join(PRESETS)}")
    if name == "gufic":
        return GUFIC(scenario, PRESETS[preset])
    if name == "gic":
        return GIC(scenario)
    raise BenchError(f"unknown controller '{name}': expected one of {', '.join(CONTROLLERS)}")


__all__ = [
    "CONTROLLERS",
    "GIC",
    "GUFIC",
    "PRESETS",
    "Controller",
    "GUFICOptions",
    "make_controller",
]
