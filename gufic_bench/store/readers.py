"""Reading the tables a command is given (summary.csv, sweep.csv, convergence.csv, a time
series): a file that is missing, empty, garbled, cut short or without the columns the command
needs is one line naming the file and what was expected (:class:`BenchError`, exit 2), never a
traceback."""

from __future__ import annotations

from collections.abc import Iterable
from pathlib import Path

import pandas as pd

from gufic_bench.base.errors import BenchError
from gufic_bench.base.registry import one_line

#: The columns that say which run a row of summary.csv or sweep.csv is.
RUN_KEYS = ("scenario", "controller", "backend", "contact_model", "status")


def read_csv(path: Path, columns: Iterable[str] = (), what: str = "a table") -> pd.DataFrame:
    """The CSV table ``path`` with at least ``columns``; ``what`` names it in the message."""
    path = Path(path)
    try:
        df = pd.read_csv(path)
    except FileNotFoundError:
        raise BenchError(f"{path}: missing (expected {what})") from None
    except OSError as exc:
        raise BenchError(f"{path}: cannot be read ({exc.strerror or one_line(exc)})") from None
    except (ValueError, UnicodeDecodeError) as exc:  # EmptyDataError, ParserError: ValueErrors
        raise BenchError(f"{path}: expected {what}, got {_what_is_wrong(exc)}") from None
    lacking = [c for c in columns if c not in df.columns]
    if lacking:
        raise BenchError(f"{path}: expected {what} with the columns {', '.join(lacking)}; it has "
                         f"{_columns(df)}")  # fmt: skip
    return df


def numeric(path: Path, df: pd.DataFrame, names: Iterable[str]) -> None:
    """Refuse a table whose column in ``names`` holds something other than numbers."""
    for c in names:
        if c in df.columns and not pd.api.types.is_numeric_dtype(df[c]):
            bad = next((v for v in df[c] if not _is_number(v)), None)
            if bad is None:
                continue
            raise BenchError(f"{path}: column '{c}': expected numbers, got {bad!r}")


def read_parquet(path: Path, columns: list[str] | None = None) -> pd.DataFrame:
    """A time-series file (its ``columns``), or one line naming it: cut short, not parquet, or
    without a column."""
    try:
        return pd.read_parquet(path, columns=columns)
    except FileNotFoundError:
        raise BenchError(f"{path}: missing (expected a run's time series)") from None
    except Exception as exc:  # pyarrow's ArrowInvalid, ArrowIOError, a missing column
        raise BenchError(f"{path}: expected a run's time series (parquet), got "
                         f"{type(exc).__name__}: {one_line(exc)}") from None  # fmt: skip


def parquet_columns(path: Path) -> list[str]:
    """The column names of a time-series file, or one line naming it."""
    import pyarrow.parquet as pq

    try:
        return list(pq.read_schema(path).names)
    except FileNotFoundError:
        raise BenchError(f"{path}: missing (expected a run's time series)") from None
    except Exception as exc:
        raise BenchError(f"{path}: expected a run's time series (parquet), got "
                         f"{type(exc).__name__}: {one_line(exc)}") from None  # fmt: skip


def _what_is_wrong(exc: BaseException) -> str:
    if isinstance(exc, pd.errors.EmptyDataError):
        return "an empty file"
    if isinstance(exc, UnicodeDecodeError):
        return "a file that is not text (not UTF-8)"
    return f"a file that is not a table ({one_line(exc)})"


def _columns(df: pd.DataFrame) -> str:
    names = [str(c) for c in df.columns]
    shown = ", ".join(names[:8]) + (f" and {len(names) - 8} more" if len(names) > 8 else "")
    return f"the columns {shown}" if names else "no columns"


def _is_number(v) -> bool:
    try:
        float(v)
        return True
    except (TypeError, ValueError):
        return False
