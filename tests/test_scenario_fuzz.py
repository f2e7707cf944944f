"""Property: the scenario loader, fed random documents built around the real schema, either
accepts them or raises the benchmark's own ScenarioError naming the file and a key; never an
unrelated exception. The same holds for what the MuJoCo adapter and the controllers read."""

from __future__ import annotations

import copy
import tomllib

from gufic_bench.backends.drake.backend import DrakeBackend
from gufic_bench.backends.mujoco.backend import MujocoBackend
from gufic_bench.backends.pybullet.backend import PybulletBackend
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from gufic_bench.base.errors import ScenarioError
from gufic_bench.base.paths import SCENARIO_DIR
from gufic_bench.config.contact import load_library
from gufic_bench.config.scenario import parse_scenario
from gufic_bench.controllers import make_controller

FILE = "fuzz.toml"
#: The shipped scenarios, one with the contact models written out in full (as older files did).
BASES = [
    tomllib.loads((SCENARIO_DIR / f"{n}.toml").read_text()) for n in ("plane_circle", "sphere_line")
]
BASES[1]["contact"] = {e: {"default": m.default, "models": {k: dict(v) for k, v in m.models.items()}}
                       for e, m in load_library().items()}  # fmt: skip


def paths(doc, prefix=()):
    """Every key path of a nested document, tables and leaves, list items included."""
    out = []
    items = (
        doc.items() if isinstance(doc, dict) else enumerate(doc) if isinstance(doc, list) else []
    )
    for k, v in items:
        out.append((*prefix, k))
        out += paths(v, (*prefix, k))
    return out


scalars = st.one_of(
    st.none(),
    st.booleans(),
    st.integers(-(10**6), 10**6),
    st.floats(allow_nan=True, allow_infinity=True),
    st.text(max_size=8),
)
values = st.recursive(
    scalars, lambda inner: st.lists(inner, max_size=4) | st.dictionaries(st.text(max_size=6), inner, max_size=3),
    max_leaves=8,
)  # fmt: skip


@st.composite
def documents(draw):
    doc = copy.deepcopy(draw(st.sampled_from(BASES)))
    for _ in range(draw(st.integers(1, 3))):
        path = draw(st.sampled_from(paths(doc) or [()]))
        if not path:
            continue
        parent = doc
        for k in path[:-1]:
            parent = parent[k]
        key = path[-1]
        op = draw(st.sampled_from(["replace", "delete", "add"]))
        if op == "replace":
            parent[key] = draw(values)
        elif op == "delete" and isinstance(parent, dict):
            del parent[key]
        elif op == "add" and isinstance(parent, dict):
            parent[draw(st.text(min_size=1, max_size=6))] = draw(values)
    return doc


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(documents())
def test_loader_accepts_or_explains(doc):
    try:
        sc = parse_scenario(doc, FILE)
        MujocoBackend.check_scene(sc.scene, None)
        PybulletBackend.check_scene(sc.scene, None)
        DrakeBackend.check_scene(sc.scene, None)
        for name in sc.controllers:
            make_controller(name, sc)
    except ScenarioError as exc:
        assert exc.file == FILE and exc.key, exc
        assert str(exc).startswith(f"{FILE}: key '")
