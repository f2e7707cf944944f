"""A sweep drawn over the set-up's tolerances (``ensemble = N``, ``spread = "tolerances"``): each
member's document holds its draws (start, surface, F/T bias) and re-parses to that member's
set-up, the members differ from one another and from a numerical sweep's, and ``spread`` without
an ensemble is refused naming the sweep file and the key."""

from __future__ import annotations

import pytest

from gufic_bench.base.errors import ScenarioError
from gufic_bench.config.tolerances import member_scenario
from gufic_bench.sweep.runs import spec_of
from gufic_bench.sweep.variants import load_sweep

SWEEP = """name = "tol"
scenario = "plane_regulation"
backends = ["mujoco"]
controllers = ["gic"]
ensemble = 3
{spread}
[[axis]]
key = "dt"
values = [0.001, 0.002]
"""


def _sweep(tmp_path, spread: str):
    f = tmp_path / "s.toml"
    f.write_text(SWEEP.format(spread=spread), encoding="utf-8")
    return load_sweep(f)


def test_members_are_set_up_within_the_tolerances(tmp_path):
    tol = _sweep(tmp_path, 'spread = "tolerances"')
    num = _sweep(tmp_path, "")
    assert tol.spread == "tolerances" and num.spread == "numerical" and tol.members == 3
    assert [t.run_id for t in tol.tasks] == [t.run_id for t in num.tasks]
    at_1ms = [t for t in tol.tasks if t.axes["dt"] == 0.001]
    shifts = {tuple(t.doc["start"]["shift_m"]) for t in at_1ms}
    assert len(shifts) == 3  # three members, three set-ups
    assert all("shift_m" not in (t.doc.get("start") or {}) for t in num.tasks)
    numerical = {n.run_id: n for n in num.tasks}
    for t in at_1ms:
        got = spec_of(t).scenario  # the task's document is the member's set-up
        want = member_scenario(spec_of(numerical[t.run_id]).scenario, t.member)
        assert got.task.start == want.task.start
        assert got.sensor.bias == want.sensor.bias
        assert [s.center for s in got.scene.surfaces] == [s.center for s in want.scene.surfaces]
    assert len({t.scenario_sha256 for t in at_1ms}) == 3  # each member its own document


def test_tolerances_without_an_ensemble_are_refused(tmp_path):
    f = tmp_path / "s.toml"
    f.write_text(SWEEP.format(spread='spread = "tolerances"').replace("ensemble = 3", "ensemble = 1"))
    with pytest.raises(ScenarioError) as e:
        load_sweep(f)
    assert e.value.key == "spread" and str(f) in str(e.value)


def test_the_sweeps_manifest_says_over_which_spread(tmp_path):
    import json

    from gufic_bench.commands.cli import main

    f = tmp_path / "s.toml"
    f.write_text(SWEEP.format(spread='spread = "tolerances"').replace("ensemble = 3", "ensemble = 2")
                 .replace("values = [0.001, 0.002]", "values = [0.001]"))  # fmt: skip
    out = tmp_path / "out"
    assert main(["sweep", str(f), "--out", str(out), "--quiet"]) == 0
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["ensemble"] == {"members": 2, "spread": "tolerances"}
