"""While numba compiles, a command is never silent: a line every few seconds says how many of
the compiled functions imported so far are done and which one is being compiled (maths/jit.py)."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap

import pytest

from gufic_bench.maths import jit

pytestmark = pytest.mark.skipif(not jit.COMPILED, reason="numba compiles nothing here")


def _compile(tmp_path, quiet: bool) -> str:
    """A fresh module of two compiled functions, compiled with an empty cache and a progress
    line at every function; its stderr."""
    (tmp_path / "freshmod.py").write_text(textwrap.dedent(f"""
        from gufic_bench.maths import jit as J

        J.PROGRESS_S = 0.0
        J.show_progress({not quiet})

        @J.jit
        def inner(x):
            return x * 2.0

        @J.jit
        def outer(x):
            return inner(x) + 1.0

        assert outer(1.0) == 3.0
    """))
    env = os.environ | {"NUMBA_CACHE_DIR": str(tmp_path / "cache")}
    res = subprocess.run([sys.executable, "-c", "import freshmod"], cwd=tmp_path, env=env,
                         capture_output=True, text=True, timeout=300)  # fmt: skip
    assert res.returncode == 0, res.stderr
    return res.stderr


def test_a_compile_says_how_far_it_is_and_what_it_compiles(tmp_path):
    lines = [ln for ln in _compile(tmp_path, quiet=False).splitlines() if "compiling:" in ln]
    assert lines, "no progress line while compiling"
    assert any("freshmod.outer" in ln for ln in lines) and any("freshmod.inner" in ln for ln in lines)
    assert "2 of the 2 compiled functions imported so far" in lines[-1]


def test_quiet_keeps_the_compile_silent_but_for_its_notice(tmp_path):
    err = _compile(tmp_path, quiet=True)
    assert "compiling:" not in err
    assert "compiling the control laws" in err  # the one notice stays


def test_a_silent_progress_printer_leaves_the_compile_lines_to_the_command(monkeypatch):
    """A sweep runs its tasks through the suite with a Progress that prints nothing (its own
    lines come from the records): that must not silence numba's compile lines, which only a
    command's --quiet turns off."""
    from gufic_bench.orchestration.suite import Progress

    monkeypatch.setattr(jit, "PROGRESS", True)
    Progress(3, enabled=False)
    assert jit.PROGRESS
