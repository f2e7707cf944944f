"""Compilation of the control laws: :func:`jit` compiles a function with numba when numba is
installed (``nopython`` mode, cached on disk), and leaves it a plain Python function otherwise.

One source: the law a reader checks against the paper is the code that runs, compiled or not.
``NUMBA_DISABLE_JIT=1`` runs every such function as plain Python (numba's own switch; the tests
run both ways). Without numba the package works uncompiled and says so once, on stderr.

The cache lives in ``gufic_bench/__pycache__/numba-<hash>/`` (or ``NUMBA_CACHE_DIR`` when it
is set), so a second run, and every run forked by ``--jobs`` or sent to a Dask worker, loads the
compiled law instead of compiling it again (docs/speed.md). ``<hash>`` is that of every source
file of the package and its adapters that compiles code: numba checks only the file that defines
a cached function, so a changed function it calls (in another file) would otherwise be run from
the old compiled code.
"""

from __future__ import annotations

import hashlib
import importlib.util
import os
import re
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any, TypeVar

F = TypeVar("F", bound=Callable[..., Any])

try:
    import numba as _numba
except ModuleNotFoundError:  # the package works without it, uncompiled
    _numba = None

#: Whether the laws run compiled (numba importable and not disabled).
COMPILED = _numba is not None and os.environ.get("NUMBA_DISABLE_JIT", "0") in ("", "0")


#: What marks a file that compiles code: a ``@jit`` decorator or a ``jit(...)`` call.
_COMPILES = re.compile(rb"@(?:\w+\.)?jit\b|\bjit\(")


def _compiled_sources() -> list[Path]:
    """The source files of gufic_bench and of its adapters (gufic_bench.backends) that compile
    code with :func:`jit`."""
    roots = [Path(__file__).resolve().parents[1]]
    spec = importlib.util.find_spec("gufic_bench.backends")
    roots += [Path(p) for p in (spec.submodule_search_locations or [])] if spec else []
    files = sorted({f for r in roots for f in r.rglob("*.py")})
    return [f for f in files if _COMPILES.search(f.read_bytes())]


def cache_dir() -> Path:
    """Where this version of the compiled code is cached: a folder named after the hash of
    :func:`_compiled_sources` in the package's ``__pycache__``."""
    h = hashlib.sha256()
    for f in _compiled_sources():
        h.update(f.name.encode())
        h.update(f.read_bytes())
    return Path(__file__).resolve().parents[1] / "__pycache__" / f"numba-{h.hexdigest()[:16]}"


if COMPILED and not os.environ.get("NUMBA_CACHE_DIR"):
    _numba.config.CACHE_DIR = str(cache_dir())
_warned = False
#: What the first compile of a command says (once: the flag lives in memory shared with the
#: processes the command forks, so its workers do not say it again).
COMPILE_NOTICE = (
    "gufic_bench: note: compiling the control laws for this machine, once after an install or "
    "an upgrade (15-25 s on two idle cores, a minute or more on a loaded machine); numba "
    "caches them for every later command, and the time is kept out of steps/s (column compile_s)"
)


#: Seconds between two progress lines while numba compiles (the first after this long too).
PROGRESS_S = 5.0
#: The package's compiled functions, in the order they were defined (:func:`jit`): how far a
#: first compile is, counted in them.
DEFINED: list[Any] = []
#: Whether the compile's progress lines are said (a command's ``--quiet`` turns them off:
#: :func:`show_progress`).
PROGRESS = True


def show_progress(enabled: bool) -> None:
    """Say the compile's progress lines or not (set before a command forks its workers)."""
    global PROGRESS
    PROGRESS = enabled


