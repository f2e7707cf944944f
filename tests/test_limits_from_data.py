"""Regression limits from data (gufic_bench/analysis/limits_from_data.py): a band about the
ensemble's mean, as wide as the largest of the members' spread, the floating-point paths'
distance and the floor, rounded outward by at most a tenth of its half-width; a thresholds
file with both sides of any metric loads, and a file of one side only still does."""

from __future__ import annotations

import math

import numpy as np
import pytest
import tomlkit
from hypothesis import given
from hypothesis import strategies as st

from gufic_bench.analysis.limits import Limits, judge, load_thresholds, write_thresholds
from gufic_bench.analysis.limits_from_data import (
    ABS_FLOOR,
    K_PATH,
    K_SPREAD,
    REL_FLOOR,
    half_width,
    new_limits,
    round_out,
)
from gufic_bench.base.paths import SCENARIO_DIR


@given(x=st.floats(-1e6, 1e6, allow_nan=False), step=st.floats(1e-12, 1e3), up=st.booleans())
def test_rounding_is_outward_and_by_at_most_one_step(x, step, up):
    r = round_out(x, up, step)
    assert (r >= x) if up else (r <= x)
    assert abs(r - x) <= 2 * step + 1e-12 * max(1.0, abs(x))
    assert float(repr(r)) == r


def test_the_half_width_is_the_largest_of_its_parts():
    x = np.array([1.0, 1.0 + 1e-9, 1.0 - 1e-9])
    assert half_width(x) == pytest.approx(REL_FLOOR)  # a smooth cell: the floor
    assert half_width(x, [1.01]) == pytest.approx(K_PATH * 0.01, rel=1e-6)  # a path's run
    assert half_width(x, [], 0.5) == 0.5  # a time-step error named
    y = np.array([1.0, 1.1, 0.9])
    assert half_width(y) == pytest.approx(K_SPREAD * 0.1)
    assert half_width(np.zeros(3)) == ABS_FLOOR
    assert half_width(x, [math.nan]) == pytest.approx(REL_FLOOR)  # a path without the value


def _rows(values, metric="force_rmse_n", member=True):
    return [{"scenario": "plane_circle", "controller": "gufic", "backend": "mujoco",
             "contact_model": "matched", "preset": "published", "dt": 0.001, "status": "ok",
             "member": k if member else None, metric: v} for k, v in enumerate(values)]  # fmt: skip


def test_an_ensemble_gets_a_band_and_a_path_run_falls_inside_it():
    rows = _rows([4.0, 4.0 + 1e-7, 4.0 - 1e-7])
    (lim,) = new_limits(rows, 0.1)
    up, lo = lim.upper["force_rmse_n"], lim.lower["force_rmse_n"]
    assert lo < 4.0 < up and up - 4.0 == pytest.approx(4.0 * REL_FLOOR, rel=0.11)
    # a move of 3 floors either way breaches: the band catches an improvement too
    for moved in (4.0 * (1 + 3 * REL_FLOOR), 4.0 * (1 - 3 * REL_FLOOR)):
        verdicts = judge([lim], {lim.run_id: _rows([moved], member=False)})
        assert [v.ok for v in verdicts].count(False) == 1
    path = {lim.run_id: _rows([4.003], member=False)[0]}
    (wide,) = new_limits(rows, 0.1, paths=[path])
    assert wide.lower["force_rmse_n"] <= 4.0 - K_PATH * 0.003 <= 4.0 + K_PATH * 0.003 <= wide.upper["force_rmse_n"]
    assert all(v.ok for v in judge([wide], {wide.run_id: [path[wide.run_id]]}))


def test_a_run_alone_keeps_its_one_sided_margin():
    (lim,) = new_limits(_rows([4.0], member=False), 0.1)
    assert lim.upper == {"force_rmse_n": 4.4} and lim.lower == {}


def test_a_band_round_trips_through_the_file_and_one_sided_files_still_load(tmp_path):
    p = tmp_path / "t.toml"
    lim = Limits("plane_circle", "gufic", "mujoco", "matched",
                 {"force_rmse_n": 4.0004, "tank_i_min_j": 9.1},
                 {"force_rmse_n": 3.9996, "tank_i_min_j": 8.9})  # fmt: skip
    write_thresholds(p, [lim], 0.1, {})
    _, (back,) = load_thresholds(p)
    assert back.upper == lim.upper and back.lower == lim.lower
    old = tmp_path / "old.toml"  # a file written before the bands: errors above, margins below
    old.write_text('[[run]]\nscenario = "plane_circle"\ncontroller = "gufic"\nbackend = "mujoco"\n'
                   'contact_model = "matched"\nmax = {force_rmse_n = 4.4}\nmin = {tank_i_min_j = 8.0}\n')  # fmt: skip
    _, (one,) = load_thresholds(old)
    assert one.upper == {"force_rmse_n": 4.4} and one.lower == {"tank_i_min_j": 8.0}


