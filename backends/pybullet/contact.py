"""The PyBullet contact model of a scene, read and validated (``[contact.pybullet.models.*]``;
the keys are listed in :mod:`gufic_bench.backends.pybullet.backend` and docs/scenarios.md),
and the contact record of a step from Bullet's contact points."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gufic_bench.config.scene import Scene
from gufic_bench.maths.jit import jit
from gufic_bench.seam.contact_summary import summarize

#: Contact-model kinds; a scenario may define further models of a kind.
KINDS = ("rigid", "compliant")
#: Armature pre-shaping variants (module docstring): "contact" feeds back the previous step's
#: generalized contact force, "free" is exact in free motion only.
PRESHAPING = ("contact", "free")
#: How −Dq̇ enters a step: "implicit" like MuJoCo's Euler integrator (damping at the end of the
#: step: (M + A + dt·D)q̈ = τ − Dq̇_k − h), "explicit" the continuous plant's forward Euler.
DAMPING_INTEGRATION = ("implicit", "explicit")


@dataclass(frozen=True)
class PybulletContact:
    """A validated PyBullet contact model (see the module docstring for every key)."""

    name: str
    kind: str
    lateral_friction: float
    spinning_friction: float
    rolling_friction: float
    restitution: float
    solver_iterations: int
    solver_residual_threshold: float
    contact_erp: float | None = None
    contact_stiffness: float | None = None
    contact_damping: float | None = None
    armature_preshaping: str = "contact"
    damping_integration: str = "implicit"
    #: Bullet's contactSlop (m): penetration below it is not corrected, so a compliant
    #: contact's spring acts on the penetration beyond it. None: Bullet's default (1e-5 m).
    contact_slop: float | None = None


def read_contact_model(scene: Scene, model: str | None) -> PybulletContact:
    """Read and validate the scene's PyBullet contact model ``model`` (None: the default)."""
    name, r = scene.contact_reader("pybullet", model)
    kind = r.get("kind", name if name in KINDS else None)
    if kind not in KINDS:
        raise r.fail("kind", f"one of {', '.join(KINDS)} (required unless the model is named so)")
    common = {
        "lateral_friction": r.number("lateral_friction", nonneg=True),
        "spinning_friction": r.number("spinning_friction", nonneg=True),
        "rolling_friction": r.number("rolling_friction", nonneg=True),
        "restitution": r.number("restitution", nonneg=True, hi=1.0),
        "solver_iterations": r.integer("solver_iterations", positive=True),
        "solver_residual_threshold": r.number("solver_residual_threshold", nonneg=True),
        "armature_preshaping": r.string("armature_preshaping", "contact", choices=PRESHAPING),
        "damping_integration": r.string(
            "damping_integration", "implicit", choices=DAMPING_INTEGRATION
        ),
        "contact_slop": r.number("contact_slop", nonneg=True) if r.has("contact_slop") else None,
    }
    if kind == "rigid":
        erp = r.number("contact_erp", positive=True, hi=1.0)
        r.done()
        return PybulletContact(name, kind, **common, contact_erp=erp)
    stiffness = r.number("contact_stiffness", positive=True)
    damping = r.number("contact_damping", nonneg=True)
    r.done()
    return PybulletContact(
        name, kind, **common, contact_stiffness=stiffness, contact_damping=damping
    )


#: Per contact point, the numbers of a getContactPoints tuple the contact record reads:
#: positionOnB (3), contactNormalOnB (3), contactDistance, normalForce, lateralFriction1,
#: lateralFrictionDir1 (3), lateralFriction2, lateralFrictionDir2 (3).
def point_rows(points) -> np.ndarray:
    """The getContactPoints tuples of the robot (body A) as rows of :func:`contact_record`."""
    return np.array(
        [cp[6] + cp[7] + (cp[8], cp[9], cp[10]) + cp[11] + (cp[12],) + cp[13] for cp in points]
    )


@jit
def contact_record(
    rows: np.ndarray, mu: float, p: np.ndarray, R: np.ndarray, J_b: np.ndarray, qd: np.ndarray
) -> np.ndarray:
    """The step's contact record (:mod:`gufic_bench.seam.contact_summary`) from Bullet's contact
    points (:func:`point_rows`; body A the robot, B the environment). Bullet's normal points
    from B to A and its normal and friction forces act on A: the tool exerts
    f = −(f_n n_B + f_1 d_1 + f_2 d_2) on the environment, along n = −n_B."""
    m = rows.shape[0]
    f, n, c = np.zeros((m, 3)), np.zeros((m, 3)), np.zeros((m, 3))
    gap, mus = np.zeros(m), np.full(m, mu)
    for i in range(m):
        for j in range(3):
            c[i, j] = rows[i, j]
            n[i, j] = -rows[i, 3 + j]
            f[i, j] = -(rows[i, 7] * rows[i, 3 + j] + rows[i, 8] * rows[i, 9 + j]
                        + rows[i, 12] * rows[i, 13 + j])  # fmt: skip
        gap[i] = rows[i, 6]
    Vb = np.zeros(6)
    for i in range(6):
        for j in range(qd.shape[0]):
            Vb[i] += J_b[i, j] * qd[j]
    return summarize(f, n, c, gap, mus, m, p, R, Vb)
