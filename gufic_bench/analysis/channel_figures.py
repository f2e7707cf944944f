"""Figures of the controllers' own channels, and of the figures a controller contributes.

For every controller of a scenario that declares channels other than tanks (tanks have their
figure with their bounds, gufic_bench/analysis/plots.py), ``<scenario>_channels_<controller>`` draws each
channel over time, a panel per channel, for every run set of that controller in the directory
(each (backend, contact model, preset) variant in its colour): a scalar as its value, a vector
or matrix of up to six components component by component (line styles name the components),
a larger one (a 3x3 matrix) as its distance from its first value, ‖x(t) − x(0)‖.

A controller may draw figures of its own: :meth:`gufic_bench.controllers.base.Controller.figures`
returns ``{name: Figure}`` from its runs of one scenario, written as
``<scenario>_<controller>_<name>.<format>`` and linked in report.md (docs/plugins.md).
"""

from __future__ import annotations

import re
from collections.abc import Callable, Mapping
from typing import TYPE_CHECKING

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.figure import Figure
from matplotlib.lines import Line2D

from gufic_bench.base.errors import BenchError

if TYPE_CHECKING:
    from gufic_bench.analysis.result_dir import Run

#: Line styles of a channel's components, in order.
COMPONENT_STYLES = ("-", "--", ":", "-.", (0, (5, 1, 1, 1)), (0, (1, 3)))
#: Components drawn one by one up to this many; beyond, the distance from the first value.
MAX_COMPONENTS = len(COMPONENT_STYLES)
#: Names a controller's own figures may have (they become file names).
FIGURE_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.-]*")
#: A panel's y-axis spans these percentiles of its values when an extreme lies more than
#: :data:`CLIP_FACTOR` times their spread beyond them (a 10 kW spike at t = 0 would flatten the
#: rest of the run to a line); the axis then says so and names the extreme.
CLIP_PERCENTILES, CLIP_FACTOR = (0.5, 99.5), 3.0


def robust_limits(ax, t: np.ndarray, y: np.ndarray, unit: str = "") -> str | None:
    """Set ``ax``'s y-limits to the :data:`CLIP_PERCENTILES` of the values ``y`` (at times
    ``t``) when an extreme would flatten the rest (:data:`CLIP_FACTOR`), and say above the
    axis (its right-hand title) what was clipped: the extreme, its time and the percentiles. Returns that note, or
    None when every value is shown."""
    ok = np.isfinite(y)
    t, y = np.asarray(t)[ok], np.asarray(y)[ok]
    if y.size < 10:
        return None
    lo, hi = np.percentile(y, CLIP_PERCENTILES)
    span = hi - lo if hi > lo else max(abs(hi), 1e-12)
    top, bottom = y.max() > hi + CLIP_FACTOR * span, y.min() < lo - CLIP_FACTOR * span
    if not (top or bottom):
        return None
    pad = 0.08 * span
    ax.set_ylim(lo - pad if bottom else min(y.min(), lo) - pad,
                hi + pad if top else max(y.max(), hi) + pad)  # fmt: skip
    u = f" {unit}" if unit else ""
    extremes = [f"{'max' if up else 'min'} {y[i]:.3g}{u} at t = {t[i]:.3g} s"
                for up, i in ((True, int(y.argmax())), (False, int(y.argmin())))
                if (top if up else bottom)]  # fmt: skip
    a, b = CLIP_PERCENTILES
    note = f"y: {a:g}–{b:g}th percentiles; off the axis: {', '.join(extremes)}"
    ax.set_title(note, loc="right", fontsize=7, color="tab:red")  # above the data and legend
    return note


def channel_panels(runs: list[Run]) -> list[tuple[str, dict]]:
    """(channel, its manifest info) of every channel of the runs that is not a tank, in order
    of first appearance."""
    out: dict[str, dict] = {}
    for r in runs:
        for name, info in r.entry.get("channels", {}).items():
            if info.get("kind") != "tank" and info.get("columns"):
                out.setdefault(name, info)
    return list(out.items())


