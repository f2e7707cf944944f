"""When the tool touches, and what happens when it stops touching for good.

The contact flag these read is the run's (gufic_bench/seam/contact_summary.py): the contact-only
normal force above 0.1 N in every engine, breaks shorter than 10 ms bridged."""

from __future__ import annotations

import math

import numpy as np

from gufic_bench.metrics.base import metric

#: Settling time after first contact excluded from the after-contact force figures (s).
CONTACT_SETTLE_S = 0.5
#: A final contact-free stretch at least this long (s) counts as contact lost for good.
LOSS_HOLD_S = 0.5
#: Band (m) within which the error along the force direction counts as settled after a loss.
SETTLE_BAND_M = 0.001


def first_contact_index(log) -> int | None:
    idx = np.flatnonzero(log.contact)
    return int(idx[0]) if idx.size else None


def after_contact(log) -> np.ndarray | None:
    """Mask of the steps from CONTACT_SETTLE_S after first contact on (None without contact)."""
    k0 = first_contact_index(log)
    if k0 is None:
        return None
    return log.t >= float(log.t[k0]) + CONTACT_SETTLE_S


def loss_index(log) -> int | None:
    """The first step of the final contact-free stretch, if contact was made before it and the
    stretch lasts at least LOSS_HOLD_S (contact lost for good); else None."""
    c = log.contact
    hits = np.flatnonzero(c)
    if not hits.size:
        return None
    k = int(hits[-1]) + 1  # first step after the last contact
    if k >= len(c) or float(log.t[-1] - log.t[k]) + log.dt < LOSS_HOLD_S:
        return None
    return k


def force_direction_world(log, k: int) -> np.ndarray | None:
    """The desired force's direction in the world frame at step k (None if F_d has no force)."""
    f = np.asarray(log.F_d[:3], dtype=float)
    n = float(np.linalg.norm(f))
    if n == 0.0:
        return None
    return log.R[k] @ (f / n)


@metric("contact_loss_frac", "",
        "share of steps without contact from 0.5 s after first contact (the settled contact)",
        header="loss", fmt=".2f", order=100)  # fmt: skip
def contact_loss_frac(log) -> float:
    """The impact's bounces (the first CONTACT_SETTLE_S of contact) are ``bounce_s``'s, and
    breaks shorter than the contact flag's bridge are chatter (``chatter_hz``)."""
    after = after_contact(log)
    if after is None or not after.any():
        return math.nan
    return float(np.mean(~log.contact[after]))


@metric("bounce_s", "s", "time without contact in the first 0.5 s after first contact (the impact)",
        fmt=".3f", order=102, figure=False)  # fmt: skip
def bounce_s(log) -> float:
    k0 = first_contact_index(log)
    if k0 is None:
        return math.nan
    impact = log.t[k0:] < float(log.t[k0]) + CONTACT_SETTLE_S - 1e-12
    return float(np.count_nonzero(~log.contact[k0:][impact]) * log.dt)


@metric("contact_lost_s", "s", "time contact was lost for good (final contact-free stretch)",
        order=150, figure=False)  # fmt: skip
def contact_lost_s(log) -> float:
    k = loss_index(log)
    return math.nan if k is None else float(log.t[k])


@metric("loss_overshoot_m", "m",
        "largest travel along the desired force's direction beyond where contact was lost",
        order=160, figure=False)  # fmt: skip
def loss_overshoot_m(log) -> float:
    k = loss_index(log)
    d = None if k is None else force_direction_world(log, k)
    if d is None:
        return math.nan
    return float(np.max((log.p[k:] - log.p[k]) @ d))


@metric("loss_settle_s", "s",
        "time after contact loss until the error along the force direction stays within 1 mm of its final value",
        order=170, figure=False)  # fmt: skip
def loss_settle_s(log) -> float:
    k = loss_index(log)
    d = None if k is None else force_direction_world(log, k)
    if d is None:
        return math.nan
    y = (log.p[k:] - log.pd[k:]) @ d
    out = np.flatnonzero(np.abs(y - y[-1]) > SETTLE_BAND_M)
    if not out.size:
        return 0.0
    return float(log.t[k + int(out[-1]) + 1] - log.t[k])  # y[-1] is inside: index stays in range


@metric("first_contact_s", "s", "first contact", order=990, figure=False)
def first_contact_s(log) -> float:
    k0 = first_contact_index(log)
    return math.nan if k0 is None else float(log.t[k0])
