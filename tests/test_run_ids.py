"""One run-id scheme and one hash for the main command and ``sweep``: a sweep run's id is the
main command's id of its spec plus ``__`` and 12 hex digits of the hash of its variant; the
main command's ids are those of before; a sweep directory stored with the older ids resumes."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import pytest

from gufic_bench.base.paths import SCENARIO_DIR
from gufic_bench.commands.cli import main
from gufic_bench.config.scenario import load_scenario
from gufic_bench.orchestration import suite
from gufic_bench.run.identity import identity, sha
from gufic_bench.run.spec import RunSpec, row_run_id, run_id
from gufic_bench.sweep import load_sweep, stored
from gufic_bench.sweep.runs import spec_of

REPO = Path(__file__).resolve().parent.parent


def short_scenario(d: Path) -> Path:
    text = (SCENARIO_DIR / "plane_regulation.toml").read_text()
    for old, new in (
        ('name = "plane_regulation"', 'name = "reg"'),
        ("duration = 6.0", "duration = 0.05"),
    ):
        assert old in text
        text = text.replace(old, new, 1)
    (d / "reg.toml").write_text(text)
    return d / "reg.toml"


SWEEP = """name = "ids"
scenario = "reg.toml"
controllers = ["gufic", "gic"]
preset = ["published", "paper"]
ensemble = 2

[set]
"start.perturb_position_m" = 0.001

