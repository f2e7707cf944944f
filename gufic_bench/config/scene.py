"""What an engine gets: the scene of a scenario.

A :class:`Scene` is the robot, the surfaces (each with a full pose), the contact models of every
engine, gravity and the time step. Engines never see gains, trajectories or desired wrenches.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path

from gufic_bench.base.errors import ScenarioError
from gufic_bench.base.schema import Reader
from gufic_bench.config.contact import ContactModels
from gufic_bench.surfaces import Surface


@dataclass(frozen=True)
class Scene:
    """The physical world of one scenario. ``file`` is the scenario file (for messages)."""

    name: str
    file: str
    #: The robot as the scenario names it, and the folder of its robot.toml.
    robot: str
    robot_dir: Path
    dt: float
    gravity: tuple[float, float, float]
    surfaces: tuple[Surface, ...]
    contact: Mapping[str, ContactModels]
    #: False: ``--robot`` put another robot than the scenario file's own into this scene.
    own_robot: bool = True
    #: The robot's ``q_reference`` (robot.toml), the IK seed when the scenario's
    #: ``start.q_guess`` is for another robot (gufic_bench.config.task.joint_guess).
    q_reference: tuple[float, ...] | None = None
    #: For a robot derived from a packaged description: package, version, file, sha256
    #: (robot.toml ``[source]``; empty otherwise). Every run's manifest entry records it.
    robot_source: Mapping[str, str] = field(default_factory=dict)

    def contact_models(self, engine: str) -> ContactModels:
        """The models ``engine`` may build (library models with this scenario's changes)."""
        if engine not in self.contact:
            raise ScenarioError(
                self.file, f"contact.{engine}",
                f"a [contact.{engine}] table for backend '{engine}' (the contact-model library has none)",
            )  # fmt: skip
        return self.contact[engine]

    def contact_reader(self, engine: str, model: str | None) -> tuple[str, Reader]:
        """(model name, a reader over its parameters) for ``engine``; ``None`` picks the default."""
        spec = self.contact_models(engine)
        name = model or spec.default
        if name not in spec.models:
            raise ScenarioError(
                self.file, f"contact.{engine}.models",
                f"a contact model named '{name}' (defined: {', '.join(sorted(spec.models))})",
            )  # fmt: skip
        return name, spec.reader(name)

    def contact_params(self, engine: str, model: str | None) -> tuple[str, Mapping]:
        """(model name, parameters) for ``engine``; ``None`` picks the default."""
        name, r = self.contact_reader(engine, model)
        return name, r.data
