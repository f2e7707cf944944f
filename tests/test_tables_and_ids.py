"""What the tables say: the terminal tables never run two columns together, failure and suspect
lines (and report.md's list) name a run by its whole id (preset and member too), a suspect
ensemble cell is shown with its metrics and counted in ensemble.csv, and a suspect reason lists
every criterion the run breaks."""

from __future__ import annotations

import math
import re

import pandas as pd
import pytest

from gufic_bench.analysis.limits import Limits, Verdict, format_verdicts, row_id
from gufic_bench.analysis.table import ensemble_table, summary_table
from gufic_bench.metrics import all_metrics
from gufic_bench.run import plausibility

#: Cells that ran together on main: a long negative figure after a short one, and figures of
#: nine digits before the point.
WIDE = (0.0, -387.8604, 11.2436, 360027348.4234, -4360028091.4199, 1e9)


def _cells(line: str) -> list[str]:
    """A printed line's cells: the text between runs of two or more spaces."""
    return re.split(r"\s{2,}", line.strip())


def _summary_rows(n: int = 3, status: str = "ok") -> pd.DataFrame:
    rows = []
    for i in range(n):
        row = {"scenario": "plane_circle", "controller": "gufic", "backend": "mujoco",
               "contact_model": "published", "status": status, "reason": "x", "member": None,
               "preset": "published", "steps_per_s": 123456.0}  # fmt: skip
        for j, m in enumerate(all_metrics()):
            row[m.name] = WIDE[(i + j) % len(WIDE)] * (1 + i)
        rows.append(row)
    return pd.DataFrame(rows)


# --- tables --------------------------------------------------------------------------------------


def test_grid_sizes_every_column_to_its_widest_cell():
    from gufic_bench.analysis.table import grid

    rows = [["a", "b", "c"], ["0.000", "-387.8604", "x"], ["11.2436002734", "8.42", "91.4199"]]
    lines = grid(rows, right=(1, 2))
    assert set(lines[1]) == {"-"}
    for line, row in zip([lines[0], *lines[2:]], rows, strict=True):
        assert _cells(line) == row
    # a right-aligned column ends where its widest cell ends
    ends = {ln.rstrip().rfind(c) + len(c) for ln, c in ((lines[2], "x"), (lines[3], "91.4199"))}
    assert len(ends) == 1


def test_the_run_table_never_runs_two_figures_together():
    df = _summary_rows()
    lines = summary_table(df).splitlines()
    head = lines[0].split()
    rows = lines[2:]
    assert len(rows) == len(df)
    metrics = [m for m in all_metrics() if m.header]
    for line, r in zip(rows, df.to_dict("records"), strict=True):
        cells = line.split()
        assert len(cells) == len(head), line
        shown = cells[5 : 5 + len(metrics)]
        assert shown == [format(r[m.name], m.fmt) for m in metrics]


def test_a_row_that_is_not_ok_keeps_its_reason_below_it():
    df = _summary_rows(2, status="failed")
    lines = summary_table(df).splitlines()
    assert [ln.startswith("    reason: ") for ln in lines[2:]] == [False, True, False, True]
    assert all(len(ln.split()) == len(lines[0].split()) for ln in lines[2::2])


def test_the_verdict_table_of_check_never_runs_two_columns_together():
    rid = "plane_circle__gufic__mujoco__matched__paper__m000"
    verdicts = [
        Verdict(rid, "force_tangential_rmse_contact_n_long", -1.23457e10, -1.2e10, "min", False),
        Verdict(rid, "rot_rmse", 360027348.4234, 1e9, "max", True),
        Verdict(rid, "status (penetration)", math.nan, math.nan, "status", False),
    ]
    lines = format_verdicts(verdicts).splitlines()
    assert _cells(lines[0]) == ["run", "metric", "value", "limit", "result"]
    assert _cells(lines[2]) == [rid, verdicts[0].metric, "-1.23457e+10", ">= -1.2e+10", "BREACH"]
    assert _cells(lines[3]) == [rid, "rot_rmse", "3.60027e+08", "<= 1e+09", "ok"]
    assert _cells(lines[4])[0] == rid and _cells(lines[4])[-1] == "BREACH"


