"""gufic_bench: one engine-free GUFIC/GIC core, thin engine adapters, identical contact scenarios."""

from gufic_bench import _checkout

__version__ = "0.2.0"

_checkout.install()  # a source checkout imported directly finds its adapters and data in place
