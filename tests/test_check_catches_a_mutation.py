"""`check` catches a 0.5% change: limits written from a small ensemble of the built-in
plane_circle (GUFIC, MuJoCo's matched contact) hold the cell's own run and its run through
``--fp-path``, and the same cell with GUFIC's translational stiffness K_p raised by 0.5% breaches
them, naming the cell (docs/design.md, "Regression limits from data"; the committed study over
every cell and several mutations: results/studies/mutations)."""

from __future__ import annotations

from dataclasses import replace

import tomlkit

from gufic_bench.analysis.limits import load_thresholds, write_thresholds
from gufic_bench.base.paths import SCENARIO_DIR
from gufic_bench.commands.cli import main

CELL = "plane_circle__gufic__mujoco__matched"


def test_a_half_percent_stiffer_law_breaches_the_limits(tmp_path, capsys):
    ens, own, limits = tmp_path / "ens", tmp_path / "own", tmp_path / "limits.toml"
    assert main(["--scenario", "plane_circle", "--controller", "gufic", "--backend", "mujoco",
                 "--contact-model", "matched", "--ensemble", "3", "--out", str(ens),
                 "--quiet"]) == 0  # fmt: skip
    assert main(["check", str(ens), "--thresholds", str(limits), "--update"]) == 0
    # the cell's own start, run fresh and kept (three perturbed members need not hold it: its
    # verdict is not asserted), then held by the limits through --fp-path
    main(["check", "--thresholds", str(limits), "--out", str(own), "--quiet"])
    assert (own / "summary.csv").is_file()
    assert main(["check", str(ens), "--thresholds", str(limits), "--update",
                 "--fp-path", str(own)]) == 0  # fmt: skip
    meta, (lim,) = load_thresholds(limits)
    assert set(lim.upper) == set(lim.lower)  # a band on every metric
    capsys.readouterr()
    assert main(["check", "--thresholds", str(limits), "--quiet"]) == 0

    doc = tomlkit.parse((SCENARIO_DIR / "plane_circle.toml").read_text(encoding="utf-8"))
    doc["controllers"]["gufic"]["K_p"] = [k * 1.005 for k in doc["controllers"]["gufic"]["K_p"]]
    stiffer = tmp_path / "stiffer.toml"
    stiffer.write_text(tomlkit.dumps(doc), encoding="utf-8")
    pointed = tmp_path / "pointed.toml"
    write_thresholds(pointed, [replace(lim, scenario_file="stiffer.toml")], 0.1, meta["versions"])
    capsys.readouterr()
    assert main(["check", "--thresholds", str(pointed), "--quiet"]) == 1
    err = capsys.readouterr().err
    assert f"breach: {CELL}: " in err
