"""Figures and report of a result directory (``python -m gufic_bench plot DIR``)."""

from __future__ import annotations

import hashlib
import json
import os
import re
import shutil
import subprocess
import sys

import pandas as pd
import pytest

from gufic_bench.analysis.plots import KINDS, plot_results, variant_colours
from gufic_bench.analysis.report import main_plot, write_report
from gufic_bench.analysis.result_dir import load_manifest, load_runs
from gufic_bench.base.errors import BenchError
from gufic_bench.commands.cli import main


@pytest.fixture(scope="module")
def fresh(tmp_path_factory):
    """A real result directory: two short scenarios, both controllers, MuJoCo (committed results
    carry no time series, so the tests make their own)."""
    out = tmp_path_factory.mktemp("runs") / "suite"
    args = ["--scenario", "plane_regulation", "--scenario", "plane_line", "--out", str(out)]
    assert main([*args, "--quiet", "--jobs", "2"]) == 0
    return out


@pytest.fixture(scope="module")
def suite(fresh, tmp_path_factory):
    """A copy of that result directory, plotted once."""
    out = tmp_path_factory.mktemp("plots") / "suite"
    shutil.copytree(fresh, out, ignore=shutil.ignore_patterns("figures", "report.md"))
    figures = plot_results(out)
    report = write_report(out, figures)
    return out, figures, report


@pytest.fixture
def small(tmp_path, fresh):
    """A fast result directory: the suite's MuJoCo runs, first 0.5 s, and a fake second backend."""
    out = tmp_path / "small"
    (out / "timeseries").mkdir(parents=True)
    manifest = json.loads((fresh / "manifest.json").read_text())
    runs = []
    for run in [r for r in manifest["runs"] if r["backend"] == "mujoco"]:
        ts = pd.read_parquet(fresh / run["timeseries"]).iloc[:500]
        for backend in ("mujoco", "otherengine"):
            rid = run["run_id"].replace("__mujoco__", f"__{backend}__")
            ts.to_parquet(out / "timeseries" / f"{rid}.parquet")
            runs.append(
                run | {"run_id": rid, "backend": backend, "timeseries": f"timeseries/{rid}.parquet"}
            )
    manifest["runs"] = runs
    summary = pd.read_csv(fresh / "summary.csv")
    summary = summary[summary.backend == "mujoco"]
    other = summary.assign(backend="otherengine")
    pd.concat([summary, other]).to_csv(out / "summary.csv", index=False)
    # the manifest records the summary it goes with (plot refuses one that is not)
    data = (out / "summary.csv").read_bytes()
    manifest["summary"] = {"rows": len(runs), "sha256": hashlib.sha256(data).hexdigest()}
    (out / "manifest.json").write_text(json.dumps(manifest))
    return out


def _links(report_text: str) -> list[str]:
    return re.findall(r"\]\(([^)]+)\)", report_text)


def test_figures_written(suite):
    out, figures, _ = suite
    summary = pd.read_csv(out / "summary.csv")
    for sc in summary.scenario.unique():
        stems = [f"{sc}_{kind}" for kind in KINDS]
        stems += [f"{sc}_channels_{c}" for c in summary.controller.unique()]  # each has channels
        for stem in stems:
            for fmt in ("png", "svg"):
                f = out / "figures" / f"{stem}.{fmt}"
                assert f in figures and f.is_file() and f.stat().st_size > 0, f
    for f in figures:
        if f.suffix == ".png":
            assert f.stat().st_size < 150_000, f"{f.name}: {f.stat().st_size} bytes"


def test_report_links_and_rows(suite):
    out, figures, report = suite
    text = report.read_text()
    links = _links(text)
    assert links and all((out / link).is_file() for link in links)
    assert {out / link for link in links} == {f for f in figures if f.suffix == ".png"}
    for r in pd.read_csv(out / "summary.csv").itertuples():
        assert (
            f"| {r.scenario} | {r.controller} | {r.backend} | {r.contact_model} | {r.status} |"
            in text
        )
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["created_utc"] in text and " ".join(manifest["command"]) in text
    assert all(f"{k} {v}" in text for k, v in manifest["versions"].items())


