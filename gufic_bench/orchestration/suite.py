"""Run a list of independent runs, serially or on a process pool, with progress on a terminal.

Runs share nothing, so ``jobs > 1`` sends them to worker processes (fork) and collects the
results in the order of the specs: the metrics are identical to a serial run
(tests/test_suite.py). Each finished run is handed to ``on_result`` as it arrives, so that an
interruption keeps what finished: Ctrl-C (or SIGTERM, which :func:`interruptible` turns into the
same) terminates the workers at once and re-raises KeyboardInterrupt to the caller, and so does a
progress line whose reader went away (a broken pipe: gufic_bench/base/streams.py). Progress goes to
stderr, a terminal or not: a line per finished run, and on a terminal also the running run's
percentage of simulated time (serial runs).
"""

from __future__ import annotations

import math
import multiprocessing
import os
import signal
import sys
import threading
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import TextIO

from gufic_bench.base.errors import is_storage_full, storage_full
from gufic_bench.base.streams import progress as progress_line
from gufic_bench.run.interrupts import deferred, interrupted
from gufic_bench.run.runner import run
from gufic_bench.run.spec import RunResult, RunSpec

#: Runs of one engine model stepped in lockstep at most, by default (``--batch``).
DEFAULT_BATCH = 64


class Progress:
    """Progress lines on ``stream``; silent when disabled. A line per finished run; on a terminal
    also a live percentage of the running run."""

    def __init__(self, total: int, enabled: bool, stream: TextIO | None = None) -> None:
        stream = sys.stderr if stream is None else stream  # the stderr of now, not of the import
        self.total, self.enabled, self.stream = total, enabled and stream is not None, stream
        self.live = self.enabled and _isatty(stream)
        self.done = 0

    def _write(self, text: str, end: str = "\n") -> None:
        """A progress line; a reader gone away interrupts the command (gufic_bench/base/streams.py)."""
        if self.enabled:
            progress_line(text, self.stream, end)

    def running(self, index: int, spec: RunSpec, fraction: float) -> None:
        """A serial run is ``fraction`` of the way through its simulated time."""
        if self.live:
            self._write(f"\r[{index}/{self.total}] {spec.run_id} {100 * fraction:3.0f}%", end="")

    def note(self, text: str) -> None:
        """A line of its own (what the command is about to do)."""
        self._write(text)

    def finished(self, index: int, result: RunResult, serial: bool) -> None:
        self.done += 1
        what = _what(result.status, result.wall_time_s, result.steps_per_s, result.reason)
        if serial:
            cr = "\r" if self.live else ""
            self._write(f"{cr}[{index}/{self.total}] {result.spec.run_id} {what}")
        else:
            self._write(f"[{self.done}/{self.total} done] {result.spec.run_id} {what}")

    def recorded(self, rec: dict) -> None:
        """A sweep's run finished (on this machine or a Dask worker) and stored as record
        ``rec``: its line, with the run's axis values."""
        self.done += 1
        s = rec["summary"]
        what = _what(s.get("status", "?"), s.get("wall_time_s"), s.get("steps_per_s"),
                     s.get("reason"))  # fmt: skip
        axes = "".join(f" {k}={v}" for k, v in rec["axes"].items())
        self._write(f"[{self.done}/{self.total} done] {rec['run_id']}{axes} {what}")


def _what(status: str, wall_s, steps_per_s, reason) -> str:
    """A finished run's status, wall time and speed, and its reason, as a progress line says."""
    what = status
    if isinstance(wall_s, float) and wall_s == wall_s:
        what += f" in {wall_s:.2f} s"
        if isinstance(steps_per_s, float) and steps_per_s == steps_per_s:
            what += f" ({steps_per_s:,.0f} steps/s)"
    return f"{what}: {reason}" if reason else what


def _isatty(stream) -> bool:
    try:
        return bool(stream.isatty())
    except (AttributeError, OSError, ValueError):  # closed, or not a file
        return False


