"""``python -m gufic_bench``."""

import sys

from gufic_bench.cli import main

sys.exit(main())
