"""Regression limits: the thresholds file, and judging summary rows against it.

``results/thresholds.toml`` holds, per scenario x controller x backend x contact model, limits
on the metrics registered with a ``limit``: an upper one (``max``) and a lower one (``min``),
a band about an ensemble's mean (gufic_bench/analysis/limits_from_data.py), or one side only
(an error's upper limit, ``limit = "max"``; a margin's lower one, ``limit = "min"``, such as a
tank minimum), with the engine versions the limits were set on. A limit file may cover any
subset of the metrics; one that names a metric nobody registers,
a controller, engine or preset that does not exist, or one run twice is refused, naming the file
and the key. A ``[[run]]`` may name its scenario's file
(``scenario_file``, relative to the thresholds file) for a scenario that is not built in, and
may carry no limits at all (``check --update`` fills them in). A ``[[run]]`` may name a
``robot`` (a registered robot's name, gufic_bench/config/robot.py): the scenario run on that
robot as ``--robot`` runs it (its runs are named ``<scenario>.<robot>``); without the key, or
naming the scenario's own robot, the run is the scenario's own robot's, as before. An unknown
robot is refused like an unknown controller.

The file is rewritten with tomlkit (:func:`write_thresholds`): comments and the order of the
runs already in it are kept, only the limits, the runs added and ``[meta]`` change.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path

import tomlkit
import tomlkit.items

from gufic_bench.base.errors import BenchError, ScenarioError
from gufic_bench.base.notes import note
from gufic_bench.base.schema import Reader, read_toml, words
from gufic_bench.config.contact import ALL, DEFAULT, RENAMED, RENAMED_ENGINE
from gufic_bench.controllers import is_default_preset
from gufic_bench.metrics import all_metrics
from gufic_bench.run.spec import row_run_id, run_id

KEYS = ("scenario", "controller", "backend", "contact_model")


def limited_metrics(kind: str) -> tuple[str, ...]:
    """Metrics with an upper (``"max"``: errors) or a lower (``"min"``: margins) limit."""
    return tuple(m.name for m in all_metrics() if m.limit == kind)


@dataclass(frozen=True)
class Limits:
    """The limits of one run."""

    scenario: str
    controller: str
    backend: str
    contact_model: str
    upper: dict[str, float] = field(default_factory=dict)
    lower: dict[str, float] = field(default_factory=dict)
    #: The controller's preset; None: its default (its first preset).
    preset: str | None = None
    #: The scenario's file as the thresholds file names it (relative to that file), for a
    #: scenario that is not built in; None: the built-in scenario ``scenario``.
    scenario_file: str | None = None
    #: The robot the scenario runs on (a registered robot's name, as ``--robot`` takes it);
    #: None: the scenario's own robot.
    robot: str | None = None

    @property
    def run_scenario(self) -> str:
        """The name the runs of these limits carry: the scenario's, ``<scenario>.<robot>`` on
        another robot than its own (gufic_bench.config.scenario, ``--robot``)."""
        return self.scenario if self.robot is None else f"{self.scenario}.{self.robot}"

    @property
    def run_id(self) -> str:
        """The id of the run these limits hold (gufic_bench.run.spec.run_id), the id every
        member of an ensemble of it shares."""
        return run_id(self.run_scenario, self.controller, self.backend, self.contact_model,
                      self.preset)  # fmt: skip


def row_id(row: Mapping) -> str:
    """The run id of a summary row as :attr:`Limits.run_id` names it: without the member."""
    return row_run_id(row, member=False)


def load_thresholds(path: Path) -> tuple[dict, list[Limits]]:
    """(meta, limits) from a thresholds file; errors name the file and the key."""
    file = str(path)
    if not path.is_file():
        raise ScenarioError(
            file, "<file>", "an existing thresholds file (create one: check --update)"
        )
    top = Reader(file, read_toml(path, "thresholds file"))
    meta = _meta(top.table("meta", {}))
    runs = top.get("run", None)
    if not isinstance(runs, list) or not runs:
        raise top.fail("run", "one or more [[run]] tables", None)
    top.done()
    out = []
    seen: dict[str, int] = {}
    allowed = (*limited_metrics("max"), *limited_metrics("min"))
    for i, raw in enumerate(runs):
        r = Reader(file, raw, f"run[{i}]")
        ident = [r.string(k) for k in KEYS]
        ident[3] = _model_name(r, ident[2], ident[3])
        preset = r.string("preset", "") or None
        scenario_file = r.string("scenario_file", "") or None
        robot = r.string("robot", "") if r.has("robot") else None
        upper = _limits(r.table("max", {}), allowed)
        lower = _limits(r.table("min", {}), allowed)
        r.done()
        _check_names(r, ident[1], ident[2], preset)
        if robot is not None:
            robot = _robot_key(r, path, ident[0], scenario_file, robot)
        if is_default_preset(ident[1], preset):
            preset = None
        lim = Limits(*ident, upper, lower, preset, scenario_file, robot)
        first = seen.get(lim.run_id)
        if first is not None:  # the second would silently win, or a rewrite keep the first
            raise ScenarioError(file, f"run[{i}]", f"one [[run]] per run (run[{first}] is "
                                f"{lim.run_id} already)", lim.run_id)  # fmt: skip
        seen[lim.run_id] = i
        out.append(lim)
    return meta, out


def _check_names(r: Reader, controller: str, backend: str, preset: str | None) -> None:
    """A run's controller and engine are registered and its preset is one of the
    controller's: anything else is a mistake in the file (exit 2), not a breach."""
    from gufic_bench.base.registry import BACKENDS, CONTROLLERS

    if controller not in CONTROLLERS:
        raise r.fail("controller", f"a registered controller ({words(CONTROLLERS.names())})",
                     controller)  # fmt: skip
    if backend not in BACKENDS:
        raise r.fail("backend", f"a registered engine ({words(BACKENDS.names())})", backend)
    if preset is not None:
        presets = CONTROLLERS.load(controller).presets
        if preset not in presets:
            raise r.fail("preset", f"a preset of controller '{controller}' ({words(presets)})",
                         preset)  # fmt: skip


