"""Issue 21, what a run does when its controller, a metric or the engine misbehaves: a
non-finite torque fails the run on every engine and is never stepped (item 3), a plug-in that
raises or returns the wrong thing is a failed row while every other run is kept (6), a metric
whose import fails is unavailable instead of breaking every run (11), ``check --update`` says
which limits it left out (14), the compile of the laws is said once and kept out of steps/s
(16), and MuJoCo's log never lands in the working directory (19)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pandas as pd
import pytest

from gufic_bench.base.paths import SCENARIO_DIR
from gufic_bench.commands.cli import main

BASE = (SCENARIO_DIR / "plane_regulation.toml").read_text()

PLUGINS = '''import numpy as np

from gufic_bench.controllers import Controller
from gufic_bench.metrics import metric


class Base(Controller):
    @classmethod
    def read_config(cls, r):
        return r.number("scale", 1.0)

    def control(self, s):
        return s.bias  # holds the arm up: a run that goes on


class Raising(Base):
    name = "raising"

    def control(self, s):
        raise ValueError("the plug-in's own bug")


class Shape(Base):
    name = "shape"

    def control(self, s):
        return np.zeros(3)


class Text(Base):
    name = "text"

    def control(self, s):
        return "tau"


class NotFinite(Base):
    name = "notfinite"  # NaN after 10 ms (scale 1: never)

    def control(self, s):
        return s.bias * np.nan if s.t > 0.01 and self.config != 1.0 else s.bias


class Huge(Base):
    name = "huge"  # finite, but beyond anything an engine can integrate (scale 1: gentle)

    def control(self, s):
        return s.bias * self.config


@metric("raising_metric", "", "raises")
def raising_metric(log):
    raise KeyError("a column it expected")


@metric("text_metric", "", "returns a string")
def text_metric(log):
    return "1.5"


@metric("array_metric", "", "returns an array")
def array_metric(log):
    return log.p[:, 0]
'''


@pytest.fixture
def plugins(tmp_path, monkeypatch):
    """Install a distribution registering the given entry points of the module above."""

    def install(**groups: list[str]) -> None:
        site = tmp_path / "site"
        d = site / "h21_plugins-0.1.dist-info"
        d.mkdir(parents=True)
        (d / "METADATA").write_text("Metadata-Version: 2.1\nName: h21-plugins\nVersion: 0.1\n")
        text = ""
        for group, entries in groups.items():
            text += f"[gufic_bench.{group}]\n" + "".join(f"{e}\n" for e in entries)
        (d / "entry_points.txt").write_text(text)
        (site / "h21_plugins.py").write_text(PLUGINS)
        monkeypatch.syspath_prepend(str(site))

    return install


def scenario(tmp_path: Path, name: str, old: str = "", new: str = "", duration: float = 0.2) -> Path:
    path = tmp_path / f"{name}.toml"
    text = BASE.replace(old, new, 1) if old else BASE
    path.write_text(text.replace('name = "plane_regulation"', f'name = "{name}"')
                    .replace("duration = 6.0", f"duration = {duration}"))  # fmt: skip
    return path


def rows(out: Path) -> dict[str, dict]:
    df = pd.read_csv(out / "summary.csv")
    return {r["controller"]: r for r in df.to_dict("records")}


FAST = "velocity = [1e308, 0.0, 0.0]"  # a trajectory no law can follow: its torque is not finite


# --- 3: a non-finite torque fails the run, on every engine, and is never stepped ------------------


@pytest.mark.parametrize("backend", ["mujoco", "pybullet", "drake"])
def test_a_non_finite_torque_fails_the_run_on_every_engine(tmp_path, monkeypatch, backend):
    monkeypatch.chdir(tmp_path)
    path = scenario(tmp_path, "fast", "velocity = [0.0, 0.0, 0.0]", FAST)
    out = tmp_path / "out"
    assert main(["--scenario", str(path), "--controller", "gic", "--backend", backend,
                 "--batch", "1", "--out", str(out), "--quiet"]) == 1  # fmt: skip
    r = rows(out)["gic"]
    assert r["status"] == "failed" and r["reason"].startswith("non-finite torque at t = 0.000 s")
    assert r["steps"] == 1 and sorted(os.listdir(tmp_path)) == ["fast.toml", "out"]


def batch(path: Path, controller: str, **variants: tuple[str, str]) -> list:
    """Runs of one scene in one lockstep batch (as a sweep makes them: one scenario document,
    a key changed per world)."""
    from gufic_bench.base.schema import parse_toml
    from gufic_bench.config.scenario import parse_scenario
    from gufic_bench.run.lockstep import run_lockstep
    from gufic_bench.run.spec import RunSpec

    specs = []
    for old, new in variants.values():
        text = path.read_text().replace(old, new, 1) if old else path.read_text()
        doc = parse_toml(text, str(path))
        specs.append(RunSpec(parse_scenario(doc, str(path)), controller, "mujoco"))
    return run_lockstep(specs, None, 1)


def test_a_non_finite_torque_in_a_compiled_lockstep_batch_fails_that_world_only(tmp_path):
    path = scenario(tmp_path, "s")
    calm, fast = batch(path, "gic", calm=("", ""), fast=("velocity = [0.0, 0.0, 0.0]", FAST))
    assert calm.status == "ok" and calm.steps == 200
    assert fast.status == "failed" and fast.reason.startswith("non-finite torque at t = 0.000 s")
    assert fast.steps == 1 and fast.config["lockstep"]["compiled_batch_law"]


# --- 6: a plug-in that raises or returns the wrong thing is a failed row ---------------------------


def test_controller_plugins_that_raise_or_return_garbage_are_failed_rows(tmp_path, plugins, capsys):
    plugins(controllers=["raising = h21_plugins:Raising", "shape = h21_plugins:Shape",
                         "text = h21_plugins:Text", "notfinite = h21_plugins:NotFinite"])  # fmt: skip
    out = tmp_path / "out"
    path = scenario(tmp_path, "s", "[controllers.gic]", "[controllers.notfinite]\nscale = 2.0\n\n[controllers.gic]")
    assert main(["--scenario", str(path), "--controller", "raising,shape,text,notfinite,gic",
                 "--jobs", "2", "--out", str(out), "--quiet"]) == 1  # fmt: skip
    assert "Traceback" not in capsys.readouterr().err
    r = rows(out)
    assert r["gic"]["status"] == "ok"
    assert r["raising"]["reason"] == ("controller 'raising' raised ValueError: the plug-in's own "
                                      "bug at t = 0.000 s")  # fmt: skip
    assert r["shape"]["reason"].startswith("controller 'shape' returned an array of shape (3,)")
    assert r["text"]["reason"].startswith("controller 'text' returned str 'tau'")
    assert r["notfinite"]["reason"].startswith("non-finite torque at t = 0.010 s (controller 'notfinite'")
    assert all(r[c]["status"] == "failed" for c in ("raising", "shape", "text", "notfinite"))


def test_a_plugin_that_returns_nan_in_a_lockstep_batch_fails_that_world_only(tmp_path, plugins):
    plugins(controllers=["notfinite = h21_plugins:NotFinite"])
    path = scenario(tmp_path, "s", "[controllers.gic]", "[controllers.notfinite]\nscale = 1.0\n\n[controllers.gic]")
    calm, bad = batch(path, "notfinite", calm=("", ""), bad=("scale = 1.0", "scale = 2.0"))
    assert calm.status == "ok" and calm.steps == 200 and not calm.config["lockstep"]["compiled_batch_law"]
    assert bad.status == "failed" and bad.reason.startswith("non-finite torque at t = 0.010 s")
    assert bad.steps == 11


def test_metric_plugins_that_raise_or_return_no_number_fail_the_run_with_the_reason(tmp_path,
                                                                                    plugins):  # fmt: skip
    plugins(metrics=["raising_metric = h21_plugins:raising_metric",
                     "text_metric = h21_plugins:text_metric",
                     "array_metric = h21_plugins:array_metric"])  # fmt: skip
    out = tmp_path / "out"
    assert main(["--scenario", str(scenario(tmp_path, "s")), "--controller", "gic", "--out",
                 str(out), "--quiet"]) == 1  # fmt: skip
    reason = rows(out)["gic"]["reason"]
    assert "metric 'raising_metric' raised KeyError: 'a column it expected'" in reason
    assert "metric 'text_metric' returned '1.5'; expected a number" in reason
    assert "metric 'array_metric' returned an array of shape (200,); expected a number" in reason
    assert (out / "timeseries" / "s__gic__mujoco__published.parquet").is_file()


# --- 11: a metric whose import fails is unavailable ---------------------------------------------


def test_a_metric_whose_import_fails_is_unavailable_and_the_runs_and_check_go_on(tmp_path, plugins,
                                                                                 capsys):  # fmt: skip
    plugins(metrics=["ghost_metric = h21_no_such_module:ghost"])
    out = tmp_path / "out"
    assert main(["--scenario", str(scenario(tmp_path, "s")), "--controller", "gic", "--out",
                 str(out), "--quiet"]) == 0  # fmt: skip
    err = capsys.readouterr().err
    assert err.count("metric 'ghost_metric' is unavailable") == 1 and "h21_no_such_module" in err
    m = json.loads((out / "manifest.json").read_text())
    assert "h21_no_such_module" in m["unavailable_metrics"]["ghost_metric"]
    limits = tmp_path / "t.toml"
    assert main(["check", str(out), "--update", "--thresholds", str(limits)]) == 0
    assert main(["check", str(out), "--thresholds", str(limits)]) == 0


# --- 14: check --update says which limits it left out -----------------------------------------------


def test_check_update_names_the_metrics_it_dropped(tmp_path, capsys):
    out = tmp_path / "out"
    assert main(["--scenario", str(scenario(tmp_path, "s")), "--controller", "gic,gufic", "--out",
                 str(out), "--quiet"]) == 0  # fmt: skip
    capsys.readouterr()
    assert main(["check", str(out), "--update", "--thresholds", str(tmp_path / "t.toml")]) == 0
    said = [l for l in capsys.readouterr().out.splitlines() if l.startswith("no limit: ")]
    gic = [l for l in said if l.startswith("no limit: s__gic__")]
    assert len(gic) == 1 and "tank_f_min_j" in gic[0] and "tank_i_min_j" in gic[0], said
    assert not any("tank_f_min_j" in l for l in said if "__gufic__" in l)


# --- 16: the first compile, said once and kept out of steps/s ---------------------------------------


COMPILE = """
import multiprocessing, sys
from gufic_bench.maths.jit import jit, jit_seconds
@jit
def f(x):
    return x + 1
