"""A result directory read back for figures and reports: its manifest, checked against the files
it names, and each run's time series (every n-th sample of the columns the figures read)."""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path

import pandas as pd
import pyarrow.parquet as pq

from gufic_bench.base.errors import BenchError
from gufic_bench.controllers import is_default_preset

#: Plot every n-th sample of the 1 kHz series.
DOWNSAMPLE = 5
#: Time-series columns the figures read.
COLUMNS = ["t", "p_x", "p_y", "p_z", "pd_x", "pd_y", "pd_z", "fz_filt"]
#: Columns read when present (a controller's tank channels, the passivity audit).
OPTIONAL_COLUMNS = ["passivity_gap_j"]



@dataclass(frozen=True)
class Run:
    """One run of a result directory: its manifest entry and its (downsampled) time series:
    the columns the figures read and the controller's channels (:meth:`columns` reads others)."""

    entry: dict
    data: pd.DataFrame
    path: Path | None = None
    step: int = DOWNSAMPLE

    def columns(self, names: list[str]) -> pd.DataFrame:
        """More time-series columns of this run (every ``step``-th sample, as :attr:`data`)."""
        if self.path is None:
            raise BenchError(f"run {self.entry.get('run_id')}: no time-series file")
        return (
            pd.read_parquet(self.path, columns=list(names))
            .iloc[:: self.step]
            .reset_index(drop=True)
        )

    @property
    def scenario(self) -> str:
        return self.entry["scenario"]

    @property
    def controller(self) -> str:
        return self.entry["controller"]["controller"]

    @property
    def variant(self) -> tuple[str, str, str]:
        """What a colour stands for: (backend, contact model, preset)."""
        e = self.entry
        return e["backend"], e["contact_model"], e.get("preset", "published")

    def tank_channels(self) -> list[str]:
        """This run's channels of kind "tank", as the manifest records them."""
        return [n for n, c in self.entry.get("channels", {}).items() if c.get("kind") == "tank"]

    @property
    def label(self) -> str:
        """Legend text: backend/contact/CONTROLLER, plus the preset and status when unusual."""
        backend, contact, preset = self.variant
        text = f"{backend}/{contact}/{self.controller.upper()}"
        if not is_default_preset(self.controller, preset):
            text += f" [{preset}]"
        if self.entry.get("status", "ok") != "ok":
            text += f" ({self.entry['status']})"
        return text


def load_manifest(result_dir: Path) -> dict:
    """The manifest of ``result_dir``, after checking the directory and every file it names.

    Raises :class:`BenchError` naming the missing directory or file.
    """
    result_dir = Path(result_dir)
    if not result_dir.is_dir():
        raise BenchError(f"{result_dir}: result directory not found")
    for name in ("summary.csv", "manifest.json"):
        if not (result_dir / name).is_file():
            raise BenchError(f"{result_dir / name}: missing (not a result directory?)")
    try:
        manifest = json.loads((result_dir / "manifest.json").read_text())
    except json.JSONDecodeError as exc:
        raise BenchError(f"{result_dir / 'manifest.json'}: not valid JSON: {exc}") from exc
    runs = manifest.get("runs")
    if not isinstance(runs, list) or not runs:
        raise BenchError(f"{result_dir / 'manifest.json'}: key 'runs': expected a non-empty list")
    for run in runs:
        if run.get("timeseries") is None and run.get("status") == "failed":
            continue  # a run that raised before it had a record: nothing to draw
        ts = result_dir / run.get("timeseries", "")
        if not ts.is_file():
            raise BenchError(
                f"{ts}: time-series file named in manifest.json (run {run.get('run_id')}) is missing"
            )
    return manifest


def load_runs(result_dir: Path, manifest: dict, step: int = DOWNSAMPLE) -> list[Run]:
    """Every run of the manifest with every ``step``-th sample of the columns the figures use."""
    runs = []
    for entry in manifest["runs"]:
        if entry.get("timeseries") is None:
            continue
        path = Path(result_dir) / entry["timeseries"]
        tanks = [n for n, c in entry.get("channels", {}).items() if c.get("kind") == "tank"]
        channel_columns = [col for c in entry.get("channels", {}).values()
                           if c.get("kind") != "tank" for col in c.get("columns", [])]  # fmt: skip
        names = pq.read_schema(path).names
        wanted = dict.fromkeys([*OPTIONAL_COLUMNS, *tanks, *channel_columns])
        optional = [c for c in wanted if c in names and c not in COLUMNS]
        df = pd.read_parquet(path, columns=COLUMNS + optional)
        if "passivity_gap_j" in df:  # energy created since the last minimum, at full rate
            gap = df["passivity_gap_j"]
            df["energy_created_j"] = gap - gap.cummin()
        df = df.iloc[::step].reset_index(drop=True)
        runs.append(Run(entry, df.replace([math.inf, -math.inf], math.nan), path, step))
    return runs