def _robot_key(
    r: Reader, path: Path, scenario: str, scenario_file: str | None, robot: str
) -> str | None:  # fmt: skip
    """A run's ``robot``: a registered robot's name (anything else is a mistake in the file,
    exit 2), None where it is the scenario's own robot (the same run as without the key)."""
    from gufic_bench.base.paths import SCENARIO_DIR
    from gufic_bench.base.schema import SAFE_NAME
    from gufic_bench.config.robot import resolve_robot, robot_folder, robot_names

    names = robot_names()
    if not SAFE_NAME.fullmatch(robot) or robot not in names:
        raise r.fail("robot", f"the name of a registered robot ({words(names)})", robot)
    source = path.parent / scenario_file if scenario_file else SCENARIO_DIR / f"{scenario}.toml"
    try:  # the scenario's own robot; a scenario that cannot be read is refused when it runs
        own = read_toml(source, "scenario file").get("robot")
        own_folder = resolve_robot(str(source), "robot", own, source.parent)
    except (BenchError, OSError, TypeError, AttributeError):
        return robot
    return None if own_folder.resolve() == robot_folder(robot).resolve() else robot


def _meta(r: Reader) -> dict:
    """``[meta]``, a table: the margin, when the limits were written, the versions and plug-in
    distributions they were set on (tables of strings); other keys of one's own stay as they
    are (the file is one's own: gufic_bench rewrites only these)."""
    meta = dict(r.data)
    if r.has("margin"):
        meta["margin"] = r.number("margin", nonneg=True)
    if r.has("created_utc"):
        meta["created_utc"] = r.string("created_utc")
    for key in ("versions", "plugins"):
        t = r.table(key, {})
        for k in list(t.data):
            t.string(k)
        meta[key] = dict(t.data)
    return meta


