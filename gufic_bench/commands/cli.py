"""Command line: ``python -m gufic_bench [options]`` runs a suite; ``... bench`` measures speed;
``... sweep FILE`` runs a parameter sweep (gufic_bench/sweep/).

Exit codes: 0 all good; 1 a run failed (diverged, tank violated, a regression limit breached);
2 bad input (usage, scenario, unknown or missing engine, existing results without --force), an
interrupted command (Ctrl-C, SIGTERM, a broken pipe) or a full disk. A report cut by a reader
that went away keeps a 1 and turns a 0 into a 2 (gufic_bench/base/streams.py).
"""

from __future__ import annotations

import argparse
import sys
from importlib.metadata import entry_points

from gufic_bench import __version__
from gufic_bench.base.errors import BenchError
from gufic_bench.base.registry import CONTROLLERS, one_line
from gufic_bench.base.schema import words
from gufic_bench.config.contact import select
from gufic_bench.config.scenario import PAPER_SUITE, load_scenario
from gufic_bench.config.tolerances import SPREADS
from gufic_bench.maths import jit
from gufic_bench.orchestration.record import write_directory
from gufic_bench.orchestration.suite import DEFAULT_BATCH, default_jobs
from gufic_bench.run.identity import identity
from gufic_bench.run.interrupts import BROKEN_PIPE, stop_reason
from gufic_bench.seam.backend import installed_backends, load_backend
from gufic_bench.store.outdir import out_option


def _comma(value: str) -> list[str]:
    return [v.strip() for v in value.split(",") if v.strip()]


def run_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(
        prog="python -m gufic_bench",
        description="Run force-control scenarios on physics engines; print a Table-1-style table "
        "and write a result directory. Subcommands: 'bench' (speed), 'plot DIR' (figures and "
        "report.md), 'check' (regression thresholds), 'equivalence' (same robot in every engine), "
        "'contact-fit' (one physical contact in every engine), 'sweep FILE' (parameter sweeps), "
        "'attribute DIR' (controller or simulator), 'converge DIR' (time-step error).",
    )
    ap.add_argument("--backend", default="mujoco", help="engine name, comma list, or 'all'")
    ap.add_argument(
        "--scenario",
        action="append",
        help=f"scenario name or path to a .toml file (repeatable; default: {', '.join(PAPER_SUITE)})",
    )
    ap.add_argument(
        "--robot",
        action="append",
        default=None,
        help="robot name or path to a folder with a robot.toml, for every scenario (repeatable "
        "or a comma list; default: each scenario's own robot). Another robot than a scenario's "
        "own names its runs <scenario>.<robot>__...",
    )
    ap.add_argument(
        "--controller",
        default=None,
        help="comma list of registered controllers (default: every controller the scenario "
        "configures)",
    )
    ap.add_argument(
        "--contact-model",
        default=None,
        help="comma list of contact model names; 'default' (each scenario's default model, "
        "the default) and 'all' (every model); each engine takes the names it has",
    )
    ap.add_argument(
        "--preset",
        default=None,
        help="comma list of named variants of every selected controller's law, e.g. "
        "published,paper (default: each controller's first preset)",
    )
    ap.add_argument(
        "--out", type=out_option, default=None, help="result directory (default: runs/<time>)"
    )
    ap.add_argument(
        "--jobs", type=int, default=None, help="parallel runs (default: the number of cores)"
    )
    ap.add_argument(
        "--batch", type=int, default=DEFAULT_BATCH,
        help=f"at most N runs of one engine model stepped in lockstep (default {DEFAULT_BATCH}; "
        "1: one run at a time); the results are the same",
    )  # fmt: skip
    ap.add_argument(
        "--ensemble", type=int, default=1, metavar="N",
        help="run every cell N times from seeded micro-perturbed starts (1 µm, 1e-5 rad) and "
        "print each metric's mean ± its 95%% interval (default 1: the cell's own start)",
    )  # fmt: skip
    ap.add_argument(
        "--spread", choices=SPREADS, default="numerical",
        help="what an --ensemble's members differ by: 'numerical' (the micro-perturbed start; "
        "the interval of the mean, the default) or 'tolerances' (each member also set up within "
        "the scenario's [tolerances]: start, surface, F/T bias; the interval of one set-up)",
    )  # fmt: skip
    ap.add_argument("--force", action="store_true", help="replace results already in --out")
    ap.add_argument("--version", action="version", version=f"gufic_bench {__version__}")
    ap.add_argument("--quiet", action="store_true", help="no progress lines on stderr")
    ap.add_argument(
        "--plot", action="store_true", help="also write figures/ and report.md (see 'plot')"
    )
    return ap


