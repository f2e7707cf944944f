"""Third-party surface kinds on every engine: two kinds defined here, in the test file, and
registered as an installed distribution registers them: an inclined slab given by a point on its
top face and its normal, and a step (non-convex: two convex pieces). Each is built by MuJoCo,
PyBullet and Drake from its convex pieces, passes the equivalence report (same pose, same signed
distance), and a run on it has status ok on all three engines."""

from __future__ import annotations

import math
import re
import tomllib
from dataclasses import dataclass

import numpy as np
import pytest

from gufic_bench.base.errors import ScenarioError
from gufic_bench.base.paths import SCENARIO_DIR
from gufic_bench.base.registry import SURFACES
from gufic_bench.commands.cli import main
from gufic_bench.config.scenario import load_scenario
from gufic_bench.maths.se3 import rotation_zyx_deg
from gufic_bench.surfaces.base import Surface
from gufic_bench.surfaces.geometry import (
    box_vertices,
    checked_pieces,
    inside_pieces,
    piece_names,
    prism_vertices,
    surface_of,
)

# --- the third party's code ------------------------------------------------------------------


def _frame_from_normal(n: np.ndarray) -> np.ndarray:
    """A rotation whose z column is the unit normal ``n``, x the world x projected on the plane
    (the world y when the normal is along x)."""
    z = n / np.linalg.norm(n)
    ref = np.array([1.0, 0.0, 0.0]) if abs(z[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    x = ref - (ref @ z) * z
    x /= np.linalg.norm(x)
    return np.column_stack((x, np.cross(z, x), z))


def _box_sdf(x: np.ndarray, half: np.ndarray, centre: np.ndarray) -> np.ndarray:
    q = np.abs(x - centre) - half
    return np.linalg.norm(np.maximum(q, 0.0), axis=1) + np.minimum(q.max(axis=1), 0.0)


@dataclass(frozen=True, eq=False)
class InclinedSlab(Surface):
    """A slab whose top face passes through ``center`` with outward normal ``normal``:
    ``half_extent`` (m) along the face, ``thickness`` (m) below it."""

    kind = "slab"
    normal: tuple[float, float, float] = (0.0, 0.0, 1.0)
    half_extent: tuple[float, float] = (0.0, 0.0)
    thickness: float = 0.0

    @classmethod
    def read(cls, r, name, center, R) -> InclinedSlab:
        if not np.array_equal(R, np.eye(3)):
            raise r.fail("rotation_zyx_deg", "no orientation key: the normal gives it")
        n = np.array(r.vector("normal", 3))
        if np.linalg.norm(n) < 1e-9:
            raise r.fail("normal", "a non-zero vector")
        return cls(name, center, _frame_from_normal(n), tuple(n / np.linalg.norm(n)),
                   r.vector("half_extent", 2, positive=True), r.number("thickness", positive=True))  # fmt: skip

    @classmethod
    def example(cls) -> InclinedSlab:
        n = np.array([math.sin(0.4), 0.2, math.cos(0.4)])
        return cls("surface", (0.5, 0.05, 0.1), _frame_from_normal(n), tuple(n / np.linalg.norm(n)),
                   (0.2, 0.15), 0.03)  # fmt: skip

    def _half(self) -> np.ndarray:
        return np.array([*self.half_extent, 0.5 * self.thickness])

    def local_signed_distance(self, x):
        return _box_sdf(x, self._half(), np.array([0.0, 0.0, -0.5 * self.thickness]))

    def convex_pieces(self):
        return (box_vertices(self._half(), (0.0, 0.0, -0.5 * self.thickness)),)


@dataclass(frozen=True, eq=False)
class Step(Surface):
    """A stair step, non-convex: across x ∈ [−length, length] (y ∈ ±half_width), a lower tread
    at z = 0 for x < 0 and an upper tread at z = rise for x ≥ 0, solid down to z = −depth."""

    kind = "step"
    length: float = 0.0
    half_width: float = 0.0
    rise: float = 0.0
    depth: float = 0.0

    @classmethod
    def read(cls, r, name, center, R) -> Step:
        return cls(name, center, R, *(r.number(k, positive=True)
                                     for k in ("length", "half_width", "rise", "depth")))  # fmt: skip

    @classmethod
    def example(cls) -> Step:
        return cls("surface", (0.5, 0.0, 0.05), rotation_zyx_deg(25.0, 10.0, -5.0),
                   0.15, 0.12, 0.04, 0.03)  # fmt: skip

    def _profile(self) -> np.ndarray:
        """The L-shaped outline in the x-z plane, counter-clockwise."""
        a, h, t = self.length, self.rise, self.depth
        return np.array([(-a, -t), (a, -t), (a, h), (0.0, h), (0.0, 0.0), (-a, 0.0)])

    def local_signed_distance(self, x):
        """The profile's exact 2-D signed distance extruded along y:
        min(max(d₂, d_y), 0) + ‖max((d₂, d_y), 0)‖, d_y = |y| − half_width."""
        return _extruded(self._profile(), self.half_width, x)

    def convex_pieces(self):
        a, w, h, t = self.length, self.half_width, self.rise, self.depth
        lower = box_vertices((a, w, 0.5 * t), (0.0, 0.0, -0.5 * t))
        upper = box_vertices((0.5 * a, w, 0.5 * h), (0.5 * a, 0.0, 0.5 * h))
        return (lower, upper)


@dataclass(frozen=True, eq=False)
class Wedge(Surface):
    """A wedge: a right triangle in x-z (base 2·length, height ``height`` at x = length) swept
    over y ∈ ±half_width (one convex piece that is not a box: Bullet's GJK has work to do)."""

    kind = "wedge"
    length: float = 0.0
    height: float = 0.0
    half_width: float = 0.0

    @classmethod
    def read(cls, r, name, center, R) -> Wedge:
        return cls(name, center, R, *(r.number(k, positive=True)
                                     for k in ("length", "height", "half_width")))  # fmt: skip

    @classmethod
    def example(cls) -> Wedge:
        return cls("surface", (0.5, 0.0, 0.05), rotation_zyx_deg(-30.0, 10.0, 5.0), 0.15, 0.05, 0.1)

    def _triangle(self) -> np.ndarray:
        """The cross-section, its frame's origin inside: the base at z = −height/3."""
        a, h = self.length, self.height
        return np.array([(-a, -h / 3), (a, -h / 3), (a, 2 * h / 3)])

    def local_signed_distance(self, x):
        """The triangle's exact 2-D signed distance extruded along y (as the step's)."""
        return _extruded(self._triangle(), self.half_width, x)

    def convex_pieces(self):
        return (prism_vertices(self._triangle(), self.half_width),)


def _extruded(poly: np.ndarray, half_width: float, x: np.ndarray) -> np.ndarray:
    """The exact signed distance of the polygon ``poly`` (x-z, any winding) swept over
    y ∈ ±half_width."""
    xz = x[:, [0, 2]]
    d2 = np.full(len(x), np.inf)
    inside = np.zeros(len(x), dtype=bool)
    for a, b in zip(poly, np.roll(poly, -1, axis=0), strict=True):
        e, w = b - a, xz - a
        t = np.clip((w @ e) / (e @ e), 0.0, 1.0)
        d2 = np.minimum(d2, np.linalg.norm(w - t[:, None] * e, axis=1))
        crosses = (a[1] > xz[:, 1]) != (b[1] > xz[:, 1])
        at = a[0] + (xz[:, 1] - a[1]) * e[0] / np.where(e[1] == 0, 1.0, e[1])
        inside ^= crosses & (xz[:, 0] < at)
    d = np.stack((np.where(inside, -d2, d2), np.abs(x[:, 1]) - half_width), axis=1)
    return np.minimum(d.max(axis=1), 0.0) + np.linalg.norm(np.maximum(d, 0.0), axis=1)


ENTRY_POINTS = """\
[gufic_bench.surfaces]
slab = tests.test_surface_geometry:InclinedSlab
step = tests.test_surface_geometry:Step
wedge = tests.test_surface_geometry:Wedge
"""


@pytest.fixture
def kinds(tmp_path, monkeypatch):
    """An installed distribution that registers the two kinds above."""
    site = tmp_path / "site"
    dist = site / "shapes_bench-0.1.dist-info"
    dist.mkdir(parents=True)
    (dist / "METADATA").write_text("Metadata-Version: 2.1\nName: shapes-bench\nVersion: 0.1\n")
    (dist / "entry_points.txt").write_text(ENTRY_POINTS)
    monkeypatch.syspath_prepend(str(site))
    assert "slab" in SURFACES and "step" in SURFACES and "wedge" in SURFACES
    return tmp_path


# --- scenarios on the kinds -------------------------------------------------------------------

S15, C15 = math.sin(math.radians(15.0)), math.cos(math.radians(15.0))
#: tilted_plane_line's box (half size 0.2, 0.2, 0.015 turned 15° about y) as a slab.
SLAB = (
    '[surface]\nkind = "slab"\n'
    f"center = [{0.5 + 0.015 * S15!r}, 0.0, {0.11 + 0.015 * C15!r}]\n"
    f"normal = [{S15!r}, 0.0, {C15!r}]\nhalf_extent = [0.2, 0.2]\nthickness = 0.03\n"
)
#: plane_regulation's press point (0.5, 0, 0.125) on the upper tread, 5 cm from the riser.
STEP = (
    '[surface]\nkind = "step"\ncenter = [0.45, 0.0, 0.095]\nlength = 0.2\nhalf_width = 0.2\n'
    "rise = 0.03\ndepth = 0.03\n"
)


def _scenario(tmp_path, base: str, surface: str, duration: float):
    """Built-in scenario ``base`` with its box replaced by ``surface`` and the duration set."""
    text = (SCENARIO_DIR / f"{base}.toml").read_text()
    start, end = text.index("[surface]"), text.index("[trajectory]")
    assert 'kind = "box"' in text[start:end]
    kind = tomllib.loads(surface)["surface"]["kind"]
    text = text[:start] + surface + "\n" + text[end:]
    text = text.replace(f'name = "{base}"', f'name = "{base}_on_{kind}"')
    text = text.replace("duration = ", f"duration = {duration}\n# was: ", 1)
    path = tmp_path / f"{base}_on_{kind}.toml"
    path.write_text(text)
    return path


# --- the tests ---------------------------------------------------------------------------------


@pytest.mark.parametrize("kind", ["slab", "step", "wedge"])
def test_the_pieces_and_the_signed_distance_are_one_solid(kinds, kind):
    s = SURFACES.load(kind).example()
    pieces = checked_pieces(s)
    assert pieces is not None
    for p in pieces:  # every vertex lies in the solid or on its surface
        assert s.local_signed_distance(p).max() <= 1e-12
    rng = np.random.default_rng(1)
    x = rng.uniform(-0.25, 0.25, size=(4000, 3))
    d, hull = s.local_signed_distance(x), inside_pieces(pieces, x)
    far = np.abs(d) > 1e-9
    assert np.array_equal(d[far] < 0, hull[far] < 0)  # inside one form iff inside the other


@pytest.mark.parametrize("kind", ["slab", "step", "wedge"])
def test_the_third_party_kinds_keep_the_testing_kits_contract(kinds, kind):
    from gufic_bench.testing.contracts import check_surface_geometry, check_surface_kind

    check_surface_kind(kind)
    assert check_surface_geometry(kind)


def test_the_step_is_not_its_convex_hull():
    s = Step("s", (0.0, 0.0, 0.0), np.eye(3), 0.15, 0.12, 0.04, 0.03)
    corner = np.array([[-0.005, 0.0, 0.02]])  # above the lower tread, 5 mm from the riser
    assert s.local_signed_distance(corner)[0] == pytest.approx(0.005, abs=1e-15)
    assert inside_pieces(s.convex_pieces(), corner)[0] > 0  # outside both pieces
    from scipy.spatial import ConvexHull

    hull = ConvexHull(np.vstack(s.convex_pieces()))
    assert (hull.equations[:, :3] @ corner[0] + hull.equations[:, 3]).max() < 0  # inside the hull


def test_each_engine_builds_the_step_as_a_step_not_its_hull(kinds):
    from gufic_bench.backends import surface_equivalence as se

    s = Step("s", (0.4, 0.1, 0.05), rotation_zyx_deg(25.0, 10.0, -5.0), 0.15, 0.12, 0.04, 0.03)
    local = np.array([[-0.005, 0.0, 0.02], [-0.05, 0.03, 0.01], [0.05, -0.02, 0.06]])
    world = local @ s.R.T + np.asarray(s.center)
    truth = s.signed_distance(world) - se.PROBE_RADIUS
    for engine, (_, fn) in se.ENGINES.items():
        _, dist = fn(s, list(world))
        assert np.allclose(dist, truth, atol=1e-7), (engine, dist, truth)


def test_equivalence_covers_the_third_party_kinds_on_all_three_engines(kinds):
    from gufic_bench.backends.surface_equivalence import surface_rows

    rows = surface_rows(n=60, seed=3)
    for engine in ("MuJoCo", "PyBullet", "Drake"):
        for kind in ("slab", "step", "wedge", "box", "sphere", "cylinder"):
            mine = [r for r in rows if r[0] == f"{engine} surface '{kind}'"]
            checked = [r for r in mine if r[3] is not None]
            assert any("face points" in r[1] for r in checked), (engine, kind, mine)
            assert all(r[2] <= r[3] for r in checked), (engine, kind, mine)


def test_piece_names_map_back_to_their_surface():
    names = piece_names("step", 3)
    assert names == ["step", "step/1", "step/2"]
    assert [surface_of(n, ["step", "box"]) for n in [*names, "box", "floor", "box/x"]] == [
        "step", "step", "step", "box", None, None,
    ]  # fmt: skip


def test_every_engine_registers_each_piece_as_environment_geometry(kinds, tmp_path):
    from gufic_bench.backends.drake.backend import DrakeBackend
    from gufic_bench.backends.mujoco.backend import MujocoBackend
    from gufic_bench.backends.pybullet.backend import PybulletBackend

    path = _scenario(tmp_path, "plane_regulation", STEP, 1.0)
    sc = load_scenario(path).scene
    mj = MujocoBackend(sc)
    m = mj.model
    env = [m.geom(g).name for g in range(m.ngeom)
           if m.geom_bodyid[g] == 0 and m.geom_contype[g] == 1]  # fmt: skip
    assert env == ["floor", "surface", "surface/1"]
    for g in ("surface", "surface/1"):  # the tool-contact parameters, as a primitive surface gets
        assert m.geom(g).margin[0] == mj.contact.tool_margin
        assert np.allclose(m.geom(g).solref, mj.contact.tool_solref)
    pb = PybulletBackend(sc)
    try:
        assert pb.env_names == ("floor", "surface", "surface/1") and len(pb.env) == 3
    finally:
        pb.close()
    dk = DrakeBackend(sc)
    assert sorted(dk.world.environment.values()) == ["floor", "surface", "surface/1"]


@pytest.mark.slow
@pytest.mark.parametrize(
    ("base", "surface"),
    [("tilted_plane_line", SLAB), ("plane_regulation", STEP)],
    ids=["slab", "step"],
)
def test_a_run_on_a_third_party_kind_is_ok_on_every_engine_and_matches_the_box(
    kinds, tmp_path, capsys, base, surface
):
    """GIC on the kind and on the built-in box it stands in for (the slab is the tilted box;
    the step's upper tread is the box's top where the tool presses): status ok on MuJoCo,
    PyBullet and Drake, and the same figures on each engine."""
    import pandas as pd

    mine = _scenario(tmp_path, base, surface, 2.0)
    twin = tmp_path / f"{base}.toml"
    text = (SCENARIO_DIR / f"{base}.toml").read_text()
    twin.write_text(text.replace("duration = ", "duration = 2.0\n# was: ", 1))
    out = tmp_path / "out"
    args = ["--scenario", str(mine), "--scenario", str(twin), "--controller", "gic",
            "--backend", "mujoco,pybullet,drake", "--out", str(out), "--quiet", "--jobs", "2"]  # fmt: skip
    assert main(args) == 0, capsys.readouterr().err
    df = pd.read_csv(out / "summary.csv").set_index(["scenario", "backend"])
    kind = tomllib.loads(surface)["surface"]["kind"]
    assert set(df.status) == {"ok"} and len(df) == 6
    for engine in ("mujoco", "pybullet", "drake"):
        a, b = df.loc[(f"{base}_on_{kind}", engine)], df.loc[(base, engine)]
        assert a.first_contact_s < 1.5  # the tool reached the surface and pressed on it
        for m in ("trans_rmse_m", "force_rmse_n", "force_rmse_contact_n"):
            assert a[m] == pytest.approx(b[m], rel=0.01), (engine, m, a[m], b[m])


def test_a_kind_with_bad_pieces_is_refused_naming_the_surface(kinds, tmp_path):
    path = _scenario(tmp_path, "plane_regulation", STEP, 1.0)
    from dataclasses import replace

    from gufic_bench.backends.mujoco.backend import MujocoBackend

    @dataclass(frozen=True, eq=False)
    class FlatStep(Step):
        def convex_pieces(self):
            return (np.zeros((4, 3)),)  # four points at one place: no volume

    flat = FlatStep("surface", (0.5, 0.0, 0.1), np.eye(3), 0.1, 0.1, 0.03, 0.03)
    scene = replace(load_scenario(path).scene, surfaces=(flat,))
    with pytest.raises(ScenarioError) as err:
        MujocoBackend.check_scene(scene, None)
    assert err.value.key == "surface" and "span no volume" in err.value.expected


def test_equivalence_with_a_scenario_on_a_third_party_kind(kinds, tmp_path, capsys):
    path = _scenario(tmp_path, "plane_regulation", STEP, 1.0)
    assert main(["equivalence", "--quick", "--n", "5", "--scenario", str(path)]) == 0
    out = capsys.readouterr().out
    for engine in ("MuJoCo", "PyBullet", "Drake"):
        assert f"{engine} surface 'step' (scenario: surface)" in out
        assert f"{engine} surface 'slab'" in out
    for line in out.splitlines():  # check, quantity, value, tolerance, status: apart
        assert line.startswith("versions:") or len(re.split(r"\s{2,}", line.strip())) == 5, line


def test_the_slab_scenario_is_the_tilted_box(kinds, tmp_path):
    """The slab scenario's surface is the very solid of tilted_plane_line's box."""
    box = load_scenario("tilted_plane_line").scene.surfaces[0]
    slab = load_scenario(_scenario(tmp_path, "tilted_plane_line", SLAB, 1.0))
    s = slab.scene.surfaces[0]
    x = np.random.default_rng(0).uniform(-0.3, 0.3, (500, 3)) + np.asarray(box.center)
    assert s.kind == "slab"
    assert np.allclose(s.signed_distance(x), box.signed_distance(x), atol=1e-12)


def test_drake_hydroelastic_on_convex_pieces_keeps_coulombs_cone(kinds, tmp_path, capsys):
    """On a surface built from convex pieces, Drake's hydroelastic contact is audited with the
    piece's own face normal (a signed-distance query exactly on a convex face has no defined
    gradient): the cone holds and the audit is the box's."""
    import pandas as pd

    mine = _scenario(tmp_path, "plane_regulation", STEP, 1.5)
    twin = tmp_path / "plane_regulation.toml"
    text = (SCENARIO_DIR / "plane_regulation.toml").read_text()
    twin.write_text(text.replace("duration = ", "duration = 1.5\n# was: ", 1))
    out = tmp_path / "out"
    args = ["--scenario", str(mine), "--scenario", str(twin), "--controller", "gic",
            "--backend", "drake", "--contact-model", "hydroelastic", "--out", str(out),
            "--quiet", "--jobs", "2"]  # fmt: skip
    assert main(args) == 0, capsys.readouterr().err
    df = pd.read_csv(out / "summary.csv").set_index("scenario")
    assert set(df.status) == {"ok"}, df.reason
    a, b = df.loc["plane_regulation_on_step"], df.loc["plane_regulation"]
    assert a.cone_exceed_frac <= 0.01 and a.cone_ratio_max < 1.05, (a.cone_exceed_frac, a.cone_ratio_max)
    assert a.cone_ratio_max == pytest.approx(b.cone_ratio_max, rel=0.01)
