"""Contracts every plug-in keeps, written once in the testing kit (gufic_bench/testing/, shipped
in the wheel: ``python -m pytest --pyargs gufic_bench.testing``) and run here over everything
registered, as jaxlie runs the group axioms over every group: a new controller, surface kind,
metric, trajectory kind or engine is tested for free."""

from gufic_bench.testing.test_contracts import *  # noqa: F403 - the kit's tests, collected here
