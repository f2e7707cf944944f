"""The passivity audit's verdicts (gufic_bench/maths/passivity.py); NaN for a controller that states no
storage function. The gap figures are the paper's inequality as stated; the booked figures close
the account with the engine's damping and the law's own dissipation, so that nothing hides
creation, and ``created_w`` is the headline."""

from __future__ import annotations

import math

from gufic_bench.maths.passivity import largest_window_rate
from gufic_bench.metrics.base import metric


@metric("passivity_residual_j", "J", "passivity residual, max_t [S(t) − S(0) − ∫V^bᵀF_e dt]",
        header="Pres[J]", fmt=".3f", order=110, figure=False)  # fmt: skip
def passivity_residual_j(log) -> float:
    return math.nan if log.audit is None else log.audit.residual


@metric("energy_created_j", "J", "energy created by the gap alone, its largest rise over any interval",
        fmt=".3f", order=120, figure=False)  # fmt: skip
def energy_created_j(log) -> float:
    return math.nan if log.audit is None else log.audit.created


@metric("created_j", "J", "energy created, booked balance: its largest rise over any interval",
        fmt=".3f", order=121, figure=False)  # fmt: skip
def created_j(log) -> float:
    return math.nan if log.audit is None else log.audit.created_booked


@metric("created_w", "W", "energy created per second, booked balance: the largest net rise over any 1 s window",
        header="made[W]", fmt=".4f", order=122, figure=False)  # fmt: skip
def created_w(log) -> float:
    return math.nan if log.audit is None else log.audit.created_rate(log.dt, 1.0)


@metric("unexplained_w", "W", "energy created per second that no named mechanism explains (torque law, time step): largest net rise over any 1 s window",
        fmt=".4f", order=123, figure=False)  # fmt: skip
def unexplained_w(log) -> float:
    return math.nan if log.audit is None else largest_window_rate(log.audit.unexplained, log.dt)


def _late_rate(x, dt: float) -> float:
    """The mean rate of ``x`` over the second half of the run (W): past the start transient."""
    n = len(x)
    if n < 4:
        return math.nan
    k = n // 2
    return float((x[-1] - x[k]) / ((n - 1 - k) * dt))


@metric("created_steady_w", "W", "energy created per second, booked balance: its mean rate over the second half of the run",
        fmt=".4f", order=124, figure=False)  # fmt: skip
def created_steady_w(log) -> float:
    return math.nan if log.audit is None else _late_rate(log.audit.balance, log.dt)


@metric("unexplained_steady_w", "W", "energy created per second that no named mechanism explains: its mean rate over the second half of the run",
        fmt=".4f", order=125, figure=False)  # fmt: skip
def unexplained_steady_w(log) -> float:
    return math.nan if log.audit is None else _late_rate(log.audit.unexplained, log.dt)
