"""The contracts of every registered plug-in (gufic_bench/testing/contracts.py), parametrised
over the registries: ``python -m pytest --pyargs gufic_bench.testing`` from an installed
gufic_bench tests whatever is installed beside it; ``GUFIC_BENCH_TEST_ONLY=DIST[,DIST]`` keeps
the entries of those distributions. A row on an engine whose Python package is not installed is
skipped, saying which package; nothing else is."""

from __future__ import annotations

import importlib

import pytest

from gufic_bench.base.errors import EntryUnavailable
from gufic_bench.base.registry import BACKENDS, CONTROLLERS, METRICS, SURFACES, TRAJECTORIES
from gufic_bench.config.robot import ROBOTS
from gufic_bench.testing import ONLY, distributions_seen, entries, wanted_distributions
from gufic_bench.testing.contracts import (
    check_controller,
    check_engine,
    check_left_invariance,
    check_metric,
    check_refuses_unknown_keys,
    check_surface_geometry,
    check_surface_kind,
    check_surface_on_engine,
    check_trajectory,
)

REGISTRIES = [BACKENDS, CONTROLLERS, METRICS, SURFACES, TRAJECTORIES, ROBOTS]
#: Engines the equivalence report builds surfaces in, and their adapter's scene module.
SURFACE_ENGINES = {"MuJoCo": "mujoco.scene", "PyBullet": "pybullet.backend", "Drake": "drake.scene"}


def _missing_package(engine: str) -> str | None:
    """The Python package an engine's adapter needs and cannot import, or None."""
    try:
        importlib.import_module(f"gufic_bench.backends.{SURFACE_ENGINES[engine]}")
    except ModuleNotFoundError as exc:
        return exc.name
    return None


def test_the_distributions_asked_for_register_something():
    wanted = wanted_distributions()
    if wanted is None:
        assert any(r.names() for r in REGISTRIES)
        return
    missing = set(wanted) - distributions_seen(REGISTRIES)
    assert not missing, f"{ONLY} names distributions with no registered entry: {sorted(missing)}"


@pytest.mark.parametrize("name", entries(CONTROLLERS))
def test_controller_contract(name):
    check_controller(name)


@pytest.mark.parametrize("name", entries(CONTROLLERS))
def test_controller_refuses_unknown_keys_naming_file_and_key(name):
    check_refuses_unknown_keys(name)


def _claims_left_invariance(name: str) -> bool:
    return bool(CONTROLLERS.load(name).left_invariant)


@pytest.mark.parametrize("name", [n for n in entries(CONTROLLERS) if _claims_left_invariance(n)])
def test_controllers_that_claim_left_invariance_have_it(name):
    check_left_invariance(name)


@pytest.mark.parametrize("kind", entries(SURFACES))
def test_surface_kind_contract(kind):
    check_surface_kind(kind)


def _installed_engines() -> list:
    out = []
    for name in BACKENDS.names():
        try:
            out.append(BACKENDS.load(name))
        except EntryUnavailable:
            pass
    return out


@pytest.mark.parametrize("kind", entries(SURFACES))
def test_surface_pieces_are_the_solid_of_the_signed_distance(kind):
    if not check_surface_geometry(kind):  # no pieces: every installed engine needs a primitive
        missing = [e.name for e in _installed_engines() if kind not in e.surface_kinds]
        assert not missing, (
            f"surface kind '{kind}' gives no convex_pieces(), and {missing} have no primitive "
            "for it: they cannot build it"
        )


@pytest.mark.parametrize("engine", list(SURFACE_ENGINES))
@pytest.mark.parametrize("kind", entries(SURFACES))
def test_surface_kind_on_every_engine(kind, engine):
    missing = _missing_package(engine)
    if missing is not None:
        pytest.skip(f"{engine}'s adapter needs the Python package '{missing}', not installed")
    check_surface_on_engine(kind, engine)


@pytest.mark.parametrize("name", entries(METRICS))
def test_metric_contract(name):
    check_metric(name)


def test_metric_names_are_unique_and_ordered():
    from gufic_bench.metrics import all_metrics

    names = [m.name for m in all_metrics()]
    assert len(names) == len(set(names)) == len(METRICS.names())


@pytest.mark.parametrize("kind", entries(TRAJECTORIES))
def test_trajectory_contract(kind):
    check_trajectory(kind)


@pytest.mark.parametrize("name", entries(BACKENDS))
def test_engine_contract(name):
    try:
        BACKENDS.load(name)
    except EntryUnavailable as exc:
        pytest.skip(str(exc))
    check_engine(name)


# --- robots (gufic_bench/testing/robot_contracts.py) -----------------------------------------------


def _engine_missing(engine: str) -> str | None:
    from gufic_bench.testing.robot_contracts import ENGINE_PACKAGES, PRESS_PACKAGES

    packages = PRESS_PACKAGES if engine == "press" else ENGINE_PACKAGES[engine]
    for package in packages:
        try:
            importlib.import_module(package)
        except ModuleNotFoundError:
            return package
    return None


def _need(*engines: str) -> None:
    for e in engines:
        missing = _engine_missing(e)
        if missing:
            what = "the press" if e == "press" else f"the {e} backend"
            pytest.skip(f"{what} needs the Python package '{missing}', not installed")


ROBOT_ENGINES = ("mujoco", "pybullet", "drake")


@pytest.mark.parametrize("name", entries(ROBOTS))
def test_robot_description_contract(name):
    from gufic_bench.testing.robot_contracts import check_robot_description

    check_robot_description(name)


@pytest.mark.parametrize("name", entries(ROBOTS))
def test_robot_terms_contract(name):
    from gufic_bench.testing.robot_contracts import check_robot_terms

    _need(*ROBOT_ENGINES)
    check_robot_terms(name)


@pytest.mark.parametrize("engine", ROBOT_ENGINES)
@pytest.mark.parametrize("name", entries(ROBOTS))
def test_robot_closed_loop_contract(name, engine):
    from gufic_bench.testing.robot_contracts import check_robot_closed_loop

    _need(engine)
    check_robot_closed_loop(name, engine)


@pytest.mark.parametrize("engine", ROBOT_ENGINES)
@pytest.mark.parametrize("name", entries(ROBOTS))
def test_robot_press_contract(name, engine):
    from gufic_bench.testing.robot_contracts import check_robot_press

    _need(engine, "press")
    check_robot_press(name, engine)


@pytest.mark.parametrize("name", entries(ROBOTS))
def test_robot_starts_contract(name):
    from gufic_bench.testing.robot_contracts import check_robot_starts

    _need("mujoco")
    check_robot_starts(name)
