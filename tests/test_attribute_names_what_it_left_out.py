"""``attribute`` on three engines whose default models include one declared non-physical
(MuJoCo's published contact, Signorini broken on purpose): the claims count 2 models, and the
output names the one left out and why, never a bare "of 2"."""

from __future__ import annotations

from gufic_bench.commands.cli import main
from tests.analysis_dirs import cells, result_dir

MODELS = (("mujoco", "published"), ("pybullet", "rigid"), ("drake", "point_tamsi"))


def test_of_2_on_three_engines_names_the_model_left_out(tmp_path, capsys):
    d = result_dir(tmp_path / "d", cells(models=MODELS, scenario="plane_circle"),
                   declared={("plane_circle", "mujoco", "published"): {"signorini": "a margin"}})  # fmt: skip
    assert main(["attribute", str(d)]) == 0
    out = capsys.readouterr().out
    assert "of 2" in out and "over 2 physically valid models" in out
    _, _, rest = out.partition("left out of the claims and the headline split (judged apart):")
    assert rest, out
    (named,) = [ln.strip() for ln in rest.splitlines()[1:] if ln.startswith("  ")][:1]
    assert named == "plane_circle: mujoco published: declared non-physical (signorini)"
