"""``python -m gufic_bench``."""

import sys

from gufic_bench.commands.cli import main

sys.exit(main())
