"""The public module names that moved when the package was laid out in layers (docs/design.md,
Layout) keep working: ``import gufic_bench.se3`` or ``from gufic_bench.compiled import
CompiledController`` gives the objects of the module's new home and warns once, naming it.

Each old name is an entry of ``sys.modules`` whose attributes are those of the new module (read
when first used, so importing gufic_bench stays cheap); it is not a second copy of the module."""

from __future__ import annotations

import importlib
import sys
import types
import warnings

#: Old public module -> its module now (the names docs/plugins.md documented before the move).
MOVED = {
    "gufic_bench.backend": "gufic_bench.seam.backend",
    "gufic_bench.snapshot": "gufic_bench.seam.snapshot",
    "gufic_bench.runlog": "gufic_bench.seam.runlog",
    "gufic_bench.compiled": "gufic_bench.controllers.compiled",
    "gufic_bench.errors": "gufic_bench.base.errors",
    "gufic_bench.schema": "gufic_bench.base.schema",
    "gufic_bench.registry": "gufic_bench.base.registry",
    "gufic_bench.jit": "gufic_bench.maths.jit",
    "gufic_bench.se3": "gufic_bench.maths.se3",
    "gufic_bench.lie": "gufic_bench.maths.lie",
    "gufic_bench.linalg": "gufic_bench.maths.linalg",
    "gufic_bench.fields": "gufic_bench.maths.fields",
    "gufic_bench.filters": "gufic_bench.maths.filters",
    "gufic_bench.tanks": "gufic_bench.maths.tanks",
    "gufic_bench.passivity": "gufic_bench.maths.passivity",
    "gufic_bench.scenario": "gufic_bench.config.scenario",
    "gufic_bench.task": "gufic_bench.config.task",
    "gufic_bench.scene": "gufic_bench.config.scene",
    "gufic_bench.backends.mujoco_backend": "gufic_bench.backends.mujoco.backend",
    "gufic_bench.backends.pybullet_backend": "gufic_bench.backends.pybullet.backend",
    "gufic_bench.backends.drake_backend": "gufic_bench.backends.drake.backend",
}


class MovedModule(types.ModuleType):
    """Stands for a moved module under its old name: every attribute is the new module's."""

    def __init__(self, old: str, new: str) -> None:
        super().__init__(old, f"moved to {new}")
        self.__dict__["_new"] = new

    def _target(self) -> types.ModuleType:
        new = self.__dict__["_new"]
        if not self.__dict__.get("_warned"):
            self.__dict__["_warned"] = True
            warnings.warn(
                f"{self.__name__} moved to {new}: import it from there", DeprecationWarning,
                stacklevel=3,
            )
        return importlib.import_module(new)

    def __getattr__(self, name: str):
        if name.startswith("__") and name.endswith("__") and name != "__all__":
            raise AttributeError(name)
        return getattr(self._target(), name)

    def __dir__(self) -> list[str]:
        return dir(self._target())


def register(package: dict) -> None:
    """Put each old name into ``sys.modules`` (once; a real module of that name wins), and the
    top-level ones into the package's namespace ``package`` (so ``gufic_bench.se3.X`` reads)."""
    for old, new in MOVED.items():
        module = sys.modules.setdefault(old, MovedModule(old, new))
        parent, _, leaf = old.rpartition(".")
        if parent == "gufic_bench":
            package.setdefault(leaf, module)
