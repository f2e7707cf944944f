"""When a run that finished is physically absurd: status "suspect", with the reason.

A run can finish with a finite state and still be nonsense: a contact that broke Coulomb's law,
pushed from a distance or sank into the surface, friction that drove the slip it should resist,
or a controller that claims passivity and created hundreds of joules. Such a run is marked
``suspect`` (neither ``ok`` nor ``failed``): its metrics are kept, the table, the report and
``check`` show the reason, and the command exits 1 as for a failed run (docs/design.md).

The contact criteria are the contact-physics audit's (gufic_bench/metrics/audit.py), each with
its tolerance below. A contact model may declare a criterion it breaks on purpose (its
``nonphysical`` table in the contact-model library, with the reason: MuJoCo's published model
pushes from its 4 mm margins by design); a declared breach is reported, not suspect. The peak
force alone decides nothing: on a stiff contact it is a one-step impulse that doubles with each
halving of the time step, while the impact impulse converges.
"""

from __future__ import annotations

import math
from collections.abc import Collection, Mapping

#: Energy created (J) beyond which a controller that claims passivity is suspect.
ENERGY_CREATED_J = 50.0
#: Coulomb: the share of loaded steps beyond the cone a run may have.
CONE_SHARE = 0.01
#: Signorini: the normal force (N) contacts may carry from more than 0.1 mm away, and the
#: deepest a tool geometry may go into the environment (m; 1 mm is also the deepest start the
#: preflight allows).
DISTANT_FORCE_N = 1.0
PENETRATION_M = 1e-3
#: Maximum dissipation: the share of sliding steps in which friction may do positive work.
FRICTION_WORK_SHARE = 0.01


def contact_breaches(metrics: Mapping[str, float]) -> dict[str, str]:
    """The contact criteria the run breaks beyond their tolerance, criterion -> what happened
    (criteria as gufic_bench.config.contact.CRITERIA names them)."""
    out: dict[str, str] = {}
    share = metrics.get("cone_exceed_frac", math.nan)
    if share > CONE_SHARE:
        out["cone"] = (
            f"Coulomb's cone broken: friction beyond 1.02 μ f_n in {share:.0%} of loaded steps "
            f"(largest Σ|f_t| / Σ μ f_n {metrics.get('cone_ratio_max', math.nan):.3g})"
        )
    far = metrics.get("force_at_distance_n", math.nan)
    deep = metrics.get("penetration_max_m", math.nan)
    signorini = []
    if far > DISTANT_FORCE_N:
        gap = metrics.get("contact_gap_max_m", math.nan)
        signorini.append(f"force at a distance: {far:.4g} N from up to {gap * 1e3:.3g} mm away")
    if deep > PENETRATION_M:
        signorini.append(f"penetration {deep * 1e3:.3g} mm into the environment")
    if signorini:
        out["signorini"] = "; ".join(signorini)
    work = metrics.get("friction_work_frac", math.nan)
    if work > FRICTION_WORK_SHARE:
        out["dissipation"] = f"friction did positive work in {work:.0%} of sliding steps"
    return out


def suspicion(
    metrics: Mapping[str, float], claims_passivity: bool, declared: Collection[str] = ()
) -> str | None:
    """Why a finished run is suspect, or None: every criterion it breaks, "; "-separated (each
    contact criterion not in ``declared``, the criteria its contact model breaks on purpose,
    then the energy a controller that claims passivity created)."""
    why = [text for c, text in contact_breaches(metrics).items() if c not in declared]
    made = metrics.get("energy_created_j", math.nan)
    if claims_passivity and made > ENERGY_CREATED_J:
        why.append(
            f"the controller claims passivity but created {made:.4g} J "
            f"(more than {ENERGY_CREATED_J:g} J)"
        )
    return "; ".join(why) or None
