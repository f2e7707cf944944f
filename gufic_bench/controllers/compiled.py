"""The public compiled path for a controller plug-in: write one step as a compiled function with
declared parameters, state and outputs; the framework packs them, builds the serial call and the
batch kernel of the lockstep runner, and fills the channels (docs/compiled.md).

::

    import numpy as np
    from gufic_bench.controllers.compiled import (Channel, CompiledController, Field, jit, matvec, tmatvec,
                                      tmul, tvec, vee_skew)

    @jit
    def pd_step(x, K, D, e_pos):               # x: StepIn; then parameters, state, outputs
        e = np.empty(6)
        e[:3] = tvec(x.R, x.p - x.p_d)
        e[3:] = vee_skew(tmul(x.R_d, x.R))
        e_pos[:] = e[:3]
        return tmatvec(x.J, x.F_d - K * e - D * matvec(x.J, x.qd)) + x.bias

    class PD(CompiledController):
        name = "pd"
        parameters = (Field("K", 6, default=(800,) * 3 + (60,) * 3),
                      Field("D", 6, default=(60,) * 3 + (6,) * 3))
        channels = (Channel("e_pos", (3,), "m", "position error, TCP frame"),)
        step = pd_step

The step's arguments after ``x`` are the declared :attr:`~CompiledController.parameters`, then
:attr:`~CompiledController.state`, then one per declared channel (the outputs), in declaration
order and under the same names (checked when the class is defined). A parameter of shape () is a
float; every other argument is a view into the controller's packed arrays: state and outputs
are written in place (a scalar state or output is an array of one element, ``e[0] = ...``), a
(3, 3) field is a 3x3 view. The step returns the joint torque, a new array.

``x`` (:class:`StepIn`) holds the snapshot (``t``, ``R``, ``p``, ``J`` = J_b, ``qd``, ``M``,
``bias``; ``C``, ``J_dot``: the Coriolis matrix and J̇_b where ``needs_coriolis``, else zeros),
the nominal g_d(t) and its body twists (``R_d``, ``p_d``, ``V_d``, ``dV_d``), the
filtered wrench and its rate the step may read (``f_m``, ``fdot``: the task's F/T filter, one
step delayed, as for every controller), the desired wrench ``F_d`` and the control period ``dt``.

The framework generates two small functions per class — the serial call, which builds ``x`` and
the views from the snapshot and the packed arrays and calls the step, and the batch kernel,
which calls the serial one for each world of a lockstep batch — compiles them with
:func:`gufic_bench.maths.jit.jit` and caches them on disk beside the step's own module (their names
carry a hash of the generated text, so a changed layout or framework compiles anew). A world of
a batch runs the very code a serial run runs: the same results, bit for bit.

The compiled helpers a step may call are re-exported here, each documented where it lives:
:mod:`gufic_bench.maths.linalg` (small dense products and the LU solve), :mod:`gufic_bench.maths.se3` (SE(3)
of the paper, closed forms), :func:`gufic_bench.maths.fields.velocity_field` (the velocity field
V_d(t, g), eq. 14), and :mod:`gufic_bench.maths.filters` (the F/T low-pass step).
"""

from __future__ import annotations

import hashlib
import inspect
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from types import MappingProxyType
from typing import Any, ClassVar, NamedTuple

import numpy as np

from gufic_bench.base.schema import REQUIRED, Reader
from gufic_bench.controllers.base import Channel, Controller, zero_coriolis
from gufic_bench.maths.fields import velocity_field
from gufic_bench.maths.filters import zoh, zoh_step
from gufic_bench.maths.jit import COMPILED, jit
from gufic_bench.maths.linalg import (
    NULL_DAMPING,
    dot,
    lu,
    lu_solve,
    matvec,
    null_space_torque,
    solve6,
    task_factor,
    task_solve,
    task_torque,
    tmatvec,
)
from gufic_bench.maths.se3 import (
    Ad_inv_relative,
    add3,
    cross,
    cross3,
    e_G,
    exp_se3,
    exp_so3,
    f_G,
    log_so3,
    mul,
    mvec,
    mvec3,
    put3,
    scale3,
    sub3,
    tmul,
    tvec,
    tvec3,
    vec3,
    vee_skew,
    vee_skew3,
)
from gufic_bench.seam.snapshot import RobotState

