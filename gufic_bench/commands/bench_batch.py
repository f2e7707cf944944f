"""``bench --batch``: world-steps per second of runs in lockstep (gufic_bench.run.lockstep) for
batches of N = 1, 16, 64 and 256 worlds, beside the serial closed loop's steps per second.

The worlds are the scenario's run with its start perturbed by up to 2 mm and 1 degree (seeds
0..N−1, as the predictability study does), each :data:`SECONDS` of simulated time. Two figures
per N:

* one process — the N worlds as one batch in this process, the engine on every core;
* split — the N worlds as one batch per core, each in a process of its own with the engine on
  one thread, as a suite or sweep with ``--jobs`` runs them (gufic_bench.orchestration.suite).

A figure is Σ steps / wall, a run's wall being its share of its batch's loop plus its own
record's post-processing (logging and the passivity audit included, the same definition as a
serial run's steps per second); for the split figure the wall is the slowest process's.
"""

from __future__ import annotations

import dataclasses
import multiprocessing
from dataclasses import dataclass

from gufic_bench.config.scenario import Scenario
from gufic_bench.run.lockstep import run_lockstep
from gufic_bench.run.spec import RunSpec

#: Batch sizes measured.
SIZES = (1, 16, 64, 256)
#: Simulated seconds per world.
SECONDS = 2.0


@dataclass(frozen=True)
class BatchRow:
    worlds: int
    one_process: float  # world-steps/s, one batch, engine on every core
    split: float  # world-steps/s, one batch per core, a process each (NaN for N < cores)
    processes: int
    compiled_law: bool


def worlds(scenario: Scenario, n: int, first_seed: int = 0) -> list[Scenario]:
    """``n`` copies of ``scenario`` with perturbed starts (seeds first_seed..), SECONDS long."""
    out = []
    for seed in range(first_seed, first_seed + n):
        start = dataclasses.replace(scenario.task.start, seed=seed, perturb_position_m=0.002,
                                    perturb_rotation_deg=1.0)  # fmt: skip
        task = dataclasses.replace(scenario.task, start=start)
        out.append(dataclasses.replace(scenario, duration=SECONDS, task=task))
    return out


def _batch(job: tuple) -> tuple[int, float, bool]:
    """(steps, Σ wall, compiled law?) of one lockstep batch; runs in a worker process too."""
    scenario, backend, controller, contact_model, n, first_seed, threads = job
    specs = [RunSpec(s, controller, backend, contact_model)
             for s in worlds(scenario, n, first_seed)]  # fmt: skip
    results = run_lockstep(specs, None, threads)
    compiled = results[0].config["lockstep"]["compiled_batch_law"]
    return sum(r.steps for r in results), sum(r.wall_time_s for r in results), compiled


def measure_batches(
    scenario: Scenario,
    backend: str,
    controller: str,
    sizes=SIZES,
    processes: int = 2,
    contact_model: str | None = None,
) -> list[BatchRow]:
    rows = []
    ctx = multiprocessing.get_context("spawn")  # a fresh interpreter per worker
    with ctx.Pool(processes) as pool:
        pool.map(_batch, [(scenario, backend, controller, contact_model, 1, 0, 1)] * processes)
        for n in sizes:
            steps, wall, compiled = _batch((scenario, backend, controller, contact_model, n, 0, 0))
            split = float("nan")
            if n >= processes:
                part = n // processes
                jobs = [(scenario, backend, controller, contact_model, part, k * part, 1)
                        for k in range(processes)]  # fmt: skip
                res = pool.map(_batch, jobs)
                split = sum(r[0] for r in res) / max(r[1] for r in res)
            rows.append(BatchRow(n, steps / wall, split, processes, compiled))
    return rows


def format_batch_rows(rows: list[BatchRow], serial: float, backend: str, controller: str) -> str:
    p = rows[0].processes if rows else 2
    head = (f"{'worlds':>8}{'one process':>14}{'x serial':>10}"
            f"{f'split over {p}':>16}{'x serial':>10}  law")  # fmt: skip
    lines = [f"lockstep: {backend} {controller}, {SECONDS:g} s per world, world-steps/s; serial "
             f"closed loop {serial:,.0f} steps/s", head, "-" * len(head)]  # fmt: skip
    for r in rows:
        law = "compiled over the batch" if r.compiled_law else "world by world"
        split = "-" if r.split != r.split else f"{r.split:,.0f}"
        ratio = "-" if r.split != r.split else f"{r.split / serial:.2f}"
        lines.append(f"{r.worlds:>8}{r.one_process:>14,.0f}{r.one_process / serial:>10.2f}"
                     f"{split:>16}{ratio:>10}  {law}")  # fmt: skip
    return "\n".join(lines)
