"""Test-wide settings: hypothesis without its per-example deadline (200 ms by default), which
times the machine rather than the code — a loaded two-core machine misses it on examples that
compile or build a scene (the tests assert what the code does, not how fast it ran)."""

from hypothesis import settings

settings.register_profile("gufic_bench", deadline=None)
settings.load_profile("gufic_bench")
