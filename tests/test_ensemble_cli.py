"""Ensembles end to end: `--ensemble N` runs N members of every cell (in lockstep on MuJoCo, the
same bits as one at a time), summary.csv keeps each, ensemble.csv and the table give mean ±
interval, and `check --update` on them writes limits from the members' spread that `check DIR`
then holds every member to."""

from __future__ import annotations

import math

import pandas as pd
import pytest

from gufic_bench.commands.cli import main

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def ensemble_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("ens") / "out"
    args = ["--scenario", "plane_regulation", "--controller", "gic", "--contact-model",
            "matched", "--ensemble", "3", "--out", str(out), "--quiet"]  # fmt: skip
    assert main(args) == 0
    return out


def test_members_are_rows_and_the_ensemble_is_summarised(ensemble_dir, capsys):
    df = pd.read_csv(ensemble_dir / "summary.csv")
    assert sorted(df["member"]) == [0, 1, 2] and (df["dt"] == 0.001).all()
    assert df["trans_rmse_m"].nunique() == 3  # three starts, three runs
    ens = pd.read_csv(ensemble_dir / "ensemble.csv")
    row = ens[ens.metric == "force_rmse_n"].iloc[0]
    assert row.members == row.ok == 3
    assert row["mean"] == pytest.approx(df["force_rmse_n"].mean())
    assert row.ci_low < row["mean"] < row.ci_high
    assert row.half_width == pytest.approx((row.ci_high - row.ci_low) / 2)


def test_lockstep_members_equal_members_run_one_at_a_time(ensemble_dir, tmp_path):
    out = tmp_path / "serial"
    args = ["--scenario", "plane_regulation", "--controller", "gic", "--contact-model",
            "matched", "--ensemble", "3", "--batch", "1", "--out", str(out), "--quiet"]  # fmt: skip
    assert main(args) == 0
    timing = ["wall_time_s", "steps_per_s", "compile_s"]  # the machine's, not the runs'
    a = pd.read_csv(ensemble_dir / "summary.csv").drop(columns=timing)
    b = pd.read_csv(out / "summary.csv").drop(columns=timing)
    pd.testing.assert_frame_equal(a, b)


def test_limits_from_the_members_spread_hold_every_member(ensemble_dir, tmp_path, capsys):
    from gufic_bench.analysis.limits import load_thresholds
    from gufic_bench.analysis.limits_from_data import K_SPREAD, REL_FLOOR

    limits = tmp_path / "limits.toml"
    assert main(["check", str(ensemble_dir), "--thresholds", str(limits), "--update"]) == 0
    _, (lim,) = load_thresholds(limits)
    df = pd.read_csv(ensemble_dir / "summary.csv")
    x = df["force_rmse_n"]
    width = max(K_SPREAD * x.std(ddof=1), REL_FLOOR * abs(x.mean()))
    assert lim.upper["force_rmse_n"] == pytest.approx(x.mean() + width, rel=1e-3)
    assert lim.lower["force_rmse_n"] == pytest.approx(x.mean() - width, rel=1e-3)  # a band
    step = width / 10  # rounded outward by at most a tenth of the half-width
    assert x.mean() + width <= lim.upper["force_rmse_n"] <= x.mean() + width + step
    assert x.mean() - width - step <= lim.lower["force_rmse_n"] <= x.mean() - width
    capsys.readouterr()
    assert main(["check", str(ensemble_dir), "--thresholds", str(limits)]) == 0
    text = capsys.readouterr().out
    assert "__m002" in text and "BREACH" not in text
    assert not math.isnan(lim.upper["trans_rmse_m"])


def test_the_preset_comparison_of_an_ensemble_shows_each_cells_members_mean():
    """results/paper_law as an ensemble: one row per cell and preset, the members' mean, and a
    suspect member (its contact, not its tanks) does not make the tanks claim fail."""
    import pandas as pd

    from gufic_bench.analysis.table import preset_comparison

    rows = []
    for preset, ctrl, k in [(p, c, k) for p in ("published", "paper") for c in ("gufic", "gic")
                            for k in range(3)]:  # fmt: skip
        f = {"gufic": 4.0, "gic": 6.0}[ctrl] + (2.5 if preset == "paper" and ctrl == "gufic" else 0)
        rows.append({"scenario": "plane_circle", "controller": ctrl, "backend": "mujoco",
                     "contact_model": "matched", "preset": preset, "member": k,
                     "status": "suspect" if (preset, ctrl, k) == ("paper", "gufic", 0) else "ok",
                     "trans_rmse_m": 0.02, "rot_rmse": 0.01, "force_rmse_n": f + 0.1 * k,
                     "force_normal_rmse_contact_n": 1.0, "created_w": 0.1,
                     "created_steady_w": 0.0})  # fmt: skip
    text = preset_comparison(pd.DataFrame(rows))
    table, claims = text.split("\n\n")
    assert len(table.splitlines()) == 2 + 2  # header, rule, GUFIC, GIC
    assert "4.100 / 6.600" in table and "6.100 / 6.100" in table
    assert "| plane_circle | mujoco | matched | published | yes | yes |" in claims
    assert "| plane_circle | mujoco | matched | paper | no | yes |" in claims