def default_jobs() -> int:
    """The number of cores this process may use."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # not on Linux
        return max(1, os.cpu_count() or 1)


def pool_context() -> multiprocessing.context.BaseContext:
    """fork where it exists (workers start in milliseconds), spawn elsewhere."""
    methods = multiprocessing.get_all_start_methods()
    return multiprocessing.get_context("fork" if "fork" in methods else "spawn")


def worker_init(parent: int) -> None:
    """Pool workers: the parent handles Ctrl-C and terminates them; if the parent is killed
    outright, they exit instead of lingering."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)

    def watch() -> None:
        while os.getppid() == parent:
            time.sleep(0.5)
        os._exit(1)

    threading.Thread(target=watch, daemon=True).start()


def _timeseries(directory: Path | None, spec: RunSpec) -> Path | None:
    return None if directory is None else directory / f"{spec.run_id}.parquet"


def error_result(spec: RunSpec, exc: BaseException, elapsed: float = 0.0,
                 compile_s: float = 0.0) -> RunResult:  # fmt: skip
    """A run that raised before it had a record: a failed result with the error as its
    reason and no figures (the other runs of the suite go on); ``compile_s`` numba's compile
    before it raised."""
    from gufic_bench.metrics import all_metrics
    from gufic_bench.metrics.base import exc_text

    config: dict = {"run_id": spec.run_id, "scenario": spec.scenario.name,
                    "scenario_file": spec.scenario.file, "backend": spec.backend,
                    "preset": spec.preset, "controller": {"controller": spec.controller}}  # fmt: skip
    model, preset = spec.contact_model or "", spec.preset or ""
    try:
        model = spec.scenario.scene.contact_params(spec.backend, spec.contact_model)[0]
        preset = preset or spec.controller_class.presets[0]
        config["identity"] = spec.identity
    except Exception:  # what raised may be what these read (a broken plug-in)
        pass
    config["contact_model"], config["preset"] = model, preset
    return RunResult(
        spec=spec, status="failed", reason=f"error: {exc_text(exc, 'the run')}",
        metrics=dict.fromkeys((m.name for m in all_metrics()), math.nan), steps=0,
        sim_time_s=0.0, wall_time_s=elapsed, config=config, contact_model=model, preset=preset,
        compile_s=compile_s, raised=True,
    )  # fmt: skip


def guarded(spec: RunSpec, call: Callable[[], RunResult], where: Path | None = None) -> RunResult:
    """``call()``, a run of ``spec``; an exception it raises is that run's failed result (the
    suite goes on), except an interruption and a full disk, which stop the command: a full
    disk becomes :class:`~gufic_bench.base.errors.StorageFull` (it crosses process boundaries; a
    batch whose storage ran out keeps the worlds it wrote first, journaled)."""
    from gufic_bench.maths.jit import jit_seconds

    t0, jit0 = time.perf_counter(), jit_seconds()
    try:
        return call()
    except Exception as exc:
        if interrupted():
            raise KeyboardInterrupt from None
        if is_storage_full(exc):  # ``where``: the file the run writes (pyarrow names none)
            raise storage_full(exc, str(where or "the result directory")) from None
        compiled = jit_seconds() - jit0  # numba's compile before it raised: compile_s, not wall
        return error_result(spec, exc, time.perf_counter() - t0 - compiled, compiled)


def _journal(directory: Path | None, r: RunResult) -> None:
    """The finished run's record beside its time series (gufic_bench/store/outdir.py)."""
    if directory is None:
        return
    from gufic_bench.store.outdir import journal
    from gufic_bench.store.results import run_record

    ts = f"timeseries/{r.spec.run_id}.parquet" if r.timeseries else None
    try:
        journal(directory.parent, run_record(r, ts))
    except OSError as exc:
        if is_storage_full(exc):
            raise storage_full(exc) from None
        raise


def _execute(job: tuple[int, RunSpec, Path | None]) -> tuple[int, RunResult]:
    i, spec, directory = job
    path = _timeseries(directory, spec)
    r = guarded(spec, lambda: run(spec, timeseries_path=path), path)
    _journal(directory, r)
    return i, r


