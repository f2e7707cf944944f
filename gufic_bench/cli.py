"""Command line: ``python -m gufic_bench [options]`` runs a suite; ``... bench`` measures speed.

Exit codes: 0 all good; 1 a run failed (diverged, tank violated); 2 bad input.
"""

from __future__ import annotations

import argparse
import sys
from datetime import datetime
from pathlib import Path

from gufic_bench.backend import available_backends, load_backend
from gufic_bench.controllers import CONTROLLERS, PRESETS, make_controller
from gufic_bench.errors import BenchError
from gufic_bench.scenario import PAPER_SUITE, load_scenario


def _comma(value: str) -> list[str]:
    return [v.strip() for v in value.split(",") if v.strip()]


def run_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(
        prog="python -m gufic_bench",
        description="Run GUFIC/GIC scenarios on physics engines; print a Table-1-style table and "
        "write a result directory. Subcommand: 'bench' (speed).",
    )
    ap.add_argument("--backend", default="mujoco", help="engine name, comma list, or 'all'")
    ap.add_argument(
        "--scenario",
        action="append",
        help=f"scenario name or path to a .toml file (repeatable; default: {', '.join(PAPER_SUITE)})",
    )
    ap.add_argument("--controller", default="gufic,gic", help="comma list of: gufic, gic")
    ap.add_argument(
        "--contact-model", default=None, help="contact model name (default: scenario's)"
    )
    ap.add_argument("--preset", default="published", choices=sorted(PRESETS))
    ap.add_argument(
        "--out", type=Path, default=None, help="result directory (default: runs/<time>)"
    )
    ap.add_argument("--quiet", action="store_true", help="no progress lines")
    return ap


def _backends(arg: str) -> list[str]:
    known = available_backends()
    names = sorted(known) if arg == "all" else _comma(arg)
    if not names:
        raise BenchError("--backend: expected a backend name, a comma list, or 'all'")
    for n in names:
        load_backend(n)  # fails early with an explanation when unknown or not installed
    return names


def main_run(argv: list[str]) -> int:
    from gufic_bench.results import summary_frame, write_results
    from gufic_bench.runner import RunSpec, run
    from gufic_bench.table import paper_comparison, summary_table

    args = run_parser().parse_args(argv)
    backends = _backends(args.backend)
    controllers = _comma(args.controller)
    for c in controllers:
        if c not in CONTROLLERS:
            raise BenchError(f"--controller: unknown '{c}', expected a comma list of {CONTROLLERS}")
    scenarios = [load_scenario(s) for s in (args.scenario or PAPER_SUITE)]
    specs = [
        RunSpec(sc, c, b, args.contact_model, args.preset)
        for sc in scenarios
        for c in controllers
        for b in backends
    ]
    for sp in specs:  # validate everything each run reads before running anything
        load_backend(sp.backend).check_scenario(sp.scenario, sp.contact_model)
        make_controller(sp.controller, sp.scenario, sp.preset)
    out = args.out or Path("runs") / datetime.now().strftime("%Y%m%d-%H%M%S")

    results = []
    for i, sp in enumerate(specs, 1):
        if not args.quiet:
            print(f"[{i}/{len(specs)}] {sp.run_id} ...", end="", file=sys.stderr, flush=True)
        r = run(sp)
        results.append(r)
        if not args.quiet:
            print(
                f" {r.status} in {r.wall_time_s:.2f} s ({r.steps_per_s:,.0f} steps/s)"
                + (f": {r.reason}" if r.reason else ""),
                file=sys.stderr,
            )
    versions: dict[str, str] = {}
    for b in backends:
        versions |= load_backend(b).versions()
    write_results(out, results, versions, argv)
    df = summary_frame(results)
    print(summary_table(df))
    if args.preset == "published":
        cmp = paper_comparison(df)
        if cmp:
            print()
            print(cmp)
    print()
    print("versions: " + ", ".join(f"{k} {v}" for k, v in versions.items()))
    print(f"results: {out}/ (summary.csv, manifest.json, timeseries/)")
    return 0 if all(r.status == "ok" for r in results) else 1


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    try:
        if argv and argv[0] == "bench":
            from gufic_bench.bench import main_bench

            return main_bench(argv[1:])
        return main_run(argv)
    except BenchError as exc:
        print(f"gufic_bench: error: {exc}", file=sys.stderr)
        return exc.exit_code
    except KeyboardInterrupt:
        print("gufic_bench: interrupted", file=sys.stderr)
        return 130