def _backends(arg: str) -> list[str]:
    if arg == "all":
        return installed_backends("--backend all")
    names = _comma(arg)
    if not names:
        raise BenchError("--backend: expected a backend name, a comma list, or 'all'")
    for n in names:
        load_backend(n)  # fails early with an explanation when unknown or not installed
    return names


def check_run_ids(specs: list, where: str = "--out") -> None:
    """Refuse runs whose ids collide (one result would replace the other), naming both
    sources, and ids too long to be file names."""
    from gufic_bench.store.outdir import MAX_RUN_ID

    seen: dict[str, object] = {}
    for sp in specs:
        if len(sp.run_id.encode()) > MAX_RUN_ID:
            raise BenchError(
                f"{sp.scenario.file}: run id {sp.run_id[:60]}... is {len(sp.run_id.encode())} "
                f"bytes; expected at most {MAX_RUN_ID} (it names the run's files): shorten the "
                "scenario, contact model or controller name"
            )
        other = seen.get(sp.run_id)
        if other is not None:
            raise BenchError(
                f"run id '{sp.run_id}' comes from two different runs, {_source(other)} and "
                f"{_source(sp)}: one result would replace the other; give the scenarios "
                "different names (key 'name'), or rename the contact model"
            )
        seen[sp.run_id] = sp


def _source(sp) -> str:
    model = sp.contact_model or "its default contact model"
    return (f"({sp.scenario.file}, controller {sp.controller}, {sp.backend}, contact model "
            f"{model}, preset {sp.preset or 'default'})")  # fmt: skip


def _contact_models(scenario, backends: list[str], arg: str | None) -> dict[str, list]:
    """--contact-model per backend: [None] (each engine's default for the scenario), or the
    models a comma list of names, 'default' and 'all' selects (gufic_bench.config.contact.select:
    each engine takes the names it has)."""
    if arg is None:
        return {b: [None] for b in backends}
    try:
        return select(scenario.scene, backends, _comma(arg))
    except BenchError as exc:
        raise BenchError(f"--contact-model {arg}: {exc}") from exc


