"""report.md's comparison of the published and the printed law (``--preset published,paper``,
results/paper_law): a claim is drawn only from runs that finished. Runs that all failed
(diverged) are named, and the claim says it cannot be drawn, never "no"."""

from __future__ import annotations

import json
import math

import pandas as pd

from gufic_bench.analysis.report import write_report
from gufic_bench.analysis.table import preset_comparison
from tests.analysis_dirs import result_dir

#: What a claim cell says in place of a verdict (gufic_bench.analysis.table.NOT_DRAWN).
NOT_DRAWN = "cannot be drawn"
FIGURES = {"trans_rmse_m": 0.02, "rot_rmse": 0.01, "force_normal_rmse_contact_n": 1.0,
           "created_w": 0.1, "created_steady_w": 0.0}  # fmt: skip


def rows(failed, members: int = 2) -> pd.DataFrame:
    """GUFIC and GIC under both laws on one model; the (preset, controller) pairs in ``failed``
    diverge in every member (their metrics NaN, as a failed run's row has them)."""
    out = []
    for preset in ("published", "paper"):
        for ctrl in ("gufic", "gic"):
            for k in range(members):
                bad = (preset, ctrl) in failed
                out.append({"scenario": "plane_circle", "controller": ctrl, "backend": "mujoco",
                            "contact_model": "matched", "preset": preset, "member": k,
                            "status": "failed" if bad else "ok",
                            "reason": f"diverged at t = 0.{k + 3} s" if bad else "",
                            "force_rmse_n": math.nan if bad else {"gufic": 4.0, "gic": 6.0}[ctrl]}
                           | {m: math.nan if bad else v for m, v in FIGURES.items()})  # fmt: skip
    return pd.DataFrame(out)


def claim(text: str, preset: str) -> str:
    (line,) = [ln for ln in text.splitlines()
               if ln.startswith(f"| plane_circle | mujoco | matched | {preset} |")]  # fmt: skip
    return line


def test_runs_that_all_diverged_are_not_a_no():
    text = preset_comparison(rows({("paper", "gufic"), ("paper", "gic")}))
    assert claim(text, "published") == "| plane_circle | mujoco | matched | published | yes | yes |"
    assert claim(text, "paper") == (f"| plane_circle | mujoco | matched | paper | {NOT_DRAWN} | "
                                    f"{NOT_DRAWN} |")  # fmt: skip
    assert "| no |" not in text and "- /" not in text and "/ -" not in text
    assert "| plane_circle | gufic | mujoco | matched | 0.0200 / failed |" in text
    (note,) = [ln for ln in text.splitlines() if ln.startswith("- ")]
    assert "cannot be drawn" in note and "every run of GUFIC and GIC failed" in note
    for ctrl in ("gufic", "gic"):  # each run by its whole id (preset and member), its reason
        for k in range(2):
            assert f"`plane_circle__{ctrl}__mujoco__matched__paper__m00{k}` (diverged at t = 0.{k + 3} s)" in note


def test_only_the_claims_that_read_the_failed_runs_are_withheld():
    text = preset_comparison(rows({("paper", "gic")}))  # GUFIC's tanks can still be judged
    assert claim(text, "paper") == f"| plane_circle | mujoco | matched | paper | {NOT_DRAWN} | yes |"
    (note,) = [ln for ln in text.splitlines() if ln.startswith("- ")]
    assert "every run of GIC failed" in note and "__gufic__" not in note


def test_a_cell_with_a_finished_member_keeps_its_verdict():
    df = rows({("paper", "gufic")})
    df.loc[(df.preset == "paper") & (df.controller == "gufic") & (df.member == 0),
           ["status", "reason", "force_rmse_n"]] = ["ok", "", 7.0]  # fmt: skip
    text = preset_comparison(df)
    assert claim(text, "paper") == "| plane_circle | mujoco | matched | paper | no | no |"
    assert NOT_DRAWN not in text


def test_report_md_says_the_printed_law_comparison_cannot_be_drawn(tmp_path):
    df = rows({("paper", "gufic"), ("paper", "gic")})
    d = result_dir(tmp_path / "d", df)
    manifest = json.loads((d / "manifest.json").read_text())
    (d / "timeseries").mkdir()
    for i, run in enumerate(manifest["runs"]):
        if run["status"] == "failed":
            run["timeseries"] = None
        else:
            run["timeseries"] = f"timeseries/{i}.parquet"
            (d / run["timeseries"]).touch()
    (d / "manifest.json").write_text(json.dumps(manifest))
    text = write_report(d, []).read_text()
    section = text.split("## Table 1 under the published and the printed law")[1].split("\n## ")[0]
    assert claim(section, "paper").endswith(f"| {NOT_DRAWN} | {NOT_DRAWN} |")
    assert "the comparison cannot be drawn, every run of GUFIC and GIC failed" in section
    assert "`plane_circle__gic__mujoco__matched__paper__m001`" in section
