"""The controller plug-in contract, and what every controller shares: the F/T filter, the
desired trajectory, and the map from a task-space command to joint torques.

A controller is one module registered under the entry-point group ``gufic_bench.controllers``.
Its class subclasses :class:`Controller` and implements two methods, :meth:`~Controller.read_config`
(its ``[controllers.<name>]`` table of a scenario: gains and options, validated) and
:meth:`~Controller.control` (one step of its law). It declares the :class:`Channel` s it logs;
the runner records them generically into the time series, and plots, metrics and sweeps find
them by name. It may override :meth:`~Controller.failure` (its own failure check, e.g. a tank
below its bound), :meth:`~Controller.storage` (its storage function, for the passivity
audit) and :meth:`~Controller.booked_power` (what its own energy account dissipates). Nothing
outside the module knows the controller by name.

Per-step code in the core writes small matrix products as ``A.dot(x)``, not ``A @ x``: on 3x3 and
6x6 arrays numpy's ``@`` goes through the generalized-ufunc machinery and costs about twice as
much per call; the result is the same. Tests and one-off code keep ``@``.
"""

from __future__ import annotations

import dataclasses
import inspect
from abc import ABC, abstractmethod
from collections.abc import Mapping
from dataclasses import dataclass
from functools import lru_cache
from operator import attrgetter
from types import MappingProxyType
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np

from gufic_bench.base.schema import Reader, words
from gufic_bench.config.task import Task
from gufic_bench.maths.filters import FilterSpec, WrenchFilter
from gufic_bench.maths.linalg import task_factor, task_torque
from gufic_bench.seam.backend import RobotState
from gufic_bench.trajectories import DesiredState

if TYPE_CHECKING:
    from gufic_bench.seam.runlog import RunLog


def joint_torque(
    J: np.ndarray,
    M: np.ndarray,
    a: np.ndarray,
    F: np.ndarray,
    qd: np.ndarray | None = None,
    d_null: float = 0.0,
) -> np.ndarray:
    """τ = J_bᵀ(M̃ a + F) + τ_null with M̃ = (J_b M⁻¹ J_bᵀ)⁻¹, the task-space inertia (paper
    eq. 1): :func:`gufic_bench.maths.linalg.task_torque`, the map every built-in law uses.

    For a square J_b J_bᵀM̃ = M J_b⁻¹, so τ = M J_b⁻¹ a + J_bᵀF: one LU solve and no inverse.
    For a redundant arm τ_null = −Nᵀ D_null N q̇ damps the self-motion in the dynamically
    consistent null space (N = I − J̄ J_b, J̄ = M⁻¹J_bᵀM̃; docs/passivity.md); without ``qd``
    there is none. Pass ``d_null=self.null_damping`` from a controller, so that the audit books
    what the law applies (:attr:`Controller.null_damping`).
    """
    J, M = np.ascontiguousarray(J, dtype=float), np.ascontiguousarray(M, dtype=float)
    qd = np.zeros(J.shape[1]) if qd is None else np.asarray(qd, dtype=float)
    Fa, order, Jbar, Lam = task_factor(J, M)
    return task_torque(J, M, Fa, order, Jbar, Lam, np.asarray(a, dtype=float),
                       np.asarray(F, dtype=float), qd, float(d_null))  # fmt: skip


#: The arguments of every compiled batch law (:attr:`Controller.batch_kernel`), in order.
LAW_ARGS = ("t", "R", "p", "J_b", "qd", "M", "bias", "R_d", "p_d", "V_d", "dV_d", "f_m", "fdot",
            "P", "S", "O", "ids", "tau")  # fmt: skip


def law_arguments(kernel: Any) -> list[str] | None:
    """The argument names of a compiled (or plain) kernel, None if it has no Python signature."""
    py = getattr(kernel, "py_func", kernel)
    try:
        return list(inspect.signature(py).parameters)
    except (TypeError, ValueError):
        return None


#: The kernels whose signature :meth:`Controller.law_kernel` has checked.
_CHECKED: set = set()


@lru_cache(maxsize=16)
def zero_coriolis(shape: tuple[int, int]) -> tuple[np.ndarray, np.ndarray]:
    """Zero stand-ins (C, J̇_b) for a law that does not read the Coriolis terms, sized from J_b's
    ``shape`` (twist rows, joints): C is (n, n), J̇_b (6, n). Shared: never written."""
    nq = shape[1]
    C, J_dot = np.zeros((nq, nq)), np.zeros(shape)
    C.flags.writeable = J_dot.flags.writeable = False
    return C, J_dot


