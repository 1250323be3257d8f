"""``python -m orbitsr.cli``."""

import sys

from orbitsr.cli import main

sys.exit(main())