def _model_name(r: Reader, backend: str, name: str) -> str:
    """A limit names one model; "default" and "all" are selection words, not names (a MuJoCo
    limit written before the rename reads "default" as "stock", with a notice)."""
    if name in RENAMED and backend == RENAMED_ENGINE:
        new = RENAMED[name]
        note(f"{r.file}: key '{r.key('contact_model')}': the MuJoCo model '{name}' is now "
             f"called '{new}'; read as '{new}'")  # fmt: skip
        return new
    if name in (ALL, DEFAULT):
        raise r.fail("contact_model", "a model name, not 'default' or 'all'", name)
    return name


def _limits(r: Reader, allowed: tuple[str, ...]) -> dict[str, float]:
    out = {}
    for k in list(r.data):
        if k not in allowed:
            raise r.fail(k, f"a metric with such a limit ({words(allowed)})", None)
        out[k] = r.number(k)
    return out


@dataclass(frozen=True)
class Verdict:
    run_id: str
    metric: str
    value: float
    limit: float
    kind: str  # "max" | "min" | "status" | "missing"
    ok: bool


def judge(limits: Iterable[Limits], rows: Mapping[str, Mapping | list[Mapping]]) -> list[Verdict]:
    """Every limit against the summary row of its run (``rows`` by run id; a list: the members
    of an ensemble, each judged); a run that failed, or that ``rows`` lacks, is a breach too."""
    out = []
    for lim in limits:
        found = rows.get(lim.run_id)
        if found is None:
            out.append(Verdict(lim.run_id, "run missing", math.nan, math.nan, "missing", False))
            continue
        for row in found if isinstance(found, list) else [found]:
            m = _float(row.get("member"))
            rid = run_id(lim.run_scenario, lim.controller, lim.backend, lim.contact_model,
                         lim.preset, None if math.isnan(m) else int(m))  # fmt: skip
            if row["status"] != "ok":
                out.append(Verdict(rid, f"status ({row.get('reason')})", math.nan, math.nan,
                                   "status", False))  # fmt: skip
            for k, v in lim.upper.items():
                x = _float(row.get(k))
                out.append(Verdict(rid, k, x, v, "max", x <= v))  # NaN fails
            for k, v in lim.lower.items():
                x = _float(row.get(k))
                out.append(Verdict(rid, k, x, v, "min", x >= v))
    return out


def _float(x) -> float:
    try:
        return float(x)
    except (TypeError, ValueError):
        return math.nan


def format_verdicts(verdicts: list[Verdict]) -> str:
    """The verdicts as a table (run, metric, value, limit, result), each column as wide as its
    widest cell, two spaces between columns (gufic_bench.analysis.table.grid)."""
    from gufic_bench.analysis.table import grid

    rows = [["run", "metric", "value", "limit", "result"]]
    for v in verdicts:
        op = "<=" if v.kind == "max" else ">="
        limit = f"{op} {v.limit:.6g}" if v.kind in ("max", "min") else ""
        rows.append([v.run_id, v.metric, f"{v.value:.6g}", limit, "ok" if v.ok else "BREACH"])
    return "\n".join(grid(rows, right=(2, 3)))


def merge(old: list[Limits], new: list[Limits]) -> list[Limits]:
    """``old`` with the runs of ``new`` replaced or added (``new``'s order for added runs)."""
    by_id = {l.run_id: l for l in new}
    out = [by_id.pop(l.run_id, l) for l in old]
    return out + list(by_id.values())


#: The comment a new thresholds file starts with.
HEADER = """\
Regression limits for `python -m gufic_bench check` (gufic_bench/analysis/limits.py, docs/plugins.md).
Upper (max) and lower (min) limits on the metrics, a band about an ensemble's mean (a run
alone: an upper limit on errors, a lower one on margins), per scenario x controller x
backend x contact model (x preset, when not the controller's default; x robot, when not the
scenario's own). Rewrite from fresh runs:
check --thresholds FILE --update; from a result directory: check DIR --thresholds FILE --update
(its runs replace or join the ones here). Comments in this file are kept on rewrite."""


