"""Issue 28's "silently wrong answers off the beaten path" of attribute, converge and check DIR:
each reproduction ends in the right answer or in a one-line refusal (exit 2) with nothing
written or emptied. Directories are written by hand (tests/analysis_dirs.py): no engine runs."""

from __future__ import annotations

import copy
import math

import numpy as np
import pandas as pd
import pytest

from gufic_bench.commands.cli import main
from tests.analysis_dirs import cells, plane_doc, result_dir, sweep_dir


def _one_line_refusal(capsys, code: int) -> str:
    assert code == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("gufic_bench: error: ") and "\n" not in err, err
    return err


def _verdicts(d) -> pd.DataFrame:
    return pd.read_csv(d / "verdicts.csv").drop_duplicates(subset=["scenario", "where", "claim"])


# --- attribute: each run judged by its own scenario --------------------------------------------


def test_each_scenarios_tanks_are_judged_against_its_own_bounds(tmp_path):
    """Scenario 'a' has 6 J bounds and tanks at 7 J; 'b' has 0.5 J bounds and tanks at 3 J.
    Judged against the first run's 6 J, 'b' read "controller: fails" while every run is ok."""
    df = pd.concat([cells(scenario="a", tank=7.0), cells(scenario="b", tank=3.0, seed=1)])
    d = result_dir(tmp_path / "r", df, lower={"a": 6.0, "b": 0.5})
    assert main(["attribute", str(d)]) == 0
    v = _verdicts(d).set_index(["scenario", "claim"])["verdict"]
    for sc in ("a", "b"):
        for m in ("tank_f_min_j", "tank_i_min_j"):
            assert v[(sc, f"GUFIC {m} − lower bound")] == "controller: holds", (sc, m)
    each = pd.read_csv(d / "verdicts.csv")
    b = each[(each.scenario == "b") & (each.claim == "GUFIC tank_f_min_j − lower bound")]
    assert b["estimate"].between(2.4, 2.6).all()  # 3 J over the 0.5 J bound, not 3 − 6


def _sweep_rows(axis_key: str, values, **kw) -> pd.DataFrame:
    parts = []
    for i, v in enumerate(values):
        x = cells(models=(("mujoco", "stock"), ("drake", "point_tamsi")), seed=i, **kw)
        parts.append(x.assign(scenario="plane_circle", **{axis_key: v}))
    return pd.concat(parts, ignore_index=True)


def test_a_sweep_takes_declared_criteria_from_its_own_scenario(tmp_path):
    """The sweep's own scenario declares MuJoCo's stock model non-physical: it is left out of
    the claims (read from plane_circle's library it was judged valid)."""
    doc = plane_doc()
    doc.setdefault("contact", {}).setdefault("mujoco", {}).setdefault("models", {})["stock"] = {
        "nonphysical": {"signorini": "a margin of this study's own"}}  # fmt: skip
    df = _sweep_rows("start.seed", [0, 1])
    d = sweep_dir(tmp_path / "s", df, [{"key": "start.seed", "values": [0, 1]}],
                  {"plane_circle": doc})  # fmt: skip
    assert main(["attribute", str(d)]) == 0
    v = _verdicts(d)
    assert (v["models"] == 1).all()  # drake point_tamsi only
    each = pd.read_csv(d / "verdicts.csv")
    assert set(each["backend"]) == {"drake"}


def test_a_sweeps_tank_bounds_are_each_variants_own(tmp_path, capsys):
    """A sweep over the force tank's lower bound: tanks at 3 J hold above 0.5 J and fail
    under 6 J, each at its own value."""
    key = "controllers.gufic.force_tank.lower"
    df = _sweep_rows(key, [0.5, 6.0], tank=3.0)
    d = sweep_dir(tmp_path / "s", df, [{"key": key, "values": [0.5, 6.0]}], {"plane_circle": plane_doc()})
    assert main(["attribute", str(d)]) == 0
    v = _verdicts(d).set_index(["where", "claim"])["verdict"]
    assert v[(f"{key}=0.5", "GUFIC tank_f_min_j − lower bound")] == "controller: holds"
    assert v[(f"{key}=6.0", "GUFIC tank_f_min_j − lower bound")] == "controller: fails"
    # the impedance tank's bound is 0.5 J at both values
    assert v[(f"{key}=6.0", "GUFIC tank_i_min_j − lower bound")] == "controller: holds"


