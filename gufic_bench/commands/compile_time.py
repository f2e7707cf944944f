"""What compiling the control law costs a user: a fresh interpreter does the same 0.1 s run
(100 steps at 1 ms) twice, first with numba's cache empty (a first run after an install), then
again with the cache filled (every later command).

In each interpreter the run is done twice in a row; the first pays the JIT (compiling, or
loading from the cache: the law, the maths it calls, the adapter's compiled helpers), the second
nothing, so their difference is the JIT's cost.
The cache of these two runs lives in a temporary directory (``NUMBA_CACHE_DIR``), which is
removed afterwards; the user's own cache is neither read nor touched.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field

from gufic_bench.base.errors import BenchError
from gufic_bench.maths import jit

#: Simulated seconds of each timed run.
SHORT_RUN_S = 0.1

_RUN = """
import dataclasses, json, sys, time
from gufic_bench.commands.compile_time import listen
split = listen()
from gufic_bench.run.runner import RunSpec, run
from gufic_bench.config.scenario import load_scenario
sc = dataclasses.replace(load_scenario(sys.argv[1]), duration=float(sys.argv[4]))
for _ in range(2):
    t0 = time.perf_counter()
    r = run(RunSpec(sc, sys.argv[3], sys.argv[2]))
    print(time.perf_counter() - t0)
    if r.status != "ok":
        sys.exit(1)
print(json.dumps(split))
"""

#: Where a compiled function's own compile time is booked (by the module that defines it).
GROUPS = (
    ("the laws", ("gufic_bench.controllers", "gufic_bench.maths.se3", "gufic_bench.maths.fields",
                  "gufic_bench.maths.tanks", "gufic_bench.maths.linalg")),
    ("the engine's snapshot and step", ("gufic_bench.backends", "gufic_bench.seam.contact_summary")),
    ("the fused loop, record and checks", ("gufic_bench.run.fused", "gufic_bench.run.runner",
                                           "gufic_bench.run.lockstep")),
    ("g_d(t) and the F/T filter", ("gufic_bench.trajectories", "gufic_bench.maths.filters")),
    ("the IK and the rest of the package", ("gufic_bench",)),
    ("numba's own (numpy and string implementations)", ("",)),
)  # fmt: skip


def listen() -> dict[str, float]:
    """Book every numba compilation of this process from now on to :data:`GROUPS` (each
    function's own CPU time, its callees' compilations taken out: CPU seconds, which another
    tenant of the machine does not inflate as it does wall seconds); the dict fills as it
    runs, its key ``_count`` counting the functions compiled."""
    from numba.core import event

    split: dict[str, float] = {}
    stack: list[list] = []

    class Listener(event.Listener):
        def on_start(self, ev) -> None:
            d = ev.data.get("dispatcher")
            module = getattr(getattr(d, "py_func", None), "__module__", "") or ""
            stack.append([module, time.process_time(), 0.0])

        def on_end(self, ev) -> None:
            module, t0, children = stack.pop()
            dt = time.process_time() - t0
            if stack:
                stack[-1][2] += dt
            group = next(name for name, prefixes in GROUPS
                         if any(module.startswith(p) for p in prefixes))  # fmt: skip
            split[group] = split.get(group, 0.0) + dt - children
            split["_count"] = split.get("_count", 0) + 1  # functions compiled (not seconds)

    event.register("numba:compile", Listener())
    return split


@dataclass(frozen=True)
class CompileTime:
    """Seconds of a short run in a fresh interpreter, without and with numba's cache."""

    first_run_s: float  #: wall time of the whole command, cache empty
    cached_run_s: float  #: the same, cache filled
    compile_s: float  #: JIT with the cache empty: compiling
    cache_load_s: float  #: JIT with the cache filled: loading the compiled code
    #: The first run's compile time by what was compiled (:data:`GROUPS`), seconds.
    split: dict = field(default_factory=dict)
    #: Functions numba compiled (cache misses) with the cache empty, and with it filled.
    compiled: tuple[int, int] = (0, 0)


def measure_compile_time(scenario: str, backend: str, controller: str) -> CompileTime | None:
    """The first and the cached run's wall time, or None when the laws run uncompiled."""
    if not jit.COMPILED:
        return None
    with tempfile.TemporaryDirectory(prefix="gufic_bench_numba_") as cache:
        env = dict(os.environ, NUMBA_CACHE_DIR=cache)
        times, jit_s, splits, counts = [], [], [], []
        for _ in range(2):
            t0 = time.perf_counter()
            res = subprocess.run(
                [sys.executable, "-c", _RUN, scenario, backend, controller, str(SHORT_RUN_S)],
                env=env, capture_output=True, text=True,
            )  # fmt: skip
            if res.returncode != 0:
                raise BenchError(f"compile-time run ({backend}, {controller}) failed:\n"
                                 + res.stderr[-2000:])  # fmt: skip
            times.append(time.perf_counter() - t0)
            lines = res.stdout.split("\n")
            out = [x for x in lines if x.strip()]
            first, second = (float(x) for x in out[-3:-1])
            split = json.loads(out[-1])
            counts.append(int(split.pop("_count", 0)))
            splits.append(split)
            jit_s.append(first - second)
    return CompileTime(times[0], times[1], jit_s[0], jit_s[1], splits[0], (counts[0], counts[1]))
