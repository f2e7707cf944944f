"""Scenario files (TOML) -> validated, frozen configuration objects.

A scenario is data: the surface, the desired trajectory, the start offset, timing, the desired
wrench, the gains and tanks of each controller, the F/T filter, and contact parameters per
engine. Anything wrong is refused before a run starts, with a :class:`ScenarioError` naming the
file, the key and what was expected. See ``scenarios/plane_circle.toml`` for a commented example.
"""

from __future__ import annotations

import copyreg
import math
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType
from typing import Any

import numpy as np

from gufic_bench.errors import ScenarioError
from gufic_bench.trajectories import (
    CircleTrajectory,
    LineTrajectory,
    SphereArcTrajectory,
    Trajectory,
)


def _frozen_mapping(data: dict) -> MappingProxyType:
    """Rebuild a read-only mapping (the pickle reducer below refers to this function)."""
    return MappingProxyType(data)


# Scenarios hold read-only mappings (MappingProxyType), which pickle cannot handle by default;
# runs cross process boundaries (--jobs), so teach pickle (and copy.deepcopy) to rebuild them.
copyreg.pickle(MappingProxyType, lambda m: (_frozen_mapping, (dict(m),)))

REPO_ROOT = Path(__file__).resolve().parents[1]
SCENARIO_DIR = REPO_ROOT / "scenarios"
ROBOT_DIR = REPO_ROOT / "robots"

#: The paper suite: ``python -m gufic_bench`` with no --scenario runs these.
PAPER_SUITE = ("plane_circle", "sphere_line")


@dataclass(frozen=True)
class Surface:
    """The contact surface. ``box``: centre and half sizes; ``sphere``: centre and radius."""

    kind: str
    center: tuple[float, float, float]
    half_size: tuple[float, float, float] | None = None
    radius: float | None = None
    #: Rotation of a box about the world z axis (degrees); spheres need none.
    yaw_deg: float = 0.0


@dataclass(frozen=True)
class Start:
    """Start pose relative to the desired one: p(0) = p_d(0) + R_d(0)·offset,
    R(0) = R_d(0)·R_z(a)·R_y(b)·R_x(c) with (a, b, c) = rotation_zyx_deg. ``q_guess`` seeds the IK."""

    offset: tuple[float, float, float]
    rotation_zyx_deg: tuple[float, float, float]
    q_guess: tuple[float, ...]
    #: Optional random perturbation of that pose (for predictability studies): a position
    #: offset of uniform random direction and length in [0, perturb_position_m] (world frame)
    #: and a rotation about a uniform random axis by an angle in [0, perturb_rotation_deg],
    #: drawn from ``seed``.
    perturb_position_m: float = 0.0
    perturb_rotation_deg: float = 0.0
    seed: int = 0


@dataclass(frozen=True)
class SensorNoise:
    """White Gaussian noise added to the raw F/T reading before the filter, per component and
    per step (N for forces, N·m for moments), drawn from ``seed``. Zero: no noise."""

    force_std_n: float = 0.0
    torque_std_nm: float = 0.0
    seed: int = 0


@dataclass(frozen=True)
class TankSpec:
    """Energy tank (paper eq. 8-9, 11-12): initial energy, lower bound, smoothing margin δ, upper bound (J)."""

    initial: float
    lower: float
    margin: float
    upper: float


@dataclass(frozen=True)
class GICGains:
    """GIC gains (paper eq. 2-4): K_p, K_R (diagonals), K_d (6-diagonal)."""

    K_p: tuple[float, float, float]
    K_R: tuple[float, float, float]
    K_d: tuple[float, ...]


@dataclass(frozen=True)
class GUFICGains:
    """GUFIC gains: impedance part, velocity-field gain ζ, force PID and the two tanks."""

    K_p: tuple[float, float, float]
    K_R: tuple[float, float, float]
    K_d: tuple[float, ...]
    zeta: float
    force_kp: float
    force_kd: float
    force_ki: float
    force_tank: TankSpec
    impedance_tank: TankSpec
    #: Overrides of controller options (``[controllers.gufic.options]``), validated by the controller.
    options: Mapping[str, Any] = field(default_factory=lambda: MappingProxyType({}))


@dataclass(frozen=True)
class ContactModels:
    """One engine's contact models: ``default`` names one of ``models`` (name -> parameters)."""

    default: str
    models: Mapping[str, Mapping[str, Any]]


