"""Bad inputs and faults a new user meets: each is refused before anything runs (exit 2, one
line naming file, key and what was expected) or behaves as documented: nothing is written
outside --out, an interrupted suite keeps what finished and resumes, --force replaces the whole
directory, two commands never share a directory, a run that is absurd is marked suspect, a run
that failed reports no figures, and a run's memory is bounded."""

from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pandas as pd
import pytest

from gufic_bench.base.paths import REPO_ROOT, SCENARIO_DIR
from gufic_bench.base.registry import CONTROLLERS
from gufic_bench.commands.cli import main
from gufic_bench.controllers import controller_class
from gufic_bench.run import plausibility
from gufic_bench.run.recorder import Recorder
from gufic_bench.store import outdir

BASE = (SCENARIO_DIR / "plane_regulation.toml").read_text()


def variant(tmp_path: Path, old: str, new: str, name: str = "variant") -> Path:
    assert old in BASE, old
    path = tmp_path / f"{name}.toml"
    path.write_text(
        BASE.replace(old, new, 1).replace('name = "plane_regulation"', f'name = "{name}"')
    )
    return path


def one_error_line(capsys) -> str:
    err = [l for l in capsys.readouterr().err.splitlines() if l.strip() and "build time" not in l]
    assert len(err) == 1, err
    return err[0]


@pytest.fixture
def no_runs(monkeypatch):
    """Any run that starts fails the test: refusals must come before anything runs."""
    from gufic_bench.orchestration import suite

    monkeypatch.setattr(suite, "run", lambda *a, **k: pytest.fail("a run started"))


# --- refused before anything runs ------------------------------------------------------------


@pytest.mark.parametrize(
    ("old", "new", "key"),
    [
        ('name = "plane_regulation"', 'name = "../../../../tmp/x"', "name"),
        ('name = "plane_regulation"', 'name = "a/b"', "name"),
        ("duration = 6.0", "duration = 1e9", "duration"),
        ('robot = "indy7"', 'robot = "../../../../../../tmp/somerobot"', "robot"),
        ('robot = "indy7"', 'robot = "no_such_robot"', "robot"),
        ("offset = [0.05, -0.05, -0.10]", "offset = [0.0, 0.0, 0.02]", "start"),  # 2 cm inside
        ("offset = [0.05, -0.05, -0.10]", "offset = [0.05, -0.05, -3.0]", "start"),  # out of reach
    ],
)
def test_bad_scenarios_are_refused_before_anything_runs(tmp_path, capsys, no_runs, old, new, key):
    # the name variants keep their own name; the others get a safe one
    path = tmp_path / "bad.toml"
    text = BASE.replace(old, new, 1)
    if key != "name":
        text = text.replace('name = "plane_regulation"', 'name = "bad"')
    path.write_text(text)
    out = tmp_path / "out"
    assert main(["--scenario", str(path), "--backend", "all", "--out", str(out)]) == 2
    line = one_error_line(capsys)
    assert line.startswith(f"gufic_bench: error: {path}: key '{key}'"), line
    assert not out.exists()
    assert not (Path("/tmp") / "x").exists() or key != "name"


def test_a_start_inside_a_surface_names_the_depth_and_the_engine(tmp_path, capsys, no_runs):
    path = variant(tmp_path, "offset = [0.05, -0.05, -0.10]", "offset = [0.0, 0.0, 0.02]")
    for backend in ("mujoco", "pybullet"):
        assert (
            main(["--scenario", str(path), "--backend", backend, "--out", str(tmp_path / "o")]) == 2
        )
        line = one_error_line(capsys)
        assert "mm inside surface on " + backend in line and "at most 1 mm" in line, line


