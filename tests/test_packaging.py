"""The package as a user installs it: a wheel built from this checkout, installed outside it.

The wheel must hold one top-level name (``gufic_bench``; the repository's backends/, scenarios/,
robots/ and results/ folders under it), carry the built-in scenarios, the contact-model library,
the robot description and the committed thresholds as package data, and run from an empty
directory, writing its results there. The installed copy runs in a fresh interpreter that sees
neither the checkout nor its editable install (``python -S``: no ``.pth`` files; the wheel's
folder first on the path, then this environment's site-packages for numpy, MuJoCo, ...).
"""

from __future__ import annotations

import os
import re
import shutil
import site
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

import gufic_bench
from gufic_bench.base.paths import REPO_ROOT

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def wheel(tmp_path_factory) -> Path:
    # built from a copy: a build in place leaves build/ and an egg-info in the checkout, whose
    # stale entry points would shadow the editable install's
    src = tmp_path_factory.mktemp("src") / "gufic_bench"
    skip = shutil.ignore_patterns(".git", ".venv", "runs", "build", "*.egg-info", "__pycache__")
    shutil.copytree(REPO_ROOT, src, ignore=skip)
    out = tmp_path_factory.mktemp("wheel")
    subprocess.run(
        [
            sys.executable,
            "-m",
            "pip",
            "wheel",
            "--no-deps",
            "--no-build-isolation",
            "--quiet",
            "--wheel-dir",
            str(out),
            str(src),
        ],
        check=True,
        capture_output=True,
        cwd=out,
    )
    (path,) = out.glob("gufic_bench-*.whl")
    return path


@pytest.fixture(scope="module")
def installed(wheel, tmp_path_factory) -> Path:
    target = tmp_path_factory.mktemp("site")
    subprocess.run(
        [
            sys.executable,
            "-m",
            "pip",
            "install",
            "--no-deps",
            "--no-index",
            "--quiet",
            "--target",
            str(target),
            str(wheel),
        ],
        check=True,
        capture_output=True,
    )
    return target


def _python(installed: Path, cwd: Path, *args: str) -> subprocess.CompletedProcess:
    path = os.pathsep.join([str(installed), *site.getsitepackages()])
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"} | {"PYTHONPATH": path}
    return subprocess.run(
        [sys.executable, "-S", *args], cwd=cwd, env=env, capture_output=True, text=True
    )


def test_the_wheel_has_one_top_level_name_and_its_data(wheel):
    names = zipfile.ZipFile(wheel).namelist()
    tops = {n.split("/")[0] for n in names}
    assert tops == {"gufic_bench", f"gufic_bench-{gufic_bench.__version__}.dist-info"}, tops
    for scenario in (REPO_ROOT / "scenarios").glob("*.toml"):
        assert f"gufic_bench/scenarios/{scenario.name}" in names
    for data in ("robots/indy7/indy7.urdf", "robots/indy7/robot.toml",
                 "robots/panda/panda.urdf", "robots/panda/robot.toml",
                 "robots/ur10/ur10.urdf", "robots/ur10/robot.toml",
                 "reference_results/thresholds.toml", "backends/mujoco/backend.py"):  # fmt: skip
        assert f"gufic_bench/{data}" in names
    entry_points = (
        zipfile.ZipFile(wheel)
        .read(f"gufic_bench-{gufic_bench.__version__}.dist-info/entry_points.txt")
        .decode()
    )
    assert "gufic_bench.backends.mujoco.backend:MujocoBackend" in entry_points
    assert "ur10 = gufic_bench.robots.ur10" in entry_points
    assert "gufic-bench = gufic_bench.commands.cli:main" in entry_points
    # every module of the package's own tree is in the wheel (a subpackage missing from
    # pyproject's list would leave its entry points, e.g. the pfc example, unloadable)
    source = REPO_ROOT / "gufic_bench"
    missing = [str(f.relative_to(REPO_ROOT)) for f in source.rglob("*.py")
               if "__pycache__" not in f.parts
               and f"gufic_bench/{f.relative_to(source).as_posix()}" not in names]  # fmt: skip
    assert not missing, missing
    for line in entry_points.splitlines():  # every registered object's module is shipped
        if " = " in line:
            module = line.split(" = ", 1)[1].split(":")[0]
            path = module.replace(".", "/")
            assert f"{path}.py" in names or f"{path}/__init__.py" in names, line