def build_specs(args: argparse.Namespace) -> list:
    """Every (scenario, controller, backend) run the arguments ask for, validated up front:
    each scenario file, backend, contact model and controller option is checked before the
    first run starts."""
    from gufic_bench.run.spec import RunSpec

    backends = _backends(args.backend)
    controllers = _comma(args.controller) if args.controller is not None else None
    registered = CONTROLLERS.names()
    for c in controllers or []:
        if c not in registered:
            raise BenchError(
                f"--controller: unknown '{c}'; registered controllers: {words(registered)}"
            )
    robots = list(
        dict.fromkeys(r for arg in (getattr(args, "robot", None) or []) for r in _comma(arg))
    )
    robots = robots or [None]  # each scenario's own robot
    scenarios = [load_scenario(s, r) for s in (args.scenario or PAPER_SUITE) for r in robots]
    models = {sc.file: _contact_models(sc, backends, args.contact_model) for sc in scenarios}
    presets = _comma(args.preset) if args.preset is not None else [None]
    if not presets:
        raise BenchError("--preset: expected a preset name or a comma list")
    specs = [
        RunSpec(sc, c, b, model, preset)
        for sc in scenarios
        for c in (controllers or list(sc.controllers))
        for preset in presets
        for b in backends
        for model in models[sc.file][b]
    ]
    from gufic_bench.sweep.spec import MAX_RUNS

    n = getattr(args, "ensemble", 1)
    if n < 1:
        raise BenchError("--ensemble: expected a positive integer")
    if len(specs) * n > MAX_RUNS:  # refused at once, as a sweep of that size is
        raise BenchError(
            f"--ensemble {n}: {len(specs):,} cells x {n:,} members is {len(specs) * n:,} runs; "
            f"expected at most {MAX_RUNS:,} runs in one command (fewer members, or split the "
            "cells over several commands)"
        )
    if len(specs) * n > 500:  # each run is checked and hashed first: say why nothing runs yet
        from gufic_bench.base.notes import note

        note(f"validating {len(specs) * n:,} runs before the first starts")
    from gufic_bench.run.runner import preflight

    for sp in specs:
        load_backend(sp.backend).check_scene(sp.scenario.scene, sp.contact_model)
        cls = CONTROLLERS.load(sp.controller)
        if sp.preset is not None and sp.preset not in cls.presets:
            raise BenchError(
                f"--preset: controller '{sp.controller}' has no preset '{sp.preset}' "
                f"(its presets: {words(cls.presets)})"
            )
        sp.scenario.controller_config(sp.controller)  # a required key missing: refused here
    check_run_ids(specs)
    seen = set()
    for sp in specs:  # one start-pose check per scene (the controller does not change it)
        key = (sp.scenario.file, sp.scenario.name, sp.backend, sp.contact_model)
        if key not in seen:
            seen.add(key)
            try:
                preflight(sp)
            except BenchError:
                raise
            except Exception as exc:  # the engine refuses to build the scene
                raise BenchError(f"{sp.scenario.file}: the {sp.backend} engine cannot build this "
                                 f"scene: {type(exc).__name__}: {one_line(exc)}") from exc  # fmt: skip
    spread = getattr(args, "spread", "numerical")
    if spread != "numerical" and n < 2:
        raise BenchError(f"--spread {spread}: expected --ensemble N with N >= 2 (the members "
                         "are drawn over the spread)")  # fmt: skip
    if n > 1:  # members of a cell next to each other: lockstep batches them
        specs = ensemble_members(specs, n, spread)
        check_run_ids(specs)
    return specs


def ensemble_members(specs: list, n: int, spread: str) -> list:
    """The ``n`` members of every cell of ``specs``, a cell's members next to each other: each
    from its micro-perturbed start (the run's ``member``), and for the tolerance spread also
    with the scenario set up as that member's draws say (one scenario per scenario and member,
    shared by the cells that run it: gufic_bench/config/tolerances.py)."""
    from dataclasses import replace

    if spread == "numerical":
        return [replace(sp, member=k) for sp in specs for k in range(n)]
    from gufic_bench.config.tolerances import member_scenario

    built: dict[tuple[int, int], object] = {}

    def scenario(sc, k: int):
        key = (id(sc), k)
        if key not in built:
            built[key] = member_scenario(sc, k)
        return built[key]

    return [replace(sp, scenario=scenario(sp.scenario, k), member=k)
            for sp in specs for k in range(n)]  # fmt: skip


