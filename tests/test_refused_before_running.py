"""Issue 21, refused before anything runs: each input is one a hostile new user tried, and each
ends in exit 2 with one line naming the file, key or option and what was expected, no
traceback and nothing run or written (items 2, 10, 11, 12, 13, 15 and 17)."""

from __future__ import annotations

import os
from importlib.metadata import EntryPoint
from pathlib import Path

import pytest

from gufic_bench.base import registry
from gufic_bench.base.paths import SCENARIO_DIR
from gufic_bench.commands.cli import main

BASE = (SCENARIO_DIR / "plane_regulation.toml").read_text()


def model_table(name: str) -> str:
    """A new MuJoCo contact model ``name`` with every key of the library's published model."""
    lib = (SCENARIO_DIR / "contact_models.toml").read_text()
    body = lib.split("[mujoco.models.published]", 1)[1].split("\n", 1)[1].split("\n[", 1)[0]
    return f"\n[contact.mujoco.models.{name}]\n{body.strip()}\n"


def variant(tmp_path: Path, old: str, new: str, name: str = "variant") -> Path:
    assert old in BASE, old
    path = tmp_path / f"{name}.toml"
    path.write_text(BASE.replace(old, new, 1).replace('name = "plane_regulation"', f'name = "{name}"'))
    return path


def one_error_line(capsys) -> str:
    err = [l for l in capsys.readouterr().err.splitlines() if l.strip()]
    assert len(err) == 1, err
    assert "Traceback" not in err[0]
    return err[0]


@pytest.fixture
def no_runs(monkeypatch):
    """Any run that starts fails the test: refusals must come before anything runs."""
    from gufic_bench.orchestration import suite

    monkeypatch.setattr(suite, "run", lambda *a, **k: pytest.fail("a run started"))


def refused(capsys, args: list[str], *needles: str) -> str:
    assert main(args) == 2
    line = one_error_line(capsys)
    for n in needles:
        assert n in line, line
    return line


# --- 2: run-id collisions ----------------------------------------------------------------------


def test_two_scenarios_with_one_name_are_refused_naming_both_files(tmp_path, capsys, no_runs):
    a = variant(tmp_path, "K_p = [2500.0, 2500.0, 1500.0]", "K_p = [2400.0, 2500.0, 1500.0]", "same")
    b = tmp_path / "other" / "same.toml"
    b.parent.mkdir()
    b.write_text(a.read_text().replace("2400.0", "2300.0"))
    out = tmp_path / "out"
    refused(capsys, ["--scenario", str(a), "--scenario", str(b), "--controller", "gic",
                     "--out", str(out)], str(a), str(b), "same__gic__mujoco__published")  # fmt: skip
    assert not out.exists()


def test_a_model_named_like_a_preset_suffix_is_refused_naming_both(tmp_path, capsys, no_runs):
    path = variant(tmp_path, '[contact.mujoco]\ndefault = "published"',
                   '[contact.mujoco]\ndefault = "published"\n' + model_table("published__paper"))
    line = refused(capsys, ["--scenario", str(path), "--controller", "gic", "--preset",
                            "published,paper", "--contact-model", "published,published__paper",
                            "--out", str(tmp_path / "o")], "variant__gic__mujoco__published__paper")  # fmt: skip
    assert "contact model published__paper, preset published" in line
    assert "contact model published, preset paper" in line


# --- 10: names too long for a file, --out that cannot be replaced by a rename ---------------------


def test_a_300_character_name_is_refused(tmp_path, capsys, no_runs):
    path = variant(tmp_path, "duration = 6.0", "duration = 0.01")
    path.write_text(path.read_text().replace('name = "variant"', f'name = "{"x" * 300}"'))
    refused(capsys, ["--scenario", str(path), "--out", str(tmp_path / "o")], "key 'name'",
            "at most 64 characters")  # fmt: skip


@pytest.mark.parametrize("out", [".", "..", "/"])
def test_an_out_that_a_rename_cannot_replace_is_refused(tmp_path, capsys, monkeypatch, no_runs, out):
    (tmp_path / "cwd").mkdir()
    monkeypatch.chdir(tmp_path / "cwd")
    refused(capsys, ["--scenario", "plane_regulation", "--out", out], "not the working directory")
    assert os.listdir(tmp_path / "cwd") == [] and sorted(os.listdir(tmp_path)) == ["cwd"]


