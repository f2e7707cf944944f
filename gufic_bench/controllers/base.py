"""What every controller shares: the F/T filter, the desired trajectory, and the map from a
task-space command to joint torques.

Per-step code in the core writes small matrix products as ``A.dot(x)``, not ``A @ x``: on 3x3 and
6x6 arrays numpy's ``@`` goes through the generalized-ufunc machinery and costs about twice as
much per call (0.84 against 0.44 µs for 6x6 by 6 on the benchmark machine); the result is the
same. Tests and one-off code keep ``@``."""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import ClassVar

import numpy as np
from scipy.linalg.lapack import dgesv

from gufic_bench.backend import RobotState
from gufic_bench.filters import WrenchFilter
from gufic_bench.scenario import Scenario
from gufic_bench.trajectories import DesiredState


def solve6(J: np.ndarray, v: np.ndarray) -> np.ndarray:
    """J⁻¹v for a square J through LAPACK's dgesv directly (numpy's wrapper costs five times
    more on 6x6)."""
    _, _, x, info = dgesv(J, v)
    if info != 0:
        raise np.linalg.LinAlgError(f"singular body Jacobian (dgesv info={info})")
    return x


def joint_torque(J: np.ndarray, M: np.ndarray, a: np.ndarray, F: np.ndarray) -> np.ndarray:
    """τ = J_bᵀ(M̃ a + F) with M̃ = (J_b M⁻¹ J_bᵀ)⁻¹, the task-space inertia (paper eq. 1).

    For a square J_b (6 joints) J_bᵀM̃ = M J_b⁻¹, so τ = M J_b⁻¹ a + J_bᵀF: one 6x6 solve and
    no inverse (:func:`solve6`). For redundant arms the general form uses two solves.
    """
    if J.shape[0] == J.shape[1]:
        return M.dot(solve6(J, a)) + J.T.dot(F)
    X = np.linalg.solve(M, J.T)  # M⁻¹J_bᵀ
    return J.T @ (np.linalg.solve(J @ X, a) + F)


class Controller(ABC):
    """A task-space controller. Call it with each snapshot; it returns the joint torque.

    After each call these attributes describe the step just computed (for logging):
    ``des`` (nominal g_d(t) and its twists), ``f_m``/``fdot`` (the filtered wrench and its
    derivative the controller used), ``p_set``/``R_set`` (the set-point the elastic wrench
    pulls towards), ``V_ref`` (the twist the damping acts on: V_d' for GUFIC, V_d* for GIC),
    ``tank_f``/``tank_i`` (tank energies in J; NaN without tanks).
    """

    name: ClassVar[str]

    def __init__(self, scenario: Scenario) -> None:
        self.dt = scenario.dt
        self.trajectory = scenario.trajectory
        self.F_d = np.array(scenario.desired_wrench, dtype=float)
        self.filter = WrenchFilter(scenario.filter_natural_frequency, scenario.dt)
        self.des: DesiredState | None = None
        self.f_m = self.filter.y
        self.fdot = self.filter.yd
        self.p_set = np.zeros(3)
        self.R_set = np.eye(3)
        self.V_ref: np.ndarray | list[float] = np.zeros(6)
        self.tank_f = float("nan")
        self.tank_i = float("nan")

    def reset(self, state: RobotState) -> None:
        """Start a run at ``state``."""
        self.filter.reset()

    def __call__(self, state: RobotState) -> np.ndarray:
        """Joint torque for this snapshot. The controller reads the filter state from before this
        step's update (one step of delay), then feeds the raw wrench to the filter."""
        self.f_m, self.fdot = self.filter.y, self.filter.yd
        tau = self.control(state)
        self.filter.update(state.wrench)
        return tau

    #: Whether the control law needs the snapshot's C and J̇_b (Backend.enable_coriolis).
    needs_coriolis: bool = False

    @abstractmethod
    def control(self, state: RobotState) -> np.ndarray:
        """The control law proper."""

    def config(self) -> dict:
        """Resolved configuration, for the result manifest."""
        return {"controller": self.name}