@dataclass(frozen=True)
class Scenario:
    """A validated scenario. ``file`` is where it came from (for error messages and records)."""

    name: str
    file: str
    description: str
    duration: float
    dt: float
    gravity: tuple[float, float, float]
    robot: str
    surface: Surface
    trajectory: Trajectory
    start: Start
    sensor: SensorNoise
    desired_wrench: tuple[float, ...]
    filter_natural_frequency: float
    gic: GICGains
    gufic: GUFICGains
    contact: Mapping[str, ContactModels]
    raw: Mapping[str, Any] = field(repr=False, compare=False, default_factory=dict)

    @property
    def steps(self) -> int:
        """Number of control steps of the run."""
        return round(self.duration / self.dt)

    @property
    def robot_dir(self) -> Path:
        return ROBOT_DIR / self.robot

    def contact_params(self, engine: str, model: str | None) -> tuple[str, Mapping[str, Any]]:
        """(model name, parameters) for ``engine``; ``None`` picks the scenario's default."""
        if engine not in self.contact:
            raise ScenarioError(
                self.file, f"contact.{engine}", f"a [contact.{engine}] table for backend '{engine}'"
            )
        spec = self.contact[engine]
        name = model or spec.default
        if name not in spec.models:
            raise ScenarioError(
                self.file,
                f"contact.{engine}.models",
                f"a contact model named '{name}' (defined: {', '.join(sorted(spec.models))})",
            )
        return name, spec.models[name]


# --------------------------------------------------------------------------------------
# Validation helpers: a reader over one table that knows its file and key path.
# --------------------------------------------------------------------------------------


class _Table:
    def __init__(self, file: str, data: Any, path: str) -> None:
        if not isinstance(data, dict):
            raise ScenarioError(file, path or "<top level>", "a table", type(data).__name__)
        self.file, self.data, self.path, self.used = file, data, path, set()

    def key(self, k: str) -> str:
        return f"{self.path}.{k}" if self.path else k

    def _get(self, k: str, default: Any) -> Any:
        self.used.add(k)
        if k not in self.data:
            if default is _REQUIRED:
                raise ScenarioError(self.file, self.key(k), "this key (it is required)")
            return default
        return self.data[k]

    def has(self, k: str) -> bool:
        return k in self.data

    def table(self, k: str, default: Any = None) -> _Table:
        v = self._get(k, _REQUIRED if default is None else default)
        return _Table(self.file, v, self.key(k))

    def string(self, k: str, default: Any = None, choices: tuple[str, ...] | None = None) -> str:
        v = self._get(k, _REQUIRED if default is None else default)
        if not isinstance(v, str):
            raise ScenarioError(self.file, self.key(k), "a string", v)
        if choices is not None and v not in choices:
            raise ScenarioError(self.file, self.key(k), f"one of {', '.join(choices)}", v)
        return v

    def number(
        self,
        k: str,
        default: Any = None,
        *,
        positive: bool = False,
        nonneg: bool = False,
        lo: float | None = None,
        hi: float | None = None,
    ) -> float:
        v = self._get(k, _REQUIRED if default is None else default)
        return _check_number(self.file, self.key(k), v, positive, nonneg, lo, hi)

    def integer(self, k: str, default: Any = None, *, positive: bool = False) -> int:
        v = self._get(k, _REQUIRED if default is None else default)
        if isinstance(v, bool) or not isinstance(v, int) or (positive and v <= 0):
            raise ScenarioError(
                self.file, self.key(k), "a positive integer" if positive else "an integer", v
            )
        return v

    def boolean(self, k: str, default: Any = None) -> bool:
        v = self._get(k, _REQUIRED if default is None else default)
        if not isinstance(v, bool):
            raise ScenarioError(self.file, self.key(k), "true or false", v)
        return v

    def vector(
        self, k: str, n: int, default: Any = None, *, positive: bool = False
    ) -> tuple[float, ...]:
        v = self._get(k, _REQUIRED if default is None else default)
        what = f"a list of {n} {'positive ' if positive else ''}numbers"
        if not isinstance(v, list) or len(v) != n:
            raise ScenarioError(self.file, self.key(k), what, v)
        return tuple(
            _check_number(self.file, f"{self.key(k)}[{i}]", x, positive, False, None, None)
            for i, x in enumerate(v)
        )

    def matrix3(self, k: str) -> np.ndarray:
        v = self._get(k, _REQUIRED)
        what = "a 3x3 rotation matrix as a list of 3 rows of 3 numbers"
        if not (isinstance(v, list) and len(v) == 3 and all(isinstance(r, list) for r in v)):
            raise ScenarioError(self.file, self.key(k), what, v)
        rows = [self._row(k, i, r) for i, r in enumerate(v)]
        R = np.array(rows, dtype=float)
        if np.abs(R.T @ R - np.eye(3)).max() > 1e-9 or np.linalg.det(R) < 0:
            raise ScenarioError(
                self.file, self.key(k), "a rotation matrix (RᵀR = I, det R = +1)", v
            )
        return R

    def _row(self, k: str, i: int, r: list) -> list[float]:
        if len(r) != 3:
            raise ScenarioError(self.file, f"{self.key(k)}[{i}]", "a row of 3 numbers", r)
        return [_check_number(self.file, f"{self.key(k)}[{i}]", x) for x in r]

    def raw(self, k: str) -> Any:
        return self._get(k, _REQUIRED)

    def done(self) -> None:
        """Refuse keys this table does not know."""
        extra = sorted(set(self.data) - self.used)
        if extra:
            known = ", ".join(sorted(self.used))
            raise ScenarioError(self.file, self.key(extra[0]), f"a known key (known here: {known})")


