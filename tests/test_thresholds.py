"""Regression thresholds: ``check`` passes on the committed limits, and fails with exit 1 naming
the metric when one limit is set below the measured value."""

from __future__ import annotations

import re

import pytest

from gufic_bench.analysis.limits import load_thresholds
from gufic_bench.base.errors import ScenarioError
from gufic_bench.commands.check import DEFAULT_PATH
from gufic_bench.commands.cli import main

pytestmark = pytest.mark.slow


def test_committed_thresholds_pass_on_fresh_runs(tmp_path, capsys):
    """The committed limits of the plane circle's runs on MuJoCo's published model hold on a
    fresh run of them (CI's `check` step runs every committed limit)."""
    head, *runs = DEFAULT_PATH.read_text().split("[[run]]")
    # the Indy7's runs (the robot cells run at a fifth of its step)
    mine = [r for r in runs if '"plane_circle"' in r and '"published"' in r
            and "robot =" not in r]  # fmt: skip
    assert len(mine) >= 3  # GUFIC, GIC, UFIC
    path = tmp_path / "thresholds.toml"
    path.write_text("[[run]]".join([head, *mine]))
    assert main(["check", "--thresholds", str(path), "--jobs", "2", "--quiet"]) == 0
    out = capsys.readouterr().out
    assert "BREACH" not in out and "within limits" in out


def test_a_limit_below_the_measured_value_fails_naming_it(tmp_path, capsys):
    text = DEFAULT_PATH.read_text()
    # a copy with the committed file's first two runs, the first one's force limit cut to a tenth
    head, *runs = text.split("[[run]]")
    text = "[[run]]".join([head, *runs[:2]])
    m = re.search(r"force_rmse_n = ([0-9.e-]+)", text)
    assert m
    lowered = text.replace(m.group(0), f"force_rmse_n = {float(m.group(1)) / 10}", 1)
    path = tmp_path / "thresholds.toml"
    path.write_text(lowered)
    assert main(["check", "--thresholds", str(path), "--jobs", "2", "--quiet"]) == 1
    captured = capsys.readouterr()
    assert "BREACH" in captured.out
    (breach,) = [l for l in captured.err.splitlines() if l.startswith("breach:")]
    first = {k: re.search(rf'^{k} = "([^"]+)"', runs[0], flags=re.M).group(1)
             for k in ("scenario", "controller", "backend", "contact_model")}  # fmt: skip
    run_id = "__".join(first[k] for k in ("scenario", "controller", "backend", "contact_model"))
    assert "force_rmse_n" in breach and run_id in breach


def test_update_writes_limits_that_then_pass(tmp_path):
    path = tmp_path / "t.toml"
    path.write_text(
        '[[run]]\nscenario = "plane_regulation"\ncontroller = "gic"\nbackend = "mujoco"\n'
        'contact_model = "published"\nmax = { trans_rmse_m = 1e-9 }\n'
    )
    assert main(["check", "--thresholds", str(path), "--quiet"]) == 1
    assert (
        main(["check", "--thresholds", str(path), "--update", "--margin", "0.05", "--quiet"]) == 0
    )
    _, (lim,) = load_thresholds(path)
    assert lim.scenario == "plane_regulation" and set(lim.upper) >= {"trans_rmse_m", "force_rmse_n"}
    assert main(["check", "--thresholds", str(path), "--quiet"]) == 0


def test_bad_thresholds_file_names_file_and_key(tmp_path):
    path = tmp_path / "t.toml"
    path.write_text('[[run]]\nscenario = "plane_circle"\ncontroller = "gic"\nbackend = "mujoco"\n'
                    'contact_model = "published"\nmax = { speed = 3 }\n')  # fmt: skip
    with pytest.raises(ScenarioError, match=r"run\[0\]\.max\.speed"):
        load_thresholds(path)
    assert main(["check", "--thresholds", str(path)]) == 2


def test_a_thresholds_file_naming_an_unknown_scenario_names_its_key(tmp_path, capsys):
    path = tmp_path / "t.toml"
    path.write_text('[[run]]\nscenario = "plane_cirle"\ncontroller = "gic"\nbackend = "mujoco"\n'
                    'contact_model = "published"\nmax = { trans_rmse_m = 1.0 }\n')  # fmt: skip
    assert main(["check", "--thresholds", str(path)]) == 2
    err = capsys.readouterr().err
    assert str(path) in err and "'run[0].scenario'" in err and "plane_circle" in err


def test_check_dir_judges_committed_results_without_running(tmp_path, capsys, monkeypatch):
    """check results/paper_suite passes as committed; a copy with one metric doctored fails,
    naming the run and the limit; nothing is run either time."""
    import shutil

    import pandas as pd

    from gufic_bench.commands import check as thresholds

    monkeypatch.setattr(thresholds, "run_all", lambda *a, **k: pytest.fail("check DIR ran"))
    committed = DEFAULT_PATH.parent / "paper_suite"
    assert main(["check", str(committed)]) == 0
    assert "BREACH" not in capsys.readouterr().out
    copy = tmp_path / "suite"
    shutil.copytree(committed, copy, ignore=shutil.ignore_patterns("figures"))
    df = pd.read_csv(copy / "summary.csv")
    i = df.index[(df.scenario == "sphere_line") & (df.controller == "gufic")][0]
    df.loc[i, "force_rmse_n"] *= 2
    df.to_csv(copy / "summary.csv", index=False)
    assert main(["check", str(copy)]) == 1
    (breach,) = [l for l in capsys.readouterr().err.splitlines() if l.startswith("breach:")]
    assert (
        f"{df.loc[i, 'scenario']}__gufic__{df.loc[i, 'backend']}__{df.loc[i, 'contact_model']}"
        in breach
    )
    assert "force_rmse_n" in breach


def test_a_limit_on_the_model_once_named_default_loads_as_stock_with_a_notice(tmp_path, capsys):
    path = tmp_path / "t.toml"
    path.write_text('[[run]]\nscenario = "plane_circle"\ncontroller = "gic"\nbackend = "mujoco"\n'
                    'contact_model = "default"\nmax = { trans_rmse_m = 1.0 }\n')  # fmt: skip
    (lim,) = load_thresholds(path)[1]
    assert lim.contact_model == "stock"
    (line,) = capsys.readouterr().err.splitlines()
    assert str(path) in line and "'run[0].contact_model'" in line and "read as 'stock'" in line


def test_update_from_a_directory_with_failed_runs_refuses_unless_told_to_skip(tmp_path, capsys):
    """results/paper_law holds runs that are not ok (the printed law's impacts, suspect by the
    contact audit): --update refuses them, and with --skip-failed leaves them without limits and
    names each."""
    from gufic_bench.base.paths import REPO_ROOT

    d = REPO_ROOT / "results" / "paper_law"
    out = tmp_path / "t.toml"
    assert main(["check", str(d), "--update", "--thresholds", str(out)]) == 2
    assert "no limits written" in capsys.readouterr().err and not out.exists()
    assert main(["check", str(d), "--update", "--skip-failed", "--thresholds", str(out)]) == 0
    printed = capsys.readouterr().out
    failed = [ln for ln in printed.splitlines() if ln.startswith("not covered: ")]
    assert failed and all(" failed (" in ln or " suspect (" in ln for ln in failed)
    ids = {l.run_id for l in load_thresholds(out)[1]}
    # a not-covered line names the whole run (preset and member); its cell has no limit
    cells = {re.sub(r"__m\d{3}$", "", ln.split()[2]) for ln in failed}
    assert cells and not cells & ids
    assert main(["check", str(d), "--thresholds", str(out)]) == 0  # the rest within its limits