def test_the_installed_wheel_runs_from_an_empty_directory(installed, tmp_path):
    where = _python(installed, tmp_path, "-c", "import gufic_bench; print(gufic_bench.__file__)")
    assert where.returncode == 0, where.stderr
    assert Path(where.stdout.strip()).is_relative_to(installed)  # not the checkout
    assert _python(installed, tmp_path, "-c", "import backends").returncode != 0

    version = _python(installed, tmp_path, "-m", "gufic_bench", "--version")
    assert version.returncode == 0 and gufic_bench.__version__ in version.stdout

    run = _python(installed, tmp_path, "-m", "gufic_bench", "--scenario", "plane_regulation",
                  "--controller", "gic", "--backend", "mujoco", "--quiet")  # fmt: skip
    assert run.returncode == 0, run.stderr
    assert re.search(r"plane_regulation\s+gic\s+mujoco\s+published\s+ok", run.stdout)
    (out,) = (tmp_path / "runs").iterdir()
    assert {p.name for p in out.iterdir()} == {"summary.csv", "manifest.json", "timeseries"}
    assert sorted(os.listdir(tmp_path)) == ["runs"]  # nothing written anywhere else


def test_the_testing_kit_runs_from_the_wheel(installed, tmp_path):
    """``python -m pytest --pyargs gufic_bench.testing`` from an empty directory, against the
    installed wheel: every registered entry's contract, engines included."""
    kit = _python(installed, tmp_path, "-m", "pytest", "-q", "-rs", "-p", "no:cacheprovider",
                  "--pyargs", "gufic_bench.testing")  # fmt: skip
    assert kit.returncode == 0, kit.stdout[-3000:] + kit.stderr[-2000:]
    assert re.search(r"\d+ passed", kit.stdout) and "failed" not in kit.stdout
    # with python -S, Pinocchio (which cmeel puts on the path with a .pth file) cannot import:
    # PyBullet's rows say so and are skipped; nothing else is
    skipped = re.findall(r"SKIPPED \[\d+\] (.*)", kit.stdout)
    assert all("'pinocchio'" in s for s in skipped), skipped
    assert set(os.listdir(tmp_path)) <= {".benchmarks"}  # nothing but pytest-benchmark's folder


def test_the_testing_kit_keeps_one_distribution_and_refuses_a_name_with_nothing(
    installed, tmp_path
):
    site = tmp_path / "site"
    (site / "tinykind").mkdir(parents=True)
    (site / "tinykind" / "__init__.py").write_text(
        "from dataclasses import dataclass\nimport numpy as np\n"
        "from gufic_bench.surfaces.base import Surface\n"
        "from gufic_bench.surfaces.geometry import box_vertices\n\n"
        "@dataclass(frozen=True, eq=False)\nclass Cube(Surface):\n    kind = 'cube'\n"
        "    half: float = 0.0\n\n    @classmethod\n    def read(cls, r, name, center, R):\n"
        "        return cls(name, center, R, r.number('half', positive=True))\n\n"
        "    @classmethod\n    def example(cls):\n"
        "        return cls('surface', (0.5, 0.0, 0.1), np.eye(3), 0.05)\n\n"
        "    def local_signed_distance(self, x):\n        q = np.abs(x) - self.half\n"
        "        return np.linalg.norm(np.maximum(q, 0), axis=1) + np.minimum(q.max(axis=1), 0)\n\n"
        "    def convex_pieces(self):\n        return (box_vertices((self.half,) * 3),)\n"
    )
    dist = site / "tiny_kind-1.0.dist-info"
    dist.mkdir()
    (dist / "METADATA").write_text("Metadata-Version: 2.1\nName: tiny-kind\nVersion: 1.0\n")
    (dist / "entry_points.txt").write_text("[gufic_bench.surfaces]\ncube = tinykind:Cube\n")
    path = os.pathsep.join([str(site), str(installed), *site_packages()])
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"} | {"PYTHONPATH": path}
    cmd = [sys.executable, "-S", "-m", "pytest", "-q", "-p", "no:cacheprovider", "--pyargs",
           "gufic_bench.testing", "-rA"]  # fmt: skip
    mine = subprocess.run(cmd, cwd=tmp_path, capture_output=True, text=True,
                          env=env | {"GUFIC_BENCH_TEST_ONLY": "tiny-kind"})  # fmt: skip
    assert mine.returncode == 0, mine.stdout[-3000:]
    ran = re.findall(r"PASSED \S+::(\S+)", mine.stdout)
    assert ran and all("cube" in r or r.startswith("test_the_distributions") or
                       r.startswith("test_metric_names") for r in ran), ran  # fmt: skip
    assert {
        "test_surface_kind_on_every_engine[cube-MuJoCo]",
        "test_surface_kind_on_every_engine[cube-Drake]",
    } <= set(ran)
    typo = subprocess.run(cmd, cwd=tmp_path, capture_output=True, text=True,
                          env=env | {"GUFIC_BENCH_TEST_ONLY": "tiny-knd"})  # fmt: skip
    assert typo.returncode == 1 and "tiny-knd" in typo.stdout