def test_several_backends_and_main_plot(small, capsys):
    assert main_plot([str(small), "--format", "png"]) == 0
    printed = capsys.readouterr().out.split()
    assert str(small / "report.md") in printed
    assert not list((small / "figures").glob("*.svg"))
    text = (small / "report.md").read_text()
    assert all((small / link).is_file() for link in _links(text))
    sections = {part.split("\n", 1)[0]: part for part in text.split("\n## ")}
    n = len(pd.read_csv(small / "summary.csv"))
    for name in ("Table 1 by phase", "Summary", "Contact audit"):  # a row per run of the engine
        assert sections[name].count("| otherengine |") == n // 2, name


@pytest.mark.parametrize("what", ["timeseries", "manifest.json", "summary.csv", "dir"])
def test_missing_file_is_named(small, what):
    if what == "timeseries":
        missing = small / json.loads((small / "manifest.json").read_text())["runs"][1]["timeseries"]
        missing.unlink()
        target = small
    elif what == "dir":
        missing = target = small / "nope"
    else:
        missing = small / what
        missing.unlink()
        target = small
    with pytest.raises(BenchError, match=re.escape(str(missing))):
        plot_results(target)
    with pytest.raises(BenchError, match=re.escape(missing.name)):
        main_plot([str(target)])


def test_unknown_format(small):
    with pytest.raises(BenchError, match="--format"):
        main_plot([str(small), "--format", "png,bmp"])


def test_one_colour_per_backend_and_contact(small):
    runs = load_runs(small, load_manifest(small))
    colours = variant_colours(runs)
    assert set(colours) == {
        ("mujoco", "published", "published"),
        ("otherengine", "published", "published"),
    }
    assert len(set(colours.values())) == 2


@pytest.mark.parametrize("mplbackend", [None, "TkAgg"])
def test_forces_agg_without_display(small, mplbackend):
    env = {
        k: v for k, v in os.environ.items() if k not in ("MPLBACKEND", "DISPLAY", "WAYLAND_DISPLAY")
    }
    if mplbackend:
        env["MPLBACKEND"] = mplbackend
    code = (
        "import sys, matplotlib; from pathlib import Path; from gufic_bench.analysis.plots import plot_results;"
        "chosen = matplotlib.rcParams['backend'];"  # right after import, before any figure
        "files = plot_results(Path(sys.argv[1]), ('png',)); print(chosen, len(files))"
    )
    proc = subprocess.run(
        [sys.executable, "-c", code, str(small)],
        env=env,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 0, proc.stderr
    # without matplotlib.use("Agg") in the module, MPLBACKEND=TkAgg would still be selected here
    backend, n = proc.stdout.split()
    # 2 scenarios x (position, force, tanks, passivity, the channels of GUFIC, GIC and UFIC)
    assert backend.lower() == "agg" and int(n) == 14


def test_every_declared_channel_is_drawn(suite):
    """The channels figure of each controller has a panel per channel that is not a tank, and
    report.md links it."""
    import matplotlib.image as mpimg

    from gufic_bench.analysis.channel_figures import channel_panels

    out, _, report = suite
    runs = load_runs(out, load_manifest(out))
    gufic = [r for r in runs if r.controller == "gufic"]
    names = [n for n, _ in channel_panels(gufic)]
    declared = [n for n, c in gufic[0].entry["channels"].items() if c["kind"] != "tank"]
    assert names == declared and "V_ref" in names and "tank_f" not in names
    for r in gufic:  # the data of every panel was read
        assert {col for n in names for col in r.entry["channels"][n]["columns"]} <= set(r.data)
    png = out / "figures" / f"{gufic[0].scenario}_channels_gufic.png"
    assert mpimg.imread(png).shape[0] > 2.0 * len(names) * 100  # a panel per channel
    assert f"figures/{png.name}" in report.read_text() and "Channels of GUFIC" in report.read_text()


def test_a_variant_drawn_later_is_thinner_so_agreeing_engines_stay_visible(small):
    from gufic_bench.analysis.plots import Styles

    runs = load_runs(small, load_manifest(small))
    styles = Styles.of_runs(runs)
    first = next(r for r in runs if r.variant[0] == "mujoco")
    later = next(r for r in runs if r.variant[0] == "otherengine")
    assert styles.line(first)["linewidth"] > styles.line(later)["linewidth"]