@dataclass(frozen=True)
class Channel:
    """A per-step quantity a controller logs: attribute ``attr`` of the controller after each
    step (default: ``name``), of ``shape`` () / (n,) / (3, 3), written to the time series as
    ``columns`` (default: ``name``, ``name_0``... or ``name_00``...). ``kind = "tank"`` marks an
    energy tank (J), drawn with its bounds in the tank figure."""

    name: str
    shape: tuple[int, ...] = ()
    unit: str = ""
    description: str = ""
    columns: tuple[str, ...] = ()
    attr: str = ""
    kind: str = ""

    def column_names(self) -> tuple[str, ...]:
        if self.columns:
            return self.columns
        if self.shape == ():
            return (self.name,)
        if len(self.shape) == 1:
            return tuple(f"{self.name}_{i}" for i in range(self.shape[0]))
        return tuple(
            f"{self.name}_{i}{j}" for i in range(self.shape[0]) for j in range(self.shape[1])
        )


class Controller(ABC):
    """A task-space controller. Call it with each snapshot; it returns the joint torque.

    After each call, ``des`` is the nominal g_d(t) and its twists, ``f_m``/``fdot`` the filtered
    wrench and its derivative the step used, and every declared channel's attribute holds the
    value of the step just computed.
    """

    #: The name the controller is registered under (entry point) and configured by.
    name: ClassVar[str]
    #: Named variants of the law (``--preset``); the first is the default.
    presets: ClassVar[tuple[str, ...]] = ("published",)
    #: Presets that bring their own F/T filter instead of the scenario's (preset -> filter).
    preset_filters: ClassVar[Mapping[str, FilterSpec]] = MappingProxyType({})
    #: What the controller logs every step, besides what the runner logs for every controller.
    channels: ClassVar[tuple[Channel, ...]] = ()
    #: Whether the controller claims a passive closed loop (its storage is audited).
    claims_passivity: ClassVar[bool] = False
    #: Whether the law claims left invariance: the same torque when the world frame moves
    #: (g → g_l g and g_d → g_l g_d for every g_l ∈ SE(3)); tests/test_left_invariance.py holds
    #: every registered controller that claims it to it.
    left_invariant: ClassVar[bool] = False
    #: D_null (N·m·s/rad): the damping a law applies to a redundant arm's self-motion in the
    #: dynamically consistent null space (gufic_bench.maths.linalg.task_torque), and what the passivity
    #: audit books for it: 0 for a law that applies none; the built-in laws apply
    #: gufic_bench.maths.linalg.NULL_DAMPING. A configuration with a field ``null_damping`` sets it per
    #: run; no effect on a 6-joint arm.
    null_damping: float = 0.0

    def __init__(self, task: Task, config: Any, dt: float, preset: str | None = None) -> None:
        preset = preset or self.presets[0]
        if preset not in self.presets:
            raise ValueError(f"controller '{self.name}' has no preset '{preset}'")
        self.task, self.config, self.dt, self.preset = task, config, dt, preset
        self.null_damping = float(getattr(config, "null_damping", type(self).null_damping))
        self.trajectory = task.trajectory
        self.F_d = np.array(task.desired_wrench, dtype=float)
        self.filter = WrenchFilter(self.preset_filters.get(preset, task.filter), dt)
        self.des: DesiredState | None = None
        self.f_m = self.filter.y
        self.fdot = self.filter.yd
        #: Whether the law needs the snapshot's C and J̇_b (Backend.enable_coriolis).
        self.needs_coriolis = type(self).reads_coriolis(config, preset)
        #: (lower, upper) bounds of "tank" channels, for figures (name -> bounds).
        self.bounds: dict[str, tuple[float, float]] = {}
        attrs = [c.attr or c.name for c in self.channels]
        getter = attrgetter(*attrs) if attrs else (lambda obj: ())
        self._values = (lambda obj: (getter(obj),)) if len(attrs) == 1 else getter

    #: The law over a batch of worlds, compiled (gufic_bench.run.lockstep, gufic_bench.run.fused),
    #: or None: the lockstep runner then calls each world's controller. Signature: ``(t, R, p,
    #: J_b, qd, M, bias, R_d, p_d, V_d, dV_d, f_m, fdot, P, S, O, ids, tau)`` (:data:`LAW_ARGS`),
    #: every argument stacked over the worlds (the law's parameter, state and output rows P, S, O
    #: of :meth:`law_arrays`); it writes world i's torque into ``tau[i]`` for each i in ``ids``,
    #: exactly as :meth:`control` would. A
    #: :class:`~gufic_bench.controllers.compiled.CompiledController` has its kernel generated.
    batch_kernel: ClassVar[Any] = None

    # --- the two methods a controller implements -------------------------------------------------

    @classmethod
    @abstractmethod
    def read_config(cls, r: Reader) -> Any:
        """The controller's configuration from its ``[controllers.<name>]`` table (``r``):
        validated, frozen. Unknown keys are refused by the caller after this returns."""

    @abstractmethod
    def control(self, state: RobotState) -> np.ndarray:
        """The control law proper: joint torque for ``state`` (``self.des`` is g_d(t))."""

    # --- hooks with defaults ------------------------------------------------------------------

    def reset(self, state: RobotState) -> None:
        """Start a run at ``state``."""
        self.filter.reset()

    def failure(self, log: RunLog) -> str | None:
        """Why a run that did not diverge still failed by this controller's own standard (e.g.
        an energy tank below its lower bound), or None."""
        return None

    def storage(self, log: RunLog) -> np.ndarray | None:
        """The closed loop's storage function per logged step (J), for the passivity audit;
        None if the controller states none."""
        return None

    def booked_power(self, log: RunLog) -> np.ndarray | None:
        """Per logged step, the power (W) the law's own energy account sends out of its storage
        by design (damping it does not refund to a tank, a full tank's overflow), for the audit's
        booked balance (gufic_bench/maths/passivity.py); None: the law books nothing."""
        return None

    def unmetered_power(self, log: RunLog) -> dict[str, np.ndarray] | None:
        """Named mechanisms by which the loop creates energy that the law's account does not
        meter, as power per logged step (W; e.g. gufic_bench.maths.passivity.reference_power); the
        audit reports what they leave unexplained. None: none named."""
        return None

    # --- used by the runner ---------------------------------------------------------------------

    def __call__(self, state: RobotState) -> np.ndarray:
        """Joint torque for this snapshot. The controller reads the filter state from before this
        step's update (one step of delay), then feeds the raw wrench to the filter."""
        self.f_m, self.fdot = self.filter.y, self.filter.yd
        self.des = self.trajectory(state.t)
        tau = self.control(state)
        self.filter.update(state.wrench)
        return tau

    @classmethod
    def has_batch_law(cls) -> bool:
        """Whether the lockstep and fused loops can run this law compiled (:meth:`law_kernel`)."""
        return cls.batch_kernel is not None

    @classmethod
    def law_kernel(cls) -> Any:
        """The compiled law over a batch (:attr:`batch_kernel`'s signature), the one function the
        lockstep and the fused loops call; refused naming the migration if a hand-written
        kernel still has the signature without ``t`` of gufic_bench 0.2."""
        kernel = cls.batch_kernel
        if kernel is None or kernel in _CHECKED:
            return kernel
        args = law_arguments(kernel)
        if args is not None and len(args) != len(LAW_ARGS):
            raise TypeError(
                f"controller '{cls.name}': its batch_kernel takes {len(args)} arguments {args}; "
                f"it must take {len(LAW_ARGS)}, {list(LAW_ARGS)} (since 0.3 the time t comes "
                "first: add a leading t argument)"
            )
        _CHECKED.add(kernel)
        return kernel

    @classmethod
    def batch_law(cls, st, R_d, p_d, V_d, dV_d, f_m, fdot, P, S, O, ids, tau) -> None:
        """The law over the worlds ``ids`` of batch snapshot ``st`` (gufic_bench.seam.batch), writing
        each world's torque into ``tau[i]``: :meth:`law_kernel` on the snapshot's fields."""
        cls.law_kernel()(st.t, st.R, st.p, st.J_b, st.qd, st.M, st.bias, R_d, p_d, V_d, dV_d,
                         f_m, fdot, P, S, O, ids, tau)  # fmt: skip

    def law_arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The parameter, state and output arrays :attr:`batch_kernel` reads and writes for
        this controller (after :meth:`reset`)."""
        raise NotImplementedError(f"controller '{self.name}' has no batched law")

    @classmethod
    def batch_values(cls, S: np.ndarray, O: np.ndarray) -> tuple[np.ndarray, ...]:
        """The declared channels of every world from the stacked state and output rows, in
        declaration order, each with a leading world axis (what :meth:`values` gives world by
        world)."""
        raise NotImplementedError(f"controller '{cls.name}' has no batched law")

    def values(self) -> tuple:
        """The declared channels' values after the last step, in declaration order."""
        return self._values(self)

    @classmethod
    def reads_coriolis(cls, config: Any, preset: str) -> bool:
        """Whether the law with ``config`` and ``preset`` reads the snapshot's C and J̇_b
        (:attr:`needs_coriolis`; such a run enables them on its engine and is never batched).
        Default: no."""
        return False

    @classmethod
    def describe(cls, task: Task, config: Any, preset: str) -> dict:
        """The resolved configuration of this controller with ``config`` and ``preset`` for
        ``task``, as the result manifest records it and the run's identity hashes it — without
        building the controller. Default: name, preset, the configuration, the F/T filter."""
        spec = cls.preset_filters.get(preset, task.filter)
        return {"controller": cls.name, "preset": preset, "config": plain(config),
                "filter": plain(spec) | {"cutoff_hz": spec.cutoff_hz}}  # fmt: skip

    def record(self) -> dict:
        """Resolved configuration, for the result manifest (:meth:`describe`)."""
        return type(self).describe(self.task, self.config, self.preset)

    def channel_info(self) -> dict[str, dict]:
        """What the manifest records of each channel: columns, unit, description, kind, bounds."""
        out = {}
        for c in self.channels:
            info = {"columns": list(c.column_names()), "unit": c.unit,
                    "description": c.description, "kind": c.kind}  # fmt: skip
            if c.name in self.bounds:
                info["lower"], info["upper"] = self.bounds[c.name]
            out[c.name] = info
        return out

    @classmethod
    def figures(cls, scenario: str, runs: list, line) -> Mapping[str, Any]:
        """Figures of your own for ``plot DIR``: ``{name: matplotlib Figure}`` drawn from this
        controller's runs of ``scenario`` in the directory (each a
        :class:`gufic_bench.analysis.result_dir.Run`: ``entry`` its manifest entry, ``data`` its time series
        downsampled with its channels, ``columns(names)`` other columns, ``label``), every
        variant in the directory's colour and line style (``line(run)``: plot keywords).
        Written as ``<scenario>_<controller>_<name>.<format>`` and linked in report.md.
        Default: none (every declared channel is drawn anyway)."""
        return {}

    @classmethod
    def option_names(cls) -> tuple[str, ...]:
        """Names a scenario may set under ``[controllers.<name>.options]`` (sweeps address them
        as ``options.<name>``)."""
        return ()


