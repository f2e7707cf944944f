"""The metric plug-in contract: one function of a run's log, with its name, unit and description.

A metric is a :class:`Metric` (made with the :func:`metric` decorator) registered under the
entry-point group ``gufic_bench.metrics``. Every registered metric is a column of summary.csv
and sweep.csv; ``header`` puts it in the terminal table, ``limit`` gives it a regression limit
in ``check`` (``"max"``: an error that must not grow, ``"min"``: a margin that must not shrink),
``figure`` draws it in sweep figures by default. ``order`` sorts the columns (the built-ins use
10-990; a third-party metric without one comes after them, by name).
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from gufic_bench.base.errors import BenchError
from gufic_bench.base.notes import note
from gufic_bench.base.registry import METRICS, one_line

if TYPE_CHECKING:
    from gufic_bench.seam.runlog import RunLog


@dataclass(frozen=True)
class Metric:
    name: str
    unit: str
    description: str
    fn: Callable[[RunLog], float]
    header: str = ""
    fmt: str = ".4f"
    limit: str | None = None
    figure: bool = True
    order: int = 1000

    @property
    def label(self) -> str:
        """Axis label: the description and the unit."""
        return f"{self.description} [{self.unit}]" if self.unit else self.description

    def __call__(self, log: RunLog) -> float:
        """The metric of ``log`` as a float (NaN for an empty log); a :class:`MetricFailure`
        when the function returns anything but one real number."""
        if len(log) == 0:
            return math.nan
        v = self.fn(log)
        if isinstance(v, np.ndarray) and v.ndim == 0:
            v = v.item()
        if isinstance(v, bool) or not isinstance(v, numbers.Real):
            shown = f"an array of shape {v.shape}" if isinstance(v, np.ndarray) else repr(v)[:60]
            raise MetricFailure(f"metric '{self.name}' returned {shown}; expected a number")
        return float(v)


class MetricFailure(Exception):
    """A metric function returned something that is not a number."""


def metric(name: str, unit: str, description: str, **kw) -> Callable[[Callable], Metric]:
    """Decorator: the function becomes a :class:`Metric` of that name."""

    def wrap(fn: Callable[[RunLog], float]) -> Metric:
        return Metric(name, unit, description, fn, **kw)

    return wrap


def all_metrics() -> list[Metric]:
    """Every registered metric that can be used, in column order. A metric whose entry cannot
    be imported, or is not a :class:`Metric` of its name, is left out and said to be
    unavailable (once, on stderr; :func:`unavailable_metrics`): one broken plug-in must not
    stop every run and ``check``."""
    out = []
    for name in METRICS.names():
        m = _load(name)
        if m is not None:
            out.append(m)
    return sorted(out, key=lambda m: (m.order, m.name))


def unavailable_metrics() -> dict[str, str]:
    """Registered metrics that cannot be used -> why (recorded in the manifest)."""
    return {name: why for name in METRICS.names() if (why := _why(name))}


def _why(name: str) -> str:
    try:
        m = METRICS.load(name)
    except BenchError as exc:
        return str(exc)
    if not isinstance(m, Metric) or m.name != name:
        return (f"metric entry point '{name}' must name a Metric called '{name}' "
                f"(gufic_bench.metrics.base.metric), got {m!r}"[:300])  # fmt: skip
    return ""


def _load(name: str) -> Metric | None:
    why = _why(name)
    if why:
        note(f"metric '{name}' is unavailable, its column stays empty: {why}")
        return None
    return METRICS.load(name)


def compute(log: RunLog, errors: list[str] | None = None) -> dict[str, float]:
    """Every usable metric of ``log``. With ``errors``, a metric that raises or returns no
    number is NaN and its error is appended there (the runner fails the run with it); without,
    the exception propagates."""
    out = {}
    for m in all_metrics():
        try:
            out[m.name] = m(log)
        except Exception as exc:
            if errors is None:
                raise
            errors.append(exc_text(exc, f"metric '{m.name}'"))
            out[m.name] = math.nan
    return out


def exc_text(exc: BaseException, who: str) -> str:
    """``who raised Type: message`` (a MetricFailure already says who and what)."""
    if isinstance(exc, MetricFailure):
        return str(exc)
    return f"{who} raised {type(exc).__name__}: {one_line(exc)}"
