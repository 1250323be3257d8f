"""``python -m orbitsr.cli``."""

from orbitsr.cli import run

run()