def figure_channels(
    scenario: str, controller: str, runs: list[Run], line: Callable[[Run], dict],
    finish: Callable,
) -> Figure | None:  # fmt: skip
    """Every non-tank channel of ``controller``'s runs over time (module docstring); None when
    it declares none."""
    panels = channel_panels(runs)
    if not panels:
        return None
    fig, axes = plt.subplots(
        len(panels), 1, figsize=(7.5, 1.2 + 2.0 * len(panels)), sharex=True,
        layout="constrained", squeeze=False,
    )  # fmt: skip
    axes = list(axes[:, 0])
    for ax, (name, info) in zip(axes, panels, strict=True):
        cols = list(info["columns"])
        many = len(cols) > MAX_COMPONENTS
        drawn_t, drawn_y = [], []
        for r in runs:
            present = [c for c in cols if c in r.data]
            if not present:
                continue
            kw = line(r)
            if many:
                x = r.data[present].to_numpy()
                ax.plot(r.data["t"], y := np.linalg.norm(x - x[:1], axis=1), **kw)
                drawn_t.append(r.data["t"].to_numpy())
                drawn_y.append(y)
                continue
            for k, c in enumerate(present):
                ax.plot(r.data["t"], r.data[c], **(kw | {"linestyle": COMPONENT_STYLES[k],
                                                         "label": kw["label"] if k == 0 else None}))  # fmt: skip
                drawn_t.append(r.data["t"].to_numpy())
                drawn_y.append(r.data[c].to_numpy(dtype=float))
        if drawn_y:
            robust_limits(ax, np.concatenate(drawn_t), np.concatenate(drawn_y),
                          str(info.get("unit") or ""))  # fmt: skip
        unit = f" [{info['unit']}]" if info.get("unit") else ""
        ax.set_ylabel(f"‖{name} − {name}(0)‖{unit}" if many else f"{name}{unit}", fontsize=9)
        ax.ticklabel_format(axis="y", useOffset=False)
        if info.get("description"):
            ax.set_title(info["description"], fontsize=8, loc="left")
        if 1 < len(cols) <= MAX_COMPONENTS:  # which line style is which component
            handles = [Line2D([], [], color="0.3", linestyle=COMPONENT_STYLES[k], linewidth=1.0)
                       for k in range(len(cols))]  # fmt: skip
            ax.legend(handles, cols, fontsize=7, ncol=min(6, len(cols)), loc="upper right",
                      frameon=False)  # fmt: skip
    finish(fig, axes, f"{scenario}: channels of {controller.upper()}")
    return fig


def own_figures(
    cls, scenario: str, controller: str, runs: list[Run], line: Callable[[Run], dict]
) -> Mapping[str, Figure]:
    """The figures controller class ``cls`` contributes for its runs of ``scenario``
    (:meth:`~gufic_bench.controllers.base.Controller.figures`), checked: names that are file
    names, values that are figures. A hook that raises is reported naming the controller."""
    try:
        figures = cls.figures(scenario, runs, line) or {}
    except Exception as exc:
        raise BenchError(f"controller '{controller}': its figures() raised {exc!r}") from exc
    for name, fig in figures.items():
        if not (isinstance(name, str) and FIGURE_NAME.fullmatch(name)):
            raise BenchError(f"controller '{controller}': figures() named a figure {name!r}; "
                             "expected letters, digits, '_', '.', '-'")  # fmt: skip
        if not isinstance(fig, Figure):
            raise BenchError(f"controller '{controller}': figures()['{name}'] is not a "
                             f"matplotlib Figure ({type(fig).__name__})")  # fmt: skip
    return figures


def caption(stem: str, scenario: str, controllers: list[str]) -> str | None:
    """The report caption of a figure file stem of ``scenario`` that this module names (None:
    not one of them)."""
    for c in sorted(controllers, key=len, reverse=True):
        if stem == f"{scenario}_channels_{c}":
            return f"Channels of {c.upper()}"
        prefix = f"{scenario}_{c}_"
        if stem.startswith(prefix):
            return f"{c.upper()}: {stem[len(prefix) :].replace('_', ' ')}"
    return None


def controller_figures(
    scenario: str, group: list[Run], line: Callable[[Run], dict], finish: Callable,
    save: Callable[[Figure, str], list],
) -> list:  # fmt: skip
    """Per controller of the scenario's runs ``group``: its channels, and the figures it
    contributes when its class is installed; ``save(fig, stem)`` writes one, returning paths."""
    from gufic_bench.base.registry import CONTROLLERS

    written: list = []
    for name in dict.fromkeys(r.controller for r in group):
        runs = [r for r in group if r.controller == name]
        fig = figure_channels(scenario, name, runs, line, finish)
        if fig is not None:
            written += save(fig, f"{scenario}_channels_{name}")
        if name in CONTROLLERS:
            cls = CONTROLLERS.load(name)
            for fig_name, own in own_figures(cls, scenario, name, runs, line).items():
                written += save(own, f"{scenario}_{name}_{fig_name}")
    return written
