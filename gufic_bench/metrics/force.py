"""Force metrics on the filtered wrench the controller sees (f_m), as the paper computes them,
and the steady-state figures a force controller is judged by."""

from __future__ import annotations

import math

import numpy as np

from gufic_bench.metrics.base import metric
from gufic_bench.metrics.contact import after_contact


def _error2(log) -> np.ndarray:
    return np.sum((log.f_m[:, :3] - log.F_d[:3]) ** 2, axis=1)


@metric("force_rmse_n", "N", "force RMSE, whole run, sqrt(mean ‖f_m − f_d‖²)", header="force[N]",
        limit="max", order=30)  # fmt: skip
def force_rmse_n(log) -> float:
    return math.sqrt(float(np.mean(_error2(log))))


@metric("force_rmse_contact_n", "N", "force RMSE from 0.5 s after first contact",
        header="F@cont[N]", limit="max", order=40)  # fmt: skip
def force_rmse_contact_n(log) -> float:
    after = after_contact(log)
    if after is None or not after.any():
        return math.nan
    return math.sqrt(float(np.mean(_error2(log)[after])))


@metric("force_normal_rmse_contact_n", "N",
        "RMS error of the force along F_d's direction from 0.5 s after first contact",
        header="Fn@cont", limit="max", order=45, figure=False)  # fmt: skip
def force_normal_rmse_contact_n(log) -> float:
    """RMS of f_m·n̂ − ‖f_d‖ with n̂ = f_d/‖f_d‖ (the normal figure: a sliding tool's friction,
    about μ·F_n across n̂, is left out)."""
    after = after_contact(log)
    f_d = np.asarray(log.F_d[:3], dtype=float)
    mag = float(np.linalg.norm(f_d))
    if after is None or not after.any() or mag == 0.0:
        return math.nan
    e = log.f_m[after, :3] @ (f_d / mag) - mag
    return math.sqrt(float(np.mean(e * e)))


@metric("peak_force_n", "N",
        "largest raw F/T force magnitude (a per-step figure: on a stiff contact it grows as dt shrinks)",
        fmt=".1f", order=50)  # fmt: skip
def peak_force_n(log) -> float:
    return float(np.max(np.linalg.norm(log.wrench[:, :3], axis=1)))