def main_run(argv: list[str]) -> int:
    from gufic_bench.analysis.table import (
        cell_means,
        ensemble_table,
        paper_comparison,
        summary_table,
    )
    from gufic_bench.base.streams import out as out_
    from gufic_bench.base.streams import say
    from gufic_bench.orchestration.suite import Progress, run_all
    from gufic_bench.run.ensemble import is_ensemble
    from gufic_bench.run.interrupts import interruptible
    from gufic_bench.store.outdir import ResultDir
    from gufic_bench.store.results import run_record, summary_frame

    args = run_parser().parse_args(argv)
    if args.jobs is not None and args.jobs < 1:
        raise BenchError("--jobs: expected a positive integer")
    if args.batch < 1:
        raise BenchError("--batch: expected a positive integer")
    specs = build_specs(args)
    wanted = {sp.run_id: identity(sp) for sp in specs}
    rd = ResultDir.open(args.out, args.force, wanted=wanted)
    records: dict[str, dict] = dict(rd.resumed)
    todo = [sp for sp in specs if sp.run_id not in records]

    def keep(_: int, r) -> None:
        ts = f"timeseries/{r.spec.run_id}.parquet" if r.timeseries else None
        records[r.spec.run_id] = run_record(r, ts)

    progress = Progress(len(todo), enabled=not args.quiet)
    jit.show_progress(not args.quiet)  # numba's compile lines too (maths/jit.py)
    try:
        with interruptible():
            run_all(todo, args.jobs or default_jobs(), progress, rd.timeseries, keep, args.batch)
            versions = write_directory(rd, specs, records, argv, [], args.spread)
            if args.plot:
                from gufic_bench.analysis.plots import plot_results
                from gufic_bench.analysis.report import write_report

                write_report(rd.work, plot_results(rd.work))
            out = rd.commit()
    except BaseException as exc:
        why = stop_reason(exc)
        if why is None:
            rd.discard()
            raise
        _keep_partial(rd, specs, records, argv, args, why)
    df = summary_frame([records[sp.run_id]["summary"] for sp in specs])
    ensemble = is_ensemble(df)
    # Every result is in place: a reader that goes away now cuts the report, not the results
    # (gufic_bench/base/streams.py: out() and say() drop what cannot be written).
    out_(ensemble_table(df, args.spread) if ensemble else summary_table(df))
    cmp = paper_comparison(cell_means(df) if ensemble else df)
    if cmp:
        out_()
        out_(cmp)
    out_()
    out_("versions: " + ", ".join(f"{k} {v}" for k, v in versions.items()))
    out_(f"results: {out}/ (summary.csv, {'ensemble.csv, ' if ensemble else ''}"
         "manifest.json, timeseries/)")  # fmt: skip
    from gufic_bench.maths.jit import compiled_now

    if compiled_now():  # said when it began; now how long it took, once
        from gufic_bench.base.notes import note

        spent = sum(records[sp.run_id]["summary"].get("compile_s") or 0.0 for sp in todo)
        if spent >= 0.05:
            note(f"compiling the control laws took {spent:.1f} s of the runs' time (summed over "
                 "the workers; column compile_s); the next command loads them from numba's cache")  # fmt: skip
        else:  # never "0.0 s": the runs stopped before their compile was measured, or had none
            note("the control laws were compiled, but no run measured it (every run stopped "
                 "before it, or the compile fell outside the runs); the next command loads them "
                 "from numba's cache")  # fmt: skip
    if args.plot:
        out_(f"figures: {out}/figures/, report: {out / 'report.md'}")
    bad = [(sp, r) for sp, r in zip(specs, df.to_dict("records"), strict=True)
           if r["status"] != "ok"]  # fmt: skip
    for sp, r in bad:  # the run's whole id: its preset and member too
        say(f"{r['status']}: {sp.run_id}: {r['reason']}")
    return 1 if bad else 0


