"""The contact-physics audit of a run: was the simulator's contact physical?

Every figure reads the engine's own contact record of each step (the snapshot's ``contact``,
gufic_bench/seam/contact_summary.py), so each criterion is written once for every engine. A run
whose engine gave no contact record has none of these figures.

* **Coulomb's cone** — a loaded step (touching) breaks it when the friction load exceeds what
  the cone allows, Σ|f_t| > 1.02 Σ μ f_n: ``cone_exceed_frac`` is the share of loaded steps
  that do, ``cone_ratio_max`` the largest Σ|f_t| / Σ μ f_n.
* **Signorini** — no force without contact, no interpenetration: ``force_at_distance_n`` is the
  largest normal force carried by contacts more than 0.1 mm from the surface (a contact margin),
  ``penetration_max_m`` the deepest a tool geometry went into the environment.
* **Maximum dissipation** — friction opposes slip: ``friction_work_frac`` is the share of
  sliding steps (touching, slip faster than :data:`SLIDING_M_S`) in which friction did positive
  work on the tool beyond 1% of |f_t||v_t|.
* **Impact** — ``impact_impulse_ns``, the normal impulse over the first :data:`IMPACT_S` of the
  first contact: what a stiff contact delivers in one step or over several, it delivers the
  same momentum, so unlike the peak force it does not grow as the time step shrinks.
* **Chatter** — ``chatter_hz``, breaks of touching per second after first contact (a contact
  flag bridges breaks shorter than 10 ms; they are counted here).

The tolerances beyond which a run is ``suspect`` are in gufic_bench/run/plausibility.py.
"""

from __future__ import annotations

import math

import numpy as np

from gufic_bench.metrics.base import metric
from gufic_bench.metrics.contact import first_contact_index
from gufic_bench.seam import contact_summary as cs

#: A loaded step breaks Coulomb's cone beyond this multiple of μ f_n (plus 1e-6 f_n, so that
#: rounding in the split of a force into normal and tangential parts never counts, μ = 0 too).
CONE_TOLERANCE = 1.02
CONE_FLOOR = 1e-6
#: Slip speed (m/s) above which a touching step is sliding.
SLIDING_M_S = 1e-3
#: Friction power on the tool above this share of |f_t||v_t| counts as positive work.
WORK_TOLERANCE = 0.01
#: The span of the first contact over which the impact impulse is taken (s).
IMPACT_S = 0.02


def _loaded(log) -> np.ndarray | None:
    """The contact records of the touching steps (None without a record)."""
    if log.contact_data is None:
        return None
    return log.contact_data[log.touch]


@metric("cone_exceed_frac", "", "share of loaded steps with friction beyond 1.02 μ f_n (Coulomb)",
        header="cone", fmt=".2f", order=300)  # fmt: skip
def cone_exceed_frac(log) -> float:
    r = _loaded(log)
    if r is None or not len(r):
        return math.nan
    return float(np.mean(r[:, cs.FT] > CONE_TOLERANCE * r[:, cs.MU_FN] + CONE_FLOOR * r[:, cs.FN]))


@metric("cone_ratio_max", "", "largest friction load over the cone's, Σ|f_t| / Σ μ f_n",
        fmt=".3f", order=310, figure=False)  # fmt: skip
def cone_ratio_max(log) -> float:
    r = _loaded(log)
    if r is None or not len(r):
        return math.nan
    cap = r[:, cs.MU_FN]
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = np.where(cap > 0, r[:, cs.FT] / cap, np.where(r[:, cs.FT] > 0, np.inf, 0.0))
    return float(np.max(ratio))


@metric("force_at_distance_n", "N",
        "largest normal force of contacts more than 0.1 mm from the surface (Signorini)",
        fmt=".2f", order=320)  # fmt: skip
def force_at_distance_n(log) -> float:
    if log.contact_data is None:
        return math.nan
    return float(np.max(log.contact_data[:, cs.FN_FAR], initial=0.0))


@metric("contact_gap_max_m", "m", "largest distance from the surface of a contact that pushes",
        fmt=".2e", order=325, figure=False)  # fmt: skip
def contact_gap_max_m(log) -> float:
    if log.contact_data is None:
        return math.nan
    return float(np.max(log.contact_data[:, cs.GAP], initial=0.0))


@metric("penetration_max_m", "m", "deepest penetration of a tool geometry into the environment",
        fmt=".2e", order=330)  # fmt: skip
def penetration_max_m(log) -> float:
    if log.contact_data is None:
        return math.nan
    return float(np.max(log.contact_data[:, cs.DEPTH], initial=0.0))


@metric("friction_work_frac", "", "share of sliding steps in which friction did positive work",
        fmt=".3f", order=340, figure=False)  # fmt: skip
def friction_work_frac(log) -> float:
    r = _loaded(log)
    if r is None:
        return math.nan
    sliding = (r[:, cs.SLIP] > SLIDING_M_S) & (r[:, cs.FT] > 0)
    if not sliding.any():
        return math.nan
    s = r[sliding]
    return float(np.mean(s[:, cs.P_FRIC] > WORK_TOLERANCE * s[:, cs.P_SLIP]))


@metric("impact_impulse_ns", "N·s", "normal impulse over the first 20 ms of the first contact",
        header="imp[Ns]", fmt=".3f", order=55)  # fmt: skip
def impact_impulse_ns(log) -> float:
    if log.contact_data is None:
        return math.nan
    k0 = first_contact_index(log)
    if k0 is None:
        return math.nan
    span = log.t < float(log.t[k0]) + IMPACT_S - 1e-12
    span[:k0] = False
    return float(np.sum(log.contact_data[span, cs.FN]) * log.dt)


@metric("chatter_hz", "1/s", "breaks of touching per second after first contact",
        header="chat/s", fmt=".1f", order=105)  # fmt: skip
def chatter_hz(log) -> float:
    k0 = first_contact_index(log)
    if k0 is None:
        return math.nan
    touch = log.touch[k0:]
    breaks = int(np.count_nonzero(touch[:-1] & ~touch[1:]))
    span = len(touch) * log.dt
    return breaks / span if span > 0 else math.nan
