"""What every analysis command reads, verified before it is analysed: a result directory whose
summary.csv is the one its manifest recorded and complete, or a sweep directory whose sweep.csv
holds every run of its sweep; and the metrics asked for, known and in the table.

``check DIR``, ``attribute``, ``converge`` and ``plot`` refuse the same directories in one line
(exit 2) before they write anything: a partial directory (an interrupted command), a summary
cut short or edited by hand, a sweep with runs lost or missing.
"""

from __future__ import annotations

import difflib
import hashlib
import io
import json
from pathlib import Path

import pandas as pd

from gufic_bench.base.errors import BenchError
from gufic_bench.base.registry import one_line

#: The columns every analysed table has.
KEY_COLUMNS = ("scenario", "controller", "backend", "contact_model", "status")


def _corrupt(result_dir: Path, what: str) -> BenchError:
    return BenchError(f"{result_dir}: corrupt or incomplete result directory: {what}")


def _manifest(result_dir: Path) -> dict:
    try:
        manifest = json.loads((result_dir / "manifest.json").read_text())
    except (OSError, ValueError):
        raise _corrupt(result_dir, "manifest.json is missing or not JSON") from None
    if not isinstance(manifest, dict):
        raise _corrupt(result_dir, "manifest.json is not a JSON object")
    return manifest


def _table(result_dir: Path, name: str, data: bytes) -> pd.DataFrame:
    try:
        df = pd.read_csv(io.BytesIO(data))
    except (ValueError, UnicodeDecodeError) as exc:  # EmptyDataError, ParserError are ValueErrors
        raise _corrupt(result_dir, f"{name} is not a table ({one_line(exc)})") from None
    lacking = [c for c in KEY_COLUMNS if c not in df.columns]
    if lacking:
        raise _corrupt(result_dir, f"{name} lacks the columns {', '.join(lacking)}")
    from gufic_bench.metrics import all_metrics
    from gufic_bench.store.readers import numeric

    numeric(Path(result_dir) / name, df, [m.name for m in all_metrics()])
    return df


def result_directory(result_dir: Path, partial: bool = False) -> tuple[pd.DataFrame, dict]:
    """(summary.csv, manifest) of a result directory, verified against its manifest: a
    summary.csv cut short, edited or garbled is refused (exit 2) instead of analysed; so is a
    directory an interruption left partial, unless ``partial`` (``check DIR`` judges the runs it
    holds, with a notice naming how many are missing)."""
    result_dir = Path(result_dir)
    summary = result_dir / "summary.csv"
    if not summary.is_file():
        raise BenchError(f"{summary}: missing (expected a result directory with summary.csv)")
    manifest = _manifest(result_dir)
    if not isinstance(manifest.get("runs"), list):
        raise _corrupt(result_dir, "manifest.json has no list of runs")
    if manifest.get("partial") and partial:
        from gufic_bench.base.notes import note

        missing = manifest.get("missing") if isinstance(manifest.get("missing"), list) else []
        note(f"{result_dir}: an interrupted command's results ({len(manifest['runs'])} runs "
             f"kept, {len(missing)} missing: the same command completes them); judging the runs "
             "it holds")  # fmt: skip
    elif manifest.get("partial"):
        raise _corrupt(result_dir, f"an interrupted command's results "
                       f"({len(manifest.get('missing') or [])} runs missing); run the same "
                       "command again to complete them")  # fmt: skip
    data = summary.read_bytes()
    recorded = manifest.get("summary")
    if isinstance(recorded, dict) and recorded.get("sha256") != hashlib.sha256(data).hexdigest():
        raise _corrupt(result_dir, f"summary.csv is not the file its manifest recorded "
                       f"({len(data)} bytes, sha256 differs)")  # fmt: skip
    df = _table(result_dir, "summary.csv", data)
    if len(df) != len(manifest["runs"]):
        raise _corrupt(result_dir, f"summary.csv has {len(df)} rows, its manifest "
                       f"{len(manifest['runs'])} runs")  # fmt: skip
    return df, manifest


def sweep_directory(sweep_dir: Path) -> tuple[pd.DataFrame, dict]:
    """(sweep.csv, manifest) of a sweep directory, verified: every run of the sweep stored (none
    lost), the table's rows those runs, and (manifests written since it was recorded) the file
    the manifest recorded."""
    sweep_dir = Path(sweep_dir)
    table = sweep_dir / "sweep.csv"
    if not table.is_file():
        raise BenchError(f"{table}: missing (expected a sweep directory with sweep.csv)")
    manifest = _manifest(sweep_dir)
    data = table.read_bytes()
    recorded = manifest.get("table")
    if isinstance(recorded, dict) and recorded.get("sha256") != hashlib.sha256(data).hexdigest():
        raise _corrupt(sweep_dir, f"sweep.csv is not the file its manifest recorded "
                       f"({len(data)} bytes, sha256 differs)")  # fmt: skip
    df = _table(sweep_dir, "sweep.csv", data)
    counts = manifest.get("counts")
    if isinstance(counts, dict):
        runs, stored = counts.get("runs"), counts.get("stored")
        if isinstance(runs, int) and isinstance(stored, int) and stored < runs:
            raise _corrupt(sweep_dir, f"{runs - stored} of the sweep's {runs} runs are missing "
                           "(lost or interrupted); run the same sweep command again to "
                           "complete them")  # fmt: skip
        if isinstance(stored, int) and len(df) != stored:
            raise _corrupt(sweep_dir, f"sweep.csv has {len(df)} rows, its manifest {stored} "
                           "runs stored")  # fmt: skip
    return df, manifest


def analysis_directory(path: Path) -> tuple[pd.DataFrame, dict, str]:
    """(table, manifest, "result" or "sweep") of a result or a sweep directory, verified."""
    path = Path(path)
    if (path / "summary.csv").is_file():
        return (*result_directory(path), "result")
    if (path / "sweep.csv").is_file():
        return (*sweep_directory(path), "sweep")
    raise BenchError(f"{path}: expected a result or sweep directory (summary.csv or sweep.csv)")


def metrics(asked: list[str] | None, default: tuple[str, ...], table: pd.DataFrame,
            where: Path | str, option: str = "--metric") -> tuple[str, ...]:  # fmt: skip
    """The metrics to analyse: ``asked`` (each a registered metric, a column of ``table``) or
    the ``default`` ones the table has. One line naming the first wrong name otherwise."""
    if not asked:
        return tuple(m for m in default if m in table.columns) or default
    from gufic_bench.metrics import all_metrics

    known = [m.name for m in all_metrics()]
    for m in asked:
        if m in table.columns and (m in known or m in default):
            continue
        if m not in known and m not in default:
            close = difflib.get_close_matches(m, known, n=1)
            hint = f" (did you mean {close[0]}?)" if close else ""
            raise BenchError(f"{option} {m}: not a metric{hint}; nothing written")
        raise BenchError(f"{option} {m}: {where} has no column {m}; nothing written")
    return tuple(dict.fromkeys(asked))