def test_a_start_in_light_contact_is_allowed(tmp_path):
    """The pads 0.5 mm into the box: allowed (1 mm tolerance)."""
    from gufic_bench.config.scenario import load_scenario
    from gufic_bench.run.runner import preflight
    from gufic_bench.run.spec import RunSpec

    path = variant(tmp_path, "offset = [0.05, -0.05, -0.10]\nrotation_zyx_deg = [15.0, -15.0, 15.0]",
                   "offset = [0.0, 0.0, -0.003]\nrotation_zyx_deg = [0.0, 0.0, 0.0]")  # fmt: skip
    for backend in ("mujoco", "pybullet"):
        preflight(RunSpec(load_scenario(path), "gic", backend))


@pytest.mark.parametrize("command", ["run", "sweep"])
def test_an_unwritable_out_is_refused_before_anything_runs(tmp_path, capsys, no_runs, command):
    if command == "run":
        code = main(["--scenario", "plane_regulation", "--out", "/proc/x"])
    else:
        sweep = tmp_path / "s.toml"
        sweep.write_text('name = "s"\nscenario = "plane_regulation"\ncontrollers = ["gic"]\n'
                         '[[axis]]\nkey = "dt"\nvalues = [0.001]\n')  # fmt: skip
        code = main(["sweep", str(sweep), "--out", "/proc/x"])
    assert code == 2
    assert "/proc/x" in one_error_line(capsys)


def test_a_non_result_directory_is_never_replaced(tmp_path, capsys, no_runs):
    out = tmp_path / "mine"
    out.mkdir()
    (out / "thesis.tex").write_text("precious")
    assert main(["--scenario", "plane_regulation", "--out", str(out), "--force"]) == 2
    assert "not a gufic_bench result directory" in one_error_line(capsys)
    assert (out / "thesis.tex").read_text() == "precious"


# --- result directories ------------------------------------------------------------------------


def _files(root: Path) -> set[str]:
    return {str(p.relative_to(root)) for p in root.rglob("*") if p.is_file()}


def test_force_replaces_the_whole_directory_and_nothing_is_written_outside(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    repo_before = subprocess.run(["git", "status", "--porcelain"], cwd=REPO_ROOT,
                                 capture_output=True, text=True).stdout  # fmt: skip
    out = tmp_path / "out"
    args = ["--scenario", "plane_regulation", "--out", str(out), "--quiet"]
    assert main([*args, "--controller", "gufic,gic", "--plot"]) == 0
    assert len(list((out / "timeseries").iterdir())) == 2 and (out / "report.md").is_file()
    assert main([*args, "--controller", "gic", "--force"]) == 0
    assert _files(out) == {"summary.csv", "manifest.json",
                           "timeseries/plane_regulation__gic__mujoco__published.parquet"}  # fmt: skip
    assert sorted(os.listdir(tmp_path)) == ["out"]  # no temporary or old directory left behind
    after = subprocess.run(["git", "status", "--porcelain"], cwd=REPO_ROOT,
                           capture_output=True, text=True).stdout  # fmt: skip
    assert after == repo_before


def test_two_commands_in_the_same_second_get_two_directories(tmp_path, monkeypatch):
    class Frozen:
        @staticmethod
        def now():
            from datetime import datetime

            return datetime(2026, 12, 16, 12, 0, 0)

    monkeypatch.setattr(outdir, "datetime", Frozen)
    monkeypatch.chdir(tmp_path)
    args = ["--scenario", "plane_regulation", "--controller", "gic", "--quiet"]
    assert main(args) == 0 and main(args) == 0
    assert sorted(os.listdir(tmp_path / "runs")) == ["20261216-120000", "20261216-120000-2"]
    for d in (tmp_path / "runs").iterdir():
        assert len(pd.read_csv(d / "summary.csv")) == 1


# --- interrupts --------------------------------------------------------------------------------


@pytest.mark.slow
@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_an_interrupted_suite_stops_at_once_keeps_what_finished_and_resumes(tmp_path, sig):
    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "gufic_bench", "--scenario", "plane_regulation", "--backend",
           "mujoco", "--contact-model", "all", "--jobs", "2", "--out", str(out)]  # fmt: skip
    # started as a non-interactive shell starts a background job (a CI job, `cmd &`): with SIGINT
    # ignored, which the command must override
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_IGN))  # fmt: skip
    # wait until the command reports its first finished run on stderr (a worker's time series
    # file exists a moment before the parent has received that run's result)
    first_row, err_lines = threading.Event(), []

    def read_rows() -> None:
        for line in proc.stderr:
            err_lines.append(f"{time.monotonic():.3f} {line}")
            if line.startswith("[1/15 done]"):
                first_row.set()

    reader = threading.Thread(target=read_rows, daemon=True)
    reader.start()
    assert first_row.wait(300), "no run finished within 300 s"
    proc.send_signal(sig)
    proc.wait(timeout=120)  # a generous bound: what is asserted is what the command did
    reader.join(timeout=60)  # stderr closes when the last worker is gone
    assert not reader.is_alive(), "a worker process outlived the command"
    err = "".join(line.split(" ", 1)[1] for line in err_lines)
    # the handler ran: the command says it was interrupted and what it kept
    assert proc.returncode == 2 and "interrupted:" in err and "run the same command" in err, err
    manifest = json.loads((out / "manifest.json").read_text())
    # the pool was terminated, not drained: runs are missing
    assert manifest["partial"] and manifest["missing"]
    kept = [r["run_id"] for r in manifest["runs"]]
    assert kept and all((out / r["timeseries"]).is_file() for r in manifest["runs"])
    assert len(pd.read_csv(out / "summary.csv")) == len(kept)
    again = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert again.returncode == 0, again.stderr
    manifest = json.loads((out / "manifest.json").read_text())
    assert not manifest["partial"] and len(manifest["runs"]) == 15  # 5 models x 3 controllers
    assert {r["run_id"] for r in manifest["runs"]} >= set(kept)