# --- the variance split: a preset factor, members only what is left in a cell ----------------


def test_presets_that_differ_are_a_factor_not_members():
    """--preset published,paper: the law's difference was booked as members (21–75%)."""
    from gufic_bench.analysis.attribution import variance_split

    pub = cells(seed=0).assign(preset="published")
    pap = cells(seed=1).assign(preset="paper")
    pap["force_rmse_n"] += np.where(pap["controller"] == "gufic", 2.0, 0.1)
    df = pd.concat([pub, pap], ignore_index=True)
    split = variance_split(df, ("force_rmse_n",)).set_index("factor")["share"]
    y = df["force_rmse_n"]
    cell = df.groupby(["controller", "backend", "contact_model", "preset"])["force_rmse_n"]
    within = float(((y - cell.transform("mean")) ** 2).sum() / ((y - y.mean()) ** 2).sum())
    assert split["members"] == pytest.approx(within, abs=1e-9) and within < 0.01
    assert split["preset"] > 0.2 and split["controller x preset"] > 0.05
    assert split.sum() == pytest.approx(1.0)


# --- converge -----------------------------------------------------------------------------------


def test_steps_that_do_not_halve_are_estimated_with_their_own_ratios():
    """dt = 1, 0.9, 0.8, 0.7 ms: Richardson's halving gave "observed order 2.05"."""
    from gufic_bench.analysis.convergence import estimate

    h = np.array([1e-3, 9e-4, 8e-4, 7e-4])
    for p in (1.0, 2.0, 3.0):
        f = 2.0 + 0.3 * (h / 1e-3) ** p
        got = estimate(h, f, np.zeros(4))
        assert got["order"] == pytest.approx(p, rel=1e-6), p
        assert got["converged_estimate"] == pytest.approx(2.0, rel=1e-6)
        assert "own ratios" in got["note"]
    # halving steps: the same as the classic formula
    h = np.array([1e-3, 5e-4, 2.5e-4])
    f = 1.0 + 0.1 * (h / 1e-3) ** 1.5
    got = estimate(h, f, np.zeros(3))
    p = math.log2((f[1] - f[0]) / (f[2] - f[1]))
    assert got["order"] == pytest.approx(p, rel=1e-9)
    assert got["converged_estimate"] == pytest.approx(f[2] + (f[2] - f[1]) / (2**p - 1), rel=1e-12)


def _dt_sweep(tmp_path, dts, fail_at=None, name="c"):
    parts = []
    for i, dt in enumerate(dts):
        x = cells(models=(("mujoco", "stock"), ("drake", "point_tamsi")), seed=i).assign(
            scenario="plane_circle", dt=dt)  # fmt: skip
        x["force_rmse_n"] += 50.0 * dt
        if fail_at is not None and dt == fail_at:
            sel = (x.backend == "mujoco") & (x.member < 2)
            x.loc[sel, "status"] = "failed"
            x.loc[sel, ["force_rmse_n", "force_rmse_contact_n", "tank_f_min_j"]] = math.nan
        parts.append(x)
    df = pd.concat(parts, ignore_index=True)
    return sweep_dir(tmp_path / name, df, [{"key": "dt", "values": list(dts)}],
                     {"plane_circle": plane_doc()})  # fmt: skip


def test_converge_without_a_cell_of_two_levels_refuses_and_keeps_convergence_csv(tmp_path, capsys):
    d = _dt_sweep(tmp_path, [0.001, 0.0005])
    df = pd.read_csv(d / "sweep.csv")
    df.loc[df.dt == 0.0005, "contact_model"] = "other"  # each cell at one time step only
    df.to_csv(d / "sweep.csv", index=False)
    (d / "convergence.csv").write_text("a good study\n")
    err = _one_line_refusal(capsys, main(["converge", str(d)]))
    assert "two or more time steps" in err
    assert (d / "convergence.csv").read_text() == "a good study\n"