def test_the_claims_table_of_attribute_never_runs_two_columns_together():
    from gufic_bench.commands.attribute import verdict_table

    claim = "GUFIC's force RMSE below GIC's over the steady contact of the run"  # > 44 chars
    v = pd.DataFrame([
        {"scenario": "a_scenario_name_longer_than_17", "where": "", "claim": claim,
         "verdict": "not resolved by the simulators", "effect_min": -4360027348.4234,
         "effect_max": 11.2436, "holds_in": 1, "fails_in": 0, "unresolved_in": 2, "models": 3,
         "time_step_assessed": True},
    ])  # fmt: skip
    line = verdict_table(v).splitlines()[2]
    assert _cells(line) == ["a_scenario_name_longer_than_17", "-", claim,
                            "not resolved by the simulators", "-4360027348.423–11.244",
                            "1/0/2 of 3"]  # fmt: skip


def test_the_split_table_of_attribute_never_runs_two_columns_together():
    from gufic_bench.commands.attribute import split_table

    sc, metric = "a_scenario_name_longer_than_17", "force_tangential_rmse_contact_n_and_more"
    split = pd.DataFrame([
        {"scenario": sc, "where": "", "metric": metric, "factor": "controller", "share": 0.9979},
        {"scenario": sc, "where": "", "metric": metric, "factor": "members", "share": 0.0021},
    ])  # fmt: skip
    lines = split_table(split).splitlines()
    assert _cells(lines[1]) == ["scenario", "metric", "controller", "members"]
    assert _cells(lines[3]) == [sc, metric, "99.79%", "0.21%"]


# --- ids -----------------------------------------------------------------------------------------


def test_a_summary_row_is_named_by_the_run_id_of_its_spec():
    from gufic_bench.config.scenario import load_scenario
    from gufic_bench.run.spec import RunSpec, row_run_id

    sc = load_scenario("plane_circle")
    for preset, member in (("paper", 0), ("paper", 1), (None, 3), ("published", None)):
        spec = RunSpec(sc, "gufic", "mujoco", "matched", preset, member)
        row = {"scenario": sc.name, "controller": "gufic", "backend": "mujoco",
               "contact_model": "matched", "preset": preset or "published",
               "member": math.nan if member is None else float(member)}  # fmt: skip
        assert row_run_id(row) == spec.run_id
        cell = RunSpec(sc, "gufic", "mujoco", "matched", preset).run_id
        assert row_id(row) == row_run_id(row, member=False) == cell
        assert Limits(sc.name, "gufic", "mujoco", "matched", preset=preset).run_id == cell
    assert spec.run_id == "plane_circle__gufic__mujoco__matched"
    assert RunSpec(sc, "gufic", "mujoco", "matched", "paper", 0).run_id == (
        "plane_circle__gufic__mujoco__matched__paper__m000"
    )


def test_the_report_names_each_run_that_is_not_ok_by_its_whole_id():
    from gufic_bench.analysis.report import _failures

    df = pd.DataFrame([
        {"scenario": "pc2", "controller": "gufic", "backend": "mujoco", "contact_model": "matched",
         "preset": p, "member": m, "status": s, "reason": "why"}
        for p, m, s in (("paper", 0, "suspect"), ("paper", 1, "failed"), ("published", 0, "ok"),
                        ("published", 1, "failed"))
    ])  # fmt: skip
    bullets = _failures(df)
    ids = [b.split("`")[1] for b in bullets]
    assert ids == ["pc2__gufic__mujoco__matched__paper__m000",
                   "pc2__gufic__mujoco__matched__paper__m001",
                   "pc2__gufic__mujoco__matched__m001"]  # fmt: skip
    assert " suspect: " in bullets[0] and " failed: " in bullets[1]


# --- suspect cells and reasons -------------------------------------------------------------------


def _ensemble(status_a: str, status_b: str) -> pd.DataFrame:
    df = pd.concat([_summary_rows(2, status_a), _summary_rows(2, status_b)], ignore_index=True)
    df["controller"] = ["gufic", "gufic", "gic", "gic"]
    df["member"] = [0, 1, 0, 1]
    df["dt"] = 0.001
    df["reason"] = ["penetration 1.07 mm", "penetration 1.06 mm", "", ""]
    return df


def test_ensemble_csv_keeps_suspect_members_and_counts_them():
    from gufic_bench.run.ensemble import summarize

    df = _ensemble("suspect", "ok")
    stats = summarize(df, ["trans_rmse_m"]).set_index("controller")
    assert stats.loc["gufic", ["members", "ok", "suspect"]].tolist() == [2, 0, 2]
    assert stats.loc["gic", ["members", "ok", "suspect"]].tolist() == [2, 2, 0]
    sus = df[df.controller == "gufic"]["trans_rmse_m"]
    assert stats.loc["gufic", "mean"] == pytest.approx(sus.mean())