@pytest.mark.parametrize("out", ["", "  "])
@pytest.mark.parametrize("command", [[], ["sweep", "sweeps/convergence.toml"]])
def test_an_empty_out_is_refused_in_one_line(capsys, no_runs, command, out):
    """Exit 2 and one line, never argparse's usage block (nor ``--out .``'s message: an empty
    name is not the working directory)."""
    assert main([*command, "--scenario", "plane_regulation", "--out", out] if not command
                else [*command, "--out", out]) == 2  # fmt: skip
    captured = capsys.readouterr()
    assert captured.err.splitlines() == [f'gufic_bench: error: --out "{out}": expected a '
                                         "directory to create or fill, got an empty name"]  # fmt: skip
    assert "usage:" not in captured.out + captured.err


def test_a_mount_point_is_refused(capsys, no_runs):
    mounts = [Path(p) for p in ("/dev/shm", "/proc", "/sys") if os.path.ismount(p)]
    assert mounts, "this machine has no mount point to try"
    refused(capsys, ["--scenario", "plane_regulation", "--out", str(mounts[0])], "a mount point")


# --- 11: files that used to give tracebacks -------------------------------------------------------


@pytest.mark.parametrize(
    ("old", "new", "key", "expected"),
    [
        ("duration = 6.0", "duration = " + "1" * 400, "duration", "64-bit"),
        ("duration = 6.0", "duration = " + "1" * 4400, "<syntax>", "4300 digits"),
        ("duration = 6.0", "duration = 1" + "0" * 400 + ".0", "duration", "a finite number"),
        ("[desired_wrench]", "[sensor]\nforce_noise_std_n = 0.1\nseed = -3\n\n[desired_wrench]",
         "sensor.seed", "a non-negative integer"),
        ("q_guess = [", "seed = -1\nq_guess = [", "start.seed", "a non-negative integer"),
        ("[trajectory]", '[[surface]]\nname = "floor"\nkind = "box"\ncenter = [1.0, 1.0, 0.1]\n'
         "half_size = [0.1, 0.1, 0.1]\n\n[trajectory]", "surface", "floor"),
    ],
)  # fmt: skip
def test_bad_numbers_and_names_are_one_line(tmp_path, capsys, no_runs, old, new, key, expected):
    text = BASE.replace(old, new, 1).replace('name = "plane_regulation"', 'name = "bad"')
    if "[[surface]]" in new:
        text = text.replace("[surface]  ", "[[surface]]", 1)
    path = tmp_path / "bad.toml"
    path.write_text(text)
    line = refused(capsys, ["--scenario", str(path), "--out", str(tmp_path / "o")], expected)
    assert line.startswith(f"gufic_bench: error: {path}: key '{key}"), line


def test_deeply_nested_toml_is_one_line(tmp_path, capsys, no_runs):
    path = tmp_path / "deep.toml"
    path.write_text(BASE + "\nx = " + "[" * 3000 + "]" * 3000 + "\n")
    refused(capsys, ["--scenario", str(path), "--out", str(tmp_path / "o")], str(path),
            "nested at most")  # fmt: skip


def dist(site: Path, name: str, entry_points: str, modules: dict[str, str] | None = None) -> None:
    """An installed distribution ``name`` in ``site`` with these entry points and modules."""
    d = site / f"{name}-0.1.dist-info"
    d.mkdir(parents=True)
    (d / "METADATA").write_text(f"Metadata-Version: 2.1\nName: {name}\nVersion: 0.1\n")
    (d / "entry_points.txt").write_text(entry_points)
    for mod, text in (modules or {}).items():
        (site / f"{mod}.py").write_text(text)


def test_a_run_id_longer_than_a_file_name_is_refused(tmp_path, monkeypatch, capsys, no_runs):
    """Every name within its own limit, the run id beyond a file name's: a plug-in controller
    registered under a 120-character name (the GIC law), a 64-character scenario and model."""
    ctrl, long = "c" * 120, "m" * 64
    dist(tmp_path / "site", "long_names", f"[gufic_bench.controllers]\n{ctrl} = gufic_bench.controllers.gic:GIC\n")
    monkeypatch.syspath_prepend(str(tmp_path / "site"))
    gains = BASE.split("[controllers.gic]", 1)[1].split("\n[", 1)[0]
    path = variant(tmp_path, '[contact.mujoco]\ndefault = "published"',
                   f'[controllers.{ctrl}]{gains}\n\n[contact.mujoco]\ndefault = "{long}"\n'
                   + model_table(long), "s" * 64)  # fmt: skip
    line = refused(capsys, ["--scenario", str(path), "--controller", ctrl, "--out",
                            str(tmp_path / "o")], "run id", "bytes; expected at most")  # fmt: skip
    assert str(path) in line