def test_the_committed_mutation_study_caught_every_mutation_that_moved_a_metric():
    """results/studies/mutations: every mutation that moved a checked metric by more than three
    times the larger of its cell's ensemble and second-path spreads made `check` fail, and the
    unmutated cells did not (the issue's criterion, held to the committed table)."""
    import pandas as pd

    from gufic_bench.base.paths import REPO_ROOT

    d = pd.read_csv(REPO_ROOT / "results" / "studies" / "mutations" / "mutations.csv")
    for name, rows in d.groupby("mutation"):
        if rows["beyond_3_spreads"].any():
            assert rows["cell_breached"].any(), name
    assert len(d["mutation"].unique()) == 9
    report = (REPO_ROOT / "results" / "studies" / "mutations" / "report.md").read_text()
    assert "740/740 within limits" in report and "1864/1864 within limits" in report


def test_a_recorded_scenario_file_that_is_gone_is_taken_as_the_built_in(tmp_path, capsys):
    """Results written in a clean clone since removed: check --update names the built-in
    scenario, with a note, not a file that is not there (a path into the removed clone)."""
    import shutil

    from gufic_bench.base.paths import SCENARIO_DIR
    from gufic_bench.commands.cli import main

    clone = tmp_path / "clone"
    clone.mkdir()
    shutil.copy(SCENARIO_DIR / "plane_regulation.toml", clone / "plane_regulation.toml")
    shutil.copy(SCENARIO_DIR / "contact_models.toml", clone / "contact_models.toml")
    out, limits = tmp_path / "out", tmp_path / "limits.toml"
    assert main(["--scenario", str(clone / "plane_regulation.toml"), "--controller", "gic",
                 "--contact-model", "matched", "--out", str(out), "--quiet"]) == 0  # fmt: skip
    shutil.rmtree(clone)
    capsys.readouterr()
    assert main(["check", str(out), "--thresholds", str(limits), "--update"]) == 0
    assert "is not on this machine" in capsys.readouterr().err
    _, (lim,) = load_thresholds(limits)
    assert lim.scenario_file is None and lim.scenario == "plane_regulation"


def test_fp_path_and_out_refusals_are_one_line(tmp_path, capsys):
    """--fp-path without --update, --out with DIR, an ensemble given as a floating-point path and
    a path of another scenario: each refused in one line (exit 2), the limits file untouched."""
    from gufic_bench.commands.cli import main

    ens, other, limits = tmp_path / "ens", tmp_path / "other", tmp_path / "limits.toml"
    args = ["--controller", "gic", "--contact-model", "matched", "--quiet"]
    assert main([*args, "--scenario", "plane_regulation", "--ensemble", "2", "--out", str(ens)]) == 0
    assert main(["check", str(ens), "--thresholds", str(limits), "--update"]) == 0
    written = limits.read_text()
    doc = tomlkit.parse((SCENARIO_DIR / "plane_regulation.toml").read_text(encoding="utf-8"))
    doc["duration"] = 1.0
    shorter = tmp_path / "plane_regulation.toml"
    shorter.write_text(tomlkit.dumps(doc), encoding="utf-8")
    assert main([*args, "--scenario", str(shorter), "--out", str(other)]) == 0  # 1 s, not 6
    capsys.readouterr()
    cases = [
        (["check", str(ens), "--thresholds", str(limits), "--fp-path", str(ens)], "only with --update"),
        (["check", str(ens), "--thresholds", str(limits), "--out", str(tmp_path / "o")], "only for fresh runs"),
        (["check", str(ens), "--thresholds", str(limits), "--update", "--fp-path", str(ens)], "an ensemble's member"),
        (["check", str(ens), "--thresholds", str(limits), "--update", "--fp-path", str(other)],
         "not the scenario the limits are written from"),
    ]  # fmt: skip
    for argv, said in cases:
        assert main(argv) == 2, argv
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and said in err[0], err
        assert limits.read_text() == written
