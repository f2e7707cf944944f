"""`attribute` on a result directory holding runs of several robots: the robot a factor of the
variance split (its share equal to one computed from group means with pandas), each claim
judged per robot, and a directory of one robot attributed as before. Directories are written
by hand (tests/analysis_dirs.py): no engine runs."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from gufic_bench.analysis.attribution import HEADLINE, claims, verdicts
from gufic_bench.commands.attribute import main_attribute, robot_name, with_robots
from tests.analysis_dirs import cells, result_dir

MODELS = (("e1", "a"), ("e1", "b"), ("e2", "a"))
#: Per robot: (its scenario's name in the run ids, its time step, GIC's force RMSE above GUFIC's).
ROBOTS = {"indy7": ("s", 0.001, 1.0), "panda": ("s.panda", 0.0002, 0.6)}


def _two_robots(shift: float = 0.3) -> pd.DataFrame:
    """Runs of GUFIC and GIC on two robots, 4 members per cell: the Panda's force RMSE
    ``shift`` N above the Indy7's, GIC's lead over GUFIC smaller on the Panda, each robot at
    its own time step."""
    parts = []
    for i, (scenario, dt, above) in enumerate(ROBOTS.values()):
        df = cells(MODELS, members=4, seed=i, scenario=scenario, gic_above=above)
        for col in ("force_rmse_n", "force_rmse_contact_n"):
            df[col] += shift * i
        parts.append(df.assign(dt=dt))
    return pd.concat(parts, ignore_index=True)


def _configs() -> dict:
    return {
        scenario: {"name": scenario, "robot": robot} for robot, (scenario, _, _) in ROBOTS.items()
    }


def _ss_between(y: pd.Series, keys) -> float:
    """Sum of squares of the group means of ``y`` about its mean (pandas only)."""
    means = y.groupby(keys).transform("mean")
    return float(((means - y.mean()) ** 2).sum())


@pytest.fixture
def two(tmp_path) -> tuple[Path, pd.DataFrame]:
    df = _two_robots()
    return result_dir(tmp_path / "two", df, configs=_configs()), df


def test_the_robots_share_is_printed_and_equals_the_group_means_share(two, capsys):
    path, df = two
    assert main_attribute([str(path)]) == 0
    out = capsys.readouterr().out
    split = pd.read_csv(path / "attribution.csv")
    head = split[(split["comparison"] == HEADLINE) & (split["metric"] == "force_rmse_n")]
    assert set(head["scenario"]) == {"s"}  # the scenario's runs on both robots split together
    assert int(head["runs"].iloc[0]) == len(df)
    assert int(head["models"].iloc[0]) == 2 * len(MODELS)  # robot and model pairs
    share = head.set_index("factor")["share"]
    assert "time step" not in share  # each robot at its own step: the step is the robot's
    # the independent computation: the between-robot and the controller x robot sums of squares
    y = df["force_rmse_n"].astype(float).reset_index(drop=True)
    robot = pd.Series(["panda" if s.endswith(".panda") else "indy7" for s in df["scenario"]])
    ctrl = df["controller"].reset_index(drop=True)
    total = float(((y - y.mean()) ** 2).sum())
    ss_robot = _ss_between(y, robot)
    ss_inter = _ss_between(y, [robot, ctrl]) - ss_robot - _ss_between(y, ctrl)  # balanced
    assert share["robot"] == pytest.approx(ss_robot / total, rel=1e-9, abs=1e-12)
    assert share["controller x robot"] == pytest.approx(ss_inter / total, rel=1e-9, abs=1e-12)
    assert share.sum() == pytest.approx(1.0, abs=1e-9)
    # printed beside the other factors, the robot first, and in the headline
    header = next(
        line for line in out.splitlines() if line.startswith("scenario") and "robot" in line
    )
    assert header.split()[2:5] == ["robot", "engine", "model"]
    assert "ctrl x robot" in header
    row = next(line for line in out.splitlines() if line.split()[:2] == ["s", "force_rmse_n"])
    x = share["robot"]
    assert row.split()[2] == f"{100 * x:.{2 if 0 < x < 0.01 or 0.99 < x < 1 else 1}f}%"
    assert "on 2 robots (indy7, panda)" in out and "the robot " in out


def test_one_verdict_per_robot_with_its_interval(two, capsys):
    path, df = two
    assert main_attribute([str(path)]) == 0
    out = capsys.readouterr().out
    v = pd.read_csv(path / "verdicts.csv")
    rows = v[v["claim"] == "GIC − GUFIC force_rmse_n"].drop_duplicates(["scenario", "where"])
    assert sorted(rows["where"]) == ["robot=indy7", "robot=panda"]
    assert set(rows["scenario"]) == {"s"}
    assert set(rows["verdict"]) == {"controller: holds"}
    # each robot's effect is its own runs' GIC − GUFIC, over its own three models
    for robot, (scenario, _, above) in ROBOTS.items():
        mine = df[df["scenario"] == scenario]
        effect = v[(v["claim"] == "GIC − GUFIC force_rmse_n") & (v["where"] == f"robot={robot}")]
        assert len(effect) == len(MODELS)
        for r in effect.itertuples():
            x = mine[(mine["backend"] == r.backend) & (mine["contact_model"] == r.contact_model)]
            d = (x[x["controller"] == "gic"]["force_rmse_n"].mean()
                 - x[x["controller"] == "gufic"]["force_rmse_n"].mean())  # fmt: skip
            assert r.estimate == pytest.approx(d, rel=1e-12)
            assert r.low < d < r.high
        assert effect["estimate"].mean() == pytest.approx(above, abs=0.05)
        line = next(s for s in out.splitlines() if s.strip().startswith(f"{robot}: ")
                    and "N over 3 models" in s)  # fmt: skip
        assert "95% intervals within [" in line and line.endswith("controller: holds")
    assert "GIC − GUFIC force_rmse_n, per robot:" in out


def test_a_robot_without_a_valid_model_is_said_so(tmp_path, capsys):
    df = _two_robots()
    panda = df["scenario"] == "s.panda"
    df.loc[panda & (df["controller"] == "gic") & (df["member"] == 0), "status"] = "failed"
    path = result_dir(tmp_path / "d", df, configs=_configs())
    assert main_attribute([str(path)]) == 0
    out = capsys.readouterr().out
    assert "panda: no physically valid model with both controllers" in out
    assert "s at robot=panda: e1 a: 1 of 8 runs failed" in out
    v = pd.read_csv(path / "verdicts.csv")
    assert set(v["where"]) == {"robot=indy7"}


def test_one_robot_is_attributed_as_before(tmp_path, capsys):
    df = cells(MODELS, members=4)
    plain = result_dir(tmp_path / "plain", df)
    named = result_dir(tmp_path / "named", df, configs={"s": {"name": "s", "robot": "indy7"}})
    outs = []
    for path in (plain, named):
        assert main_attribute([str(path)]) == 0
        outs.append(capsys.readouterr().out.replace(str(path), "DIR"))
    assert outs[0] == outs[1]
    for name in ("attribution.csv", "verdicts.csv"):
        assert (plain / name).read_bytes() == (named / name).read_bytes()
    split = pd.read_csv(plain / "attribution.csv")
    assert not split["factor"].isin(["robot", "controller x robot"]).any()
    assert pd.read_csv(plain / "verdicts.csv")["where"].isna().all()  # judged at nothing more


def test_the_robot_of_a_run():
    here = Path(__file__).resolve().parents[1]
    assert robot_name({"scenario_config": {"robot": "panda"}}) == "panda"
    assert robot_name({"scenario_config": {"robot": str(here / "robots" / "ur10")}}) == "ur10"
    assert robot_name({"scenario_config": {"robot": "/nowhere/my_arm"}}) == "my_arm"
    assert robot_name({}) == "indy7"  # a manifest that records no robot: the paper's arm
    df = pd.DataFrame({"scenario": ["s", "s.panda", "t_panda"]})
    got = with_robots(df, ["indy7", "panda", "panda"])
    assert got["scenario"].tolist() == ["s", "s", "t_panda"]
    assert got["run_scenario"].tolist() == ["s", "s.panda", "t_panda"]
    assert with_robots(df, ["indy7"] * 3) is df


def test_a_convergence_study_widens_only_its_own_robots_intervals():
    df = _two_robots().assign(dt=0.001)
    df = with_robots(df, ["panda" if s.endswith(".panda") else "indy7" for s in df["scenario"]])
    errors = {("s", c, "published", b, m, "force_rmse_n", 0.001): 0.01
              for c in ("gufic", "gic") for b, m in MODELS}  # fmt: skip
    effects = [e for e in claims(df, dt_errors=errors) if e.claim == "GIC − GUFIC force_rmse_n"]
    by = {e.where: [] for e in effects}
    for e in effects:
        by[e.where].append(e.dt_error)
    assert sorted(by) == ["robot=indy7", "robot=panda"]
    assert by["robot=indy7"] == pytest.approx([0.02] * len(MODELS))
    assert all(math.isnan(x) for x in by["robot=panda"])
    v = verdicts(effects)
    assert v.set_index("where")["time_step_assessed"].to_dict() == {"robot=indy7": True,
                                                                    "robot=panda": False}  # fmt: skip


def test_the_time_step_within_a_robot_is_still_a_factor(tmp_path, capsys):
    df = _two_robots()
    extra = df[df["scenario"] == "s"].assign(dt=0.0005)
    extra["force_rmse_n"] += np.linspace(0.0, 0.01, len(extra))
    path = result_dir(tmp_path / "d", pd.concat([df, extra], ignore_index=True), configs=_configs())
    assert main_attribute([str(path)]) == 0
    capsys.readouterr()
    v = pd.read_csv(path / "verdicts.csv")
    assert {"robot=indy7, dt=0.001", "robot=indy7, dt=0.0005", "robot=panda, dt=0.0002"} <= set(
        v["where"]
    )
