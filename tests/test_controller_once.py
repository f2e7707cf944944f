"""Each run builds its controller once: the command's validation, the run's identity and
lockstep's batch key read the class (Controller.describe, Controller.reads_coriolis) instead of
building one, and what they read equals what the built controller says of itself."""

from __future__ import annotations

import dataclasses

import pytest

from gufic_bench.base.registry import CONTROLLERS
from gufic_bench.config.scenario import load_scenario
from gufic_bench.controllers import Controller, make_controller
from gufic_bench.run.identity import controller_record
from gufic_bench.run.spec import RunSpec

CASES = [(n, p) for n in CONTROLLERS.names() for p in CONTROLLERS.load(n).presets]


@pytest.mark.parametrize(("name", "preset"), CASES)
def test_the_class_describes_and_the_instance_records_the_same(name, preset):
    sc = load_scenario("plane_circle")
    ctrl = make_controller(name, sc, preset)
    spec = RunSpec(sc, name, "mujoco", preset=preset)
    assert controller_record(spec) == ctrl.record()
    cls = type(ctrl)
    assert cls.reads_coriolis(sc.controller_config(name), preset) == ctrl.needs_coriolis


def test_the_default_preset_is_described_as_the_first():
    sc = load_scenario("plane_circle")
    for name in CONTROLLERS.names():
        rec = controller_record(RunSpec(sc, name, "mujoco"))
        assert rec["preset"] == CONTROLLERS.load(name).presets[0]


def test_a_run_of_the_main_command_builds_its_controller_once(monkeypatch, tmp_path):
    """Two runs (GIC and GUFIC, 0.2 s on MuJoCo) through the main command, in this process:
    two controllers built, one per run."""
    built = []
    real = Controller.__init__

    def counting(self, *a, **k):
        built.append(type(self).name)
        real(self, *a, **k)

    monkeypatch.setattr(Controller, "__init__", counting)
    from gufic_bench.config.scenario import resolve_scenario_path

    text = resolve_scenario_path("plane_circle").read_text()
    short = tmp_path / "short.toml"
    short.write_text(text.replace("duration = 10.0", "duration = 0.2", 1))
    from gufic_bench.commands.cli import main

    code = main(["--scenario", str(short), "--backend", "mujoco", "--controller", "gic,gufic",
                 "--jobs", "1", "--quiet", "--out", str(tmp_path / "out")])  # fmt: skip
    assert code == 0
    assert sorted(built) == ["gic", "gufic"]


def test_a_plugin_that_sets_needs_coriolis_itself_is_refused_in_a_batch():
    """A controller that sets needs_coriolis in __init__ but not reads_coriolis would read zero
    Coriolis terms in a lockstep batch: refused, naming the fix."""
    from gufic_bench.base.errors import BenchError
    from gufic_bench.controllers.gic import GIC
    from gufic_bench.run.lockstep import run_lockstep

    class Sneaky(GIC):
        def __init__(self, *a, **k):
            super().__init__(*a, **k)
            self.needs_coriolis = True

    sc = dataclasses.replace(load_scenario("plane_circle"), duration=0.01)
    specs = [RunSpec(sc, "gic", "mujoco"), RunSpec(sc, "gic", "mujoco", member=1)]
    for spec in specs:  # the class the spec resolved "gic" to, swapped for the plug-in
        object.__setattr__(spec, "controller_class", Sneaky)
    with pytest.raises(BenchError, match="override reads_coriolis"):
        run_lockstep(specs)
