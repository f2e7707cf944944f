"""One-line notices on stderr (``gufic_bench: note: ...``), each said at most once per process:
what the benchmark did for the user without being asked (a renamed key read under its new
name, an engine skipped, a metric unavailable), so that it is never silent."""

from __future__ import annotations

_said: set[str] = set()


def note(text: str) -> None:
    """Print ``text`` as a notice on stderr, unless this process said it already."""
    if text in _said:
        return
    _said.add(text)
    from gufic_bench.base.streams import say

    say(f"gufic_bench: note: {text}")  # never raises: a notice lost is not a run lost
