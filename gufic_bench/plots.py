"""Figures and a Markdown report for a result directory: ``python -m gufic_bench plot DIR``.

Per scenario, the paper's figures are rebuilt from the time series of every run in the directory
(every backend x contact model x controller overlaid): the TCP position against the desired one,
the filtered force along the tool axis against the desired force, and both GUFIC tank energies
with their bounds. They go to ``DIR/figures/<scenario>_<kind>.<format>``; ``DIR/report.md`` shows
the summary table and links the PNGs.

Colours name a (backend, contact model, preset) variant and stay the same in every figure of the
directory; the line style names the controller (GUFIC solid, GIC dash-dotted); desired values are
black and dashed.
"""

from __future__ import annotations

import argparse
import json
import math
import shlex
from dataclasses import dataclass
from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # before pyplot: no display needed, whatever MPLBACKEND says

import matplotlib.pyplot as plt
import pandas as pd
import pyarrow.parquet as pq
from matplotlib.colors import to_hex
from matplotlib.figure import Figure

from gufic_bench.errors import BenchError

#: Figure kinds, in report order: file stem suffix -> caption.
KINDS: dict[str, str] = {
    "position": "TCP position, actual vs desired",
    "force": "Force along the tool axis (filtered) vs desired",
    "tanks": "GUFIC tank energies with their bounds",
    "passivity": "Passivity audit: energy the closed loop created (gap above its running minimum)",
}
#: Output formats ``--format`` accepts.
FORMATS = ("png", "svg", "pdf")
#: PNG resolution: small files to commit, still readable on GitHub.
DPI = 110
#: Plot every n-th sample of the 1 kHz series.
DOWNSAMPLE = 5
#: Line style per controller (anything else: dotted).
CONTROLLER_STYLE = {"gufic": "-", "gic": "-."}
#: Time-series columns the figures read.
COLUMNS = ["t", "p_x", "p_y", "p_z", "pd_x", "pd_y", "pd_z", "fz_filt", "tank_f", "tank_i"]
#: Columns read when present (result directories written before the passivity audit lack them).
OPTIONAL_COLUMNS = ["passivity_gap_j"]
#: Summary columns of the report table and their number formats.
REPORT_COLUMNS: dict[str, str | None] = {
    "scenario": None,
    "controller": None,
    "backend": None,
    "contact_model": None,
    "status": None,
    "trans_rmse_m": ".4f",
    "rot_rmse": ".4f",
    "force_rmse_n": ".2f",
    "force_rmse_contact_n": ".2f",
    "tank_f_min_j": ".2f",
    "tank_i_min_j": ".2f",
    "contact_loss_frac": ".3f",
    "passivity_residual_j": ".3f",
    "energy_created_j": ".3f",
    "steps_per_s": ",.0f",
}
_EMPTY = "—"


@dataclass(frozen=True)
class Run:
    """One run of a result directory: its manifest entry and its (downsampled) time series."""

    entry: dict
    data: pd.DataFrame

    @property
    def scenario(self) -> str:
        return self.entry["scenario"]

    @property
    def controller(self) -> str:
        return self.entry["controller"]["controller"]

    @property
    def variant(self) -> tuple[str, str, str]:
        """What a colour stands for: (backend, contact model, preset)."""
        e = self.entry
        return e["backend"], e["contact_model"], e.get("preset", "published")

    @property
    def label(self) -> str:
        """Legend text: backend/contact/CONTROLLER, plus the preset and status when unusual."""
        backend, contact, preset = self.variant
        text = f"{backend}/{contact}/{self.controller.upper()}"
        if preset != "published":
            text += f" [{preset}]"
        if self.entry.get("status", "ok") != "ok":
            text += f" ({self.entry['status']})"
        return text


# --- reading -------------------------------------------------------------------------------------


def load_manifest(result_dir: Path) -> dict:
    """The manifest of ``result_dir``, after checking the directory and every file it names.

    Raises :class:`BenchError` naming the missing directory or file.
    """
    result_dir = Path(result_dir)
    if not result_dir.is_dir():
        raise BenchError(f"{result_dir}: result directory not found")
    for name in ("summary.csv", "manifest.json"):
        if not (result_dir / name).is_file():
            raise BenchError(f"{result_dir / name}: missing (not a result directory?)")
    try:
        manifest = json.loads((result_dir / "manifest.json").read_text())
    except json.JSONDecodeError as exc:
        raise BenchError(f"{result_dir / 'manifest.json'}: not valid JSON: {exc}") from exc
    runs = manifest.get("runs")
    if not isinstance(runs, list) or not runs:
        raise BenchError(f"{result_dir / 'manifest.json'}: key 'runs': expected a non-empty list")
    for run in runs:
        ts = result_dir / run.get("timeseries", "")
        if not ts.is_file():
            raise BenchError(
                f"{ts}: time-series file named in manifest.json (run {run.get('run_id')}) is missing"
            )
    return manifest