__all__ = [
    "COMPILED",
    "NULL_DAMPING",
    "Ad_inv_relative",
    "Channel",
    "CompiledController",
    "Field",
    "StepIn",
    "add3",
    "cross",
    "cross3",
    "dot",
    "e_G",
    "exp_se3",
    "exp_so3",
    "f_G",
    "jit",
    "log_so3",
    "lu",
    "lu_solve",
    "matvec",
    "mul",
    "mvec",
    "mvec3",
    "null_space_torque",
    "put3",
    "scale3",
    "solve6",
    "sub3",
    "task_factor",
    "task_solve",
    "task_torque",
    "tmatvec",
    "tmul",
    "tvec",
    "tvec3",
    "vec3",
    "vee_skew",
    "vee_skew3",
    "velocity_field",
    "zoh",
    "zoh_step",
]

#: Bumped when the generated text's meaning changes (it is part of the cached kernels' names).
TEMPLATE_VERSION = 2
#: The hidden head of every packed parameter row: F_d (6) and dt (1).
_HEAD = 7


class StepIn(NamedTuple):
    """What a compiled step reads: the snapshot, g_d(t), the filtered wrench, F_d and dt."""

    t: float
    R: np.ndarray
    p: np.ndarray
    J: np.ndarray
    qd: np.ndarray
    M: np.ndarray
    bias: np.ndarray
    C: np.ndarray
    J_dot: np.ndarray
    R_d: np.ndarray
    p_d: np.ndarray
    V_d: np.ndarray
    dV_d: np.ndarray
    f_m: np.ndarray
    fdot: np.ndarray
    F_d: np.ndarray
    dt: float


@dataclass(frozen=True)
class Field:
    """A declared parameter or state of a compiled step: its ``name`` (the step's argument),
    ``shape`` (() a scalar, n a vector, (3, 3) a matrix), for a parameter its ``default`` and
    whether it must be ``positive`` (what the default :meth:`CompiledController.read_config`
    reads), for a state its ``initial`` value at reset (a number fills the field), and a
    ``description``."""

    name: str
    shape: int | tuple[int, ...] = ()
    default: Any = None
    positive: bool = False
    initial: float | Sequence[float] = 0.0
    description: str = ""

    @property
    def dims(self) -> tuple[int, ...]:
        return (self.shape,) if isinstance(self.shape, int) else tuple(self.shape)

    @property
    def size(self) -> int:
        return math.prod(self.dims)


def _layout(fields: Sequence[Field | Channel], start: int = 0) -> list[tuple[str, int, int, tuple]]:
    """(name, offset, size, shape) of each field packed one after another from ``start``."""
    out, k = [], start
    for f in fields:
        dims = f.dims if isinstance(f, Field) else tuple(f.shape)
        n = math.prod(dims)
        out.append((f.name, k, n, dims))
        k += n
    return out


def _view(array: str, offset: int, size: int, dims: tuple, scalar_as_float: bool) -> str:
    """The text of a field's view into row ``array`` in the generated source."""
    if not dims:
        return f"{array}[{offset}]" if scalar_as_float else f"{array}[{offset}:{offset + 1}]"
    piece = f"{array}[{offset}:{offset + size}]"
    return piece if len(dims) == 1 else f"{piece}.reshape({dims!r})"


_SERIAL = """
def {serial}(t, R, p, J, qd, M, bias, C, J_dot, R_d, p_d, V_d, dV_d, f_m, fdot, P, S, O):
    x = _StepIn(t, R, p, J, qd, M, bias, C, J_dot, R_d, p_d, V_d, dV_d, f_m, fdot, P[0:6], P[6])
    return _step(x{args})


def {batch}(t, R, p, J, qd, M, bias, R_d, p_d, V_d, dV_d, f_m, fdot, P, S, O, ids, tau):
    nq = J.shape[2]  # no Coriolis terms in a batch: laws that read them run alone
    Z = np.zeros((nq + J.shape[1], nq))  # one allocation for both
    C, J_dot = Z[:nq], Z[nq:]
    for i in ids:
        tau[i] = {serial}(t[i], R[i], p[i], J[i], qd[i], M[i], bias[i], C, J_dot, R_d[i], p_d[i],
                          V_d[i], dV_d[i], f_m[i], fdot[i], P[i], S[i], O[i])
"""


@dataclass(frozen=True)
class Kernels:
    """The generated, compiled functions of one compiled controller class."""

    serial: Any
    batch: Any
    source: str


def _compiled(fn):
    """``fn`` compiled and cached (numba's cache wants the source file the code names; where it
    cannot cache, it compiles in memory)."""
    try:
        return jit(fn)
    except RuntimeError:  # no cache locator for the file (e.g. a notebook): compile in memory
        import numba

        return numba.njit(fastmath=False, nogil=True)(fn)


