"""Run metrics as the paper computes them (reference-facts §6) plus the benchmark's own.

All are taken over every control step of the run, the approach included:

* ``trans_rmse_m`` = sqrt(mean ‖p − p_d‖²)
* ``rot_rmse``     = sqrt(mean tr(I − R_dᵀR)²)
* ``force_rmse_n`` = sqrt(mean ‖f_m,xyz − f_d,xyz‖²), f_m the filtered wrench the controller sees
* ``force_rmse_contact_n``: the same from 0.5 s after first contact to the end (NaN without contact)
* ``peak_force_n``: the largest raw sensor force magnitude
* ``contact_loss_frac``: share of steps after first contact without tool contact
* tank minima and final values (NaN for controllers without tanks)
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

#: Settling time after first contact excluded from ``force_rmse_contact_n`` (s).
CONTACT_SETTLE_S = 0.5


@dataclass(frozen=True)
class Metrics:
    trans_rmse_m: float
    rot_rmse: float
    force_rmse_n: float
    force_rmse_contact_n: float
    peak_force_n: float
    tank_f_min_j: float
    tank_i_min_j: float
    tank_f_final_j: float
    tank_i_final_j: float
    contact_loss_frac: float
    first_contact_s: float


def rotation_error(R: np.ndarray, R_d: np.ndarray) -> np.ndarray:
    """tr(I − R_dᵀR) per step for stacks of rotations (N, 3, 3)."""
    return 3.0 - np.einsum("nij,nij->n", R_d, R)


def compute_metrics(
    t: np.ndarray,
    p: np.ndarray,
    p_d: np.ndarray,
    R: np.ndarray,
    R_d: np.ndarray,
    f_m: np.ndarray,
    f_raw: np.ndarray,
    F_d: np.ndarray,
    contact: np.ndarray,
    tank_f: np.ndarray,
    tank_i: np.ndarray,
) -> Metrics:
    """Metrics of one run from its per-step logs (rows are control steps)."""
    n = len(t)
    if n == 0:
        nan = math.nan
        return Metrics(nan, nan, nan, nan, nan, nan, nan, nan, nan, nan, nan)
    trans = math.sqrt(float(np.mean(np.sum((p - p_d) ** 2, axis=1))))
    rot = math.sqrt(float(np.mean(rotation_error(R, R_d) ** 2)))
    ef2 = np.sum((f_m[:, :3] - F_d[:3]) ** 2, axis=1)
    force = math.sqrt(float(np.mean(ef2)))
    idx = np.flatnonzero(contact)
    if idx.size:
        k0 = int(idx[0])
        t0 = float(t[k0])
        after = t >= t0 + CONTACT_SETTLE_S
        force_c = math.sqrt(float(np.mean(ef2[after]))) if after.any() else math.nan
        loss = float(np.mean(~contact[k0:]))
    else:
        t0, force_c, loss = math.nan, math.nan, math.nan
    peak = float(np.max(np.linalg.norm(f_raw[:, :3], axis=1)))

    def _stat(x: np.ndarray, fn) -> float:
        return float(fn(x)) if np.isfinite(x).any() else math.nan

    return Metrics(
        trans_rmse_m=trans,
        rot_rmse=rot,
        force_rmse_n=force,
        force_rmse_contact_n=force_c,
        peak_force_n=peak,
        tank_f_min_j=_stat(tank_f, np.min),
        tank_i_min_j=_stat(tank_i, np.min),
        tank_f_final_j=_stat(tank_f[-1:], np.min),
        tank_i_final_j=_stat(tank_i[-1:], np.min),
        contact_loss_frac=loss,
        first_contact_s=t0,
    )
