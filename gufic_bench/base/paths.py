"""Where the benchmark's own data lives: the built-in scenarios and the contact-model library,
the robot descriptions, the committed regression limits. Installed, they are package data
(``gufic_bench.scenarios``, ``gufic_bench.robots``, ``gufic_bench.reference_results``: the repository's
scenarios/, robots/ and results/ folders, pyproject.toml); found through the import system, so
the same code works from a clone, an editable install and a wheel, from any working directory.
User files are always found by path."""

from __future__ import annotations

import importlib.util
from pathlib import Path


def _folder(package: str) -> Path:
    spec = importlib.util.find_spec(package)
    if spec is None or not spec.submodule_search_locations:
        raise RuntimeError(f"gufic_bench is not installed correctly: no package data '{package}'")
    return Path(next(iter(spec.submodule_search_locations)))


#: The source checkout the package runs from (its git commit is recorded), if it is one.
REPO_ROOT = Path(__file__).resolve().parents[2]
SCENARIO_DIR = _folder("gufic_bench.scenarios")
ROBOT_DIR = _folder("gufic_bench.robots")
#: Named contact models of every engine, shared by all scenarios (scenarios may override keys).
CONTACT_LIBRARY = SCENARIO_DIR / "contact_models.toml"
THRESHOLDS = _folder("gufic_bench.reference_results") / "thresholds.toml"


def scenario_files() -> list[Path]:
    """The built-in scenario files (the contact-model library is not a scenario)."""
    return sorted(p for p in SCENARIO_DIR.glob("*.toml") if p != CONTACT_LIBRARY)
