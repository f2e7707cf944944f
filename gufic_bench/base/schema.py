"""Typed reads from one table of a TOML document: the one validation helper of the project.

Every file the benchmark reads (scenario, contact-model library, robot description, sweep,
thresholds) is checked through a :class:`Reader`. A reader knows its file and the key path of
its table, so every refusal is a :class:`~gufic_bench.base.errors.ScenarioError` of the form
``FILE: key 'a.b.c': expected WHAT, got VALUE``. Keys a reader was asked for are remembered;
:meth:`Reader.done` refuses any other key of the table.
"""

from __future__ import annotations

import math
import re
import tomllib
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from gufic_bench.base.errors import ScenarioError

#: Marks a key that has no default.
REQUIRED: Any = object()
#: The longest name (scenario, contact model, sweep) a file may give: names become parts of
#: file names, which a file system caps at 255 bytes for a whole run id.
MAX_NAME = 64
#: What such a name may be: letters, digits, '_', '.', '-', no leading dot, at most MAX_NAME.
SAFE_NAME = re.compile(rf"[A-Za-z0-9][A-Za-z0-9_.-]{{0,{MAX_NAME - 1}}}")
#: How a refusal describes SAFE_NAME.
SAFE_NAME_TEXT = f"a name of letters, digits, '_', '.', '-' (at most {MAX_NAME} characters)"
#: How deep tables and arrays of a file the benchmark reads may nest (the built-in files: 4).
MAX_DEPTH = 32
#: The integers a file may hold: a signed 64-bit integer (engines and seeds take no more).
INT_RANGE = (-(2**63), 2**63 - 1)


def read_toml(path: str | Path, what: str = "TOML file") -> dict[str, Any]:
    """The parsed TOML document of ``path``; a :class:`ScenarioError` naming the file and what
    is wrong with it: missing or unreadable, not UTF-8, not TOML, nested deeper than
    :data:`MAX_DEPTH`, or an integer outside :data:`INT_RANGE` (whose key it names)."""
    file = str(path)
    try:
        text = Path(path).read_bytes().decode("utf-8")
    except FileNotFoundError:
        raise ScenarioError(file, "<file>", f"an existing {what}") from None
    except UnicodeDecodeError:
        raise ScenarioError(file, "<encoding>", "a UTF-8 text file") from None
    except OSError as exc:
        raise ScenarioError(file, "<file>", f"a readable {what} ({exc.strerror})") from None
    return parse_toml(text, file)


def parse_toml(text: str, file: str) -> dict[str, Any]:
    """:func:`read_toml` of a text already read."""
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(file, "<syntax>", f"valid TOML ({exc})") from None
    except RecursionError:
        raise ScenarioError(
            file, "<syntax>", f"tables and arrays nested at most {MAX_DEPTH} deep"
        ) from None
    except ValueError as exc:  # e.g. an integer beyond Python's 4300-digit conversion limit
        raise ScenarioError(file, "<syntax>", f"valid TOML ({str(exc).split(':')[0]})") from None
    _check_tree(file, data, "", 0)
    return data


def _check_tree(file: str, node: Any, path: str, depth: int) -> None:
    """Depth and integer range of every value of a parsed document."""
    if depth > MAX_DEPTH:
        raise ScenarioError(file, path, f"tables and arrays nested at most {MAX_DEPTH} deep")
    if isinstance(node, dict):
        for k, v in node.items():
            _check_tree(file, v, f"{path}.{k}" if path else str(k), depth + 1)
    elif isinstance(node, list):
        for i, v in enumerate(node):
            _check_tree(file, v, f"{path}[{i}]", depth + 1)
    elif isinstance(node, int) and not isinstance(node, bool):
        if not INT_RANGE[0] <= node <= INT_RANGE[1]:
            raise ScenarioError(
                file, path, "an integer within a signed 64-bit range (|n| < 2^63)",
                f"an integer of {len(str(abs(node)))} digits",
            )  # fmt: skip


def is_number(v: Any) -> bool:
    """A finite int or float (TOML booleans are not numbers)."""
    return isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)


