"""``python -m peg_in_hole.cli``."""

import sys

from peg_in_hole.cli import main

sys.exit(main())
