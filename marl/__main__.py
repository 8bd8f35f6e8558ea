"""``python -m marl``: the same command line as ``marl``."""

import sys

from marl.cli import main

sys.exit(main())
