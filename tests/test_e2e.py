"""End to end: ``python -m gufic_bench --backend mujoco`` rebuilds the paper's Table 1 within the
bands of gufic_bench/analysis/reference.py and writes the result directory of the output contract
(docs/design.md)."""

from __future__ import annotations

import json

import pandas as pd
import pytest

from gufic_bench.analysis.reference import PAPER_TABLE1, TABLE1_TOLERANCE
from gufic_bench.commands.cli import main
from gufic_bench.config.scenario import load_scenario
from gufic_bench.store.results import summary_columns

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def suite(tmp_path_factory):
    out = tmp_path_factory.mktemp("paper_suite")
    code = main(["--backend", "mujoco", "--out", str(out), "--quiet"])
    return code, out


def test_exit_code_and_contract_files(suite):
    code, out = suite
    assert code == 0
    df = pd.read_csv(out / "summary.csv")
    assert list(df.columns) == summary_columns()
    assert len(df) == 6 and set(df.status) == {"ok"}  # 2 scenarios x GUFIC, GIC, UFIC
    assert set(df.controller) == {"gufic", "gic", "ufic"}
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["versions"]["mujoco"]
    assert df.engine_versions.str.startswith("mujoco=").all()
    for run in manifest["runs"]:
        ts = pd.read_parquet(out / run["timeseries"])
        assert len(ts) == 10_000 and {"t", "p_x", "pd_x", "fz_filt"} <= set(ts.columns)
        # the controller's own channels, as its manifest entry declares them
        for name, info in run["channels"].items():
            assert set(info["columns"]) <= set(ts.columns), name
        assert run["start"]["ik_residual"] < 1e-9


def _row(df, scenario, controller):
    (row,) = df[(df.scenario == scenario) & (df.controller == controller)].itertuples()
    return row


@pytest.mark.parametrize(("scenario", "controller"), sorted(PAPER_TABLE1))
def test_table1_within_tolerance(suite, scenario, controller):
    df = pd.read_csv(suite[1] / "summary.csv")
    r = _row(df, scenario, controller)
    trans, rot, force = PAPER_TABLE1[(scenario, controller)]
    tol = TABLE1_TOLERANCE
    assert r.trans_rmse_m == pytest.approx(trans, rel=tol["trans"])
    assert r.rot_rmse == pytest.approx(rot, rel=tol["rot"])
    assert r.force_rmse_n == pytest.approx(force, rel=tol[f"force_{controller}"])


def test_papers_claims_hold(suite):
    df = pd.read_csv(suite[1] / "summary.csv")
    for scenario in ("plane_circle", "sphere_line"):
        gufic, gic = _row(df, scenario, "gufic"), _row(df, scenario, "gic")
        assert gufic.force_rmse_n < gic.force_rmse_n
        g = load_scenario(scenario).controller_config("gufic")
        assert gufic.tank_f_min_j > g.force_tank.lower
        assert gufic.tank_i_min_j > g.impedance_tank.lower
    sphere_ratio = (
        _row(df, "sphere_line", "gic").force_rmse_n / _row(df, "sphere_line", "gufic").force_rmse_n
    )
    assert sphere_ratio >= 1.3
