"""The seam between the engine-free core and a physics engine (docs/design.md, "The seam").

A backend builds a :class:`~gufic_bench.config.scene.Scene` (robot, surfaces, contact model, gravity,
dt; never gains or trajectories), and each control step hands the core one
:class:`RobotState` snapshot; it takes joint torques and steps. Every quantity has the same
definition in every engine:

* ``p, R``  — TCP pose in the world frame, g = (p, R).
* ``J_b``   — body Jacobian at the TCP, V^b = J_b q̇ with V^b = (v^b, ω^b): linear part first,
  both expressed in the TCP frame (v^b = Rᵀṗ, ω^b = (RᵀṘ)^∨).
* ``M``     — joint-space inertia M(q), rotor armature included.
* ``bias``  — C(q, q̇) q̇ + g(q) (Coriolis, centrifugal and gravity; joint damping excluded).
* ``wrench``— raw F/T reading: the wrench (force, moment) the tool exerts on the environment,
  at the TCP, in the TCP frame. Pressing the tool down onto a surface with 10 N reads
  about +10 N along the tool z axis (which points into the surface).
* ``in_contact`` — the contact-only normal force exceeds
  :data:`gufic_bench.seam.contact_summary.CONTACT_FORCE_N` (0.1 N): the one meaning in every engine.
* ``contact_wrench`` — the same wrench as ``wrench`` from the contacts alone (what the fingers
  weigh and their inertia left out): the true port wrench, for the passivity audit.
* ``passive_torque`` — the joint torque of the engine's passive elements (joint damping) over
  the last step: the audit books the energy they take out.
* ``contact`` — the step's contact record from the engine's own contact data
  (:mod:`gufic_bench.seam.contact_summary`): what the contact-physics audit reads.

New engines register under the entry point group ``gufic_bench.backends``; the core never
imports an engine. Each engine builds the surface kinds it lists in ``surface_kinds`` from
primitives of its own and, if ``builds_convex_pieces``, any other kind from the kind's convex
pieces (gufic_bench.surfaces.geometry); it refuses the others in :meth:`Backend.check_scene`,
before anything runs.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np

from gufic_bench.base.errors import ScenarioError
from gufic_bench.base.registry import BACKENDS
from gufic_bench.base.schema import words
from gufic_bench.seam.snapshot import RobotState
from gufic_bench.surfaces.geometry import GeometryError, checked_pieces

if TYPE_CHECKING:
    from gufic_bench.config.scene import Scene
    from gufic_bench.seam.batch import Worlds


class Backend(ABC):
    """A physics engine running one scenario. Subclasses hold no control law."""

    name: ClassVar[str]
    #: Surface kinds this engine builds from primitives of its own (gufic_bench.surfaces).
    surface_kinds: ClassVar[tuple[str, ...]] = ()
    #: Whether it builds any other kind from the kind's convex pieces
    #: (:meth:`gufic_bench.surfaces.base.Surface.convex_pieces`); kinds it cannot build are
    #: refused up front.
    builds_convex_pieces: ClassVar[bool] = False

    @abstractmethod
    def __init__(self, scene: Scene, contact_model: str | None = None) -> None:
        """Build robot + world for ``scene``; ``None`` picks the scene's default contact model."""

    @abstractmethod
    def reset(self, q: np.ndarray) -> RobotState:
        """Put the robot at rest at joint position ``q``, time 0; return the snapshot."""

    @abstractmethod
    def step(self, tau: np.ndarray) -> RobotState:
        """Apply joint torques ``tau`` for one dt, advance, return the new snapshot."""

    @abstractmethod
    def kinematics(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """TCP pose and body Jacobian (p, R, J_b) at ``q``, without disturbing the simulation."""

    @staticmethod
    @abstractmethod
    def versions() -> dict[str, str]:
        """Engine and helper-package versions, recorded with every result."""

    @property
    @abstractmethod
    def joint_limits(self) -> tuple[np.ndarray, np.ndarray]:
        """Lower and upper joint position limits (rad)."""

    @classmethod
    def check_scene(cls, scene: Scene, contact_model: str | None) -> None:
        """Validate what this engine reads from ``scene`` without building anything: that it
        builds every surface kind, and its contact model's parameters; raise
        :class:`~gufic_bench.base.errors.ScenarioError`. The CLI calls it for every run before the
        first run starts. Subclasses extend it with their contact-model check."""
        many = len(scene.surfaces) > 1
        for i, s in enumerate(scene.surfaces):
            where = f"surface[{i}]" if many else "surface"
            if s.kind in cls.surface_kinds:
                continue
            try:
                pieces = checked_pieces(s) if cls.builds_convex_pieces else None
            except GeometryError as exc:
                raise ScenarioError(
                    scene.file, where, f"convex pieces of surface kind '{s.kind}' that span a "
                    f"solid ({exc})", s.name,
                ) from None  # fmt: skip
            if pieces is None:
                also = ", or a kind that gives convex_pieces()" if cls.builds_convex_pieces else ""
                raise ScenarioError(
                    scene.file, f"{where}.kind",
                    f"a surface kind the {cls.name} backend builds ({words(cls.surface_kinds)}{also})",
                    s.kind,
                )  # fmt: skip
        name, _ = scene.contact_params(cls.name, contact_model)
        scene.contact_models(cls.name).declared(name)  # the core's keys of the model, validated

    @classmethod
    def diagnostics(cls, scene: Scene) -> dict:
        """Engine-specific measurements that belong in the result manifest next to the figures
        they qualify (e.g. how well an emulated feature is reproduced). Default: none."""
        return {}

    def start_clearance(self, q: np.ndarray) -> tuple[float, str, str] | None:
        """(signed distance, tool geometry, environment geometry) of the closest pair of a tool
        collision geometry and any environment geometry (surfaces and floor) at ``q``, without
        disturbing the simulation; negative: penetration. The preflight refuses a start deeper
        than ``runner.START_PENETRATION_M``. None: the engine cannot say (then nothing is
        checked)."""
        return None

    def enable_coriolis(self) -> None:
        """From now on, fill the snapshot's ``C`` and ``J_b_dot`` (costs a few µs per step;
        needed by the exact operational-space torque, option ``torque_bias = "exact_coriolis"``)."""
        raise NotImplementedError(f"backend '{self.name}' cannot give the Coriolis matrix")

    def bare_step_seconds(self, n: int) -> float:
        """Wall seconds for ``n`` engine steps from the current state with zero applied torque
        and no snapshot: the engine alone, for the speed benchmark's ratio. Optional."""
        raise NotImplementedError(f"backend '{self.name}' does not time bare stepping")

    #: Wall seconds spent inside the engine's own stepping calls since
    #: :meth:`enable_engine_clock` (NaN while the clock is off).
    engine_seconds: float = float("nan")

    def enable_engine_clock(self) -> None:
        """From now on, add the wall time of the engine's own stepping calls in :meth:`step` to
        ``engine_seconds``, so that the speed benchmark can split an adapter step into engine
        and adapter work. Off by default (it costs two clock reads per step). Optional."""
        raise NotImplementedError(f"backend '{self.name}' has no engine clock")

    def fused_engine(self) -> FusedEngine | None:
        """The engine's compiled step for the fused loop (:mod:`gufic_bench.run.fused`), taken at the
        current state (right after :meth:`reset`), or None (the default): the runner then steps
        through :meth:`step`. Its snapshot must equal :meth:`step`'s bit for bit. Optional."""
        return None

    #: Whether :meth:`open_worlds` steps many worlds of one scene per call (gufic_bench.seam.batch).
    batched: ClassVar[bool] = False

    @classmethod
    def open_worlds(
        cls, scene: Scene, contact_model: str | None, n: int, threads: int = 0
    ) -> Worlds:
        """``n`` worlds of ``scene`` stepped together on ``threads`` threads (0: every CPU)
        (:class:`gufic_bench.seam.batch.Worlds`), each world's snapshot equal to this backend's
        serial one. Optional: see :attr:`batched`."""
        raise NotImplementedError(f"backend '{cls.name}' does not step worlds in lockstep")

    def engine_log(self) -> list[str]:
        """What the engine reported during the run (its warnings), for the run's record, instead
        of a log file of the engine's own in the working directory. Optional; default none."""
        return []

    def close(self) -> None:  # noqa: B027 - optional hook
        """Release engine resources."""


def available_backends() -> dict[str, str]:
    """Registered backend names -> 'module:Class' (no engine is imported)."""
    return {name: ep.value for name, ep in BACKENDS.entries().items()}


def load_backend(name: str) -> type[Backend]:
    """Import the backend class registered as ``name``; explain what to do when it cannot."""
    return BACKENDS.load(name)


def installed_backends(option: str) -> list[str]:
    """Every registered engine whose package imports ('all'), each one skipped named in a
    notice with what installs it; none at all is an error."""
    from gufic_bench.base.errors import BenchError, EntryUnavailable
    from gufic_bench.base.notes import note

    names = []
    for n in sorted(available_backends()):
        try:
            load_backend(n)
        except EntryUnavailable as exc:
            hint = BACKENDS.install_hint(n)
            note(f"{option}: skipped {n}, " + (f"not installed ({hint})" if hint else str(exc)))
            continue
        names.append(n)
    if not names:
        raise BenchError(f"{option}: no registered engine can be imported")
    return names


@dataclass(frozen=True)
class FusedEngine:
    """What an engine hands the fused loop (module docstring): its compiled ``kernel``, the
    tuple ``args`` it reads (engine buffers, indices, scratch), and ``sync``, called after the
    loop so the adapter's own Python-side state matches the engine's again."""

    kernel: Any
    args: tuple
    sync: Callable[[tuple], None]
    #: The simulation time after the last step, as the engine keeps it (checked against the
    #: loop's own count after every call: a mismatch means the engine reset itself).
    time: Callable[[], float]