# --- what a run reports ------------------------------------------------------------------------


def test_a_failed_run_reports_no_figures(tmp_path):
    wild = variant(
        tmp_path, "K_p = [2500.0, 2500.0, 1500.0]", "K_p = [2.5e8, 2.5e8, 1.5e8]", "wild"
    )
    out = tmp_path / "out"
    assert main(["--scenario", str(wild), "--controller", "gic", "--out", str(out), "--quiet"]) == 1
    row = pd.read_csv(out / "summary.csv").iloc[0]
    assert row.status == "failed" and row.steps < 10
    for m in ("trans_rmse_m", "force_rmse_n", "peak_force_n", "energy_created_j"):
        assert math.isnan(row[m]), m


def test_an_absurd_run_is_suspect_in_the_table_the_report_and_check(tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(plausibility, "PENETRATION_M", 0.0)  # any penetration is now absurd
    out = tmp_path / "out"
    args = ["--scenario", "plane_regulation", "--controller", "gic", "--contact-model", "stock",
            "--out", str(out), "--quiet"]  # fmt: skip
    assert main([*args, "--plot"]) == 1
    captured = capsys.readouterr()
    assert " suspect " in captured.out and "suspect: plane_regulation__gic" in captured.err
    row = pd.read_csv(out / "summary.csv").iloc[0]
    assert row.status == "suspect" and "penetration" in row.reason and row.trans_rmse_m > 0
    assert "suspect" in (out / "report.md").read_text()
    limits = tmp_path / "t.toml"
    limits.write_text('[[run]]\nscenario = "plane_regulation"\ncontroller = "gic"\n'
                      'backend = "mujoco"\ncontact_model = "stock"\nmax = { rot_rmse = 1.0 }\n')  # fmt: skip
    assert main(["check", str(out), "--thresholds", str(limits)]) == 1
    assert "status (penetration" in capsys.readouterr().err


def test_no_committed_run_that_is_ok_breaks_a_criterion_its_model_does_not_declare():
    """Every committed result with status ok passes the contact audit (or breaks only what its
    contact model declares) and created less energy than the passivity limit."""
    from gufic_bench.config.scenario import load_scenario

    files = ["results/paper_suite/summary.csv", "results/paper_law/summary.csv",
             "results/scenes/summary.csv"]  # fmt: skip
    rows = pd.concat(pd.read_csv(f) for f in files)
    ok = rows[rows.status == "ok"]
    assert len(ok) > 100 and "cone_exceed_frac" in ok
    scene = load_scenario("plane_circle").scene
    for r in ok.to_dict("records"):
        declared = scene.contact_models(r["backend"]).declared(r["contact_model"])
        assert set(plausibility.contact_breaches(r)) <= set(declared), r
    assert ok.energy_created_j.max() < plausibility.ENERGY_CREATED_J


# --- memory ------------------------------------------------------------------------------------


@pytest.mark.parametrize("name", CONTROLLERS.names())
def test_the_record_keeps_under_a_kilobyte_per_step(name):
    from gufic_bench.config.scenario import load_scenario

    sc = load_scenario("plane_circle")
    ctrl = controller_class(name)(sc.task, sc.controller_config(name), sc.dt)
    assert Recorder(1000, 6, sc.dt, ctrl).nbytes_per_step() < 1000


@pytest.mark.slow
def test_a_300_s_run_stays_under_the_stated_memory_bound(tmp_path):
    """docs/design.md, "Memory": a 300 s run (300,000 steps) peaks below 600 MB once the law is
    compiled (a short run first fills numba's cache, which costs ~130 MB once)."""
    text = (SCENARIO_DIR / "free_motion.toml").read_text()
    warm = tmp_path / "warm.toml"
    warm.write_text(text.replace("duration = 10.0", "duration = 0.05", 1).replace(
        'name = "free_motion"', 'name = "warm"'))  # fmt: skip
    cmd = [sys.executable, "-m", "gufic_bench", "--scenario", str(warm), "--controller", "gic",
           "--out", str(tmp_path / "warm_out"), "--quiet"]  # fmt: skip
    assert subprocess.run(cmd, capture_output=True, text=True, timeout=300).returncode == 0
    path = tmp_path / "soak.toml"
    path.write_text(text.replace("duration = 10.0", "duration = 300.0", 1).replace(
        'name = "free_motion"', 'name = "soak"'))  # fmt: skip
    # The peak of this process's own memory (VmHWM, kB): getrusage's ru_maxrss would also count
    # the parent's (pytest's) high-water mark, which Linux folds into the child's at exec.
    code = ("import re, sys; from gufic_bench.commands.cli import main; "
            f"c = main(['--scenario', {str(path)!r}, '--controller', 'gic', '--out', "
            f"{str(tmp_path / 'out')!r}, '--quiet']); "
            "print(re.search(r'VmHWM:\\s+(\\d+)', open('/proc/self/status').read()).group(1)); "
            "sys.exit(c)")  # fmt: skip
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=600)
    assert res.returncode == 0, res.stderr
    peak_mb = int(res.stdout.split()[-1]) / 1024
    assert peak_mb < 600, peak_mb


def test_a_preset_list_runs_each_preset_and_refuses_one_a_controller_lacks(tmp_path, capsys):
    args = ["--scenario", "plane_regulation", "--controller", "gic", "--quiet"]
    assert main([*args, "--preset", "published,exact", "--out", str(tmp_path / "a")]) == 2
    err = capsys.readouterr().err
    assert "controller 'gic' has no preset 'exact' (its presets: published or paper)" in err
    assert not (tmp_path / "a").exists()
    assert main([*args, "--preset", "published,paper", "--out", str(tmp_path / "b")]) == 0
    df = pd.read_csv(tmp_path / "b" / "summary.csv")
    assert sorted(df.preset) == ["paper", "published"]
    out = capsys.readouterr().out
    assert "preset" in out.splitlines()[0]  # the table shows the preset column