def load_runs(result_dir: Path, manifest: dict, step: int = DOWNSAMPLE) -> list[Run]:
    """Every run of the manifest with every ``step``-th sample of the columns the figures use."""
    runs = []
    for entry in manifest["runs"]:
        path = Path(result_dir) / entry["timeseries"]
        optional = [c for c in OPTIONAL_COLUMNS if c in pq.read_schema(path).names]
        df = pd.read_parquet(path, columns=COLUMNS + optional)
        if "passivity_gap_j" in df:  # energy created since the last minimum, at full rate
            gap = df["passivity_gap_j"]
            df["energy_created_j"] = gap - gap.cummin()
        df = df.iloc[::step].reset_index(drop=True)
        runs.append(Run(entry, df.replace([math.inf, -math.inf], math.nan)))
    return runs


def variant_colours(runs: list[Run]) -> dict[tuple[str, str, str], str]:
    """One colour per (backend, contact model, preset), the same in every figure."""
    palette = plt.get_cmap("tab10").colors
    variants = sorted({r.variant for r in runs})
    return {v: to_hex(palette[i % len(palette)]) for i, v in enumerate(variants)}


def _scenarios(runs: list[Run]) -> dict[str, list[Run]]:
    """Runs grouped by scenario, in manifest order; GUFIC before GIC within a variant."""
    out: dict[str, list[Run]] = {}
    for r in runs:
        out.setdefault(r.scenario, []).append(r)
    order = list(CONTROLLER_STYLE)
    for group in out.values():
        group.sort(
            key=lambda r: (r.variant, order.index(r.controller) if r.controller in order else 9)
        )
    return out


# --- figures -------------------------------------------------------------------------------------


def _line_style(run: Run, colours: dict) -> dict:
    return {
        "color": colours[run.variant],
        "linestyle": CONTROLLER_STYLE.get(run.controller, ":"),
        "linewidth": 1.3,
        "label": run.label,
    }


def _finish(fig: Figure, axes, title: str, duration: float) -> None:
    """Title, time axis, grid and one legend below the plots (never over the data)."""
    for ax in axes:
        ax.grid(True, linewidth=0.4, alpha=0.6)
        ax.set_xlim(0.0, duration)
    axes[-1].set_xlabel("time [s]")
    handles, labels = axes[0].get_legend_handles_labels()
    fig.suptitle(title, fontsize=11)
    fig.legend(
        handles, labels, loc="outside lower center", ncol=min(3, len(labels)), fontsize=8,
        frameon=False,
    )  # fmt: skip


def _duration(runs: list[Run]) -> float:
    cfg = runs[0].entry.get("scenario_config", {})
    return float(cfg.get("duration") or max(r.data["t"].max() for r in runs))


def figure_position(scenario: str, runs: list[Run], colours: dict) -> Figure:
    """TCP x, y, z against time; actual per run, desired (of the first run) dashed black."""
    fig, axes = plt.subplots(3, 1, figsize=(7.5, 6.5), sharex=True, layout="constrained")
    ref = runs[0].data
    for ax, a in zip(axes, "xyz", strict=True):
        for r in runs:
            ax.plot(r.data["t"], r.data[f"p_{a}"], **_line_style(r, colours))
        ax.plot(
            ref["t"], ref[f"pd_{a}"], color="black", linestyle="--", linewidth=1.0, label="desired"
        )
        ax.set_ylabel(f"{a} [m]")
    _finish(fig, axes, f"{scenario}: TCP position", _duration(runs))
    return fig


def _desired_force(run: Run) -> float:
    """Desired force along the tool axis: scenario desired_wrench.value[2] (NaN if absent)."""
    try:
        return float(run.entry["scenario_config"]["desired_wrench"]["value"][2])
    except (KeyError, IndexError, TypeError):
        return math.nan


def figure_force(scenario: str, runs: list[Run], colours: dict) -> Figure:
    """Filtered tool-axis force f_z of every run against the desired force."""
    fig, ax = plt.subplots(figsize=(7.5, 4.0), layout="constrained")
    for r in runs:
        ax.plot(r.data["t"], r.data["fz_filt"], **_line_style(r, colours))
    fd = _desired_force(runs[0])
    if math.isfinite(fd):
        ax.axhline(fd, color="black", linestyle="--", linewidth=1.0, label=f"desired ({fd:g} N)")
    ax.set_ylabel("force along tool axis, filtered [N]")
    _finish(fig, [ax], f"{scenario}: contact force", _duration(runs))
    return fig


