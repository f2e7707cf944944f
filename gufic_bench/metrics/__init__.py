"""Run metrics: a registry (entry-point group ``gufic_bench.metrics``); see :mod:`.base`.

For a metric of one's own: :func:`metric` makes one; :func:`first_contact_index` (the first
step in contact, None without contact) and :func:`after_contact` (the mask of the steps from
0.5 s after first contact on, the steady-state window of the ``*_contact`` metrics) are the
contact windows the built-in metrics use."""

from gufic_bench.metrics.base import Metric, all_metrics, compute, metric
from gufic_bench.metrics.contact import after_contact, first_contact_index

__all__ = ["Metric", "after_contact", "all_metrics", "compute", "first_contact_index", "metric"]