def test_a_failed_member_stays_out_of_the_mean():
    from gufic_bench.run.ensemble import summarize

    df = _ensemble("ok", "ok")
    df.loc[1, "status"] = "failed"
    stats = summarize(df, ["trans_rmse_m"]).set_index("controller")
    assert stats.loc["gufic", ["members", "ok", "suspect"]].tolist() == [2, 1, 0]
    assert stats.loc["gufic", "mean"] == df.loc[0, "trans_rmse_m"]


def test_the_ensemble_table_shows_a_suspect_cell_with_its_metrics_and_reasons():
    lines = ensemble_table(_ensemble("suspect", "ok")).splitlines()
    assert lines[1].split()[4:7] == ["ok/n", "suspect", "trans[m]"]
    gufic = next(ln for ln in lines if ln.startswith("plane_circle") and " gufic " in ln)
    cells = gufic.split()
    assert cells[4:6] == ["0/2", "2"]
    assert "-" not in cells[6:8] and "±" in cells[6]  # figures, not the dashes of a failed cell
    below = lines[lines.index(gufic) + 1]
    assert below.startswith("    suspect (2 of 2): ")
    assert "penetration 1.07 mm" in below and "penetration 1.06 mm" in below


def test_the_ensemble_table_of_ok_cells_has_no_suspect_column():
    lines = ensemble_table(_ensemble("ok", "ok")).splitlines()
    assert "suspect" not in lines[1] and all(not ln.startswith("    ") for ln in lines)


#: A run that breaks every criterion: the cone, both Signorini conditions (force at a distance
#: and penetration), maximum dissipation, and 4.4e9 J created by a controller claiming passivity.
EVERYTHING = {"cone_exceed_frac": 0.5, "cone_ratio_max": 2.0, "force_at_distance_n": 5.0,
              "contact_gap_max_m": 0.002, "penetration_max_m": 0.005, "friction_work_frac": 0.3,
              "energy_created_j": 4.4e9}  # fmt: skip


def test_the_suspect_reason_lists_every_criterion_broken():
    why = plausibility.suspicion(EVERYTHING, claims_passivity=True)
    parts = why.split("; ")
    assert len(parts) == 5
    for text in ("Coulomb's cone", "force at a distance: 5 N", "penetration 5 mm",
                 "friction did positive work", "claims passivity but created 4.4e+09 J"):  # fmt: skip
        assert sum(text in p for p in parts) == 1, (text, why)


def test_what_is_suspect_is_unchanged():
    """The criteria decide as before: a declared criterion is no reason, energy counts only
    for a controller that claims passivity, and a run within every tolerance is not suspect."""
    s = plausibility.suspicion
    assert s(EVERYTHING, True, declared=("cone", "signorini", "dissipation")).startswith(
        "the controller claims passivity"
    )
    assert s(EVERYTHING, False, declared=("cone", "signorini", "dissipation")) is None
    only_energy = {k: 0.0 for k in EVERYTHING} | {"energy_created_j": 4.4e9}
    assert s(only_energy, False) is None and s(only_energy, True)
    assert s({k: 0.0 for k in EVERYTHING}, True) is None
    deep = {k: 0.0 for k in EVERYTHING} | {"penetration_max_m": 0.002}
    assert plausibility.contact_breaches(deep) == {
        "signorini": "penetration 2 mm into the environment"
    }


# --- end to end ----------------------------------------------------------------------------------


@pytest.mark.slow
def test_a_suspect_ensemble_end_to_end(tmp_path, capsys, monkeypatch):
    """Two suspect members of a preset that is not the default: each named by its whole id,
    both kept in ensemble.csv, the cell shown with its figures."""
    from gufic_bench.commands.cli import main

    monkeypatch.setattr(plausibility, "PENETRATION_M", 0.0)  # any penetration is now absurd
    out = tmp_path / "out"
    args = ["--scenario", "plane_regulation", "--controller", "gic", "--contact-model", "stock",
            "--preset", "paper", "--ensemble", "2", "--out", str(out), "--quiet"]  # fmt: skip
    assert main(args) == 1
    captured = capsys.readouterr()
    rid = "plane_regulation__gic__mujoco__stock__paper"
    named = [ln.split(": ")[1] for ln in captured.err.splitlines() if ln.startswith("suspect: ")]
    assert named == [f"{rid}__m000", f"{rid}__m001"]
    ens = pd.read_csv(out / "ensemble.csv")
    row = ens[ens.metric == "trans_rmse_m"].iloc[0]
    assert (row.members, row.ok, row.suspect) == (2, 0, 2) and row["mean"] > 0
    cell = next(ln for ln in captured.out.splitlines() if ln.startswith("plane_regulation"))
    assert cell.split()[5:7] == ["0/2", "2"] and "±" in cell.split()[7]