class PresetOptions:
    """A controller whose presets are named option sets a scenario may override in
    ``[controllers.<name>.options]`` (GUFIC, UFIC): :attr:`option_presets` maps each preset to
    its options (a frozen dataclass); the configuration's ``options`` mapping overrides fields.
    Mixed in before :class:`Controller`."""

    #: preset name -> its options.
    option_presets: ClassVar[Mapping[str, Any]] = MappingProxyType({})

    @classmethod
    def options_for(cls, config: Any, preset: str) -> Any:
        """The preset's options with the scenario's overrides."""
        return dataclasses.replace(cls.option_presets[preset], **dict(config.options))

    @classmethod
    def option_names(cls) -> tuple[str, ...]:
        first = next(iter(cls.option_presets.values()))
        return tuple(f.name for f in dataclasses.fields(first))

    @classmethod
    def describe(cls, task: Task, config: Any, preset: str) -> dict:
        """The base class's record and the resolved options."""
        o = cls.options_for(config, preset)
        return super().describe(task, config, preset) | {  # type: ignore[misc]
            "options": {f.name: getattr(o, f.name) for f in dataclasses.fields(o)}
        }

    def resolve_options(self, config: Any, preset: str | None) -> None:
        """``self.options`` for a known preset (an unknown one is refused by Controller)."""
        name = preset or self.presets[0]  # type: ignore[attr-defined]
        if name in self.option_presets:
            self.options = self.options_for(config, name)


def plain(x: Any) -> Any:
    """Mappings, dataclasses and tuples -> JSON-friendly dicts and lists."""
    if dataclasses.is_dataclass(x) and not isinstance(x, type):
        return {f.name: plain(getattr(x, f.name)) for f in dataclasses.fields(x)}
    if isinstance(x, Mapping):
        return {k: plain(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [plain(v) for v in x]
    if isinstance(x, np.ndarray):
        return x.tolist()
    return x


def read_options(
    r: Reader, defaults: Any, choices: Mapping[str, tuple[str, ...]]
) -> dict[str, Any]:
    """Validated overrides of an options dataclass ``defaults`` from table ``r``: each key must
    be a field; booleans stay booleans, numbers are non-negative, strings one of ``choices``."""
    known = {f.name: f for f in dataclasses.fields(defaults)}
    out: dict[str, Any] = {}
    for k in list(r.data):
        if k not in known:
            raise r.fail(k, f"an option of this controller (one of {words(known)})", None)
        cur = getattr(defaults, k)
        if isinstance(cur, bool):
            out[k] = r.boolean(k)
        elif isinstance(cur, float):
            out[k] = r.number(k, nonneg=True)
        else:
            out[k] = r.string(k, choices=choices[k])
    return out