_REQUIRED = object()


def _check_number(
    file: str,
    key: str,
    v: Any,
    positive: bool = False,
    nonneg: bool = False,
    lo: float | None = None,
    hi: float | None = None,
) -> float:
    if isinstance(v, bool) or not isinstance(v, int | float):
        raise ScenarioError(file, key, "a number", v)
    x = float(v)
    if not math.isfinite(x):
        raise ScenarioError(file, key, "a finite number", v)
    if positive and x <= 0:
        raise ScenarioError(file, key, "a positive number", v)
    if nonneg and x < 0:
        raise ScenarioError(file, key, "a non-negative number", v)
    if lo is not None and x < lo:
        raise ScenarioError(file, key, f"a number >= {lo}", v)
    if hi is not None and x > hi:
        raise ScenarioError(file, key, f"a number <= {hi}", v)
    return x


# --------------------------------------------------------------------------------------
# Sections
# --------------------------------------------------------------------------------------


def _surface(t: _Table) -> Surface:
    kind = t.string("kind", choices=("box", "sphere"))
    center = t.vector("center", 3)
    if kind == "box":
        s = Surface(
            kind,
            center,  # type: ignore[arg-type]
            half_size=t.vector("half_size", 3, positive=True),  # type: ignore[arg-type]
            yaw_deg=t.number("yaw_deg", 0.0, lo=-360.0, hi=360.0),
        )
    else:
        s = Surface(kind, center, radius=t.number("radius", positive=True))  # type: ignore[arg-type]
    t.done()
    return s


def _trajectory(t: _Table) -> Trajectory:
    kind = t.string("kind", choices=("circle", "sphere_arc", "line"))
    R0 = t.matrix3("R0")
    traj: Trajectory
    if kind == "circle":
        traj = CircleTrajectory(
            center=np.array(t.vector("center", 3)),
            radius=t.number("radius", positive=True),
            omega=t.number("omega"),
            R0=R0,
        )
    elif kind == "sphere_arc":
        traj = SphereArcTrajectory(
            center=np.array(t.vector("center", 3)),
            radius=t.number("radius", positive=True),
            theta0=math.radians(t.number("theta0_deg")),
            theta_rate=math.radians(t.number("theta_rate_deg_per_s")),
            R0=R0,
        )
    else:
        traj = LineTrajectory(
            p0=np.array(t.vector("p0", 3)), velocity=np.array(t.vector("velocity", 3)), R0=R0
        )
    t.done()
    return traj


def _start(t: _Table, njoints: int = 6) -> Start:
    s = Start(
        offset=t.vector("offset", 3),  # type: ignore[arg-type]
        rotation_zyx_deg=t.vector("rotation_zyx_deg", 3),  # type: ignore[arg-type]
        q_guess=t.vector("q_guess", njoints),
        perturb_position_m=t.number("perturb_position_m", 0.0, nonneg=True, hi=0.1),
        perturb_rotation_deg=t.number("perturb_rotation_deg", 0.0, nonneg=True, hi=30.0),
        seed=t.integer("seed", 0),
    )
    if max(abs(x) for x in s.rotation_zyx_deg) > 180:
        raise ScenarioError(t.file, t.key("rotation_zyx_deg"), "angles within ±180 degrees")
    t.done()
    return s


def _sensor(t: _Table) -> SensorNoise:
    n = SensorNoise(
        force_std_n=t.number("force_noise_std_n", 0.0, nonneg=True),
        torque_std_nm=t.number("torque_noise_std_nm", 0.0, nonneg=True),
        seed=t.integer("seed", 0),
    )
    t.done()
    return n


def _tank(t: _Table) -> TankSpec:
    spec = TankSpec(
        initial=t.number("initial", positive=True),
        lower=t.number("lower", positive=True),
        margin=t.number("margin", positive=True),
        upper=t.number("upper", positive=True),
    )
    if not spec.lower + spec.margin <= spec.upper:
        raise ScenarioError(t.file, t.key("upper"), "upper >= lower + margin", spec.upper)
    if not spec.lower < spec.initial <= spec.upper:
        raise ScenarioError(t.file, t.key("initial"), "lower < initial <= upper", spec.initial)
    t.done()
    return spec


