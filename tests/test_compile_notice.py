"""The notice after a command whose laws were compiled: it says how long the runs spent
compiling, and never "0.0 s" (every run stopped at its first step, before it reported the
compile; or the compile fell outside the runs). A run that raises keeps its compile time."""

from __future__ import annotations

import pandas as pd
import pytest

from gufic_bench.base import notes as notices
from gufic_bench.commands.cli import main
from gufic_bench.maths import jit
from gufic_bench.orchestration import suite


def test_every_run_failing_at_step_1_never_says_zero_seconds(tmp_path, monkeypatch, capsys):
    def raises(spec, **kw):
        raise RuntimeError("non-finite state at step 1")

    monkeypatch.setattr(suite, "run", raises)
    monkeypatch.setattr(jit, "compiled_now", lambda: True)  # as after a cold cache
    monkeypatch.setattr(notices, "_said", set())  # a notice is said once per process
    out = tmp_path / "out"
    assert main(["--scenario", "plane_regulation", "--controller", "gic", "--jobs", "1",
                 "--batch", "1", "--quiet", "--out", str(out)]) == 1  # fmt: skip
    err = capsys.readouterr().err
    notes = [ln for ln in err.splitlines() if "control laws" in ln and "compil" in ln]
    assert notes and not any("0.0 s" in ln for ln in notes), err
    assert any("no run measured it" in ln for ln in notes), err
    assert pd.read_csv(out / "summary.csv")["status"].eq("failed").all()


def test_a_run_that_raises_keeps_its_compile_time_out_of_its_wall_time(monkeypatch):
    from gufic_bench.config.scenario import load_scenario
    from gufic_bench.run.spec import RunSpec

    clock = [10.0]
    monkeypatch.setattr(jit, "jit_seconds", lambda: clock[0])

    def call():
        clock[0] += 2.5  # numba compiled for 2.5 s, then the run raised
        raise RuntimeError("bad")

    spec = RunSpec(scenario=load_scenario("plane_regulation"), controller="gic", backend="mujoco")
    r = suite.guarded(spec, call)
    assert r.status == "failed" and r.compile_s == pytest.approx(2.5)
    assert r.wall_time_s < 1.0
