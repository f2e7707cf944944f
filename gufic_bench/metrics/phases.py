"""The run in its phases: the approach (before first contact), the impact transient (the first
0.5 s of contact) and the steady contact (from then on, the span of every after-contact
figure), so that one whole-run number does not hide which phase a difference comes from.

Force errors are on the filtered wrench the controller sees (f_m), as the paper's; in steady
contact the error splits into its part along the desired force's direction (the normal figure,
``force_normal_rmse_contact_n``) and the part across it (``force_tangential_rmse_contact_n``:
a sliding tool's friction, about μ·F_n). Each tank's net power over steady contact says whether
it drains; at that rate, the projected time past the run's end to its lower bound says how long
a longer run would last (empty when the tank does not drain).
"""

from __future__ import annotations

import math

import numpy as np

from gufic_bench.metrics.base import metric
from gufic_bench.metrics.contact import CONTACT_SETTLE_S, after_contact, first_contact_index


def _approach(log) -> np.ndarray | None:
    k0 = first_contact_index(log)
    if k0 is None:
        return None
    mask = np.zeros(len(log), dtype=bool)
    mask[:k0] = True
    return mask


def _impact(log) -> np.ndarray | None:
    k0 = first_contact_index(log)
    if k0 is None:
        return None
    mask = log.t < float(log.t[k0]) + CONTACT_SETTLE_S - 1e-12
    mask[:k0] = False
    return mask


def _rms_position(log, mask) -> float:
    if mask is None or not mask.any():
        return math.nan
    return math.sqrt(float(np.mean(np.sum((log.p[mask] - log.pd[mask]) ** 2, axis=1))))


def _rms_force(log, mask) -> float:
    if mask is None or not mask.any():
        return math.nan
    e = log.f_m[mask, :3] - log.F_d[:3]
    return math.sqrt(float(np.mean(np.sum(e * e, axis=1))))


@metric("trans_rmse_approach_m", "m", "translation RMSE before first contact (the approach)",
        fmt=".5f", order=21, figure=False)  # fmt: skip
def trans_rmse_approach_m(log) -> float:
    return _rms_position(log, _approach(log))


@metric("trans_rmse_impact_m", "m", "translation RMSE over the first 0.5 s of contact (the impact)",
        fmt=".5f", order=22, figure=False)  # fmt: skip
def trans_rmse_impact_m(log) -> float:
    return _rms_position(log, _impact(log))


@metric("force_rmse_approach_n", "N", "force RMSE before first contact (the approach)",
        order=31, figure=False)  # fmt: skip
def force_rmse_approach_n(log) -> float:
    return _rms_force(log, _approach(log))


@metric("force_rmse_impact_n", "N", "force RMSE over the first 0.5 s of contact (the impact)",
        order=32, figure=False)  # fmt: skip
def force_rmse_impact_n(log) -> float:
    return _rms_force(log, _impact(log))


@metric("force_tangential_rmse_contact_n", "N",
        "RMS of the force across F_d's direction from 0.5 s after first contact (friction)",
        order=46, figure=False)  # fmt: skip
def force_tangential_rmse_contact_n(log) -> float:
    after = after_contact(log)
    f_d = np.asarray(log.F_d[:3], dtype=float)
    mag = float(np.linalg.norm(f_d))
    if after is None or not after.any() or mag == 0.0:
        return math.nan
    f = log.f_m[after, :3]
    n = f_d / mag
    across = f - np.outer(f @ n, n)
    return math.sqrt(float(np.mean(np.sum(across * across, axis=1))))


def _steady_power(log, channel: str) -> tuple[float, float]:
    """(net power in W over steady contact, the tank's final energy) of tank ``channel``."""
    x = log.channel(channel)
    after = after_contact(log)
    if x is None or after is None or after.sum() < 2:
        return math.nan, math.nan
    k = np.flatnonzero(after)
    span = float(log.t[k[-1]] - log.t[k[0]])
    if span <= 0:
        return math.nan, math.nan
    return float(x[k[-1]] - x[k[0]]) / span, float(x[-1])


def _time_to_bound(log, channel: str) -> float:
    power, final = _steady_power(log, channel)
    lower = log.bounds.get(channel, (math.nan, math.nan))[0]
    if not (power < 0.0 and math.isfinite(lower)):
        return math.nan
    return max(final - lower, 0.0) / -power


@metric("tank_f_power_w", "W", "force tank's net power over steady contact", fmt=".4f",
        order=91, figure=False)  # fmt: skip
def tank_f_power_w(log) -> float:
    return _steady_power(log, "tank_f")[0]


@metric("tank_i_power_w", "W", "impedance tank's net power over steady contact", fmt=".4f",
        order=92, figure=False)  # fmt: skip
def tank_i_power_w(log) -> float:
    return _steady_power(log, "tank_i")[0]


@metric("tank_f_bound_s", "s",
        "projected time past the run's end for the force tank to reach its lower bound",
        fmt=".1f", order=93, figure=False)  # fmt: skip
def tank_f_bound_s(log) -> float:
    return _time_to_bound(log, "tank_f")


@metric("tank_i_bound_s", "s",
        "projected time past the run's end for the impedance tank to reach its lower bound",
        fmt=".1f", order=94, figure=False)  # fmt: skip
def tank_i_bound_s(log) -> float:
    return _time_to_bound(log, "tank_i")
