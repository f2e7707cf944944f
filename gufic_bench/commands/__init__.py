"""The command line: ``cli`` parses and dispatches; each subcommand has its module (``check``,
``attribute``, ``bench``, ``sweep``; ``converge`` and ``plot`` with their analysis)."""
