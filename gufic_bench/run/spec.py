"""What one run is and what it gave: :class:`RunSpec` (scenario, controller, engine, contact
model, preset, ensemble member, a sweep's variant) and :class:`RunResult` (status, metrics, steps, configuration),
the records every layer above the runner passes around."""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from gufic_bench.config.scenario import Scenario
from gufic_bench.controllers import checked_controller_class, is_default_preset
from gufic_bench.run.identity import identity, sha
from gufic_bench.seam.backend import load_backend


@dataclass(frozen=True)
class RunSpec:
    """What to run (``preset`` None: the controller's default preset; ``member`` None: the
    cell's own start, k: member k of an ensemble, gufic_bench/run/ensemble.py; ``variant``
    None: a run of the main command, else the key paths a sweep set in the scenario document
    and their values, its axes' and its ``[set]`` table's, which name the run in its id only:
    the scenario already holds them, so the run's identity does not read them).

    Names are resolved here, once, when the spec is built: the engine and the controller to
    their registered classes (``backend_class``, ``controller_class``; an unknown name or preset is
    a :class:`~gufic_bench.base.errors.BenchError` here), and ``contact_model`` None to the
    scenario's default model of the engine (it stays None only for an engine the scenario has no
    contact table for, which then picks its own): every later step — the engine, the run id, the
    identity, lockstep's batches — reads them."""

    scenario: Scenario
    controller: str
    backend: str
    contact_model: str | None = None
    preset: str | None = None
    member: int | None = None
    variant: Mapping[str, Any] | None = None
    #: The engine adapter registered as ``backend`` (resolved here, once).
    backend_class: type = field(init=False, repr=False, compare=False)
    #: The controller class registered as ``controller``, checked to have ``preset``.
    controller_class: type = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if self.contact_model is None:
            table = self.scenario.scene.contact.get(self.backend)
            if table is not None:
                object.__setattr__(self, "contact_model", table.default)
        object.__setattr__(self, "backend_class", load_backend(self.backend))
        object.__setattr__(self, "controller_class",
                           checked_controller_class(self.controller, self.preset))  # fmt: skip

    @property
    def identity(self) -> dict[str, str]:
        """What produces this run, as content hashes (:func:`gufic_bench.run.identity.identity`:
        computed once and kept on the spec)."""
        return identity(self)

    @property
    def run_id(self) -> str:
        """A file-name-safe identifier (:func:`run_id`)."""
        return run_id(self.scenario.name, self.controller, self.backend, self.contact_model,
                      self.preset, self.member, self.variant)  # fmt: skip


def run_id(
    scenario: str,
    controller: str,
    backend: str,
    contact_model: str | None,
    preset: str | None = None,
    member: int | None = None,
    variant: Mapping[str, Any] | None = None,
) -> str:
    """A run's identifier: scenario__controller__backend__contact[__preset][__mK][__variant],
    the contact model "default" when None, the preset only when it is not the controller's
    default (its first), the member k of an ensemble as ``__m`` and three digits, and a sweep's
    variant (:class:`RunSpec`) as the first 12 hex digits of its
    :func:`~gufic_bench.run.identity.sha`. A run of the main command has no variant."""
    cm = contact_model or "default"
    suffix = "" if is_default_preset(controller, preset) else f"__{preset}"
    m = "" if member is None else f"__m{member:03d}"
    v = "" if variant is None else f"__{sha(dict(variant))[:12]}"
    return f"{scenario}__{controller}__{backend}__{cm}{suffix}{m}{v}"


def _missing(x) -> bool:
    return x is None or (isinstance(x, float) and math.isnan(x)) or x == ""


def row_run_id(row: Mapping, member: bool = True) -> str:
    """The :func:`run_id` of a summary row (summary.csv, RunResult.summary_row), its member
    too unless ``member`` is False (then the id the members of a cell share)."""
    preset = None if _missing(row.get("preset")) else str(row["preset"])
    k = None if not member or _missing(row.get("member")) else int(float(row["member"]))
    return run_id(str(row["scenario"]), str(row["controller"]), str(row["backend"]),
                  str(row["contact_model"]), preset, k)  # fmt: skip


@dataclass(frozen=True)
class RunResult:
    """Outcome of one run: status, metrics, the per-step time series and its configuration."""

    spec: RunSpec
    status: str  # "ok" | "failed" | "suspect" (gufic_bench.run.plausibility)
    reason: str
    metrics: dict[str, float]
    steps: int
    sim_time_s: float
    wall_time_s: float
    config: dict = field(repr=False)
    contact_model: str = ""
    #: The preset the controller ran with.
    preset: str = ""
    #: Engine and helper-package versions of the backend that produced this run.
    engine_versions: dict = field(default_factory=dict)
    #: The time-series file the run wrote (None: not asked for, or the run raised).
    timeseries: str | None = None
    #: Seconds numba spent compiling the control laws (or loading them from its cache) during
    #: the run: not part of ``wall_time_s``.
    compile_s: float = 0.0
    #: The run raised before it had a record: its row is an error, not a result (a sweep runs
    #: it again when started again).
    raised: bool = False

    @property
    def steps_per_s(self) -> float:
        return self.steps / self.wall_time_s if self.wall_time_s > 0 else math.nan

    def summary_row(self) -> dict:
        row = {
            "scenario": self.spec.scenario.name,
            "controller": self.spec.controller,
            "backend": self.spec.backend,
            "contact_model": self.contact_model,
            "status": self.status,
        }
        row |= self.metrics
        row |= {
            "steps": self.steps,
            "sim_time_s": self.sim_time_s,
            "wall_time_s": self.wall_time_s,
            "steps_per_s": self.steps_per_s,
            "compile_s": self.compile_s,
            "preset": self.preset,
            "member": self.spec.member,
            "dt": self.spec.scenario.dt,
            "engine_versions": ";".join(f"{k}={v}" for k, v in self.engine_versions.items()),
            "reason": self.reason,
        }
        return row
