"""The controllers the documentation shows are whole and run as written: docs/plugins.md's
numpy law and docs/compiled.md's compiled law quote gufic_bench/examples/ line for line, and both
run a pressing scenario on MuJoCo. A hand-written batch kernel with gufic_bench 0.2's signature
is refused with the migration."""

from __future__ import annotations

import ast
import dataclasses
import re
from pathlib import Path

import numpy as np
import pytest

from gufic_bench.base.registry import CONTROLLERS
from gufic_bench.config.scenario import load_scenario
from gufic_bench.controllers.base import LAW_ARGS, Controller
from gufic_bench.controllers.compiled import jit

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = ROOT / "gufic_bench" / "examples"


def _code(path: Path) -> str:
    """A module's text after its docstring."""
    src = path.read_text()
    end = ast.parse(src).body[0].end_lineno
    return "\n".join(src.splitlines()[end:]).strip("\n") + "\n"


def _python_block(doc: str, after: str) -> str:
    """The first ```python block of ``doc`` after the heading ``after``."""
    text = (ROOT / "docs" / doc).read_text()
    m = re.search(r"```python\n(.*?)```", text[text.index(after) :], re.S)
    assert m, f"docs/{doc}: no python block after '{after}'"
    return m.group(1)


@pytest.mark.parametrize(
    ("doc", "heading", "example"),
    [
        ("plugins.md", "## A controller", "impedance.py"),
        ("compiled.md", "## A worked example", "pfc.py"),
    ],
)
def test_the_documented_controller_is_the_shipped_example_line_for_line(doc, heading, example):
    assert _python_block(doc, heading) == _code(EXAMPLES / example)


def _pressing(duration: float = 2.0):
    sc = load_scenario("plane_regulation")
    return dataclasses.replace(sc, duration=duration)


@pytest.fixture
def impedance(tmp_path, monkeypatch):
    """docs/plugins.md's controller, registered as an installed distribution registers it."""
    dist = tmp_path / "site" / "impedance_bench-0.1.dist-info"
    dist.mkdir(parents=True)
    (dist / "METADATA").write_text("Metadata-Version: 2.1\nName: impedance-bench\nVersion: 0.1\n")
    (dist / "entry_points.txt").write_text(
        "[gufic_bench.controllers]\nimpedance = gufic_bench.examples.impedance:Impedance\n"
    )
    monkeypatch.syspath_prepend(str(tmp_path / "site"))
    assert "impedance" in CONTROLLERS
    return "impedance"


@pytest.mark.parametrize("name", ["impedance", "pfc"])
def test_the_documented_controller_runs_and_presses(name, request):
    """Each example on plane_regulation (press 10 N on a plane), MuJoCo: ok, in contact within
    1.5 s, its channels recorded."""
    if name == "impedance":
        request.getfixturevalue("impedance")
    from gufic_bench.run.runner import run
    from gufic_bench.run.spec import RunSpec

    r = run(RunSpec(_pressing(), name, "mujoco"))
    assert r.status == "ok", r.reason
    assert r.metrics["first_contact_s"] < 1.5
    assert "e_pos" in r.config["channels"]
    assert np.isfinite(r.metrics["force_normal_rmse_contact_n"])


def test_a_batch_kernel_without_the_time_argument_is_refused_naming_the_migration():
    @jit
    def old_kernel(R, p, J, qd, M, bias, R_d, p_d, V_d, dV_d, f_m, fdot, P, S, O, ids, tau):
        pass

    class Old(Controller):
        name = "old"

        @classmethod
        def read_config(cls, r):
            return None

        def control(self, s):
            return s.bias

    Old.batch_kernel = old_kernel
    assert Old.has_batch_law()
    with pytest.raises(TypeError, match=r"controller 'old'.*takes 17.*must take 18.*leading t"):
        Old.law_kernel()
    assert len(LAW_ARGS) == 18