#: Why a command stopped whose output's reader went away (``... | head``).
def _keep_partial(rd, specs: list, records: dict, argv: list[str], args, why: str) -> None:
    """Keep the finished runs (those received, and those a worker finished and journaled before
    it was stopped) in the result directory marked partial, and raise the one line that says
    so; if even that cannot be written, the work directory stays for the next command."""
    from gufic_bench.base.errors import is_storage_full

    if rd.committed:  # the signal came as the last rename was done
        raise BenchError(f"{why} after every result was written: {rd.final}/ is complete")
    ids = {sp.run_id for sp in specs}
    for rid, rec in rd.journaled().items():
        if rid in ids and rid not in records:
            records[rid] = rec
    missing = [sp.run_id for sp in specs if sp.run_id not in records]
    if not records:
        rd.discard()
        raise BenchError(f"{why} before any run finished; nothing was written") from None
    done = f"{len(specs) - len(missing)} of {len(specs)} runs finished"
    again = "the same command" + ("" if args.out is not None else f" with --out {rd.final}")
    try:
        import shutil

        shutil.rmtree(rd.work / "figures", ignore_errors=True)
        (rd.work / "report.md").unlink(missing_ok=True)
        rd.drop_temporaries()  # a worker stopped mid-write leaves one: room for the summary
        write_directory(rd, specs, records, argv, missing, args.spread)
        out = rd.commit()
    except OSError as exc:
        if not is_storage_full(exc):
            raise
        rd.release()
        raise BenchError(
            f"{why}: {done}; there is no room to write their summary, so they stay in {rd.work}/: "
            f"free some space and run {again}, which keeps them and runs the rest"
        ) from None
    if not missing:  # every run finished; what was lost is the figures
        raise BenchError(f"{why}: all {len(specs)} runs finished and are kept in {out}/, "
                         f"without figures (python -m gufic_bench plot {out} draws them)") from None  # fmt: skip
    raise BenchError(
        f"{why}: {done} and are kept in {out}/ (its manifest is marked partial); "
        f"run {again} to run the other {len(missing)}"
    ) from None


def _engine_commands() -> dict:
    """Subcommands registered by the engine side (entry point group ``gufic_bench.commands``),
    e.g. ``equivalence``: the core runs them without importing any engine itself."""
    return {ep.name: ep for ep in entry_points(group="gufic_bench.commands")}


def main(argv: list[str] | None = None) -> int:
    from gufic_bench.base import streams

    streams.ensure_standard()  # 2>&- or >&-: the null device, never a crash
    streams.reset()
    argv = list(sys.argv[1:] if argv is None else argv)
    try:
        code = _dispatch(argv)
    except BenchError as exc:
        streams.say(f"gufic_bench: error: {exc}")
        code = exc.exit_code
    except streams.OutputClosed:  # a progress line's reader went away before any run was kept
        streams.say(f"gufic_bench: error: {BROKEN_PIPE}")
        code = 2
    except KeyboardInterrupt:
        # Results are written only once every run is done, each file under a temporary name
        # and then renamed: an interruption leaves no half-written result file.
        streams.say("gufic_bench: error: interrupted")
        code = 2
    except BrokenPipeError:  # a report line of a subcommand that does not guard its writes
        streams.lost(sys.stdout)
        code = 0
    if streams.cut():  # what the command had to say was cut: never "all good"
        if code == 0:
            streams.say(f"gufic_bench: error: {BROKEN_PIPE}: the report was cut short; nothing "
                        "the command wrote is lost")  # fmt: skip
        streams.lost(sys.stdout)
        streams.lost(sys.stderr)
        return code or 2
    return code


def _dispatch(argv: list[str]) -> int:
    if argv and argv[0] == "bench":
        from gufic_bench.commands.bench import main_bench

        return main_bench(argv[1:])
    if argv and argv[0] in (commands := _engine_commands()):
        try:
            command = commands[argv[0]].load()
        except ModuleNotFoundError as exc:
            raise BenchError(
                f"'{argv[0]}' needs the Python package '{exc.name}', which is not installed: "
                "pip install 'gufic_bench[pybullet]'"
            ) from exc
        return command(argv[1:])
    if argv and argv[0] == "plot":
        from gufic_bench.commands.plot import main_plot

        return main_plot(argv[1:])
    if argv and argv[0] == "check":
        from gufic_bench.commands.check import main_check

        return main_check(argv[1:])
    if argv and argv[0] == "converge":
        from gufic_bench.commands.converge import main_converge

        return main_converge(argv[1:])
    if argv and argv[0] == "attribute":
        from gufic_bench.commands.attribute import main_attribute

        return main_attribute(argv[1:])
    if argv and argv[0] == "sweep":
        from gufic_bench.commands.sweep import main_sweep

        return main_sweep(argv[1:])
    return main_run(argv)