class _JitClock:
    """Seconds this process spent in numba's compiler, compiling or loading from its cache (a
    listener of numba's ``numba:compiler_lock`` event, nested calls counted once); the notice of
    the first real compile (event ``numba:compile``, a cache miss); and, while a compile goes on,
    a progress line every :data:`PROGRESS_S` seconds: how many of the package's compiled
    functions imported so far this process has compiled and which one it is compiling (one line per interval
    for the command and the workers it forks together)."""

    def __init__(self) -> None:
        self.total = 0.0
        self._depth = 0
        self._t0 = 0.0
        import multiprocessing

        self.said = multiprocessing.RawValue("b", 0)
        # when the last progress line was said (time.time(), shared with the forked workers)
        self.last_line = multiprocessing.RawValue("d", 0.0)
        self.compiled: set[int] = set()
        self._since = 0.0

    def compiling(self, dispatcher) -> None:
        """numba starts compiling ``dispatcher`` (a cache miss): count it, and say how far this
        process's compile is when the command's last line is :data:`PROGRESS_S` old."""
        now = time.time()
        if not self.compiled:
            self._since = now
            if self.last_line.value == 0.0:  # the notice starts the clock
                self.last_line.value = now
        self.compiled.add(id(dispatcher))
        if not PROGRESS or now - self.last_line.value < PROGRESS_S:
            return
        self.last_line.value = now
        py = getattr(dispatcher, "py_func", None)
        what = f"{py.__module__}.{py.__qualname__}" if py is not None else "?"
        ours = sum(1 for d in DEFINED if id(d) in self.compiled)
        from gufic_bench.base.streams import say

        say(f"gufic_bench: compiling: {ours} of the {len(DEFINED)} compiled functions imported so "
            f"far done or under way after {now - self._since:.0f} s, now {what}")  # fmt: skip

    def install(self) -> None:
        from numba.core import event

        clock = self

        class Lock(event.Listener):
            def on_start(self, ev) -> None:
                if clock._depth == 0:
                    clock._t0 = time.perf_counter()
                clock._depth += 1

            def on_end(self, ev) -> None:
                clock._depth -= 1
                if clock._depth == 0:
                    clock.total += time.perf_counter() - clock._t0

        class Compile(event.Listener):
            def on_start(self, ev) -> None:
                if not clock.said.value:
                    clock.said.value = 1
                    from gufic_bench.base.streams import say

                    say(COMPILE_NOTICE)  # inside numba's compile: never raises
                data = ev.data if isinstance(ev.data, dict) else {}
                clock.compiling(data.get("dispatcher"))

            def on_end(self, ev) -> None:
                pass

        event.register("numba:compiler_lock", Lock())
        event.register("numba:compile", Compile())


_clock: _JitClock | None = None
if COMPILED:
    try:
        _clock = _JitClock()
        _clock.install()
    except (ImportError, AttributeError, OSError):  # another numba: no clock, no notice
        _clock = None


def compiled_now() -> bool:
    """Whether this process, or one it forked, compiled a law (a cache miss) since it started."""
    return bool(_clock is not None and _clock.said.value)


def jit_seconds() -> float:
    """Seconds this process has spent in numba's compiler so far (0 when uncompiled): a run
    leaves this out of its wall time and reports it as ``compile_s``."""
    return _clock.total if _clock is not None else 0.0


def jit(fn: F) -> F:
    """``fn`` compiled by numba (nopython, cached, no fast-math: the results are the IEEE ones
    of the plain Python code), or ``fn`` itself without numba."""
    if _numba is None:
        _say_once()
        return fn
    compiled = _numba.njit(cache=True, fastmath=False, nogil=True)(fn)
    DEFINED.append(compiled)
    return compiled  # type: ignore[return-value]


def _say_once() -> None:
    global _warned
    if not _warned:
        _warned = True
        print("gufic_bench: numba is not installed; the control laws run uncompiled "
              "(pip install numba for the compiled speed)", file=sys.stderr)  # fmt: skip


def version() -> str:
    """numba's version, 'not installed', or 'disabled' (NUMBA_DISABLE_JIT)."""
    if _numba is None:
        return "not installed"
    return _numba.__version__ if COMPILED else f"{_numba.__version__} (disabled)"
