"""Published figures the benchmark compares against (data, not code).

Table 1 of the paper (Seo et al., IFAC 2026; docs/model-reference.md, References): trajectory and
force tracking RMSE of
GUFIC and GIC, MuJoCo, published model. Scenario 1 = plane_circle, Scenario 2 = sphere_line.
"""

from __future__ import annotations

#: (scenario, controller) -> (trans_rmse_m, rot_rmse, force_rmse_n)
PAPER_TABLE1: dict[tuple[str, str], tuple[float, float, float]] = {
    ("plane_circle", "gufic"): (0.01989, 0.01165, 4.0064),
    ("plane_circle", "gic"): (0.01808, 0.01293, 4.3606),
    ("sphere_line", "gufic"): (0.01286, 0.01156, 4.0356),
    ("sphere_line", "gic"): (0.01547, 0.01281, 8.2564),
}

#: The bands the rebuilt Table 1 is held to (relative, tests/test_e2e.py): translation and rotation 10 %, GUFIC force 15 %,
#: GIC force 35 % (GIC does not regulate force; its figure swings with the contact model).
TABLE1_TOLERANCE = {"trans": 0.10, "rot": 0.10, "force_gufic": 0.15, "force_gic": 0.35}