def build_kernels(cls: type[CompiledController]) -> Kernels:
    """Generate, compile and cache the serial call and the batch kernel of ``cls``."""
    step = cls.step
    params = _layout(cls.parameters, _HEAD)
    state = _layout(cls.state)
    outputs = _layout(cls.channels)
    args = [_view("P", o, n, d, True) for _, o, n, d in params]
    args += [_view("S", o, n, d, False) for _, o, n, d in state]
    args += [_view("O", o, n, d, False) for _, o, n, d in outputs]
    body = _SERIAL.format(serial="{serial}", batch="{batch}",
                          args="".join(f", {a}" for a in args))  # fmt: skip
    tag = hashlib.sha256(f"{TEMPLATE_VERSION}\n{body}".encode()).hexdigest()[:10]
    serial, batch = f"_serial_{cls.__name__}_{tag}", f"_batch_{cls.__name__}_{tag}"
    source = body.format(serial=serial, batch=batch)
    py = getattr(step, "py_func", step)
    module = inspect.getmodule(py)
    filename = py.__code__.co_filename
    line = py.__code__.co_firstlineno
    # the generated text is laid at the step's own line in the step's own file: numba names its
    # cache after the file, the function and the line, and invalidates it when the file changes
    code = compile("\n" * max(0, line - 2) + source, filename, "exec")
    g: dict[str, Any] = {"__name__": module.__name__ if module else py.__module__,
                         "_step": step, "_StepIn": StepIn, "np": np}  # fmt: skip
    exec(code, g)
    g[serial] = _compiled(g[serial])
    g[batch] = _compiled(g[batch])
    return Kernels(g[serial], g[batch], source)