[[axis]]
key = "dt"
values = [0.001, 0.0005]
"""


def test_a_main_command_run_keeps_its_id():
    sc = load_scenario("plane_circle")
    assert RunSpec(sc, "gufic", "mujoco").run_id == "plane_circle__gufic__mujoco__published"
    assert RunSpec(sc, "gufic", "pybullet", None, "exact", 3).run_id == (
        "plane_circle__gufic__pybullet__rigid__exact__m003"
    )
    assert (
        run_id("plane_circle", "gic", "mujoco", None, "published")
        == "plane_circle__gic__mujoco__default"
    )
    row = {"scenario": "plane_circle", "controller": "gufic", "backend": "drake",
           "contact_model": "point_tamsi", "preset": "published", "member": 7.0}  # fmt: skip
    assert row_run_id(row) == "plane_circle__gufic__drake__point_tamsi__m007"


def test_a_sweep_run_id_is_the_main_command_id_of_its_spec_and_its_variant(tmp_path):
    short_scenario(tmp_path)
    (tmp_path / "ids.toml").write_text(SWEEP)
    sweep = load_sweep(tmp_path / "ids.toml")
    assert len(sweep.tasks) == 2 * 2 * 2 * 2  # dt x controllers x presets x members
    for t in sweep.tasks:
        assert t.variant == {"start.perturb_position_m": 0.001, "dt": t.axes["dt"]}
        spec = spec_of(t)
        assert spec.run_id == t.run_id
        plain = RunSpec(spec.scenario, t.controller, t.backend, t.contact_model, t.preset, t.member)
        assert t.run_id == f"{plain.run_id}__{sha(t.variant)[:12]}"
        assert identity(spec) == identity(plain) == t.identity  # the variant names, not identifies
    gufic = [t.run_id for t in sweep.tasks if t.controller == "gufic" and t.axes["dt"] == 0.001]
    hashed = sha({"dt": 0.001, "start.perturb_position_m": 0.001})[:12]
    assert gufic == [f"reg__gufic__mujoco__published__m000__{hashed}",
                     f"reg__gufic__mujoco__published__m001__{hashed}",
                     f"reg__gufic__mujoco__published__paper__m000__{hashed}",
                     f"reg__gufic__mujoco__published__paper__m001__{hashed}"]  # fmt: skip


def test_there_is_one_hash():
    assert stored.sha is sha and not hasattr(stored, "run_id")  # the store hashes with identity.sha
    defined = [p.relative_to(REPO).as_posix() for p in sorted((REPO / "gufic_bench").rglob("*.py"))
               if "\ndef sha(" in p.read_text()]  # fmt: skip
    assert defined == ["gufic_bench/run/identity.py"]
    sweep = load_sweep(REPO / "sweeps" / "causality.toml")
    t = sweep.tasks[0]
    assert t.scenario_sha256 == sha(t.doc)  # the sweep's hash of a variant is identity.sha
    assert t.run_id.endswith("__" + sha(t.variant)[:12])


def test_the_committed_sweep_tables_have_the_ids_the_code_makes():
    sweep = load_sweep(REPO / "sweeps" / "causality.toml")
    with open(REPO / "results" / "studies" / "causality" / "sweep.csv", newline="") as f:
        committed = [r["run_id"] for r in csv.DictReader(f)]
    assert sorted(committed) == sorted(t.run_id for t in sweep.tasks)
    assert "plane_circle__gufic__mujoco__published__4181fe794496" in committed


def test_the_committed_sweep_tables_have_the_columns_of_the_one_writer():
    """Every study's sweep.csv: its axes, the summary columns, run_id, in the writer's order
    (docs/reorder_sweep_columns.py); the studies but convergence_paper predate compile_s, which
    they lack."""
    from gufic_bench.store.results import summary_frame

    tables = sorted((REPO / "results" / "studies").glob("*/sweep.csv"))
    assert len(tables) == 10
    for table in tables:
        axes = [a["key"] for a in json.loads((table.parent / "manifest.json").read_text())["axes"]]
        with open(table, newline="") as f:
            header = next(csv.reader(f))
        columns = list(summary_frame([], axes, run_ids=True).columns)
        assert header == [c for c in columns if c in header], table
        newer = table.parent.name == "convergence_paper"
        assert set(columns) - set(header) == (set() if newer else {"compile_s"}), table


def test_a_sweep_whose_longest_run_id_is_too_long_for_a_file_name_is_refused(tmp_path, monkeypatch):
    """The check before the variants are built counts the preset, the member and the variant."""
    from gufic_bench.base.errors import ScenarioError
    from gufic_bench.store import outdir

    short_scenario(tmp_path)
    (tmp_path / "ids.toml").write_text(SWEEP)
    longest = max(len(t.run_id.encode()) for t in load_sweep(tmp_path / "ids.toml").tasks)
    assert longest == len(b"reg__gufic__mujoco__published__paper__m001__0123456789ab")
    monkeypatch.setattr(outdir, "MAX_RUN_ID", longest - 1)
    with pytest.raises(ScenarioError, match=f"run ids of at most {longest - 1} bytes"):
        load_sweep(tmp_path / "ids.toml")
    monkeypatch.setattr(outdir, "MAX_RUN_ID", longest)
    assert len(load_sweep(tmp_path / "ids.toml").tasks) == 16


def old_record(rec: dict, task, run_id: str) -> dict:
    """Manifest entry ``rec`` of ``task`` as gufic_bench before the one store kept it, in
    ``DIR/runs/<id>.json`` (without ``member``, as the oldest scheme's)."""
    return {
        "run_id": run_id, "scenario": task.scenario, "axes": task.axes, "backend": task.backend,
        "contact_model": task.contact_model, "controller": task.controller,
        "preset": task.preset, "scenario_sha256": task.scenario_sha256,
        "identity": rec["identity"], "summary": rec["summary"],
        "engine_versions": {"mujoco": "3"}, "error": False, "host": "h", "elapsed_s": 0.1,
        "finished_utc": "2026-01-01T00:00:00+00:00",
    }  # fmt: skip


def test_an_older_sweep_directory_is_read_converted_and_resumed(tmp_path, monkeypatch, capsys):
    """A sweep directory of an older gufic_bench (``DIR/runs/<id>.json``, ids of the run-id
    scheme or of an older one): its records are converted into the manifest's entries and
    reused while their identity is unchanged; the older layout is gone once it is resumed."""
    short_scenario(tmp_path)
    sweep_file = tmp_path / "ids.toml"
    sweep_file.write_text(SWEEP.replace('preset = ["published", "paper"]\nensemble = 2\n', ""))
    out = tmp_path / "out"
    args = ["sweep", str(sweep_file), "--out", str(out), "--jobs", "1", "--quiet"]
    assert main(args) == 0
    tasks = load_sweep(sweep_file).tasks
    m = json.loads((out / "manifest.json").read_text())
    assert [r["run_id"] for r in m["runs"]] == [t.run_id for t in tasks]
    table = (out / "sweep.csv").read_text()
    # As an older gufic_bench stored them: the first two under a hash of their parameters,
    # the others under their run ids; its manifest had no runs and was marked partial.
    (out / "runs").mkdir()
    old_ids = {}
    for i, (t, rec) in enumerate(zip(tasks, m["runs"], strict=True)):
        older = f"reg__{t.controller}__{t.backend}__{t.contact_model}__{i:012x}"
        rid = older if i < 2 else t.run_id
        old = old_ids[t.run_id] = old_record(rec, t, rid)
        if i == 0:  # one whose identity is no longer the task's: it runs again
            old["identity"] = old["identity"] | {"version": "0", "sha256": "0"}
        (out / "runs" / f"{rid}.json").write_text(json.dumps(old))
    (out / "runs" / "garbled.json").write_text("{")
    for key in ("runs", "unused_runs", "missing", "table"):
        del m[key]
    (out / "manifest.json").write_text(json.dumps(m | {"partial": True}))
    (out / "sweep.csv").unlink()
    ran: list[str] = []
    real = suite.run

    def counting(spec, **kw):
        ran.append(spec.run_id)
        return real(spec, **kw)

    monkeypatch.setattr(suite, "run", counting)
    capsys.readouterr()
    assert main(args) == 0
    err = capsys.readouterr().err
    assert ran == [tasks[0].run_id]
    assert (f"{len(tasks)} runs stored by an older gufic_bench in {out}/runs/ read and converted "
            "(2 under ids of an older scheme, each now under its run's id); 1 files there are "
            "no run of this sweep and are not kept") in err, err  # fmt: skip
    assert f"1 stored runs run again: {tasks[0].run_id} (the gufic_bench version changed)" in err
    assert sorted(p.name for p in out.iterdir()) == ["figures", "manifest.json", "sweep.csv"]
    m = json.loads((out / "manifest.json").read_text())
    assert [r["run_id"] for r in m["runs"]] == [t.run_id for t in tasks] and not m["partial"]
    for t, rec in zip(tasks[1:], m["runs"][1:], strict=True):
        assert rec["member"] is None and rec["identity"] == t.identity and rec["axes"] == t.axes
        assert rec["stored_as"] == f"runs/{old_ids[t.run_id]['run_id']}.json"
        assert rec["summary"] == old_ids[t.run_id]["summary"] and rec["timeseries"] is None
    assert "stored_as" not in m["runs"][0]  # run again, now
    counts = m["counts"]
    assert (counts["from_cache"], counts["ran_now"]) == (len(tasks) - 1, 1)
    lines = table.splitlines()
    assert (out / "sweep.csv").read_text().splitlines()[0] == lines[0]
    assert (out / "sweep.csv").read_text().splitlines()[2:] == lines[2:]  # reused: the same rows
    ran.clear()
    assert main(args) == 0  # and once converted, nothing runs or is converted again
    assert ran == [] and "older gufic_bench" not in capsys.readouterr().err