def test_an_installed_package_does_not_rewrite_its_own_limits(installed, tmp_path):
    res = _python(installed, tmp_path, "-m", "gufic_bench", "check", "--update", "--quiet")
    assert res.returncode == 2 and "--thresholds MINE.toml" in res.stderr, res.stderr


def site_packages() -> list[str]:
    return site.getsitepackages()


def test_the_dirty_flag_counts_inputs_and_not_committed_results(tmp_path, monkeypatch):
    """A result's git record names the commit; it is dirty when what produces results changed
    (code, scenarios, the thresholds file), not when another committed result directory did."""
    import subprocess

    from gufic_bench.store import results

    repo = tmp_path / "repo"
    (repo / "results" / "old").mkdir(parents=True)
    (repo / "pkg").mkdir()
    (repo / "pkg" / "code.py").write_text("x = 1\n")
    (repo / "results" / "old" / "summary.csv").write_text("a\n1\n")
    (repo / "results" / "thresholds.toml").write_text("[meta]\n")
    run = lambda *a: subprocess.run(["git", *a], cwd=repo, check=True, capture_output=True)  # noqa: E731
    run("init", "-q")
    run("-c", "user.email=a@b", "-c", "user.name=a", "add", ".")
    run("-c", "user.email=a@b", "-c", "user.name=a", "commit", "-qm", "x")
    monkeypatch.setattr(results, "REPO_ROOT", repo)
    assert results.git_commit()["dirty"] is False
    (repo / "results" / "old" / "summary.csv").write_text("a\n2\n")  # another result, rewritten
    assert results.git_commit()["dirty"] is False
    (repo / "results" / "thresholds.toml").write_text("[meta]\nmargin = 1\n")
    got = results.git_commit()
    assert got["dirty"] is True and got["changed"] == ["results/thresholds.toml"]
    (repo / "pkg" / "code.py").write_text("x = 2\n")
    assert set(results.git_commit()["changed"]) == {"pkg/code.py", "results/thresholds.toml"}


def test_the_dirty_flag_ignores_a_commands_own_lock_file(tmp_path, monkeypatch):
    """A command writing results/NAME holds results/.NAME.lock while it runs: the lock is not a
    change to what produces the result (a committed manifest said dirty because of it)."""
    import subprocess

    from gufic_bench.store import results

    repo = tmp_path / "repo"
    (repo / "results").mkdir(parents=True)
    (repo / "code.py").write_text("x = 1\n")
    run = lambda *a: subprocess.run(["git", *a], cwd=repo, check=True, capture_output=True)  # noqa: E731
    run("init", "-q")
    run("-c", "user.email=a@b", "-c", "user.name=a", "add", ".")
    run("-c", "user.email=a@b", "-c", "user.name=a", "commit", "-qm", "x")
    monkeypatch.setattr(results, "REPO_ROOT", repo)
    (repo / "results" / ".robots.lock").write_text("123\n")
    assert results.git_commit()["dirty"] is False
    (repo / "results" / "notes.txt").write_text("a file that is not a lock\n")
    assert results.git_commit()["dirty"] is True