def test_a_misspelled_metric_is_refused_by_converge_and_attribute(tmp_path, capsys):
    d = _dt_sweep(tmp_path, [0.001, 0.0005, 0.00025])
    (d / "convergence.csv").write_text("a good study\n")
    err = _one_line_refusal(capsys, main(["converge", str(d), "--metric", "force_rmse"]))
    assert "force_rmse" in err and "force_rmse_n" in err  # did you mean
    assert (d / "convergence.csv").read_text() == "a good study\n"
    r = result_dir(tmp_path / "r", cells())
    (r / "attribution.csv").write_text("a good split\n")
    err = _one_line_refusal(capsys, main(["attribute", str(r), "--metric", "force_rmse"]))
    assert "force_rmse_n" in err
    assert (r / "attribution.csv").read_text() == "a good split\n"
    assert not (r / "verdicts.csv").exists()


def test_a_diverged_level_is_named_and_its_cell_judged_apart(tmp_path, capsys):
    d = _dt_sweep(tmp_path, [0.001, 0.0005, 0.00025], fail_at=0.00025)
    assert main(["converge", str(d)]) == 0
    out = capsys.readouterr().out
    assert "not judged" in out and "mujoco stock" in out and "0.25 ms: 2 of 4 runs failed" in out
    c = pd.read_csv(d / "convergence.csv")
    bad = c[c.backend == "mujoco"]
    assert len(bad) and (~bad["converged"]).all() and bad["error"].isna().all()
    good = c[c.backend == "drake"]
    assert good["not_ok"].isna().all() and good["error"].notna().all()
    from gufic_bench.analysis.convergence import time_step_errors

    assert {k[3] for k in time_step_errors(d)} == {"drake"}  # no error from a cell not judged


def test_one_diverging_time_step_leaves_the_model_out_at_that_step_only(tmp_path, capsys):
    """MuJoCo stock fails at 0.25 ms: it was taken out at every step ("no claim can be
    judged" while every run at 1 and 0.5 ms is ok)."""
    d = _dt_sweep(tmp_path, [0.001, 0.0005, 0.00025], fail_at=0.00025)
    assert main(["attribute", str(d)]) == 0
    out = capsys.readouterr().out
    assert "dt=0.00025: mujoco stock: 4 of 8 runs failed" in out
    v = _verdicts(d).set_index(["where", "claim"])
    claim = "GIC − GUFIC force_rmse_n"
    assert v.loc[("dt=0.001", claim), "models"] == 2 and v.loc[("dt=0.0005", claim), "models"] == 2
    assert v.loc[("dt=0.00025", claim), "models"] == 1
    assert (v["verdict"] == "controller: holds").all()


def test_time_step_errors_are_keyed_by_the_time_step(tmp_path):
    """A 1 ms study widened runs at 0.5 ms and marked them assessed; check --update too."""
    from gufic_bench.analysis.attribution import claims, verdicts
    from gufic_bench.analysis.convergence import time_step_errors
    from gufic_bench.analysis.limits_from_data import new_limits

    study = _dt_sweep(tmp_path, [0.001, 0.0005, 0.00025])
    assert main(["converge", str(study)]) == 0
    errors = time_step_errors(study)
    assert {k[-1] for k in errors} == {0.001}
    at_half = cells(models=(("mujoco", "stock"),)).assign(scenario="plane_circle", dt=0.0005)
    at_one = at_half.assign(dt=0.001)
    for df, assessed in ((at_half, False), (at_one, True)):
        v = verdicts(claims(df, None, {"tank_f": 0.5, "tank_i": 0.5}, errors))
        force = v[v["claim"] == "GIC − GUFIC force_rmse_n"]
        assert bool(force["time_step_assessed"].iloc[0]) is assessed
    big = {k: 10.0 for k in errors}  # a time-step error far wider than the ensemble's spread
    for df, widened in ((at_half, False), (at_one, True)):
        rows = df[df.controller == "gufic"].to_dict("records")
        lim = new_limits(rows, 0.1, None, big)[0]
        assert (lim.upper["force_rmse_n"] > 10.0) is widened


# --- check DIR: a run meets its limits by its scenario's content -------------------------------


def _limits_file(tmp_path, value: float = 100.0):
    p = tmp_path / "limits.toml"
    p.write_text('[[run]]\nscenario = "plane_circle"\ncontroller = "gufic"\nbackend = "mujoco"\n'
                 f'contact_model = "stock"\nmax = {{force_rmse_n = {value}}}\n')  # fmt: skip
    return p


