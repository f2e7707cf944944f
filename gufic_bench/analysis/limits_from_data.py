"""Regression limits from data: where each limit of ``check --update`` sits and how wide it is.

An ensemble's cell gets a band, an upper and a lower limit on every limited metric, about the
members' mean. Its half-width is the largest of

- ``K_SPREAD`` standard deviations of the members (the numerical spread: chaos, start);
- ``K_PATH`` times the distance from the mean of each floating-point path's run of the cell's
  own start (``check --out DIR``, once on this machine's path and once on another:
  ``--fp-path``), so the run ``check`` makes, and the run on the other path, fall inside;
- the cell's time-step error at its own step, when a convergence study is named
  (``--convergence``: for limits meant to hold the converged answer, not a regression of
  the same step);
- a floor, ``REL_FLOOR`` of the mean (``ABS_FLOOR`` for a mean of zero).

A band, not a one-sided limit: a result that moves is a change to explain, whichever way it
moves. A run alone (no ensemble) keeps the one-sided ``margin`` limits: upper = value·(1 +
margin) on errors, lower = value·(1 − margin) on margins. Bounds are rounded outward, to a
step of at most a tenth of the half-width. The reasons for these numbers are in
docs/design.md, "Regression limits from data".
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence

import numpy as np

from gufic_bench.analysis.attribution import dt_key
from gufic_bench.analysis.limits import KEYS, Limits, _float, limited_metrics, row_id
from gufic_bench.base.errors import BenchError
from gufic_bench.controllers import is_default_preset
from gufic_bench.run.spec import row_run_id

#: 4 standard deviations: a normally spread member falls outside once in 16,000.
K_SPREAD = 4.0
#: Twice the distance of a floating-point path's run from the mean.
K_PATH = 2.0
#: 1e-7 of the mean: under the smallest effect the mutation study must see (Drake's point
#: stiffness +0.5% moves plane_circle's cells by 1.3e-6), ten million times what a second
#: floating-point path moves a smooth cell (results/studies/mutations, results/studies/fp_path).
REL_FLOOR = 1e-7
ABS_FLOOR = 1e-9


def half_width(
    members: np.ndarray, path_values: Sequence[float] = (), dt_error: float = 0.0
) -> float:
    """The half-width of one metric's band (module docstring): from the members' values, the
    floating-point paths' values of the cell's own start and the time-step error."""
    mean = float(np.mean(members))
    spread = K_SPREAD * float(np.std(members, ddof=1))
    paths = max((K_PATH * abs(v - mean) for v in path_values if math.isfinite(v)), default=0.0)
    return max(spread, paths, abs(dt_error), REL_FLOOR * abs(mean), ABS_FLOOR)


def round_out(x: float, up: bool, step: float) -> float:
    """``x`` rounded outward (up for an upper limit, down for a lower) to a decimal step of at
    most ``step``, so the file stays readable and no limit tightens by rounding."""
    if not math.isfinite(x) or step <= 1e-12 * abs(x):  # a step near x's last digits: x as is
        return x
    decimals = -math.floor(math.log10(step))
    scale = 10.0**decimals
    n = (math.ceil if up else math.floor)(x * scale)
    r = float(f"{n / scale:.{max(decimals, 0)}f}")
    if r < x if up else r > x:  # the decimal read back sits a rounding error inside x
        r = float(f"{(n + (1 if up else -1)) / scale:.{max(decimals, 0)}f}")
    return r


def round_digits(x: float, up: bool, digits: int = 4) -> float:
    """``x`` rounded outward to ``digits`` significant digits (a run alone's margin limits)."""
    if x == 0 or not math.isfinite(x):
        return x
    scale = 10.0 ** (digits - 1 - math.floor(math.log10(abs(x))))
    return (math.ceil if up else math.floor)(x * scale) / scale


def new_limits(
    rows: Iterable[Mapping], margin: float, scenario_files: Mapping[str, str] | None = None,
    dt_errors: Mapping | None = None, paths: Sequence[Mapping[str, Mapping]] = (),
) -> list[Limits]:  # fmt: skip
    """Limits from summary rows, one entry per run (the members of an ensemble together): a run
    alone gets errors x (1 + margin) and margins x (1 − margin); an ensemble's members get a
    band of :func:`half_width` about their mean on every limited metric. ``dt_errors``:
    (scenario, controller, preset, backend, contact model, metric, time step) -> error, a
    study's error at the runs' own time step only; ``paths``: per floating-point path, run id
    -> that path's row of the cell's own start. Every run must have status ok.
    ``scenario_files``: the file to name for a scenario that is not built in (scenario name ->
    path). A row with a ``_robot`` (a scenario run on another robot than its own) gets limits
    with that ``robot`` for its scenario ``_scenario`` (the name without ``.<robot>``)."""
    files = scenario_files or {}
    out = []
    kinds = {k: "max" for k in limited_metrics("max")} | {k: "min" for k in limited_metrics("min")}
    groups: dict[str, list[Mapping]] = {}
    for row in rows:
        if row["status"] != "ok":
            raise BenchError(
                f"check --update: {row_run_id(row)} {row['status']} ({row.get('reason')}); no limits "
                "written (--skip-failed leaves such runs out)"
            )
        groups.setdefault(row_id(row), []).append(row)
    for rid, members in groups.items():
        row = members[0]
        robot = row.get("_robot") or None
        scenario = str(row.get("_scenario") or row["scenario"]) if robot else str(row["scenario"])
        cell = (scenario, *(str(row[k]) for k in KEYS[1:]))
        upper, lower = {}, {}
        own = [p[rid] for p in paths if rid in p]
        for k, kind in kinds.items():
            x = np.array([_float(m.get(k)) for m in members])
            if not len(x) or not np.isfinite(x).all():
                continue
            mean = float(np.mean(x))
            if len(x) == 1:
                if kind == "max":
                    upper[k] = round_digits(mean * (1 + margin), True)
                else:
                    lower[k] = round_digits(mean * (1 - margin), False)
                continue
            at = (row["scenario"], row["controller"], row.get("preset") or "published",
                  row["backend"], row["contact_model"], k, dt_key(row.get("dt")))  # fmt: skip
            err = float((dt_errors or {}).get(at, 0.0))
            w = half_width(x, [_float(p.get(k)) for p in own], err)
            upper[k] = round_out(mean + w, True, w / 10)
            lower[k] = round_out(mean - w, False, w / 10)
        preset = row.get("preset")
        default = is_default_preset(str(row["controller"]), preset)
        out.append(Limits(*cell, upper, lower, None if default else str(preset),
                          files.get(scenario) or files.get(str(row["scenario"])), robot))  # fmt: skip
    return out