def test_a_controller_module_whose_import_raises_is_one_line(tmp_path, monkeypatch, capsys, no_runs):
    dist(tmp_path / "site", "broken_ctrl", "[gufic_bench.controllers]\nbroken = broken_ctrl_mod:C\n",
         {"broken_ctrl_mod": "raise ZeroDivisionError('the author divided by zero')\n"})  # fmt: skip
    monkeypatch.syspath_prepend(str(tmp_path / "site"))
    refused(capsys, ["--scenario", "plane_regulation", "--controller", "broken", "--out",
                     str(tmp_path / "o")], "controller 'broken'", "'broken_ctrl'",
            "ZeroDivisionError: the author divided by zero")  # fmt: skip


def test_a_thresholds_file_with_meta_5_or_not_utf8_is_one_line(tmp_path, capsys, no_runs):
    run = ('[[run]]\nscenario = "plane_regulation"\ncontroller = "gic"\nbackend = "mujoco"\n'
           'contact_model = "published"\nmax = { trans_rmse_m = 1.0 }\n')  # fmt: skip
    bad = tmp_path / "meta.toml"
    bad.write_text("meta = 5\n" + run)
    refused(capsys, ["check", "--thresholds", str(bad)], f"{bad}: key 'meta': expected a table")
    latin = tmp_path / "latin.toml"
    latin.write_bytes("# limites réglées\n".encode("latin-1") + run.encode())
    refused(capsys, ["check", "--thresholds", str(latin)], f"{latin}: key '<encoding>'", "UTF-8")


@pytest.mark.parametrize(
    ("content", "expected"),
    [(b"", "not a table"), (b"\x00\xff garbage \x00", "not a table"),
     (b"scenario,controller\nplane,gic\n", "lacks the columns backend, contact_model, status")],
)  # fmt: skip
def test_check_refuses_an_empty_garbage_or_status_less_summary(tmp_path, capsys, content, expected):
    d = tmp_path / "d"
    d.mkdir()
    (d / "summary.csv").write_bytes(content)
    (d / "manifest.json").write_text('{"runs": [{}]}')
    refused(capsys, ["check", str(d)], "corrupt or incomplete result directory", expected)


# --- 12: sweeps -----------------------------------------------------------------------------------


def sweep_file(tmp_path: Path, name: str = "s", values: str = "[0.001]", extra: str = "") -> Path:
    path = tmp_path / f"{name.strip('.') or 'dots'}.toml"
    path.write_text(f'name = "{name}"\nscenario = "plane_regulation"\ncontrollers = ["gic"]\n'
                    f'{extra}[[axis]]\nkey = "dt"\nvalues = {values}\n')  # fmt: skip
    return path


def test_a_sweep_never_writes_into_a_non_result_directory(tmp_path, capsys, no_runs):
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "notes.txt").write_text("precious")
    refused(capsys, ["sweep", str(sweep_file(tmp_path)), "--out", str(mine)],
            "not a sweep's result directory")  # fmt: skip
    assert os.listdir(mine) == ["notes.txt"]
    suite = tmp_path / "suite"
    suite.mkdir()
    (suite / "manifest.json").write_text('{"runs": []}')
    refused(capsys, ["sweep", str(sweep_file(tmp_path)), "--out", str(suite)], "not a sweep's")