class CompiledController(Controller):
    """A controller whose law is one compiled step (module docstring).

    Declare :attr:`parameters` (read from the scenario's ``[controllers.<name>]`` table by the
    default :meth:`read_config`, or taken from your own config by :meth:`parameter_values`),
    :attr:`state` (reset by :meth:`initial_state`), the :attr:`channels` the step writes as its
    outputs, and :attr:`step`. Everything else of :class:`~gufic_bench.controllers.Controller`
    (presets, failure, storage, the audit hooks) works as for any controller.
    """

    #: The step's parameters, in the order of its arguments.
    parameters: ClassVar[tuple[Field, ...]] = ()
    #: The step's state, after the parameters.
    state: ClassVar[tuple[Field, ...]] = ()
    #: The compiled step ``step(x, *parameters, *state, *outputs) -> tau``.
    step: ClassVar[Any] = None
    _kernels: ClassVar[Kernels | None] = None

    def __init_subclass__(cls, **kw: Any) -> None:
        super().__init_subclass__(**kw)
        if cls.step is None:
            return
        cls._kernels = None  # each class builds its own, at first use
        py = getattr(cls.step, "py_func", cls.step)
        got = list(inspect.signature(py).parameters)[1:]
        want = [f.name for f in (*cls.parameters, *cls.state)] + [c.name for c in cls.channels]
        if got != want:
            raise TypeError(
                f"{cls.__name__}.step: its arguments after the step input must be the declared "
                f"parameters, state and channels in order, {want}; it takes {got}"
            )
        names = [f.name for f in (*cls.parameters, *cls.state)]
        if len(set(names)) != len(names):
            raise TypeError(f"{cls.__name__}: parameter and state names must differ: {names}")

    @classmethod
    def kernels(cls) -> Kernels:
        """The class's compiled serial call and batch kernel (built at first use)."""
        if cls.__dict__.get("_kernels") is None:
            if cls.step is None:
                raise NotImplementedError(f"controller '{cls.name}' declares no step")
            cls._kernels = build_kernels(cls)
        return cls._kernels  # type: ignore[return-value]

    # --- configuration -----------------------------------------------------------------------

    @classmethod
    def read_config(cls, r: Reader) -> Mapping[str, Any]:
        """Every declared parameter from the table, with its default (a parameter without a
        default is required): a read-only mapping name -> float or tuple of floats."""
        out: dict[str, Any] = {}
        for f in cls.parameters:
            default = f.default if f.default is not None else REQUIRED
            if not f.dims:
                out[f.name] = r.number(f.name, default, positive=f.positive)
            else:
                if default is not REQUIRED:
                    default = list(np.ravel(default).tolist())
                out[f.name] = r.vector(f.name, f.size, default, positive=f.positive)
        return MappingProxyType(out)

    def parameter_values(self) -> Mapping[str, Any]:
        """Each declared parameter's value for this run (default: the config's entry or
        attribute of that name; override it to derive values from the config or the preset)."""
        c = self.config
        return {f.name: (c[f.name] if isinstance(c, Mapping) else getattr(c, f.name))
                for f in self.parameters}  # fmt: skip

    def initial_state(self, state: RobotState) -> Mapping[str, Any]:
        """Each declared state's value at the start of a run at snapshot ``state`` (default:
        its :attr:`Field.initial`)."""
        return {f.name: f.initial for f in self.state}

    # --- the packed arrays --------------------------------------------------------------------

    def __init__(self, task, config, dt: float, preset: str | None = None) -> None:
        super().__init__(task, config, dt, preset)
        cls = type(self)
        if cls.step is None:
            raise NotImplementedError(f"controller '{cls.name}' declares no step")
        self._serial = cls.kernels().serial
        self.P = self._pack(self.parameter_values(), cls.parameters, _HEAD, "parameter")
        self.P[:6] = self.F_d
        self.P[6] = dt
        self.S = np.zeros(sum(f.size for f in cls.state))
        self.O = np.zeros(sum(math.prod(c.shape) for c in cls.channels))
        views = []
        for (name, o, n, dims), c in zip(_layout(cls.channels), cls.channels, strict=True):
            v = self.O[o : o + n].reshape(dims) if dims else self.O[o : o + 1].reshape(())
            views.append(v)
            setattr(self, c.attr or name, v)
        self._outputs = tuple(views)

    @staticmethod
    def _pack(values: Mapping[str, Any], fields: Sequence[Field], start: int, what: str):
        out = np.zeros(start + sum(f.size for f in fields))
        for name, o, n, dims in _layout(fields, start):
            if name not in values:
                raise KeyError(f"no value for {what} '{name}'")
            v = np.asarray(values[name], dtype=float)
            if v.size == 1 and n > 1:  # one number fills the field
                v = np.full(n, float(v.ravel()[0]))
            if v.size != n:
                raise ValueError(
                    f"{what} '{name}': expected {n} numbers (shape {dims}), got {v.shape}"
                )
            out[o : o + n] = v.ravel()
        return out

    def packed(self, name: str) -> np.ndarray:
        """The view of declared parameter or state ``name`` in the packed arrays (a scalar as an
        array of one element; writing it changes what the next step reads)."""
        cls = type(self)
        for fields, arr, start in ((cls.parameters, self.P, _HEAD), (cls.state, self.S, 0)):
            for n, o, k, dims in _layout(fields, start):
                if n == name:
                    return arr[o : o + k].reshape(dims) if dims else arr[o : o + 1]
        names = [f.name for f in (*cls.parameters, *cls.state)]
        raise KeyError(f"controller '{cls.name}' declares no parameter or state '{name}' ({names})")

    def reset(self, state: RobotState) -> None:
        """The filter, the declared state (:meth:`initial_state`) and the outputs, at rest."""
        super().reset(state)
        init = self.initial_state(state)
        self.S[:] = self._pack(init, type(self).state, 0, "state")
        self.O[:] = 0.0

    # --- the law ------------------------------------------------------------------------------

    def control(self, s: RobotState) -> np.ndarray:
        """One compiled step (module docstring)."""
        d = self.des
        C, J_dot = (s.C, s.J_b_dot) if self.needs_coriolis else zero_coriolis(s.J_b.shape)
        return self._serial(s.t, s.R, s.p, s.J_b, s.qd, s.M, s.bias, C, J_dot, d.R, d.p, d.V,
                            d.dV, self.f_m, self.fdot, self.P, self.S, self.O)  # fmt: skip

    def values(self) -> tuple:
        """The declared channels after the last step: views of the outputs."""
        return self._outputs

    # --- lockstep -----------------------------------------------------------------------------

    @classmethod
    def has_batch_law(cls) -> bool:
        return cls.step is not None

    @classmethod
    def law_kernel(cls) -> Any:
        """The generated batch kernel (:attr:`~gufic_bench.controllers.base.Controller.batch_kernel`'s
        signature): what the lockstep and the fused loops run."""
        return cls.kernels().batch

    def law_arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return self.P, self.S, self.O

    @classmethod
    def batch_values(cls, S: np.ndarray, O: np.ndarray) -> tuple[np.ndarray, ...]:
        n = O.shape[0]
        return tuple(O[:, o : o + k].reshape((n, *dims)) for _, o, k, dims in _layout(cls.channels))
