"""The ``orbitsr`` command line: parse, call the library, render.

One module per command (``orbitsr.cli.discover`` holds ``orbitsr discover``),
and :mod:`orbitsr.cli.app` for the group, its error handling and the options
and rendering they share. Every command is a thin layer over the Python API;
any :class:`~orbitsr.exceptions.OrbitsrError` becomes one ``Error: ...`` line
on stderr and exit code 2 (``--debug`` shows the traceback instead).
"""

from orbitsr.cli import (  # noqa: F401  (importing a command module registers it)
    batch,
    compare,
    convert,
    discover,
    engines,
    gap,
    inspect,
    laws,
    loadshare,
    report,
    synth,
)
from orbitsr.cli.app import main

__all__ = ["main"]