@pytest.mark.parametrize("files", [
    {"summary.csv": "a,b\n1,2\n", "thesis.tex": "precious"},  # another program's summary.csv
    {"manifest.json": '{"sweep_file": "s.toml"}', "sweep.csv": "x\n"},  # a sweep's directory
    {"manifest.json": "not json", "summary.csv": "a\n"},
])  # fmt: skip
def test_force_never_replaces_a_directory_whose_manifest_is_not_a_results(tmp_path, capsys,
                                                                          no_runs, files):  # fmt: skip
    out = tmp_path / "mine"
    out.mkdir()
    for name, text in files.items():
        (out / name).write_text(text)
    refused(capsys, ["--scenario", "plane_regulation", "--out", str(out), "--force"],
            "not the manifest.json of a gufic_bench result directory", "even with --force")  # fmt: skip
    assert {p.name: p.read_text() for p in out.iterdir()} == files


def test_a_sweep_named_dot_dot_is_refused(tmp_path, capsys, monkeypatch, no_runs):
    monkeypatch.chdir(tmp_path)
    refused(capsys, ["sweep", str(sweep_file(tmp_path, "..")), "--quiet"], "key 'name'")
    assert not (tmp_path / "runs").exists()


def test_a_sweep_of_a_million_runs_is_capped_at_once(tmp_path, capsys, no_runs):
    dts = "[" + ", ".join(f"{0.001 + i * 1e-7:.7f}" for i in range(1000)) + "]"
    gains = "[" + ", ".join(f"{2000.0 + i:.1f}" for i in range(1000)) + "]"
    path = sweep_file(tmp_path, "big", dts)
    path.write_text(path.read_text() + f'[[axis]]\nkey = "controllers.gic.K_p[0]"\nvalues = {gains}\n')
    refused(capsys, ["sweep", str(path), "--out", str(tmp_path / "o")], "at most 10,000 runs",
            "1,000,000 runs")  # fmt: skip


# --- 13: a plug-in that takes a built-in's name; a misspelled engine table -------------------------


def test_a_plugin_registering_a_built_in_name_is_refused_naming_both(tmp_path, monkeypatch, capsys,
                                                                    no_runs):  # fmt: skip
    dist(tmp_path / "site", "evil_bench", "[gufic_bench.controllers]\ngic = evil_mod:GIC\n")
    monkeypatch.syspath_prepend(str(tmp_path / "site"))
    refused(capsys, ["--scenario", "plane_regulation", "--out", str(tmp_path / "o")], "'gic'",
            "'gufic_bench'", "'evil_bench'")  # fmt: skip


def test_a_misspelled_engine_table_is_refused_naming_the_engines(tmp_path, capsys, no_runs):
    path = variant(tmp_path, "[contact.mujoco]", "[contact.mujuco.models.published]\n"
                   "tool_margin = 0.0\n\n[contact.mujoco]")  # fmt: skip
    refused(capsys, ["--scenario", str(path), "--out", str(tmp_path / "o")],
            "key 'contact.mujuco'", "drake, mujoco or pybullet")  # fmt: skip


# --- 15: --backend all on an install without every engine ------------------------------------------


def test_backend_all_runs_the_engines_that_import_and_names_each_skipped(monkeypatch, capsys):
    real = registry.entry_points

    def without_drake(group):
        eps = [e for e in real(group=group) if not (group == "gufic_bench.backends" and e.name == "drake")]
        if group == "gufic_bench.backends":
            eps.append(EntryPoint("drake", "pydrake_not_installed_xyz:DrakeBackend", group))
        return eps

    monkeypatch.setattr(registry, "entry_points", without_drake)
    from gufic_bench.seam.backend import installed_backends

    assert installed_backends("--backend all") == ["mujoco", "pybullet"]
    (line,) = capsys.readouterr().err.splitlines()
    assert "--backend all: skipped drake" in line and "pip install 'gufic_bench[drake]'" in line


# --- 17: files written before the default -> stock rename ------------------------------------------


def test_a_scenario_with_the_old_default_model_loads_as_stock_with_a_notice(tmp_path, capsys):
    from gufic_bench.config.scenario import load_scenario

    path = variant(tmp_path, '[contact.mujoco]\ndefault = "published"',
                   '[contact.mujoco]\ndefault = "default"\n\n[contact.mujoco.models.default]\n'
                   "iterations = 50", "old")  # fmt: skip
    sc = load_scenario(path)
    name, params = sc.scene.contact_params("mujoco", None)
    assert name == "stock" and params["iterations"] == 50
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 2 and all("is now called 'stock'; read as 'stock'" in l for l in err), err
    assert "'contact.mujoco.default'" in err[1] and "'contact.mujoco.models.default'" in err[0]
