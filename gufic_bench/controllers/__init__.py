"""Controllers: plug-ins registered under the entry-point group ``gufic_bench.controllers``
(GUFIC, its baseline GIC and its predecessor UFIC ship with the benchmark). All are engine-free."""

from __future__ import annotations

from gufic_bench.base.errors import BenchError
from gufic_bench.base.registry import CONTROLLERS
from gufic_bench.base.schema import words
from gufic_bench.controllers.base import Channel, Controller, joint_torque

__all__ = [
    "Channel",
    "Controller",
    "checked_controller_class",
    "controller_class",
    "default_preset",
    "is_default_preset",
    "joint_torque",
    "make_controller",
]


def controller_class(name: str) -> type[Controller]:
    """The class registered as ``name`` (a BenchError naming the registered ones otherwise)."""
    return CONTROLLERS.load(name)


def checked_controller_class(name: str, preset: str | None) -> type[Controller]:
    """:func:`controller_class`, refused when ``preset`` (None: the default) is not one of its
    presets."""
    cls = controller_class(name)
    if preset is not None and preset not in cls.presets:
        raise BenchError(
            f"controller '{name}' has no preset '{preset}' (its presets: {words(cls.presets)})"
        )
    return cls


def make_controller(name: str, scenario, preset: str | None = None) -> Controller:
    """Controller ``name`` for ``scenario`` (its task, its ``[controllers.<name>]`` table, dt)
    with ``preset`` (None: the controller's default)."""
    cls = checked_controller_class(name, preset)
    return cls(scenario.task, scenario.controller_config(name), scenario.dt, preset)


#: The preset assumed for a controller that cannot be loaded (the built-ins' first preset).
FALLBACK_PRESET = "published"


def default_preset(name: str) -> str:
    """Controller ``name``'s default preset, its first; ``published`` if it cannot be loaded
    (a result directory read where its plug-in is not installed)."""
    try:
        return controller_class(name).presets[0]
    except (BenchError, ImportError, AttributeError, IndexError):
        return FALLBACK_PRESET


def is_default_preset(name: str, preset) -> bool:
    """Whether ``preset`` (None or NaN: not given) is controller ``name``'s default: run ids,
    thresholds and tables name only presets that are not."""
    if preset is None or (isinstance(preset, float) and preset != preset) or preset == "":
        return True
    return preset == default_preset(name)
