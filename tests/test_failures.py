"""Failure handling: every kind of bad input gives one clear line and exit 2 before anything
runs; a diverging run is reported with status and reason while the others go on (exit 1); an
interrupted command leaves no half-written result file."""

from __future__ import annotations

from importlib.metadata import EntryPoint
from pathlib import Path

import pandas as pd
import pytest

from gufic_bench.base import registry
from gufic_bench.base.errors import BackendUnavailable
from gufic_bench.base.paths import SCENARIO_DIR
from gufic_bench.commands.cli import main
from gufic_bench.orchestration import suite

BASE = (SCENARIO_DIR / "plane_regulation.toml").read_text()


def variant(tmp_path: Path, old: str, new: str, name: str = "variant.toml") -> Path:
    assert old in BASE, old
    path = tmp_path / name
    path.write_text(
        BASE.replace(old, new, 1).replace('name = "plane_regulation"', f'name = "{path.stem}"')
    )
    return path


def last_error_line(capsys) -> str:
    err = [l for l in capsys.readouterr().err.splitlines() if l.strip()]
    assert err, "expected an error message"
    return err[-1]


def test_start_pose_out_of_reach_is_bad_input(tmp_path, capsys):
    far = variant(tmp_path, "offset = [0.05, -0.05, -0.10]", "offset = [0.05, -0.05, -3.0]")
    out = tmp_path / "out"
    assert main(["--scenario", "plane_regulation", "--scenario", str(far), "--out", str(out)]) == 2
    line = last_error_line(capsys)
    assert str(far) in line and "'start'" in line and "out of reach" in line
    assert not out.exists()


def test_missing_engine_package_says_how_to_install(monkeypatch, capsys):
    def fake_entry_points(group):
        return [EntryPoint("pybullet", "no_such_module_xyz:Backend", group)]

    monkeypatch.setattr(registry, "entry_points", fake_entry_points)
    with pytest.raises(BackendUnavailable, match=r"pip install 'gufic_bench\[pybullet\]'"):
        registry.BACKENDS.load("pybullet")
    assert main(["--backend", "pybullet", "--quiet"]) == 2
    assert "not installed" in last_error_line(capsys)


def test_diverging_run_fails_with_reason_and_the_rest_goes_on(tmp_path, capsys):
    wild = variant(
        tmp_path, "K_p = [2500.0, 2500.0, 1500.0]", "K_p = [2.5e8, 2.5e8, 1.5e8]", name="wild.toml"
    )
    out = tmp_path / "out"
    code = main(["--scenario", str(wild), "--scenario", "plane_regulation", "--controller", "gic",
                 "--out", str(out), "--quiet", "--jobs", "1"])  # fmt: skip
    assert code == 1
    df = pd.read_csv(out / "summary.csv")
    bad, good = df[df.scenario == "wild"].iloc[0], df[df.scenario == "plane_regulation"].iloc[0]
    assert bad.status == "failed" and "diverged" in bad.reason and bad.steps < 6000
    assert good.status == "ok" and good.steps == 6000
    assert "failed: wild__gic" in capsys.readouterr().err


def test_interrupted_command_writes_nothing(tmp_path, monkeypatch, capsys):
    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(suite, "run", interrupted)
    out = tmp_path / "out"
    assert main(["--scenario", "plane_regulation", "--out", str(out), "--jobs", "1"]) == 2
    assert "interrupted" in last_error_line(capsys)
    assert not (out / "summary.csv").exists() and not (out / "manifest.json").exists()


def test_a_write_that_fails_halfway_leaves_no_partial_file(tmp_path, monkeypatch):
    """A time series that cannot be written fails its run (the reason says why) and leaves no
    half-written file; the directory holds the summary of what happened."""
    import pyarrow.parquet as pq

    def broken(self, table, *args, **kwargs):
        raise OSError("the device said no")  # the writer has created its (temporary) file by now

    monkeypatch.setattr(pq.ParquetWriter, "write_table", broken)
    out = tmp_path / "out"
    assert main(["--scenario", "plane_regulation", "--controller", "gic", "--out", str(out),
                 "--quiet"]) == 1  # fmt: skip
    leftovers = sorted(str(p.relative_to(out)) for p in out.rglob("*") if p.is_file())
    assert leftovers == ["manifest.json", "summary.csv"], leftovers
    row = pd.read_csv(out / "summary.csv").iloc[0]
    assert row.status == "failed" and "OSError: the device said no" in row.reason
    assert row.contact_model == "published"


def test_an_engine_that_cannot_take_a_step_fails_the_run_not_the_suite():
    """A contact solver that does not converge (Drake raises one) is a failed run with the
    engine's reason and no metrics, like a run that diverged."""
    import math

    from gufic_bench.backends.mujoco.backend import MujocoBackend

    from gufic_bench.base.errors import EngineFailure
    from gufic_bench.run.runner import _run
    from gufic_bench.run.spec import RunSpec

    class Failing(MujocoBackend):
        def step(self, tau):
            if self.data.time > 0.05:
                raise EngineFailure("the discrete update solver failed to converge")
            return super().step(tau)

    from gufic_bench.config.scenario import load_scenario

    spec = RunSpec(load_scenario("plane_regulation"), "gufic", "mujoco")
    b = Failing(spec.scenario.scene)
    r = _run(spec, b, None, None)
    b.close()
    assert r.status == "failed"
    assert r.reason.startswith("engine failed at t=0.05") and "converge" in r.reason
    assert all(math.isnan(v) for v in r.metrics.values())
