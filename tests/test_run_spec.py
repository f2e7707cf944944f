"""A run spec resolves what it leaves to defaults once, when it is built: an omitted contact model
is the scenario's default model of the engine everywhere after (run id, lockstep's batches)."""

from __future__ import annotations

from gufic_bench.config.scenario import load_scenario
from gufic_bench.run.lockstep import groups
from gufic_bench.run.spec import RunSpec


def test_an_omitted_contact_model_is_the_scenarios_default_by_name():
    sc = load_scenario("plane_circle")
    default = sc.scene.contact["mujoco"].default
    omitted, named = RunSpec(sc, "gufic", "mujoco"), RunSpec(sc, "gufic", "mujoco", default)
    assert omitted.contact_model == default
    assert omitted == named and omitted.run_id == named.run_id
    assert omitted.run_id == f"plane_circle__gufic__mujoco__{default}"


def test_an_omitted_model_and_its_default_name_run_in_one_lockstep_batch():
    sc = load_scenario("plane_circle")
    default = sc.scene.contact["mujoco"].default
    specs = [RunSpec(sc, "gic", "mujoco"), RunSpec(sc, "gic", "mujoco", default, member=1)]
    assert groups(specs, 64) == [[0, 1]]


def test_another_model_is_another_batch():
    sc = load_scenario("plane_circle")
    specs = [RunSpec(sc, "gic", "mujoco"), RunSpec(sc, "gic", "mujoco", "matched")]
    assert sorted(groups(specs, 64)) == [[0], [1]]