@jit
def g(x):
    return x * 2
f(1)
def child():
    g(1.5)
    sys.exit(0 if jit_seconds() > 0 else 1)
p = multiprocessing.get_context("fork").Process(target=child)
p.start(); p.join()
f(1.0)
print(jit_seconds() > 0, p.exitcode)
"""


def test_the_first_compile_is_said_once_also_by_forked_workers(tmp_path):
    from gufic_bench.maths import jit

    if not jit.COMPILED:
        pytest.skip("the laws run uncompiled here (NUMBA_DISABLE_JIT or no numba): nothing compiles")
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path / "cache"))
    script = tmp_path / "compile_twice.py"  # numba caches functions of files, not of -c
    script.write_text(COMPILE)
    res = subprocess.run([sys.executable, str(script)], capture_output=True, text=True, env=env,
                         cwd=tmp_path, timeout=300)  # fmt: skip
    assert res.returncode == 0 and res.stdout.split() == ["True", "0"], res.stderr
    assert res.stderr.count("compiling the control laws for this machine") == 1, res.stderr


@pytest.mark.slow
def test_a_cold_cache_reports_the_compile_beside_steps_per_s(tmp_path):
    from gufic_bench.maths import jit

    if not jit.COMPILED:
        pytest.skip("the laws run uncompiled here (NUMBA_DISABLE_JIT or no numba): nothing compiles")
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path / "cache"))
    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "gufic_bench", "--scenario", str(scenario(tmp_path, "s")),
           "--controller", "gic,gufic", "--jobs", "2", "--batch", "1", "--out", str(out)]  # fmt: skip
    res = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=900)
    assert res.returncode == 0, res.stderr
    assert res.stderr.count("compiling the control laws for this machine") == 1, res.stderr
    assert res.stderr.count("compiling the control laws took") == 1, res.stderr
    df = pd.read_csv(out / "summary.csv")
    assert (df.compile_s > 0).all()
    assert (df.steps_per_s == df.steps / df.wall_time_s).all()  # the compile is not in it
    assert json.loads((out / "manifest.json").read_text())["compile_s"] > 0


# --- 19: MuJoCo's log goes into the run's record, never into the working directory ----------------


def test_mujoco_resetting_an_unstable_run_fails_it_and_writes_no_log_file(tmp_path, monkeypatch,
                                                                         plugins):  # fmt: skip
    plugins(controllers=["huge = h21_plugins:Huge"])
    monkeypatch.chdir(tmp_path)
    calm = scenario(tmp_path, "calm", "[controllers.gic]", "[controllers.huge]\nscale = 1.0\n\n[controllers.gic]")
    wild = scenario(tmp_path, "wild", "[controllers.gic]", "[controllers.huge]\nscale = 1e300\n\n[controllers.gic]")
    out = tmp_path / "out"
    assert main(["--scenario", str(calm), "--scenario", str(wild), "--controller", "huge",
                 "--jobs", "1", "--out", str(out), "--quiet"]) == 1  # fmt: skip
    df = pd.read_csv(out / "summary.csv").set_index("scenario")
    assert df.loc["calm", "status"] == "ok"
    reason = df.loc["wild", "reason"]
    assert "MuJoCo: Nan, Inf or huge value in QACC" in reason and "MuJoCo reset" in reason
    assert df.loc["wild", "steps"] == 1
    ok, reset = batch(calm, "huge", calm=("", ""), wild=("scale = 1.0", "scale = 1e300"))
    assert ok.status == "ok" and ok.steps == 200
    assert reset.status == "failed" and "MuJoCo reset this world" in reset.reason
    assert not (tmp_path / "MUJOCO_LOG.TXT").exists()
    assert sorted(os.listdir(tmp_path)) == ["calm.toml", "out", "site", "wild.toml"]
