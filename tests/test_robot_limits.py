"""Limits of a scenario run on another robot (``robot`` in a thresholds ``[[run]]``,
gufic_bench/analysis/limits.py): the key round-trips through ``check --update``, a run of another
robot is never judged by the limits of the scenario's own robot (it is "not covered"), an
unknown robot is refused in one line (exit 2), and a file without the key reads as before."""

from __future__ import annotations

import pytest

from gufic_bench.analysis.limits import load_thresholds
from gufic_bench.base.paths import REPO_ROOT
from gufic_bench.commands.check import DEFAULT_PATH
from gufic_bench.commands.cli import main
from gufic_bench.run.spec import run_id

ROBOTS = REPO_ROOT / "results" / "robots"
CELL = 'controller = "gufic"\nbackend = "mujoco"\ncontact_model = "published"\n'


def _no_runs(monkeypatch):
    from gufic_bench.commands import check

    monkeypatch.setattr(check, "run_all", lambda *a, **k: pytest.fail("check DIR ran"))


def test_a_robot_key_round_trips_through_update_from_a_directory(tmp_path, capsys, monkeypatch):
    _no_runs(monkeypatch)
    path = tmp_path / "t.toml"
    args = ["check", str(ROBOTS), "--thresholds", str(path), "--controller", "gufic"]
    assert main([*args, "--update", "--scenario", "plane_circle.panda"]) == 0
    capsys.readouterr()
    _, limits = load_thresholds(path)
    assert len(limits) == 6  # three engines x default and matched contact
    assert {(l.scenario, l.robot) for l in limits} == {("plane_circle", "panda")}
    assert all(l.run_id.startswith("plane_circle.panda__gufic__") for l in limits)
    assert path.read_text().count('robot = "panda"') == 6
    # a rewrite from the same runs keeps the runs (same ids, same limits) and the key
    assert main([*args, "--update", "--scenario", "plane_circle.panda"]) == 0
    assert load_thresholds(path)[1] == limits
    capsys.readouterr()
    # judged: the Panda's runs only; the other robots' runs of the directory are named
    assert main([*args, "--scenario", "plane_circle"]) == 0
    out, err = capsys.readouterr()
    judged = {ln.split()[0] for ln in out.splitlines() if "__" in ln.split(" ", 1)[0]}
    assert judged and all(i.startswith("plane_circle.panda__gufic__") for i in judged)
    (note,) = [ln for ln in err.splitlines() if ln.startswith("note: not covered:")]
    assert "plane_circle__gufic__mujoco__published" in note
    assert "plane_circle.ur10__gufic__mujoco__published" in note
    # --contact-model default: each engine's default model of the scenario
    mine = tmp_path / "default.toml"
    assert main(["check", str(ROBOTS), "--thresholds", str(mine), "--update", "--controller",
                 "gufic", "--scenario", "plane_circle.ur10", "--contact-model", "default"]) == 0  # fmt: skip
    _, limits = load_thresholds(mine)
    assert {(l.robot, l.backend, l.contact_model) for l in limits} == {
        ("ur10", "drake", "point_tamsi"), ("ur10", "mujoco", "published"),
        ("ur10", "pybullet", "rigid")}  # fmt: skip


def test_a_panda_run_is_not_judged_by_the_indy7_limits(tmp_path, capsys, monkeypatch):
    """Limits of the Indy7's cell only (tightened so that the Panda's runs would breach them):
    the directory's Indy7 runs are judged and pass, the Panda's and the UR10's are not covered."""
    _no_runs(monkeypatch)
    _, committed = load_thresholds(DEFAULT_PATH)
    (own,) = [l for l in committed if l.run_id == "plane_circle__gufic__mujoco__published"]
    assert own.robot is None
    path = tmp_path / "t.toml"
    limits = ", ".join(f"{k} = {v}" for k, v in own.upper.items())
    path.write_text(f'[[run]]\nscenario = "plane_circle"\n{CELL}max = {{{limits}}}\n')
    assert main(["check", str(ROBOTS), "--thresholds", str(path)]) == 0
    out, err = capsys.readouterr()
    judged = {ln.split()[0] for ln in out.splitlines() if "__" in ln.split(" ", 1)[0]}
    assert judged == {f"plane_circle__gufic__mujoco__published__m00{k}" for k in (0, 1)}
    (note,) = [ln for ln in err.splitlines() if ln.startswith("note: not covered:")]
    assert "plane_circle.panda__gufic__mujoco__published" in note


def test_an_unknown_robot_is_refused_in_one_line(tmp_path, capsys):
    path = tmp_path / "t.toml"
    path.write_text(f'[[run]]\nscenario = "plane_circle"\n{CELL}robot = "pandaa"\n'
                    "max = { trans_rmse_m = 1.0 }\n")  # fmt: skip
    assert main(["check", "--thresholds", str(path)]) == 2
    (line,) = capsys.readouterr().err.strip().splitlines()
    assert str(path) in line and "'run[0].robot'" in line and "pandaa" in line
    assert "panda" in line.replace("pandaa", "")  # the known robots are named


def test_a_file_without_the_key_loads_as_before_and_the_own_robot_is_the_same_run(tmp_path):
    _, limits = load_thresholds(DEFAULT_PATH)
    old = [l for l in limits if l.robot is None]
    assert len(old) == 105 and {l.robot for l in limits} == {None, "panda", "ur10"}
    for l in old:  # the ids every existing cell had
        assert l.run_id == run_id(l.scenario, l.controller, l.backend, l.contact_model, l.preset)
    text = f'[[run]]\nscenario = "plane_circle"\n{CELL}max = {{ trans_rmse_m = 1.0 }}\n'
    plain, own = tmp_path / "plain.toml", tmp_path / "own.toml"
    plain.write_text(text)
    own.write_text(text.replace(CELL, CELL + 'robot = "indy7"\n'))  # the scenario's own robot
    assert load_thresholds(own)[1] == load_thresholds(plain)[1]
    (lim,) = load_thresholds(plain)[1]
    assert lim.robot is None and lim.run_id == "plane_circle__gufic__mujoco__published"


@pytest.mark.slow
def test_a_robot_cell_runs_on_its_robot_and_update_fills_it_in(tmp_path, capsys):
    """A hand-written robot cell: ``check --update`` runs the scenario on the Panda (its run
    named so, at the Panda's step), writes the limits with the key, and ``check`` passes."""
    path = tmp_path / "t.toml"
    path.write_text(f'[[run]]\nscenario = "plane_regulation"\n{CELL.replace("gufic", "gic")}'
                    'robot = "panda"\n')  # fmt: skip
    assert main(["check", "--thresholds", str(path), "--update", "--quiet"]) == 0
    (lim,) = load_thresholds(path)[1]
    assert lim.robot == "panda" and lim.upper
    assert 'robot = "panda"' in path.read_text()
    capsys.readouterr()
    assert main(["check", "--thresholds", str(path), "--quiet"]) == 0
    out = capsys.readouterr().out
    assert "plane_regulation.panda__gic__mujoco__published" in out and "BREACH" not in out
