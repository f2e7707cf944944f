"""Determinism and parallel runs: the same command gives the same metrics, bit for bit, serially
twice and on a process pool."""

from __future__ import annotations

import pandas as pd

from gufic_bench.commands.cli import main

#: Everything in summary.csv that a run computes (not its wall time).
METRICS = [
    "status", "trans_rmse_m", "rot_rmse", "force_rmse_n", "force_rmse_contact_n", "peak_force_n",
    "tank_f_min_j", "tank_i_min_j", "tank_f_final_j", "tank_i_final_j", "contact_loss_frac",
    "steps", "first_contact_s",
]  # fmt: skip


def _summary(tmp_path, name: str, jobs: int) -> pd.DataFrame:
    out = tmp_path / name
    args = ["--scenario", "plane_regulation", "--controller", "gufic,gic"]
    assert main([*args, "--jobs", str(jobs), "--out", str(out), "--quiet"]) == 0
    return pd.read_csv(out / "summary.csv", dtype=str)  # compare the written text, not floats


def test_same_command_same_metrics_serial_and_parallel(tmp_path):
    a = _summary(tmp_path, "a", jobs=1)
    b = _summary(tmp_path, "b", jobs=1)
    c = _summary(tmp_path, "c", jobs=2)
    assert len(a) == 2
    pd.testing.assert_frame_equal(a[METRICS], b[METRICS])
    pd.testing.assert_frame_equal(a[METRICS], c[METRICS])
    assert list(c.scenario) == list(a.scenario) and list(c.controller) == list(a.controller)


def test_out_dir_with_results_is_refused_without_force(tmp_path, capsys):
    out = tmp_path / "o"
    args = ["--scenario", "plane_regulation", "--controller", "gic", "--out", str(out), "--quiet"]
    assert main(args) == 0
    assert main(args) == 2
    assert "--force" in capsys.readouterr().err
    assert main([*args, "--force"]) == 0


def test_a_sweep_record_and_a_run_result_print_one_progress_line_format():
    """The sweep and the main command print finished runs with one printer
    (orchestration/suite.Progress): the same counter, status, time and speed, a sweep's line with
    its axis values after the run id."""
    import io

    from gufic_bench.orchestration.suite import Progress

    stream = io.StringIO()
    p = Progress(2, enabled=True, stream=stream)
    summary = {"status": "ok", "wall_time_s": 1.5, "steps_per_s": 2000.0, "reason": ""}
    p.recorded({"run_id": "a__gic__mujoco__published__0123456789ab",
                "axes": {"controllers.gic.K": 3}, "summary": summary})  # fmt: skip
    failed = {"status": "failed", "wall_time_s": float("nan"), "reason": "error: boom"}
    p.recorded({"run_id": "b", "axes": {}, "summary": failed})
    lines = stream.getvalue().splitlines()
    assert lines == [
        "[1/2 done] a__gic__mujoco__published__0123456789ab controllers.gic.K=3 ok in 1.50 s "
        "(2,000 steps/s)",
        "[2/2 done] b failed: error: boom",
    ]