def _tank_bounds(runs: list[Run], tank: str) -> set[tuple[float, float]]:
    """Distinct (lower, upper) bounds of ``tank`` ("force_tank"/"impedance_tank") over the runs."""
    out = set()
    for r in runs:
        spec = r.entry.get("scenario_config", {}).get("controllers", {}).get("gufic", {}).get(tank)
        if spec:
            out.add((float(spec["lower"]), float(spec["upper"])))
    return out


def figure_tanks(scenario: str, runs: list[Run], colours: dict) -> Figure:
    """Force- and impedance-tank energy of every GUFIC run, with lower and upper bounds."""
    fig, axes = plt.subplots(2, 1, figsize=(7.5, 5.5), sharex=True, layout="constrained")
    panels = (
        ("tank_f", "force_tank", "force tank"),
        ("tank_i", "impedance_tank", "impedance tank"),
    )
    for ax, (col, key, name) in zip(axes, panels, strict=True):
        for r in runs:
            ax.plot(r.data["t"], r.data[col], **_line_style(r, colours))
        for i, (lo, hi) in enumerate(sorted(_tank_bounds(runs, key))):
            ax.axhline(
                hi,
                color="0.35",
                linestyle="--",
                linewidth=1.0,
                label="upper bound" if i == 0 else None,
            )
            ax.axhline(
                lo,
                color="tab:red",
                linestyle=":",
                linewidth=1.2,
                label="lower bound" if i == 0 else None,
            )
        ax.set_ylabel(f"{name} energy [J]")
    _finish(fig, axes, f"{scenario}: GUFIC energy tanks", _duration(runs))
    return fig


def figure_passivity(scenario: str, runs: list[Run], colours: dict) -> Figure:
    """The passivity gap S(t) − S(0) − ∫V^bᵀF_e dt of every run (gufic_bench.passivity): a
    passive loop never rises; each rise is energy the closed loop created."""
    fig, ax = plt.subplots(figsize=(7.5, 4.0), layout="constrained")
    for r in runs:
        if "energy_created_j" in r.data:
            ax.plot(r.data["t"], r.data["energy_created_j"], **_line_style(r, colours))
    ax.set_ylabel("energy created since the last minimum [J]")
    _finish(
        fig, [ax], f"{scenario}: passivity audit (gap above its running minimum)", _duration(runs)
    )
    return fig


def _save(fig: Figure, base: Path, formats: tuple[str, ...]) -> list[Path]:
    """Write ``fig`` as ``base.<format>`` for every format; close it."""
    paths = []
    for fmt in formats:
        path = base.with_suffix(f".{fmt}")
        fig.savefig(path, dpi=DPI, metadata=_metadata(fmt))
        paths.append(path)
    plt.close(fig)
    return paths


def _metadata(fmt: str) -> dict | None:
    """No creation dates or software versions in the files: re-plotting gives the same bytes."""
    if fmt == "svg":
        return {"Date": None}
    if fmt == "pdf":
        return {"CreationDate": None}
    return None


def plot_results(result_dir: Path, formats=("png", "svg")) -> list[Path]:
    """Write every figure of every scenario of ``result_dir`` to ``result_dir/figures``.

    Returns the files written. Raises :class:`BenchError` if the directory, its summary.csv,
    manifest.json or a time-series file named in the manifest is missing.
    """
    result_dir = Path(result_dir)
    formats = tuple(formats)
    for fmt in formats:
        if fmt not in FORMATS:
            raise BenchError(f"--format: unknown '{fmt}', expected a comma list of {FORMATS}")
    runs = load_runs(result_dir, load_manifest(result_dir))
    colours = variant_colours(runs)
    out = result_dir / "figures"
    out.mkdir(exist_ok=True)
    written: list[Path] = []
    for scenario, group in _scenarios(runs).items():
        written += _save(
            figure_position(scenario, group, colours), out / f"{scenario}_position", formats
        )
        written += _save(figure_force(scenario, group, colours), out / f"{scenario}_force", formats)
        if any("energy_created_j" in r.data for r in group):
            written += _save(
                figure_passivity(scenario, group, colours), out / f"{scenario}_passivity", formats
            )
        gufic = [r for r in group if r.controller == "gufic"]
        if gufic:
            written += _save(
                figure_tanks(scenario, gufic, colours), out / f"{scenario}_tanks", formats
            )
    return written


# --- report --------------------------------------------------------------------------------------


def _cell(value, fmt: str | None) -> str:
    """A table cell: numbers formatted with ``fmt``, missing values as a dash, pipes escaped."""
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return _EMPTY
    if fmt is not None:
        try:
            return format(float(value), fmt)
        except (TypeError, ValueError):
            pass
    return str(value).replace("|", "\\|")