def _inline(d: Mapping, comment: str = "") -> tomlkit.items.InlineTable:
    t = tomlkit.inline_table()
    t.update(dict(d))
    if comment:
        t.comment(comment)
    return t


def _drop_trailing_blank_lines(t: tomlkit.items.Table) -> None:
    """Remove the blank lines at the end of a parsed table's body. tomlkit parses the blank line
    before the next ``[[run]]`` into the end of this table, and the array of tables the file is
    rewritten with puts one before every run but the first again: without this, every rewrite
    added a blank line per run. A comment there (a note above the next run) stays."""
    body = t.value.body
    while body and body[-1][0] is None and isinstance(body[-1][1], tomlkit.items.Whitespace):
        body.pop()


def _run_table(l: Limits, old: tomlkit.items.Table | None) -> tomlkit.items.Table:
    """``l`` as a ``[[run]]`` table: ``old`` updated in place (its comments and key order
    kept), or a new one."""
    t = old if old is not None else tomlkit.table()
    if old is not None:
        _drop_trailing_blank_lines(t)
    for k in KEYS:
        t[k] = getattr(l, k)
    for key, value in (("preset", l.preset), ("scenario_file", l.scenario_file),
                       ("robot", l.robot)):  # fmt: skip
        if value is not None:
            t[key] = value
        elif key in t and key in ("preset", "robot"):
            del t[key]
    for key, limits in (("max", l.upper), ("min", l.lower)):
        was = t.get(key)
        note = was.trivia.comment.lstrip("#").strip() if was is not None else ""
        if limits or key == "max":
            t[key] = _inline(limits, note)
        elif key in t:
            del t[key]
    return t


def write_thresholds(
    path: Path,
    limits: list[Limits],
    margin: float,
    versions: dict[str, str],
    plugins: Mapping[str, str] | None = None,
) -> None:
    """The thresholds file ``path`` with exactly the runs ``limits``, in that order: an existing
    file is rewritten in place with tomlkit, so its comments (the header, a note above or beside
    a run) stay; ``[meta]`` gets the margin, the time and the versions the limits were set on
    (``plugins``: third-party plug-in distribution -> version). Written atomically."""
    if not limits:  # load_thresholds refuses a file without a [[run]]: never write one
        raise BenchError(f"{path}: no run to write limits for; the file is left as it was")
    doc = tomlkit.parse(path.read_text(encoding="utf-8")) if path.is_file() else None
    if doc is None:
        doc = tomlkit.document()
        for line in HEADER.splitlines():
            doc.add(tomlkit.comment(line))
        doc.add(tomlkit.nl())
    meta = doc.get("meta")
    if not isinstance(meta, tomlkit.items.Table):
        meta = tomlkit.table()
        doc["meta"] = meta
    meta["margin"] = margin
    meta["created_utc"] = datetime.now(UTC).isoformat(timespec="seconds")
    meta["versions"] = _inline(versions)
    if plugins:
        meta["plugins"] = _inline(plugins)
    elif "plugins" in meta:
        del meta["plugins"]
    old = {}
    existing = doc.get("run")
    for t in existing if isinstance(existing, tomlkit.items.AoT) else []:
        try:
            key = Limits(*(str(t[k]) for k in KEYS), preset=t.get("preset"),
                         robot=t.get("robot")).run_id  # fmt: skip
        except KeyError:
            continue
        old.setdefault(key, t)
    runs = tomlkit.aot()
    for l in limits:
        runs.append(_run_table(l, old.get(l.run_id)))
    if "run" in doc:
        del doc["run"]
    doc["run"] = runs
    text = tomlkit.dumps(doc)
    from gufic_bench.base.atomic import atomic_write

    atomic_write(path, lambda p: p.write_text(text if text.endswith("\n") else text + "\n",
                                              encoding="utf-8"))  # fmt: skip
