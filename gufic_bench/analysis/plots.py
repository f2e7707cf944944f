"""Figures of a result directory (``python -m gufic_bench plot DIR`` also writes report.md).

Per scenario, the paper's figures are rebuilt from the time series of every run in the directory
(every backend x contact model x controller overlaid): the TCP position against the desired one,
the filtered force along the tool axis against the desired force, the energy tanks of every
controller that logs tank channels (with their bounds), and the passivity audit. They go to
``DIR/figures/<scenario>_<kind>.<format>``. Then, per controller, its other declared channels
over time (``<scenario>_channels_<controller>``) and the figures it contributes itself
(``<scenario>_<controller>_<name>``; gufic_bench/analysis/channel_figures.py).

Colours name a (backend, contact model, preset) variant and stay the same in every figure of the
directory, each variant a little thinner than the one drawn before it (so engines that agree do
not hide each other); the line style names the controller (in order of appearance: solid,
dash-dotted, dashed, dotted); desired values are black and dashed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # before pyplot: no display needed, whatever MPLBACKEND says

import matplotlib
import matplotlib.pyplot as plt
from matplotlib.colors import to_hex
from matplotlib.figure import Figure
from matplotlib.lines import Line2D

from gufic_bench.analysis.result_dir import Run, load_manifest, load_runs
from gufic_bench.base.errors import BenchError

#: Figure kinds, in report order: file stem suffix -> caption.
KINDS: dict[str, str] = {
    "position": "TCP position, actual vs desired",
    "force": "Force along the tool axis (filtered) vs desired",
    "tanks": "Energy tanks with their bounds",
    "passivity": "Passivity audit: energy the closed loop created (gap above its running minimum)",
}
#: Line styles of the controllers of a directory, in order of their first appearance.
LINE_STYLES = ("-", "-.", "--", ":")
#: Output formats ``--format`` accepts.
FORMATS = ("png", "svg", "pdf")
#: PNG resolution: small files to commit, still readable on GitHub.
DPI = 110
#: Palettes of the variants' colours: the first that has a colour for every variant.
PALETTES = (("tab10",), ("tab20",), ("tab20", "tab20b", "tab20c"))


def variant_colours(runs: list[Run]) -> dict[tuple[str, str, str], str]:
    """One colour per (backend, contact model, preset), the same in every figure: no two
    variants share one while a palette has enough (60 colours)."""
    variants = sorted({r.variant for r in runs})
    names = next((p for p in PALETTES if sum(plt.get_cmap(n).N for n in p) >= len(variants)),
                 PALETTES[-1])  # fmt: skip
    palette = [c for n in names for c in plt.get_cmap(n).colors]
    return {v: to_hex(palette[i % len(palette)]) for i, v in enumerate(variants)}


def controller_styles(runs: list[Run]) -> dict[str, str]:
    """One line style per controller, in order of first appearance (the same in every figure)."""
    order = list(dict.fromkeys(r.controller for r in runs))
    return {c: LINE_STYLES[i % len(LINE_STYLES)] for i, c in enumerate(order)}


def _scenarios(runs: list[Run]) -> dict[str, list[Run]]:
    """Runs grouped by scenario, in manifest order; within a variant, controllers in order of
    first appearance."""
    out: dict[str, list[Run]] = {}
    for r in runs:
        out.setdefault(r.scenario, []).append(r)
    order = list(dict.fromkeys(r.controller for r in runs))
    for group in out.values():
        group.sort(key=lambda r: (r.variant, order.index(r.controller)))
    return out


# --- figures -------------------------------------------------------------------------------------


#: Line width of the first variant drawn, the step down to the next, and the thinnest.
WIDEST, WIDTH_STEP, THINNEST = 2.6, 0.45, 0.8


def variant_widths(runs: list[Run]) -> dict[tuple[str, str, str], float]:
    """One line width per variant, widest for the first drawn (variants are drawn in sorted
    order), so that a variant whose line lies on an earlier one's (engines that agree) leaves
    the earlier one visible around it."""
    variants = sorted({r.variant for r in runs})
    return {v: max(THINNEST, WIDEST - WIDTH_STEP * i) for i, v in enumerate(variants)}


@dataclass(frozen=True)
class Cell:
    """A cell of a scenario's figures: one controller on one variant, whatever its number of
    ensemble members (drawn alike: one colour, one line style, one legend entry)."""

    controller: str
    variant: tuple[str, str, str]
    text: str  # backend/contact/CONTROLLER and the preset when unusual
    notes: str  # how many members failed or are suspect ("" when none)
    members: int

    @property
    def label(self) -> str:
        return self.text + (f" ({self.notes})" if self.notes else "")


def cells_of(runs: list[Run]) -> dict[tuple[str, str, tuple], Cell]:
    """The cells of ``runs`` by (scenario, controller, variant)."""
    groups: dict[tuple, list[Run]] = {}
    for r in runs:
        groups.setdefault((r.scenario, r.controller, r.variant), []).append(r)
    out = {}
    for (sc, ctrl, variant), members in groups.items():
        statuses = [m.entry.get("status", "ok") for m in members]
        n = len(members)
        notes = [s if k == n == 1 else f"{k} of {n} {s}"
                 for s in ("failed", "suspect") if (k := statuses.count(s))]  # fmt: skip
        text = members[0].label.split(" (")[0]  # without one member's status
        out[(sc, ctrl, variant)] = Cell(ctrl, variant, text, ", ".join(notes), n)
    return out


@dataclass(frozen=True)
class Styles:
    """The colour and line width of each variant, the line style of each controller and the
    cells of a directory (an ensemble's members share colour, style and legend entry)."""

    colours: dict[tuple[str, str, str], str]
    lines: dict[str, str]
    widths: dict[tuple[str, str, str], float] | None = None
    cells: dict[tuple[str, str, tuple], Cell] | None = None

    @classmethod
    def of_runs(cls, runs: list[Run]) -> Styles:
        return cls(variant_colours(runs), controller_styles(runs), variant_widths(runs),
                   cells_of(runs))  # fmt: skip

    def line(self, run: Run) -> dict:
        """Plot keywords of ``run``'s line (its label its cell's: the same for every member)."""
        cell = (self.cells or {}).get((run.scenario, run.controller, run.variant))
        return {
            "color": self.colours[run.variant],
            "linestyle": self.lines[run.controller],
            "linewidth": (self.widths or {}).get(run.variant, 1.3),
            "label": cell.label if cell else run.label,
        }

    def by_label(self) -> dict[str, Cell]:
        return {c.label: c for c in (self.cells or {}).values()}


#: Up to this many cells in a figure, a legend entry per cell; beyond, a key in two parts: a
#: colour per variant (backend/contact [preset]) and a line style per controller.
CELL_ENTRIES = 6
#: The height (inches) a legend row adds to a figure, and the width of one character (8 pt).
LEGEND_ROW_IN, LEGEND_CHAR_IN = 0.19, 0.062


def legend_entries(axes) -> tuple[list, list[str]]:
    """The handles and labels of ``axes``' lines, one per label (an ensemble's members share
    theirs), in order of first appearance."""
    seen: dict[str, object] = {}
    for ax in axes:
        for h, label in zip(*ax.get_legend_handles_labels(), strict=True):
            seen.setdefault(label, h)
    return list(seen.values()), list(seen)


def _key(handles: list, labels: list[str], styles: Styles | None) -> tuple[list, list[str], str]:
    """The legend's entries and title: an entry per cell while there are few
    (:data:`CELL_ENTRIES`), else a colour per variant and a line style per controller; the
    title says how many members each cell draws alike."""
    known = styles.by_label() if styles is not None else {}
    cells = [known[x] for x in labels if x in known]
    most = max((c.members for c in cells), default=1)
    title = f"{most} members per cell, drawn alike" if most > 1 else ""
    if len(cells) <= CELL_ENTRIES:
        return handles, labels, title
    others = [(h, x) for h, x in zip(handles, labels, strict=True) if x not in known]
    variants: dict[tuple, list[Cell]] = {}
    for c in cells:
        variants.setdefault(c.variant, []).append(c)
    out_h, out_l = [], []
    for variant, group in variants.items():
        text = group[0].text.rsplit("/", 1)[0] + (f" [{variant[2]}]" if " [" in group[0].text else "")
        notes = [f"{c.controller.upper()} {c.notes}" for c in group if c.notes]
        out_h.append(Line2D([], [], color=styles.colours[variant], linewidth=2.0))
        out_l.append(text + (f" ({'; '.join(notes)})" if notes else ""))
    controllers = list(dict.fromkeys(c.controller for c in cells))
    for ctrl in controllers if len(controllers) > 1 else []:  # one: the title names it
        out_h.append(Line2D([], [], color="0.25", linestyle=styles.lines[ctrl], linewidth=1.5))
        out_l.append(ctrl.upper())
    return ([*out_h, *(h for h, _ in others)], [*out_l, *(x for _, x in others)],
            title or "colour: engine/contact model; line style: controller")  # fmt: skip


def _finish(fig: Figure, axes, title: str, duration: float, styles: Styles | None = None) -> None:
    """Title, time axis, grid and one legend below the plots (never over the data): an entry
    per cell (or per variant and per controller, :func:`_key`), in as many columns as fit the
    figure's width, the figure made taller by the legend's rows so that the panels keep their
    size."""
    for ax in axes:
        ax.grid(True, linewidth=0.4, alpha=0.6)
        ax.set_xlim(0.0, duration)
    axes[-1].set_xlabel("time [s]")
    handles, labels, key_title = _key(*legend_entries(axes), styles)
    fig.suptitle(title, fontsize=11)
    w, h = fig.get_size_inches()
    widest = max((len(x) for x in labels), default=1)
    ncol = max(1, min(len(labels), 4, int((w - 0.3) // (LEGEND_CHAR_IN * widest + 0.55))))
    rows = math.ceil(len(labels) / ncol) + (1 if key_title else 0)
    fig.set_size_inches(w, h + LEGEND_ROW_IN * max(0, rows - 2))
    fig.legend(
        handles, labels, loc="outside lower center", ncol=ncol, fontsize=8, frameon=False,
        title=key_title or None, title_fontsize=8,
    )  # fmt: skip


def _duration(runs: list[Run]) -> float:
    cfg = runs[0].entry.get("scenario_config", {})
    return float(cfg.get("duration") or max(r.data["t"].max() for r in runs))


def figure_position(scenario: str, runs: list[Run], styles: Styles) -> Figure:
    """TCP x, y, z against time; actual per run, desired (of the first run) dashed black."""
    fig, axes = plt.subplots(3, 1, figsize=(7.5, 6.5), sharex=True, layout="constrained")
    ref = runs[0].data
    for ax, a in zip(axes, "xyz", strict=True):
        for r in runs:
            ax.plot(r.data["t"], r.data[f"p_{a}"], **styles.line(r))
        ax.plot(
            ref["t"], ref[f"pd_{a}"], color="black", linestyle="--", linewidth=1.0, label="desired"
        )
        ax.set_ylabel(f"{a} [m]")
    _finish(fig, axes, f"{scenario}: TCP position", _duration(runs), styles)
    return fig


def _desired_force(run: Run) -> float:
    """Desired force along the tool axis: scenario desired_wrench.value[2] (NaN if absent)."""
    try:
        return float(run.entry["scenario_config"]["desired_wrench"]["value"][2])
    except (KeyError, IndexError, TypeError):
        return math.nan


def figure_force(scenario: str, runs: list[Run], styles: Styles) -> Figure:
    """Filtered tool-axis force f_z of every run against the desired force."""
    fig, ax = plt.subplots(figsize=(7.5, 4.0), layout="constrained")
    for r in runs:
        ax.plot(r.data["t"], r.data["fz_filt"], **styles.line(r))
    fd = _desired_force(runs[0])
    if math.isfinite(fd):
        ax.axhline(fd, color="black", linestyle="--", linewidth=1.0, label=f"desired ({fd:g} N)")
    ax.set_ylabel("force along tool axis, filtered [N]")
    _finish(fig, [ax], f"{scenario}: contact force", _duration(runs), styles)
    return fig


def _tank_panels(runs: list[Run]) -> list[tuple[str, str, set[tuple[float, float]]]]:
    """(channel, description, distinct (lower, upper) bounds) of every tank channel of the runs,
    in order of first appearance."""
    panels: dict[str, tuple[str, set]] = {}
    for r in runs:
        for name in r.tank_channels():
            info = r.entry["channels"][name]
            _, bounds = panels.setdefault(name, (info.get("description") or name, set()))
            if "lower" in info and "upper" in info:
                bounds.add((float(info["lower"]), float(info["upper"])))
    return [(n, d, b) for n, (d, b) in panels.items()]


def figure_tanks(scenario: str, runs: list[Run], styles: Styles) -> Figure:
    """Every tank channel of the runs that log one (a panel per channel), with its bounds."""
    panels = _tank_panels(runs)
    fig, axes = plt.subplots(
        len(panels), 1, figsize=(7.5, 1.0 + 2.25 * len(panels)), sharex=True,
        layout="constrained", squeeze=False,
    )  # fmt: skip
    axes = list(axes[:, 0])
    for ax, (col, desc, bounds) in zip(axes, panels, strict=True):
        for r in runs:
            if col in r.data:
                ax.plot(r.data["t"], r.data[col], **styles.line(r))
        for i, (lo, hi) in enumerate(sorted(bounds)):
            ax.axhline(
                hi, color="0.35", linestyle="--", linewidth=1.0,
                label="upper bound" if i == 0 else None,
            )  # fmt: skip
            ax.axhline(
                lo, color="tab:red", linestyle=":", linewidth=1.2,
                label="lower bound" if i == 0 else None,
            )  # fmt: skip
        ax.set_ylabel(f"{desc} [J]")
    _finish(fig, axes, f"{scenario}: energy tanks", _duration(runs), styles)
    return fig


def figure_passivity(scenario: str, runs: list[Run], styles: Styles) -> Figure:
    """The passivity gap S(t) − S(0) − ∫V^bᵀF_e dt of every run (gufic_bench.maths.passivity): a
    passive loop never rises; each rise is energy the closed loop created."""
    fig, ax = plt.subplots(figsize=(7.5, 4.0), layout="constrained")
    for r in runs:
        if "energy_created_j" in r.data:
            ax.plot(r.data["t"], r.data["energy_created_j"], **styles.line(r))
    ax.set_ylabel("energy created [J]")
    _finish(
        fig, [ax], f"{scenario}: passivity audit (gap above its running minimum)", _duration(runs),
        styles,
    )  # fmt: skip
    return fig


def _save(fig: Figure, base: Path, formats: tuple[str, ...]) -> list[Path]:
    """Write ``fig`` as ``<base>.<format>`` for every format; close it. The same figure in a
    format of :data:`FORMATS` not asked for this time (an earlier ``--format``'s) is removed:
    it would show what this figure no longer is. Nothing else is touched."""
    paths = []
    for fmt in formats:  # the stem may hold a dot (plane_circle.panda_position): no with_suffix
        path = base.parent / f"{base.name}.{fmt}"
        fig.savefig(path, dpi=DPI, metadata=_metadata(fmt))
        paths.append(path)
    plt.close(fig)
    for fmt in FORMATS:
        old = base.parent / f"{base.name}.{fmt}"
        if fmt not in formats and (old.is_file() or old.is_symlink()):
            old.unlink()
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
            raise BenchError(
                f"--format: unknown '{fmt}', expected a comma list of {', '.join(FORMATS)}"
            )
    runs = load_runs(result_dir, load_manifest(result_dir))
    styles = Styles.of_runs(runs)
    out = result_dir / "figures"
    out.mkdir(exist_ok=True)
    written: list[Path] = []
    for scenario, group in _scenarios(runs).items():
        written += _save(
            figure_position(scenario, group, styles), out / f"{scenario}_position", formats
        )
        written += _save(figure_force(scenario, group, styles), out / f"{scenario}_force", formats)
        if any("energy_created_j" in r.data for r in group):
            written += _save(
                figure_passivity(scenario, group, styles), out / f"{scenario}_passivity", formats
            )
        with_tanks = [r for r in group if r.tank_channels()]
        if with_tanks:
            written += _save(
                figure_tanks(scenario, with_tanks, styles), out / f"{scenario}_tanks", formats
            )
        written += _controller_figures(scenario, group, styles, out, formats)
    return written


def _controller_figures(
    scenario: str, group: list[Run], styles: Styles, out: Path, formats: tuple[str, ...]
) -> list[Path]:
    """Per controller: its channels and its own figures (gufic_bench/analysis/channel_figures.py)."""
    from gufic_bench.analysis.channel_figures import controller_figures

    duration = _duration(group)
    return controller_figures(
        scenario,
        group,
        styles.line,
        lambda fig, axes, title: _finish(fig, axes, title, duration, styles),
        lambda fig, stem: _save(fig, out / stem, formats),
    )
