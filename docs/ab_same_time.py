"""Two checkouts' closed-loop speed, measured at the same time (docs/speed.md, "Allocations").

On a shared machine two runs of ``bench`` minutes apart differ by more than the code does. This
runs the same rows in two interpreters at once, one pinned to each core (Linux ``taskset``), the
cores swapped every round, and prints new over old per row and round, and the median:

    python docs/ab_same_time.py OLD_PYTHON NEW_PYTHON [--rows mujoco/gufic,...] [--runs 4]
        [--rounds 8]

Each interpreter is a checkout's own environment (e.g. ``../old/.venv/bin/python``); a row's
figure is bench's closed-loop steps/s of a full plane_circle run, the best of ``--runs``.
Nothing is written.
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys

#: What each interpreter runs: the best closed-loop steps/s of each row (bench's own measure).
_ONE_SIDE = r"""
import json, sys
try:
    from gufic_bench.commands.bench import _closed_loop
    from gufic_bench.config.scenario import load_scenario
    from gufic_bench.run.spec import RunSpec
except ImportError:  # a checkout before the layered layout
    from gufic_bench.bench import _closed_loop
    from gufic_bench.scenario import load_scenario
    from gufic_bench.runner import RunSpec
sc = load_scenario("plane_circle")
rows = [r.split("/") for r in sys.argv[1].split(",")]
for b, c in rows:
    _closed_loop(RunSpec(sc, c, b, None))  # compiled and warm
best = {}
for _ in range(int(sys.argv[2])):
    for b, c in rows:
        best[f"{b}/{c}"] = max(best.get(f"{b}/{c}", 0.0), _closed_loop(RunSpec(sc, c, b, None)))
print(json.dumps(best))
"""


def _start(python: str, core: int, rows: str, runs: int) -> subprocess.Popen:
    cmd = ["taskset", "-c", str(core), python, "-c", _ONE_SIDE, rows, str(runs)]
    return subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)


def main(argv: list[str]) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("old")
    ap.add_argument("new")
    ap.add_argument("--rows", default="mujoco/gufic,mujoco/gic,pybullet/gufic,pybullet/gic,"
                    "drake/gufic,drake/gic")  # fmt: skip
    ap.add_argument("--runs", type=int, default=4)
    ap.add_argument("--rounds", type=int, default=8)
    a = ap.parse_args(argv)
    ratios: dict[str, list[float]] = {}
    for r in range(a.rounds):
        old = _start(a.old, r % 2, a.rows, a.runs)
        new = _start(a.new, 1 - r % 2, a.rows, a.runs)
        o, n = (json.loads(p.communicate()[0]) for p in (old, new))
        line = []
        for k in o:
            ratios.setdefault(k, []).append(n[k] / o[k])
            line.append(f"{k} {n[k] / o[k]:.3f}")
        print(f"round {r + 1}: " + "  ".join(line), flush=True)
    for k, v in ratios.items():
        print(f"{k}: median {statistics.median(v):.2f} over {len(v)} rounds "
              f"(min {min(v):.2f}, max {max(v):.2f})")  # fmt: skip
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