def summary_markdown(summary: pd.DataFrame) -> str:
    """The summary table (columns :data:`REPORT_COLUMNS`) as a GitHub Markdown table."""
    df = summary.reindex(columns=list(REPORT_COLUMNS))
    head = "| " + " | ".join(REPORT_COLUMNS) + " |"
    align = "|" + "|".join("---:" if f else ":---" for f in REPORT_COLUMNS.values()) + "|"
    rows = [
        "| " + " | ".join(_cell(row[c], f) for c, f in REPORT_COLUMNS.items()) + " |"
        for _, row in df.iterrows()
    ]
    return "\n".join([head, align, *rows])


def _failures(summary: pd.DataFrame) -> list[str]:
    """One bullet per failed run, with its reason."""
    if "status" not in summary:
        return []
    bad = summary[summary["status"] != "ok"]
    return [
        f"- {r.scenario}/{r.controller}/{r.backend}/{r.contact_model}: {_cell(getattr(r, 'reason', None), None)}"
        for r in bad.itertuples()
    ]


def _figure_links(result_dir: Path, scenario: str, figures: list[Path]) -> list[str]:
    """Image links of a scenario's figures that exist (PNG preferred, else SVG)."""
    by_stem: dict[str, dict[str, Path]] = {}
    for f in figures:
        by_stem.setdefault(Path(f).stem, {})[Path(f).suffix.lstrip(".")] = Path(f)
    lines = []
    for kind, caption in KINDS.items():
        files = by_stem.get(f"{scenario}_{kind}", {})
        path = next((files[x] for x in ("png", "svg") if x in files and files[x].is_file()), None)
        if path is not None:
            rel = path.resolve().relative_to(result_dir.resolve()).as_posix()
            lines += [f"**{caption}**", "", f"![{scenario} {kind}]({rel})", ""]
    return lines


def _header(manifest: dict) -> list[str]:
    """Title, when and how the results were made, and the versions."""
    cmd = manifest.get("command")
    cmd_text = shlex.join(cmd) if isinstance(cmd, list) else str(cmd or "unknown")
    git = manifest.get("git", {})
    commit = git.get("commit", "unknown")
    versions = ", ".join(f"{k} {v}" for k, v in manifest.get("versions", {}).items())
    return [
        "# GUFIC benchmark results",
        "",
        f"- created (UTC): {manifest.get('created_utc', 'unknown')}",
        f"- command: `{cmd_text}`",
        f"- git commit: `{commit}`" + (" (uncommitted changes)" if git.get("dirty") else ""),
        f"- versions: {versions or 'unknown'}",
        "",
    ]


def write_report(result_dir: Path, figures: list[Path]) -> Path:
    """Write ``result_dir/report.md``: header, summary table, then each scenario's figures."""
    result_dir = Path(result_dir)
    manifest = load_manifest(result_dir)
    summary = pd.read_csv(result_dir / "summary.csv")
    lines = [*_header(manifest), "## Summary", "", summary_markdown(summary), ""]
    if failures := _failures(summary):
        lines += ["Failed runs:", "", *failures, ""]
    scenarios = dict.fromkeys(r["scenario"] for r in manifest["runs"])
    for sc in scenarios:
        desc = next(
            (
                r.get("scenario_config", {}).get("description")
                for r in manifest["runs"]
                if r["scenario"] == sc
            ),
            None,
        )
        lines += [f"## {sc}", ""] + ([desc, ""] if desc else [])
        lines += _figure_links(result_dir, sc, figures) or ["(no figures)", ""]
    path = result_dir / "report.md"
    path.write_text("\n".join(lines).rstrip() + "\n")
    return path


# --- command line --------------------------------------------------------------------------------


def plot_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(
        prog="python -m gufic_bench plot",
        description="Rebuild the paper's figures and a report.md from a result directory.",
    )
    ap.add_argument("result_dir", type=Path, help="a result directory (summary.csv, manifest.json)")
    ap.add_argument("--format", default="png,svg", help=f"comma list of: {', '.join(FORMATS)}")
    return ap


def main_plot(argv: list[str]) -> int:
    """``plot RESULT_DIR [--format png,svg]``: write the figures and report.md; print their paths."""
    args = plot_parser().parse_args(argv)
    formats = tuple(f.strip() for f in args.format.split(",") if f.strip())
    if not formats:
        raise BenchError(f"--format: expected a comma list of {', '.join(FORMATS)}")
    figures = plot_results(args.result_dir, formats)
    report = write_report(args.result_dir, figures)
    for path in [*figures, report]:
        print(path)
    return 0
