"""``python -m gufic_bench check [DIR] [--thresholds PATH] [--update [--margin M]]
[--controller NAMES] [--scenario NAMES] [--contact-model NAMES]``.

``check`` runs exactly what the thresholds file covers (gufic_bench/analysis/limits.py), prints every
metric beside its limit and exits 1 naming each breach (a failed run is a breach too).
``check DIR`` judges an existing result directory (its summary.csv) without running anything:
the limits of the runs DIR holds (a partial directory's too, with a notice). ``--update`` rewrites limits instead of judging them, from
fresh runs (``check --update``) or from DIR's rows (``check DIR --update``, which replaces or
adds those runs' limits and keeps the others): upper = value·(1 + margin), lower =
value·(1 − margin). A thresholds file that does not exist yet is created by ``--update``: with
DIR, for the runs DIR holds; without, for the runs of ``--scenario`` (default: the paper suite)
on every engine. ``--controller``, ``--scenario`` and ``--contact-model`` (names, or
``default``: each engine's default model of the scenario) keep only those runs, in every mode.
A run of a scenario on another robot than its own (a ``[[run]]``'s ``robot``) is rerun on that
robot; in DIR it is matched to limits naming that robot only (by id and by its scenario's
document), a run of DIR without limits is named "not covered", and ``DIR --update`` writes the
``robot`` of such runs. The
package's own limits file is rewritten only from a checkout of the repository; an installed
package names the file to write (``--thresholds MINE.toml``).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path

from gufic_bench.analysis.limits import (
    Limits,
    format_verdicts,
    judge,
    limited_metrics,
    load_thresholds,
    merge,
    row_id,
    write_thresholds,
)
from gufic_bench.analysis.limits_from_data import new_limits
from gufic_bench.base.errors import BenchError, EntryUnavailable, ScenarioError
from gufic_bench.base.paths import REPO_ROOT, SCENARIO_DIR, THRESHOLDS
from gufic_bench.base.registry import BACKENDS, one_line
from gufic_bench.base.streams import out as out_
from gufic_bench.base.streams import say
from gufic_bench.config.scenario import PAPER_SUITE, load_scenario
from gufic_bench.maths import jit
from gufic_bench.orchestration.suite import Progress, default_jobs, run_all
from gufic_bench.run.spec import RunSpec, row_run_id
from gufic_bench.seam.backend import installed_backends, load_backend
from gufic_bench.store.outdir import out_option
from gufic_bench.store.results import package_versions

DEFAULT_PATH = THRESHOLDS


def specs_for(path: Path, limits: list[Limits]) -> list[RunSpec]:
    """The runs a thresholds file covers (a run's preset, or the controller's default; its
    robot, or the scenario's own); a ``scenario_file`` is read relative to the thresholds
    file."""
    scenarios: dict = {}
    for i, l in enumerate(limits):
        where = l.scenario_file or l.scenario
        source = path.parent / l.scenario_file if l.scenario_file else l.scenario
        if where in scenarios and (where, l.robot) not in scenarios:
            scenarios[where, l.robot] = load_scenario(source, robot=l.robot)
        if where not in scenarios:
            key = f"run[{i}].scenario_file" if l.scenario_file else f"run[{i}].scenario"
            source = path.parent / l.scenario_file if l.scenario_file else l.scenario
            try:
                sc = scenarios[where] = load_scenario(source)
            except ScenarioError as exc:
                if exc.key != "<file>":
                    raise
                raise ScenarioError(str(path), key, f"a scenario ({exc.expected})", where) from exc
            if sc.name != l.scenario:
                raise ScenarioError(str(path), key, f"the file of scenario '{l.scenario}' "
                                    f"(it holds '{sc.name}')", where)  # fmt: skip
            scenarios[where, None] = sc
            if l.robot is not None:
                scenarios[where, l.robot] = load_scenario(source, robot=l.robot)
    return [
        RunSpec(scenarios[l.scenario_file or l.scenario, l.robot], l.controller, l.backend,
                l.contact_model, l.preset)
        for l in limits
    ]  # fmt: skip


def installed_only(limits: list[Limits]) -> list[Limits]:
    """The limits whose engine's package is installed; each engine that is not is named in a
    notice with what installs it and every cell of it left unjudged (``check`` from a wheel
    without the drake extra judges MuJoCo and PyBullet, and says which Drake cells it skipped)."""
    missing: dict[str, str] = {}
    for b in sorted({l.backend for l in limits}):
        try:
            load_backend(b)
        except EntryUnavailable as exc:
            missing[b] = BACKENDS.install_hint(b) or one_line(exc)
    for b, hint in missing.items():
        cells = [l.run_id for l in limits if l.backend == b]
        say(f"note: check: {_runs(len(cells))} on {b} not judged, its package is not installed "
            f"({hint}): {', '.join(cells)}")  # fmt: skip
    return [l for l in limits if l.backend not in missing]


def default_specs(scenarios: list[str] | None = None) -> list[RunSpec]:
    """With no thresholds file yet: the scenarios named (default: the paper suite), every
    controller each configures, every registered backend and every contact model the scenario
    has for it."""
    specs = []
    for name in scenarios or PAPER_SUITE:
        sc = load_scenario(name)
        for backend in installed_backends("check"):
            if backend not in sc.scene.contact:
                continue
            for model in sc.scene.contact[backend].models:
                specs += [RunSpec(sc, c, backend, model) for c in sc.controllers]
    return specs


def _names(text: str | None) -> list[str] | None:
    return None if text is None else [x.strip() for x in text.split(",") if x.strip()]


def _scenario_names(wanted: list[str] | None) -> set[str] | None:
    """The scenario names a --scenario list means (a path is a scenario file: its name)."""
    if wanted is None:
        return None
    out = set()
    for w in wanted:
        p = Path(w)
        out.add(load_scenario(w).name if p.suffix == ".toml" or "/" in w else w)
    return out


def _is_built_in(f: Path, scenario_dir: Path) -> bool:
    """Whether a run's recorded scenario file is a built-in scenario: the package's own file,
    or (results written from another checkout of this package) a file of the same name whose
    text is the built-in's."""
    own = scenario_dir / f.name
    if f.resolve().parent == scenario_dir.resolve():
        return True
    try:
        return own.is_file() and f.read_bytes() == own.read_bytes()
    except OSError:
        return False


def _scenario_files(result_dir: Path, thresholds: Path) -> dict[str, str]:
    """Scenario name -> its file relative to the thresholds file's folder, for the runs of a
    result directory whose scenario is not built in (from its manifest)."""
    from gufic_bench.base.paths import SCENARIO_DIR

    try:
        runs = json.loads((result_dir / "manifest.json").read_text()).get("runs", [])
    except (OSError, ValueError):
        return {}
    out = {}
    gone: set[str] = set()
    for r in runs:
        f = r.get("scenario_file") if isinstance(r, dict) else None
        if not f or _is_built_in(Path(f), SCENARIO_DIR):
            continue
        if not Path(f).exists() and (SCENARIO_DIR / Path(f).name).is_file():
            # written in another checkout (a clean clone) since removed: the built-in of that
            # name; `check DIR` still meets each run with its limits by the scenario's content
            if f not in gone:
                gone.add(f)
                say(f"note: {f}, the scenario file runs of {result_dir} recorded, is not on "
                    f"this machine; its runs get the limits of the built-in {Path(f).stem}")  # fmt: skip
            continue
        try:
            rel = os.path.relpath(Path(f).resolve(), thresholds.resolve().parent)
        except ValueError:  # another drive
            rel = str(Path(f).resolve())
        out[str(r.get("scenario"))] = Path(rel).as_posix()
    return out


def _plugin_versions(result_dir: Path | None, specs: list[RunSpec]) -> dict[str, str]:
    """Third-party plug-in distribution -> version, of a result directory's manifest or of
    the runs about to run (gufic_bench.store.provenance)."""
    if result_dir is not None:
        try:
            plugins = json.loads((result_dir / "manifest.json").read_text()).get("plugins", [])
        except (OSError, ValueError):
            plugins = []
    else:
        from gufic_bench.store.provenance import entries_used, plugins_used

        plugins = plugins_used(e for sp in specs for e in entries_used(
            dict(sp.scenario.raw), sp.controller, sp.backend))  # fmt: skip
    return {str(p.get("name")): str(p.get("version")) for p in plugins if isinstance(p, dict)}


def _fresh_rows(
    specs: list[RunSpec], jobs: int, quiet: bool, out: Path | None = None,
    argv: list[str] | None = None,
) -> tuple[list[dict], dict[str, str]]:  # fmt: skip
    """The summary rows of ``specs`` run now, and the engines' versions; with ``out``, the runs
    are also written there as a result directory, as the main command's ``--out`` writes one
    (all or nothing: an interrupted ``check --out`` leaves no directory)."""
    for sp in specs:
        load_backend(sp.backend).check_scene(sp.scenario.scene, sp.contact_model)
    progress = Progress(len(specs), enabled=not quiet)
    jit.show_progress(not quiet)  # numba's compile lines too (maths/jit.py)
    if out is None:
        results = run_all(specs, jobs, progress)
    else:
        results = _run_into(out, specs, jobs, progress, argv or [])
    versions: dict[str, str] = {}
    for b in sorted({sp.backend for sp in specs}):
        versions |= load_backend(b).versions()
    return [r.summary_row() for r in results], versions


def _run_into(out: Path, specs: list[RunSpec], jobs: int, progress, argv: list[str]) -> list:
    """Run ``specs`` writing their time series, summary.csv and manifest.json into the new
    result directory ``out`` (committed only when every run is done)."""
    from gufic_bench.orchestration.record import write_directory
    from gufic_bench.store.outdir import ResultDir
    from gufic_bench.store.results import run_record

    rd = ResultDir.open(out, force=False)
    records: dict[str, dict] = {}

    def keep(_: int, r) -> None:
        ts = f"timeseries/{r.spec.run_id}.parquet" if r.timeseries else None
        records[r.spec.run_id] = run_record(r, ts)

    try:
        results = run_all(specs, jobs, progress, rd.timeseries, keep)
        write_directory(rd, specs, records, ["check", *argv], [])
        rd.commit()
    except BaseException:
        rd.discard()
        raise
    return results


def _directory_rows(result_dir: Path) -> tuple[list[dict], dict[str, str]]:
    """The summary rows and recorded versions of an existing result directory, verified
    against its manifest (gufic_bench/store/verify.py): a summary.csv cut short, edited or garbled,
    or a directory an interruption left partial, is refused (exit 2) instead of judged. Each
    row carries its run's manifest entry as ``_run`` (what its scenario was)."""
    from gufic_bench.store.verify import result_directory

    df, manifest = result_directory(result_dir, partial=True)
    rows = df.to_dict("records")
    for row, run in zip(rows, manifest["runs"], strict=True):
        row["_run"] = run if isinstance(run, dict) else {}
        row["_scenario"], row["_robot"] = _scenario_and_robot(row)
    versions = manifest.get("versions")
    return rows, versions if isinstance(versions, dict) else {}


def _read_path(result_dir: Path) -> list[dict]:
    """The rows of a floating-point path's directory (``--fp-path``), verified as ``check DIR``
    verifies a directory, before anything runs: each cell run once from its own start (no
    member), else refused in one line."""
    path_rows, _ = _directory_rows(result_dir)
    for r in path_rows:
        if row_run_id(r) != row_id(r):  # a member's id names it
            raise BenchError(f"--fp-path {result_dir}: {row_run_id(r)} is an ensemble's member; "
                             "expected each cell run once from its own start (check --out DIR)")  # fmt: skip
    return path_rows


def _path_rows(result_dir: Path, path_rows: list[dict], rows: list[dict]) -> dict[str, dict]:
    """Run id -> the row of a floating-point path (:func:`_read_path`) of each cell in ``rows``.
    A run of it whose scenario is not the one the limits are written from is refused, naming
    the run; a path that ran none of the cells is refused too."""
    from gufic_bench.controllers.base import plain
    from gufic_bench.run.identity import sha

    docs = {row_id(r): (r.get("_run") or {}).get("scenario_config") for r in rows}
    out: dict[str, dict] = {}
    for r in path_rows:
        rid = row_id(r)
        if rid not in docs:
            continue
        mine, theirs = docs[rid], (r.get("_run") or {}).get("scenario_config")
        if isinstance(mine, dict) and isinstance(theirs, dict) and sha(plain(mine)) != sha(plain(theirs)):
            raise BenchError(f"--fp-path {result_dir}: {rid} is not the scenario the limits are "
                             f"written from ({_first_difference(theirs, mine)})")  # fmt: skip
        if r["status"] != "ok":
            raise BenchError(f"--fp-path {result_dir}: {rid} {r['status']} ({r.get('reason')}) "
                             "on that path, ok in the ensemble: a limit cannot hold it")  # fmt: skip
        out[rid] = r
    if not out:
        raise BenchError(f"--fp-path {result_dir}: none of its runs is a cell of the limits "
                         "being written")  # fmt: skip
    return out


def _scenario_and_robot(row: dict) -> tuple[str, str | None]:
    """A result directory's run as a thresholds file names it: (scenario, robot), the robot
    None where the run is of its scenario's own robot. A run of a scenario put on another
    registered robot (``--robot``, named ``<scenario>.<robot>``) is (scenario, robot); the
    scenario's own robot is read from the file the run recorded (else the built-in's)."""
    from gufic_bench.commands.attribute import robot_name
    from gufic_bench.config.robot import resolve_robot, robot_folder, robot_names

    name, run = str(row["scenario"]), row.get("_run") or {}
    robot = robot_name(run)
    if not name.endswith(f".{robot}") or robot not in robot_names():
        return name, None
    base = name[: -len(robot) - 1]
    recorded = run.get("scenario_file")
    for source in ([Path(recorded)] if recorded else []) + [SCENARIO_DIR / f"{base}.toml"]:
        try:
            from gufic_bench.base.schema import read_toml

            own = read_toml(source, "scenario file").get("robot")
            folder = resolve_robot(str(source), "robot", own, source.parent)
        except (BenchError, OSError, TypeError, AttributeError):
            continue
        if folder.resolve() == robot_folder(robot).resolve():
            return name, None  # a scenario whose own robot is this one, named so
        return base, robot
    return base, robot


def _source(thresholds: Path, lim: Limits) -> str:
    """The scenario file (or built-in name) of a thresholds run."""
    return str(thresholds.parent / lim.scenario_file) if lim.scenario_file else lim.scenario


def _row_source(row: dict) -> str:
    """The scenario file a result directory's run recorded, else its built-in scenario."""
    recorded = (row.get("_run") or {}).get("scenario_file")
    return str(recorded) if recorded and Path(recorded).is_file() else str(row["_scenario"])


def _first_difference(a, b, path: str = "") -> str | None:
    """The first key path at which two documents differ, with both values, or None."""
    if isinstance(a, dict) and isinstance(b, dict):
        for k in sorted(set(a) | set(b), key=str):
            where = f"{path}.{k}" if path else str(k)
            if k not in a or k not in b:
                return f"key '{where}' only in {'the run' if k in a else 'the limits'}' scenario"
            got = _first_difference(a[k], b[k], where)
            if got:
                return got
        return None
    if isinstance(a, list) and isinstance(b, list) and len(a) == len(b):
        for i, (x, y) in enumerate(zip(a, b, strict=True)):
            got = _first_difference(x, y, f"{path}[{i}]")
            if got:
                return got
        return None
    return None if a == b else f"key '{path}' {a!r} against {b!r}"


def _content_mismatch(row: dict, lim: Limits, thresholds: Path, cache: dict) -> str | None:
    """Why a result directory's run is not the run its limits were set on (its scenario's
    document differs from the limits' scenario), or None. A run recorded without its scenario
    (an older manifest) is matched by name."""
    from gufic_bench.controllers.base import plain
    from gufic_bench.run.identity import sha

    run = row.get("_run") or {}
    doc = run.get("scenario_config")
    if not isinstance(doc, dict):
        return None
    where = lim.scenario_file or lim.scenario
    if (where, lim.robot) not in cache:
        source = thresholds.parent / lim.scenario_file if lim.scenario_file else lim.scenario
        try:
            cache[where, lim.robot] = plain(dict(load_scenario(source, robot=lim.robot).raw))
        except ScenarioError:
            cache[where, lim.robot] = None
    own = cache[where, lim.robot]
    if own is None:  # the limits name a file that is not here: by name, as before, said once
        if where not in cache.setdefault("_noted", set()):
            cache["_noted"].add(where)
            print(f"note: the limits' scenario file {where} cannot be read; runs of scenario "
                  f"'{lim.scenario}' are matched to them by name only", file=sys.stderr)  # fmt: skip
        return None
    if sha(doc) != sha(own):
        return _first_difference(doc, own) or "its scenario document differs"
    dt = row.get("dt")
    try:
        if dt is not None and dt == dt and abs(float(dt) - float(own.get("dt", dt))) > 1e-15:
            return f"it ran at dt = {float(dt) * 1e3:g} ms, the limits' scenario at {own['dt'] * 1e3:g} ms"
    except (TypeError, ValueError):
        pass
    return None


def main_check(argv: list[str]) -> int:
    ap = argparse.ArgumentParser(
        prog="python -m gufic_bench check",
        description="Judge runs against the regression limits of a thresholds file: run what it "
        "covers, or judge an existing result directory DIR; --update rewrites the limits.",
    )
    ap.add_argument("result_dir", nargs="?", type=Path, default=None,
                    help="judge this existing result directory instead of running")  # fmt: skip
    ap.add_argument("--thresholds", type=Path, default=DEFAULT_PATH, help="thresholds file")
    ap.add_argument("--update", action="store_true", help="rewrite the limits instead of judging")
    ap.add_argument("--margin", type=float, default=0.1, help="relative margin for --update")
    ap.add_argument(
        "--skip-failed", action="store_true",
        help="with --update: leave the runs that failed without limits (listed) instead of "
        "refusing; a result such as a tank drained on one contact model stays a finding, not a "
        "regression limit",
    )  # fmt: skip
    ap.add_argument(
        "--convergence", type=Path, action="append", default=None,
        help="with --update on an ensemble: a convergence study's directory, whose time-step "
        "errors widen the limits (repeatable)",
    )  # fmt: skip
    ap.add_argument("--controller", default=None,
                    help="comma list: only the runs of these controllers")  # fmt: skip
    ap.add_argument("--contact-model", default=None,
                    help="comma list of contact model names, 'default' for each engine's default "
                    "of the scenario: only the runs on these")  # fmt: skip
    ap.add_argument("--scenario", default=None,
                    help="comma list of scenario names or files: only their runs (with --update "
                    "and no thresholds file yet: the scenarios to run)")  # fmt: skip
    ap.add_argument(
        "--fp-path", type=Path, action="append", default=None, metavar="DIR",
        help="with --update on an ensemble: a result directory of the same cells run once from "
        "their own start on one floating-point path (check --out DIR, e.g. under "
        "OPENBLAS_CORETYPE / NUMBA_CPU_NAME): each limit holds that run too (repeatable)",
    )  # fmt: skip
    ap.add_argument(
        "--out", type=out_option, default=None, metavar="DIR",
        help="also write the fresh runs into the new result directory DIR (as the main "
        "command's --out): a second floating-point path's runs for --fp-path, a mutation's",
    )  # fmt: skip
    ap.add_argument("--jobs", type=int, default=None, help="parallel runs (default: cores)")
    ap.add_argument("--quiet", action="store_true")
    args = ap.parse_args(argv)
    if args.out is not None and args.result_dir is not None:
        raise BenchError(f"--out {args.out}: only for fresh runs; {args.result_dir} is judged "
                         "as it is")  # fmt: skip
    if args.fp_path and not args.update:
        raise BenchError("--fp-path: only with --update")
    if not 0 <= args.margin < 1:
        raise BenchError("--margin: expected a number in [0, 1)")
    if args.skip_failed and not args.update:
        raise BenchError("--skip-failed: only with --update")
    if args.update and args.thresholds == DEFAULT_PATH and not (REPO_ROOT / ".git").exists():
        raise BenchError(
            "check --update: the package's own limits are not rewritten in an installed package; "
            "name your own file: --thresholds MINE.toml (created if missing)"
        )
    dt_errors: dict = {}
    path_rows: dict[Path, list[dict]] = {}
    if args.update:  # what --update writes and reads is checked before any run
        _check_writable(args.thresholds)
        for d in args.fp_path or []:
            path_rows[d] = _read_path(d)
        for d in args.convergence or []:
            from gufic_bench.analysis.convergence import time_step_errors

            dt_errors |= time_step_errors(d)
    controllers, scenarios = _names(args.controller), _names(args.scenario)
    names = _scenario_names(scenarios)

    models = _names(args.contact_model)
    defaults: dict = {}

    def on_model(model: str, backend: str, source) -> bool:
        """Selected by --contact-model ("default": the scenario's default on the engine)."""
        if models is None or model in models:
            return True
        if "default" not in models:
            return False
        if source not in defaults:
            try:
                defaults[source] = load_scenario(source).scene.contact
            except (BenchError, OSError):
                defaults[source] = {}
        spec = defaults[source].get(backend)
        return spec is not None and spec.default == model

    def kept(controller: str, *scenario: str) -> bool:
        """Selected by --controller and --scenario (a scenario on another robot: by its own
        name or as ``<scenario>.<robot>``)."""
        return (names is None or any(s in names for s in scenario)) and (
            controllers is None or controller in controllers
        )

    exists = args.thresholds.exists()
    meta, limits = load_thresholds(args.thresholds) if exists or not args.update else ({}, [])
    chosen = [l for l in limits if kept(l.controller, l.scenario, l.run_scenario)
              and on_model(l.contact_model, l.backend, _source(args.thresholds, l))]  # fmt: skip
    jobs = args.jobs or default_jobs()
    specs: list[RunSpec] = []
    if args.result_dir is not None:
        rows, versions = _directory_rows(args.result_dir)
        rows = [r for r in rows
                if kept(str(r["controller"]), str(r["_scenario"]), str(r["scenario"]))
                and on_model(str(r["contact_model"]), str(r["backend"]), _row_source(r))]  # fmt: skip
        if not rows:
            raise BenchError(
                f"{args.result_dir}: no run of it is selected by --scenario/--controller"
            )
    else:
        if limits:
            if not chosen:  # the filters, not the engines, left nothing
                covered = sorted({l.run_scenario for l in limits})
                raise BenchError(
                    f"{args.thresholds}: no limits for the cells chosen by --scenario, "
                    f"--controller and --contact-model (its scenarios: {', '.join(covered)}; its "
                    f"controllers: {', '.join(sorted({l.controller for l in limits}))})"
                )
            if not args.update:  # --update writes what it ran: every engine it names must run
                chosen = installed_only(chosen)
                if not chosen:
                    raise BenchError(f"{args.thresholds}: none of its engines is installed")
            specs = specs_for(args.thresholds, chosen)
        else:
            specs = [sp for sp in default_specs(scenarios) if kept(sp.controller, sp.scenario.name)
                     and on_model(sp.contact_model, sp.backend, sp.scenario.file)]  # fmt: skip
        if not specs:
            raise BenchError(
                f"{args.thresholds}: no run of it is selected by --scenario/--controller"
            )
        rows, versions = _fresh_rows(specs, jobs, args.quiet, args.out, argv)
        origin = {l.run_scenario: l for l in chosen}
        for r in rows:  # a run on another robot than its scenario's: its limits name the robot
            l = origin.get(str(r["scenario"]))
            r["_scenario"], r["_robot"] = (l.scenario, l.robot) if l else (r["scenario"], None)
    if args.update:
        skipped: set[str] = set()
        if args.skip_failed:
            for r in rows:
                if r["status"] != "ok":
                    out_(f"not covered: {row_run_id(r)} {r['status']} ({r.get('reason')})")
                    skipped.add(row_id(r))
            rows = [r for r in rows if r["status"] == "ok"]
        files = _scenario_files(args.result_dir, args.thresholds) if args.result_dir else {}
        if args.result_dir is None:
            files = {l.scenario: l.scenario_file for l in chosen if l.scenario_file}
            for sp in specs:
                f = Path(sp.scenario.file)
                if sp.scenario.name not in files and not _is_built_in(f, SCENARIO_DIR):
                    files[sp.scenario.name] = os.path.relpath(
                        f.resolve(), args.thresholds.resolve().parent
                    )
        paths = [_path_rows(d, got, rows) for d, got in path_rows.items()]
        fresh = new_limits(rows, args.margin, files, dt_errors, paths)
        for lim in fresh:
            dropped = [k for k in (*limited_metrics("max"), *limited_metrics("min"))
                       if k not in lim.upper and k not in lim.lower]  # fmt: skip
            if dropped:
                out_(f"no limit: {lim.run_id}: {', '.join(dropped)} (no value in "
                     f"{args.result_dir or 'the fresh run'}: NaN or missing)")  # fmt: skip
        # DIR's runs replace or join the file's; fresh runs replace theirs, and a fresh run left
        # without limits by --skip-failed leaves the file
        if args.result_dir is None:
            limits = [l for l in limits if l.run_id not in skipped]
        out = merge(limits, fresh)
        if not out:
            raise BenchError(
                f"check --update: --skip-failed left out every run ({len(skipped)} failed or "
                f"suspect), so {args.thresholds} would hold no [[run]]; nothing written"
            )
        plugins = _plugin_versions(args.result_dir, specs)
        write_thresholds(args.thresholds, out, args.margin, package_versions(versions), plugins)
        out_(f"{'wrote' if exists else 'created'} {args.thresholds} ({len(fresh)} runs from "
             f"{args.result_dir or 'fresh runs'}, {len(out)} in all, margin {args.margin})")  # fmt: skip
        return 0
    by_id: dict[str, list] = {}
    for r in rows:  # the members of an ensemble share their run's id: each is judged
        by_id.setdefault(row_id(r), []).append(r)
    limits = chosen
    unmatched: list[str] = []
    if args.result_dir is not None:  # a run meets its limits only if it is the same scenario
        docs: dict = {}
        for lim in limits:
            if lim.run_id not in by_id:
                continue
            why = {
                id(r): _content_mismatch(r, lim, args.thresholds, docs) for r in by_id[lim.run_id]
            }
            kept = [r for r in by_id[lim.run_id] if not why[id(r)]]
            if len(kept) < len(by_id[lim.run_id]):
                first = next(w for w in why.values() if w)
                unmatched.append(f"{lim.run_id} ({len(by_id[lim.run_id]) - len(kept)} runs): "
                                 f"not the scenario its limits were set on ({first})")  # fmt: skip
            if kept:
                by_id[lim.run_id] = kept
            else:
                del by_id[lim.run_id]
    covered = [l for l in limits if l.run_id in by_id] if args.result_dir is not None else limits
    limited = {l.run_id for l in limits}
    # a run of DIR without limits (another robot's run among them: never judged by the limits
    # of the scenario's own robot) is named, not silently left out
    uncovered = {i: len(rs) for i, rs in by_id.items() if i not in limited}
    if not covered:
        if unmatched:
            raise BenchError(f"{args.result_dir}: none of its runs is a run {args.thresholds} has "
                             f"limits for: {unmatched[0]}"
                             + (f" (and {len(unmatched) - 1} more)" if len(unmatched) > 1 else ""))  # fmt: skip
        raise BenchError(f"{args.result_dir}: none of its runs has limits in {args.thresholds}")
    set_on = meta.get("versions", {})
    moved = {k: (set_on[k], v) for k, v in versions.items() if k in set_on and set_on[k] != v}
    verdicts = judge(covered, by_id)
    # the verdict stands whatever becomes of the output: a reader that goes away (check | head)
    # cuts the lines, never the exit code (gufic_bench/base/streams.py)
    out_(format_verdicts(verdicts))
    for k, (old, new) in moved.items():
        say(f"note: limits were set on {k} {old}; this is {k} {new}")
    for line in unmatched:
        say(f"note: not judged: {line}")
    if uncovered:
        say(f"note: not covered: {_runs(sum(uncovered.values()))} of {args.result_dir} "
            f"{_have(sum(uncovered.values()))} no limits in {args.thresholds}: {', '.join(uncovered)}")  # fmt: skip
    if args.result_dir is not None and len(covered) < len(limits):
        say(f"note: {_runs(len(limits) - len(covered))} of {args.thresholds} "
            f"{'is' if len(limits) - len(covered) == 1 else 'are'} not in "
            f"{args.result_dir}")  # fmt: skip
    breaches = [v for v in verdicts if not v.ok]
    for v in breaches:
        what = v.metric if v.kind in ("status", "missing") else (
            f"{v.metric} = {v.value:.6g}, limit {v.kind} {v.limit:.6g}")  # fmt: skip
        say(f"breach: {v.run_id}: {what}")
    out_(f"{len(verdicts) - len(breaches)}/{len(verdicts)} within limits ({args.thresholds})")
    return 1 if breaches else 0


def _check_writable(path: Path) -> None:
    """``check --update`` can write ``path``, or one line says why, before any run."""
    folder = path.parent if str(path.parent) else Path(".")
    if path.is_dir():
        raise BenchError(f"--thresholds {path}: a directory; name a thresholds file (.toml)")
    if not folder.is_dir():
        raise BenchError(f"--thresholds {path}: its folder {folder} does not exist; create it "
                         "or name a file in an existing folder")  # fmt: skip
    if not os.access(folder, os.W_OK | os.X_OK) or (path.exists() and not os.access(path, os.W_OK)):
        raise BenchError(f"--thresholds {path}: cannot be written (permission denied)")


def _runs(n: int) -> str:
    """``n`` runs in words: "1 run", "3 runs"."""
    return f"{n} run" if n == 1 else f"{n} runs"


def _have(n: int) -> str:
    return "has" if n == 1 else "have"