def words(choices: Iterable[Any]) -> str:
    """Choices as words for a message: ``a, b or c``."""
    items = [str(c) for c in choices]
    if len(items) <= 1:
        return "".join(items)
    return ", ".join(items[:-1]) + " or " + items[-1]


class Reader:
    """Reads the table ``data`` found at key path ``path`` of ``file``."""

    def __init__(self, file: str, data: Any, path: str = "") -> None:
        if not isinstance(data, Mapping):
            raise ScenarioError(file, path or "<top level>", "a table", _shown(data))
        self.file, self.data, self.path = str(file), data, path
        self.used: set[str] = set()

    # --- plumbing ----------------------------------------------------------------------------

    def key(self, k: str | int) -> str:
        """The full key path of ``k`` in this table."""
        if isinstance(k, int):
            return f"{self.path}[{k}]"
        return f"{self.path}.{k}" if self.path else k

    def fail(self, k: str, expected: str, got: Any = REQUIRED) -> ScenarioError:
        """The error for key ``k`` (its current value is shown unless ``got`` is given)."""
        if got is REQUIRED:
            got = self.data.get(k)
        return ScenarioError(self.file, self.key(k), expected, _shown(got))

    def has(self, k: str) -> bool:
        return k in self.data

    def get(self, k: str, default: Any = REQUIRED) -> Any:
        """The raw value of ``k`` (marked as known), or ``default``."""
        self.used.add(k)
        if k not in self.data:
            if default is REQUIRED:
                raise ScenarioError(self.file, self.key(k), "this key (it is required)")
            return default
        return self.data[k]

    def table(self, k: str, default: Any = REQUIRED) -> Reader:
        """The sub-table ``k`` as a reader (``default``: a mapping used when it is absent)."""
        return Reader(self.file, self.get(k, default), self.key(k))

    def done(self, known: Sequence[str] = ()) -> None:
        """Refuse any key of this table that was not read (nor listed in ``known``)."""
        allowed = self.used | set(known)
        extra = sorted(set(self.data) - allowed, key=str)
        if extra:
            names = ", ".join(sorted(allowed)) or "none"
            raise ScenarioError(self.file, self.key(extra[0]), f"a known key (known here: {names})")

    # --- typed reads ---------------------------------------------------------------------------

    def string(self, k: str, default: Any = REQUIRED, choices: Iterable[str] | None = None) -> str:
        """A string (one of ``choices`` if given)."""
        v = self.get(k, default)
        options = None if choices is None else tuple(choices)
        if not isinstance(v, str) or (options is not None and v not in options):
            raise self.fail(k, "a string" if options is None else f"one of {words(options)}", v)
        return v

    def number(
        self,
        k: str,
        default: Any = REQUIRED,
        *,
        positive: bool = False,
        nonneg: bool = False,
        lo: float | None = None,
        hi: float | None = None,
    ) -> float:
        """A finite number, optionally positive, non-negative or within [lo, hi]."""
        return check_number(self.file, self.key(k), self.get(k, default), positive, nonneg, lo, hi)

    def integer(
        self,
        k: str,
        default: Any = REQUIRED,
        *,
        positive: bool = False,
        nonneg: bool = False,
        allowed: Sequence[int] | None = None,
    ) -> int:
        """An integer within :data:`INT_RANGE` (positive, non-negative, or one of ``allowed``,
        if asked)."""
        v = self.get(k, default)
        ok = isinstance(v, int) and not isinstance(v, bool) and INT_RANGE[0] <= v <= INT_RANGE[1]
        if ok and positive and v <= 0:
            ok = False
        if ok and nonneg and v < 0:
            ok = False
        if ok and allowed is not None and v not in allowed:
            ok = False
        if not ok:
            what = (
                f"one of {words(allowed)}"
                if allowed is not None
                else "a positive integer" if positive
                else "a non-negative integer" if nonneg else "an integer"
            )  # fmt: skip
            raise self.fail(k, what, v)
        return v

    def boolean(self, k: str, default: Any = REQUIRED) -> bool:
        v = self.get(k, default)
        if not isinstance(v, bool):
            raise self.fail(k, "true or false", v)
        return v

    def vector(
        self,
        k: str,
        n: int | Sequence[int],
        default: Any = REQUIRED,
        *,
        positive: bool = False,
        nonneg: bool = False,
        what: str | None = None,
    ) -> tuple[float, ...]:
        """A list of finite numbers whose length is ``n`` (or one of the lengths ``n``)."""
        v = self.get(k, default)
        sizes = (n,) if isinstance(n, int) else tuple(n)
        sign = "positive " if positive else ("non-negative " if nonneg else "")
        text = what or f"a list of {words(sizes)} {sign}numbers"
        if not isinstance(v, list | tuple) or len(v) not in sizes:
            raise self.fail(k, text, v)
        if what is not None:  # one message for the whole list
            if not all(is_number(x) for x in v) or (positive and min(v) <= 0):
                raise self.fail(k, text, v)
            if nonneg and min(v) < 0:
                raise self.fail(k, text, v)
            return tuple(float(x) for x in v)
        return tuple(
            check_number(self.file, f"{self.key(k)}[{i}]", x, positive, nonneg)
            for i, x in enumerate(v)
        )

    def rotation(self, k: str, default: Any = REQUIRED) -> np.ndarray:
        """A 3x3 rotation matrix given as 3 rows of 3 numbers (RᵀR = I, det R = +1)."""
        v = self.get(k, default)
        what = "a 3x3 rotation matrix as a list of 3 rows of 3 numbers"
        if not (
            isinstance(v, list | tuple)
            and len(v) == 3
            and all(isinstance(r, list | tuple) for r in v)
        ):
            raise self.fail(k, what, v)
        rows = []
        for i, r in enumerate(v):
            if len(r) != 3:
                raise ScenarioError(self.file, f"{self.key(k)}[{i}]", "a row of 3 numbers", r)
            rows.append([check_number(self.file, f"{self.key(k)}[{i}]", x) for x in r])
        R = np.array(rows, dtype=float)
        if np.abs(R.T @ R - np.eye(3)).max() > 1e-9 or np.linalg.det(R) < 0:
            raise self.fail(k, "a rotation matrix (RᵀR = I, det R = +1)", v)
        return R

    def names(self, k: str, default: Any = REQUIRED) -> list[str]:
        """A non-empty list of distinct non-empty strings (a single string is a list of one)."""
        v = self.get(k, default)
        if isinstance(v, str):
            v = [v]
        if not (isinstance(v, list) and v and all(isinstance(x, str) and x for x in v)):
            raise self.fail(k, "a non-empty list of names", v)
        if len(set(v)) != len(v):
            raise self.fail(k, "names without repetition", v)
        return list(v)


def check_number(
    file: str,
    key: str,
    v: Any,
    positive: bool = False,
    nonneg: bool = False,
    lo: float | None = None,
    hi: float | None = None,
) -> float:
    """``v`` as a float, or a :class:`ScenarioError` saying what was expected."""
    if isinstance(v, bool) or not isinstance(v, int | float):
        raise ScenarioError(file, key, "a number", _shown(v))
    try:
        x = float(v)
    except OverflowError:  # an integer beyond any float
        raise ScenarioError(file, key, "a finite number", f"an integer of {len(str(v))} digits") from None
    if not math.isfinite(x):
        raise ScenarioError(file, key, "a finite number", v)
    if positive and x <= 0:
        raise ScenarioError(file, key, "a positive number", v)
    if nonneg and x < 0:
        raise ScenarioError(file, key, "a non-negative number", v)
    if lo is not None and x < lo:
        raise ScenarioError(file, key, f"a number >= {lo:g}", v)
    if hi is not None and x > hi:
        raise ScenarioError(file, key, f"a number <= {hi:g}", v)
    return x


def _shown(v: Any) -> Any:
    """Values as an error shows them: plain types, tables by their keys."""
    if isinstance(v, Mapping):
        return dict(v)
    return v
