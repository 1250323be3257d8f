"""What Ctrl-C and SIGTERM do to the ``orbitsr`` program: no traceback, exit 130.

Installed by :func:`orbitsr.cli.run` before anything else is imported, and by
every command while it runs, so an interrupt at any moment (start-up
included) removes half-written outputs, says ``Interrupted`` and exits 130.
"""

from __future__ import annotations

import contextlib
import os
import signal
import sys
from typing import Any

__all__ = ["EXIT_INTERRUPTED", "install", "interrupted"]

EXIT_INTERRUPTED = 130


def interrupted(signum: int, frame: Any) -> None:
    """SIGTERM or Ctrl-C: remove half-written outputs, say so, exit 130.

    Exiting from the handler (not by raising) because a KeyboardInterrupt raised
    inside HDF5's C callbacks is swallowed and the write would go on, and
    because a search running in a worker thread (Operon) ends with the process.
    """
    # only a command that has started writing has loaded the writer (and its h5py):
    # an interrupt during start-up has nothing to remove and must not import it. The
    # signal can land while either module is half-imported (in sys.modules, its
    # functions not yet defined): then nothing has been written or started by it.
    remove = getattr(sys.modules.get("orbitsr.io.atomic"), "remove_partial_files", None)
    if remove is not None:
        remove()
    # batch's pool workers must not outlive it
    children = getattr(sys.modules.get("multiprocessing"), "active_children", None)
    if children is not None:
        for child in children():
            with contextlib.suppress(OSError, ValueError):
                child.kill()
    # stderr closed, or interrupted in the middle of its own write: the exit code says it
    with contextlib.suppress(Exception):
        sys.stderr.write("Interrupted\n")
        sys.stderr.flush()
    os._exit(EXIT_INTERRUPTED)


def install() -> dict[int, Any]:
    """Make SIGINT and SIGTERM call :func:`interrupted`; the handlers they had, by signal."""
    return {sig: signal.signal(sig, interrupted) for sig in (signal.SIGTERM, signal.SIGINT)}