def _execute_batch(
    job: tuple[list[int], list[RunSpec], Path | None, int],
) -> list[tuple[int, RunResult]]:
    """A batch of runs in lockstep (gufic_bench.run.lockstep), or a run of its own; a batch that
    raises runs again run by run, so that the run that raised is the one that fails."""
    idx, specs, directory, threads = job
    if len(specs) == 1:
        return [_execute((idx[0], specs[0], directory))]
    from gufic_bench.run.lockstep import PartlyWritten, run_lockstep

    paths = [_timeseries(directory, s) for s in specs]
    try:
        results = run_lockstep(specs, paths, threads)
    except PartlyWritten as exc:  # the storage ran out: the worlds written are kept
        for r in exc.results:
            _journal(directory, r)
        raise storage_full(exc.error, str(exc.path or "the result directory")) from None
    except Exception as exc:
        if interrupted():
            raise KeyboardInterrupt from None
        if is_storage_full(exc):
            raise storage_full(exc) from None
        return [_execute((i, s, directory)) for i, s in zip(idx, specs, strict=True)]
    for r in results:
        _journal(directory, r)
    return list(zip(idx, results, strict=True))


def run_all(
    specs: Sequence[RunSpec],
    jobs: int,
    progress: Progress,
    timeseries_dir: Path | None = None,
    on_result: Callable[[int, RunResult], None] | None = None,
    batch: int = 1,
) -> list[RunResult]:
    """Every spec's result, in the order of ``specs``; each run writes its time series into
    ``timeseries_dir`` (if given) and is passed to ``on_result(index, result)`` when it ends.
    With ``batch`` > 1, runs that share an engine's model are stepped in lockstep, at most
    ``batch`` per batch (gufic_bench.run.lockstep; the results are the same, bit for bit)."""
    out: list[RunResult | None] = [None] * len(specs)
    if batch > 1:
        from gufic_bench.run.lockstep import groups, spread

        batches = spread(groups(specs, batch), jobs)
        if any(len(g) > 1 for g in batches):
            return _run_batches(specs, batches, jobs, progress, timeseries_dir, on_result)

    def done(i: int, r: RunResult, serial: bool) -> None:
        with deferred():  # kept first, then said: a signal after the line never drops the run
            out[i] = r
            if on_result is not None:
                on_result(i, r)
            progress.finished(i + 1, r, serial=serial)

    if jobs <= 1 or len(specs) <= 1:
        for i, spec in enumerate(specs):
            cb = (
                (lambda f, i=i, spec=spec: progress.running(i + 1, spec, f))
                if progress.live
                else None
            )
            path = _timeseries(timeseries_dir, spec)
            r = guarded(spec, lambda spec=spec, cb=cb, path=path: run(spec, progress=cb,
                                                                   timeseries_path=path), path)  # fmt: skip
            _journal(timeseries_dir, r)
            done(i, r, True)
        return [r for r in out if r is not None]
    ctx = pool_context()
    pool = ctx.Pool(min(jobs, len(specs)), initializer=worker_init, initargs=(os.getpid(),))
    try:
        for i, r in pool.imap_unordered(
            _execute, [(i, s, timeseries_dir) for i, s in enumerate(specs)]
        ):
            done(i, r, False)
    except BaseException:
        pool.terminate()  # Ctrl-C, SIGTERM or an error: stop the workers now, not after the queue
        raise
    finally:
        pool.close()
        pool.join()
    return [r for r in out if r is not None]


def _run_batches(
    specs: Sequence[RunSpec],
    batches: list[list[int]],
    jobs: int,
    progress: Progress,
    timeseries_dir: Path | None,
    on_result: Callable[[int, RunResult], None] | None,
) -> list[RunResult]:
    """:func:`run_all` over batches: each batch is one job; a batch's engine and law use the
    cores the jobs leave (one each with two jobs on two cores)."""
    out: list[RunResult | None] = [None] * len(specs)
    workers = max(1, min(jobs, len(batches)))
    threads = max(1, default_jobs() // workers)
    jobs_ = [(g, [specs[i] for i in g], timeseries_dir, threads) for g in batches]

    def done(pairs: list[tuple[int, RunResult]]) -> None:
        with deferred():
            for i, r in pairs:
                out[i] = r
                if on_result is not None:
                    on_result(i, r)
                progress.finished(i + 1, r, serial=False)

    if workers <= 1:
        for job in jobs_:
            done(_execute_batch(job))
        return [r for r in out if r is not None]
    ctx = pool_context()
    pool = ctx.Pool(workers, initializer=worker_init, initargs=(os.getpid(),))
    try:
        for pairs in pool.imap_unordered(_execute_batch, jobs_):
            done(pairs)
    except BaseException:
        pool.terminate()
        raise
    finally:
        pool.close()
        pool.join()
    return [r for r in out if r is not None]