def _gic(t: _Table) -> GICGains:
    g = GICGains(
        K_p=t.vector("K_p", 3, positive=True),  # type: ignore[arg-type]
        K_R=t.vector("K_R", 3, positive=True),  # type: ignore[arg-type]
        K_d=t.vector("K_d", 6, positive=True),
    )
    t.done()
    return g


def _gufic(t: _Table) -> GUFICGains:
    g = GUFICGains(
        K_p=t.vector("K_p", 3, positive=True),  # type: ignore[arg-type]
        K_R=t.vector("K_R", 3, positive=True),  # type: ignore[arg-type]
        K_d=t.vector("K_d", 6, positive=True),
        zeta=t.number("zeta", nonneg=True),
        force_kp=t.number("force_kp", nonneg=True),
        force_kd=t.number("force_kd", nonneg=True),
        force_ki=t.number("force_ki", nonneg=True),
        force_tank=_tank(t.table("force_tank")),
        impedance_tank=_tank(t.table("impedance_tank")),
        options=MappingProxyType(dict(t.table("options", default={}).data)),
    )
    t.done()
    return g


def _contact(t: _Table) -> dict[str, ContactModels]:
    out: dict[str, ContactModels] = {}
    for engine in list(t.data):
        e = t.table(engine)
        models_t = e.table("models")
        models = {}
        for name in list(models_t.data):
            models[name] = MappingProxyType(dict(models_t.table(name).data))
        if not models:
            raise ScenarioError(t.file, models_t.path, "at least one contact model")
        default = e.string("default", choices=tuple(models))
        e.done()
        out[engine] = ContactModels(default=default, models=MappingProxyType(models))
    return out


def parse_scenario(data: dict[str, Any], file: str) -> Scenario:
    """Validate a parsed TOML document; raise :class:`ScenarioError` on the first problem."""
    top = _Table(file, data, "")
    name = top.string("name")
    robot = top.string("robot")
    if not (ROBOT_DIR / robot / "robot.toml").is_file():
        known = sorted(p.name for p in ROBOT_DIR.iterdir() if (p / "robot.toml").is_file())
        raise ScenarioError(
            file, "robot", f"a robot under robots/ (known: {', '.join(known)})", robot
        )
    dt = top.number("dt", positive=True, hi=0.1)
    duration = top.number("duration", positive=True)
    if duration < dt:
        raise ScenarioError(file, "duration", f"at least one step (>= dt = {dt})", duration)
    wrench = top.table("desired_wrench")
    fd = wrench.vector("value", 6)
    wrench.done()
    filt = top.table("filter")
    wn = filt.number("natural_frequency", positive=True)
    filt.done()
    if wn * dt > 1.0:
        raise ScenarioError(
            file, "filter.natural_frequency", f"ω_n·dt <= 1 (ω_n <= {1 / dt:g} rad/s)", wn
        )
    ctrl = top.table("controllers")
    sc = Scenario(
        name=name,
        file=file,
        description=top.string("description", default=""),
        duration=duration,
        dt=dt,
        gravity=top.vector("gravity", 3),  # type: ignore[arg-type]
        robot=robot,
        surface=_surface(top.table("surface")),
        trajectory=_trajectory(top.table("trajectory")),
        start=_start(top.table("start")),
        sensor=_sensor(top.table("sensor", default={})),
        desired_wrench=fd,
        filter_natural_frequency=wn,
        gic=_gic(ctrl.table("gic")),
        gufic=_gufic(ctrl.table("gufic")),
        contact=MappingProxyType(_contact(top.table("contact"))),
        raw=MappingProxyType(data),
    )
    ctrl.done()
    top.done()
    return sc


def resolve_scenario_path(name_or_path: str) -> Path:
    """A scenario name (file under scenarios/) or a path to a TOML file."""
    p = Path(name_or_path)
    if p.suffix == ".toml" or p.exists() or "/" in name_or_path:
        return p
    return SCENARIO_DIR / f"{name_or_path}.toml"


def load_scenario(name_or_path: str | Path) -> Scenario:
    """Load and validate one scenario file."""
    path = resolve_scenario_path(str(name_or_path))
    if not path.is_file():
        known = ", ".join(sorted(p.stem for p in SCENARIO_DIR.glob("*.toml")))
        raise ScenarioError(
            str(path), "<file>", f"an existing scenario file (known names: {known})"
        )
    try:
        with path.open("rb") as f:
            data = tomllib.load(f)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(str(path), "<syntax>", f"valid TOML ({exc})") from exc
    except UnicodeDecodeError as exc:
        raise ScenarioError(str(path), "<encoding>", "a UTF-8 text file") from exc
    return parse_scenario(data, str(path))
