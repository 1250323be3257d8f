"""Standard output that survives its reader going away (``orbitsr ... | head -1``).

When the reader of a pipe exits, the next write to stdout raises
``BrokenPipeError``; unhandled, click turns it into exit code 1 with no message
and the command stops before it writes its report or JSON. :data:`stdout`
swallows that error once, points file descriptor 1 at ``/dev/null`` (so the
interpreter's final flush cannot fail either) and lets the command finish:
its files are written and it exits 0, as ``yes | head -1`` does.
"""

from __future__ import annotations

import os
import sys
from typing import Any

__all__ = ["PipeSafeStdout", "stdout"]


class PipeSafeStdout:
    """A file-like view of the current ``sys.stdout`` that drops writes once the reader left.

    The current ``sys.stdout`` is looked up at every call (click's test runner
    swaps it), so one instance serves the whole process.
    """

    def __init__(self) -> None:
        self.reader_gone = False

    def _gone(self) -> None:
        self.reader_gone = True
        try:
            devnull = os.open(os.devnull, os.O_WRONLY)
            os.dup2(devnull, sys.stdout.fileno())
            os.close(devnull)
        except (OSError, ValueError, AttributeError):
            pass  # not a real file descriptor (a test's buffer): writes are dropped below

    def write(self, text: str) -> int:
        if not self.reader_gone:
            try:
                return sys.stdout.write(text)
            except BrokenPipeError:
                self._gone()
        return len(text)

    def flush(self) -> None:
        if not self.reader_gone:
            try:
                sys.stdout.flush()
            except BrokenPipeError:
                self._gone()

    def isatty(self) -> bool:
        return not self.reader_gone and sys.stdout.isatty()

    def fileno(self) -> int:
        return sys.stdout.fileno()

    @property
    def encoding(self) -> str:
        return getattr(sys.stdout, "encoding", None) or "utf-8"

    def __getattr__(self, name: str) -> Any:
        return getattr(sys.stdout, name)


stdout = PipeSafeStdout()
