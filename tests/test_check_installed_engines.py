"""``check`` judges the engines that are installed: the cells of an engine whose package does not
import (a wheel without the drake extra) are named in one notice and left unjudged, not breaches."""

from __future__ import annotations

import pytest

from gufic_bench.base.errors import EntryUnavailable
from gufic_bench.commands import check
from gufic_bench.commands.check import DEFAULT_PATH
from gufic_bench.commands.cli import main

pytestmark = pytest.mark.slow


def _without_drake(monkeypatch) -> None:
    real = check.load_backend

    def load(name):
        if name == "drake":
            raise EntryUnavailable("engine 'drake' needs the Python package 'pydrake'")
        return real(name)

    monkeypatch.setattr(check, "load_backend", load)


def _limits(tmp_path, engines: tuple[str, ...]):
    """A copy of the committed limits of plane_circle's GIC runs on the engines' default models."""
    head, *runs = DEFAULT_PATH.read_text().split("[[run]]")
    defaults = {"mujoco": "published", "drake": "point_tamsi"}
    mine = [r for r in runs if '"plane_circle"' in r and 'controller = "gic"' in r
            and "robot =" not in r  # the Indy7's runs
            and any(f'backend = "{e}"' in r and f'contact_model = "{defaults[e]}"' in r
                    for e in engines)]  # fmt: skip
    assert len(mine) == len(engines)
    path = tmp_path / "thresholds.toml"
    path.write_text("[[run]]".join([head, *mine]))
    return path


def test_an_engine_not_installed_is_named_and_its_cells_left_unjudged(tmp_path, capsys, monkeypatch):
    _without_drake(monkeypatch)
    path = _limits(tmp_path, ("mujoco", "drake"))
    assert main(["check", "--thresholds", str(path), "--jobs", "1", "--quiet"]) == 0
    out, err = capsys.readouterr()
    (note,) = [line for line in err.splitlines() if "not judged" in line]
    assert "1 run on drake" in note and "plane_circle__gic__drake__point_tamsi" in note
    assert "within limits" in out and "drake" not in out.split("within limits")[0].split("\n")[-1]


def test_no_installed_engine_at_all_is_one_line(tmp_path, capsys, monkeypatch):
    _without_drake(monkeypatch)
    path = _limits(tmp_path, ("drake",))
    assert main(["check", "--thresholds", str(path)]) == 2
    assert "none of its engines is installed" in capsys.readouterr().err


def test_a_filter_that_leaves_no_cell_says_so_not_that_engines_are_missing(tmp_path, capsys):
    """``check --scenario X`` for a scenario the file has no limits for is refused in one line
    naming what the file covers, before anything runs (it used to say no engine was installed)."""
    path = _limits(tmp_path, ("mujoco",))
    assert main(["check", "--thresholds", str(path), "--scenario", "plane_regulation"]) == 2
    err = capsys.readouterr().err
    assert "no limits for the cells chosen" in err and "its scenarios: plane_circle" in err
    assert "none of its engines" not in err
