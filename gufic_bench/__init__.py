"""gufic_bench: one engine-free GUFIC/GIC core, thin engine adapters, identical contact scenarios."""

from gufic_bench import _moved

__version__ = "0.2.0"

_moved.register(globals())  # the public module names of 0.2.0 that moved keep working
