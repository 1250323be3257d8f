"""The ``orbitsr`` command line: parse, call the library, render.

One module per command (``orbitsr.cli.discover`` holds ``orbitsr discover``),
and :mod:`orbitsr.cli.app` for the group, its error handling and the options
and rendering they share. Every command is a thin layer over the Python API;
any :class:`~orbitsr.exceptions.OrbitsrError` becomes one ``Error: ...`` line
on stderr and exit code 2 (``--debug`` shows the traceback instead).

This module imports nothing until asked: :func:`run` (the ``orbitsr``
program) makes Ctrl-C and SIGTERM exit 130 before it loads the commands, so an
interrupt during start-up prints no traceback; ``main`` (the click group,
with every command registered) is loaded on first use.
"""

from __future__ import annotations

import importlib
import signal
import sys
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from orbitsr.cli.app import main

__all__ = ["COMMANDS", "main", "run"]

# the modules whose import registers a command on ``main``
COMMANDS = (
    "batch",
    "compare",
    "convert",
    "discover",
    "engines",
    "gap",
    "inspect",
    "laws",
    "loadshare",
    "report",
    "synth",
)


def __getattr__(name: str) -> Any:
    if name != "main":
        raise AttributeError(f"module 'orbitsr.cli' has no attribute {name!r}")
    for command in COMMANDS:
        importlib.import_module(f"orbitsr.cli.{command}")
    from orbitsr.cli.app import main

    globals()["main"] = main
    return main


def run() -> None:
    """The ``orbitsr`` program: exit 130 on Ctrl-C or SIGTERM from the first moment on."""
    from orbitsr.cli.interrupt import install

    install()
    try:
        sys.exit(__getattr__("main")())
    finally:
        # the command is over, its outputs complete: a signal during the interpreter's
        # teardown is ignored, where Python would restore the default and die of it
        # (exit -2, not 0 or 130). Python leaves ignored signals ignored at shutdown.
        for sig in (signal.SIGINT, signal.SIGTERM):
            signal.signal(sig, signal.SIG_IGN)