def _plane_runs(**doc_changes) -> tuple[pd.DataFrame, dict]:
    df = cells(models=(("mujoco", "stock"),)).assign(scenario="plane_circle")
    doc = copy.deepcopy(plane_doc()) | doc_changes
    if "dt" in doc_changes:
        df["dt"] = doc_changes["dt"]
    return df, {"plane_circle": doc}


def test_check_dir_refuses_a_run_of_another_scenario_with_the_same_name(tmp_path, capsys):
    limits = _limits_file(tmp_path)
    df, docs = _plane_runs()
    same = result_dir(tmp_path / "same", df, configs=docs)
    assert main(["check", str(same), "--thresholds", str(limits)]) == 0
    capsys.readouterr()
    for change, word in (({"duration": 2.0}, "duration"), ({"dt": 0.0005}, "dt")):
        df, docs = _plane_runs(**change)
        d = result_dir(tmp_path / word, df, configs=docs)
        err = _one_line_refusal(capsys, main(["check", str(d), "--thresholds", str(limits)]))
        assert "not the scenario its limits were set on" in err and f"'{word}'" in err, err


def test_check_dir_judges_the_matching_runs_and_names_the_others(tmp_path, capsys):
    limits = _limits_file(tmp_path)
    good, docs = _plane_runs()
    _, short_docs = _plane_runs(duration=2.0)
    d = result_dir(tmp_path / "mixed", good, configs=docs)
    # the same rows, a second scenario document for half of them
    import json

    m = json.loads((d / "manifest.json").read_text())
    for run in m["runs"][::2]:
        run["scenario_config"] = short_docs["plane_circle"]
    (d / "manifest.json").write_text(json.dumps(m))
    assert main(["check", str(d), "--thresholds", str(limits)]) == 0
    cap = capsys.readouterr()
    assert "not judged" in cap.err and "duration" in cap.err
    assert cap.out.count(" ok") == 2  # GUFIC's members 1 and 3; 0 and 2 ran the 2 s copy


# --- a directory check DIR would refuse is refused by every analysis command ------------------


@pytest.mark.parametrize("damage", ["partial", "edited"])
def test_attribute_and_plot_refuse_what_check_dir_refuses(tmp_path, capsys, damage):
    import json

    d = result_dir(tmp_path / "r", cells())
    if damage == "partial":
        m = json.loads((d / "manifest.json").read_text())
        m["partial"], m["missing"] = True, ["x"]
        (d / "manifest.json").write_text(json.dumps(m))
    else:
        df = pd.read_csv(d / "summary.csv")
        df.loc[0, "force_rmse_n"] = 1.0
        df.to_csv(d / "summary.csv", index=False)
    for command in ("attribute", "plot"):
        err = _one_line_refusal(capsys, main([command, str(d)]))
        assert "corrupt or incomplete" in err
    assert not (d / "attribution.csv").exists() and not (d / "figures").exists()
    assert not (d / "report.md").exists()


def test_converge_refuses_a_sweep_with_runs_missing(tmp_path, capsys):
    import json

    d = _dt_sweep(tmp_path, [0.001, 0.0005, 0.00025])
    m = json.loads((d / "manifest.json").read_text())
    m["counts"]["runs"] += 3
    (d / "manifest.json").write_text(json.dumps(m))
    err = _one_line_refusal(capsys, main(["converge", str(d)]))
    assert "3 of the sweep's" in err and not (d / "convergence.csv").exists()


def test_a_model_suspect_in_one_scenario_stays_valid_in_another():
    """results/paper_law: Drake hydroelastic SAP's suspect runs on the sphere took the model
    out of the plane's claims too (validity was computed over every scenario at once)."""
    from gufic_bench.analysis.attribution import claims, left_out

    a, b = cells(scenario="plane"), cells(scenario="sphere", seed=1)
    b.loc[(b.backend == "e1") & (b.contact_model == "a") & (b.member == 0), "status"] = "suspect"
    df = pd.concat([a, b], ignore_index=True)
    models = {(e.scenario, e.backend, e.contact_model) for e in claims(df, None, {"tank_f": 0.5})}
    assert ("plane", "e1", "a") in models and ("sphere", "e1", "a") not in models
    out = left_out(df)
    assert list(zip(out.scenario, out.backend, out.contact_model, strict=True)) == [("sphere", "e1", "a")]
