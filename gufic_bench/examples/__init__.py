"""The controllers the documentation shows, whole and runnable: :mod:`.impedance` (a law in numpy,
docs/plugins.md "A controller") and :mod:`.pfc` (a law on the compiled path, docs/compiled.md).
The documents quote these files; tests/test_doc_examples.py holds the quotes to them and runs
both. ``pfc`` is registered (``bench --controller gic,pfc`` measures a plug-in's cost); the numpy
example is not."""
