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

import os
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass

from gufic_bench import jit
from gufic_bench.errors import BenchError

#: Simulated seconds of each timed run.
SHORT_RUN_S = 0.1

_RUN = """
import dataclasses, sys
from numba.core import event
from gufic_bench.runner import RunSpec, run
from gufic_bench.scenario import load_scenario
import time
compiled = []
class Count(event.Listener):
    def on_start(self, ev): compiled.append(1)
    def on_end(self, ev): pass
event.register("numba:compile", Count())
sc = dataclasses.replace(load_scenario(sys.argv[1]), duration=float(sys.argv[4]))
for _ in range(2):
    t0 = time.perf_counter()
    r = run(RunSpec(sc, sys.argv[3], sys.argv[2]))
    print(time.perf_counter() - t0)
    if r.status != "ok":
        sys.exit(1)
print(len(compiled))
"""


@dataclass(frozen=True)
class CompileTime:
    """Seconds of a short run in a fresh interpreter, without and with numba's cache."""

    first_run_s: float  #: wall time of the whole command, cache empty
    cached_run_s: float  #: the same, cache filled
    compile_s: float  #: JIT with the cache empty: compiling
    cache_load_s: float  #: JIT with the cache filled: loading the compiled code
    #: Functions numba compiled (cache misses) with the cache empty, and with it filled.
    compiled: tuple[int, int] = (0, 0)


def measure_compile_time(scenario: str, backend: str, controller: str) -> CompileTime | None:
    """The first and the cached run's wall time, or None when the laws run uncompiled."""
    if not jit.COMPILED:
        return None
    with tempfile.TemporaryDirectory(prefix="gufic_bench_numba_") as cache:
        env = dict(os.environ, NUMBA_CACHE_DIR=cache)
        times, jit_s, counts = [], [], []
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
            first, second, n = res.stdout.split()[-3:]
            jit_s.append(float(first) - float(second))
            counts.append(int(n))
    return CompileTime(times[0], times[1], jit_s[0], jit_s[1], (counts[0], counts[1]))
