"""Typed reads from one engine's contact-model table of a scenario file.

Each adapter validates its own ``[contact.<engine>.models.<name>]`` table; this reader gives
them the same checks and the same errors, naming the file, the full key and what was expected.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

from gufic_bench.errors import ScenarioError

_MISSING = object()


def is_number(v: Any) -> bool:
    """A finite int or float (TOML booleans are not numbers)."""
    return isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)


class ParamReader:
    """Reads ``data`` (the table at key ``prefix`` of ``file``)."""

    def __init__(self, file: str, prefix: str, data: Mapping[str, Any]) -> None:
        self.file, self.prefix, self.data = file, prefix, data

    def fail(self, key: str, expected: str) -> ScenarioError:
        return ScenarioError(self.file, f"{self.prefix}.{key}", expected, self.data.get(key))

    def get(self, key: str, default: Any = _MISSING) -> Any:
        if key not in self.data:
            if default is _MISSING:
                raise ScenarioError(self.file, f"{self.prefix}.{key}", "this key (it is required)")
            return default
        return self.data[key]

    def number(
        self, key: str, lo: float = 0.0, hi: float = math.inf, lo_open: bool = False
    ) -> float:
        """A finite number in [lo, hi] (or (lo, hi] with ``lo_open``)."""
        v = self.get(key)
        ok = is_number(v) and (v > lo if lo_open else v >= lo) and v <= hi
        if not ok:
            left = "(" if lo_open else "["
            right = "]" if math.isfinite(hi) else ")"
            raise self.fail(key, f"a number in {left}{lo:g}, {hi:g}{right}")
        return float(v)

    def integer(self, key: str, allowed: tuple[int, ...] | None = None) -> int:
        """A positive integer (one of ``allowed`` if given)."""
        v = self.get(key)
        ok = isinstance(v, int) and not isinstance(v, bool) and v > 0
        if not ok or (allowed is not None and v not in allowed):
            raise self.fail(key, f"one of {allowed}" if allowed else "a positive integer")
        return v

    def choice(
        self, key: str, choices: Mapping[str, Any] | tuple[str, ...], default: Any = _MISSING
    ) -> str:
        """One of the names ``choices``."""
        v = self.get(key, default)
        if not isinstance(v, str) or v not in choices:
            raise self.fail(key, f"one of {', '.join(choices)}")
        return v

    def vector(self, key: str, sizes: tuple[int, ...], what: str) -> tuple[float, ...]:
        """A list of finite numbers whose length is one of ``sizes``."""
        v = self.get(key)
        if not (isinstance(v, list) and len(v) in sizes and all(is_number(x) for x in v)):
            raise self.fail(key, what)
        return tuple(float(x) for x in v)

    def refuse_unknown(self, known: tuple[str, ...], what: str = "a known key") -> None:
        """Refuse any key of the table not in ``known``."""
        unknown = sorted(set(self.data) - set(known))
        if unknown:
            raise ScenarioError(
                self.file, f"{self.prefix}.{unknown[0]}", f"{what} (known: {', '.join(known)})"
            )
