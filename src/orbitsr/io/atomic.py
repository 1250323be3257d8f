"""Write-then-rename, so a failed or interrupted command never leaves half a file."""

from __future__ import annotations

import contextlib
import os
import tempfile
from collections.abc import Iterator
from pathlib import Path

__all__ = ["atomic_path", "remove_partial_files", "write_text_atomic"]

# Temporary files being written now, for a signal handler to remove.
_ACTIVE: set[Path] = set()


def remove_partial_files() -> None:
    """Remove every temporary file an unfinished :func:`atomic_path` holds."""
    for path in list(_ACTIVE):
        with contextlib.suppress(OSError):
            path.unlink()
        _ACTIVE.discard(path)


@contextlib.contextmanager
def atomic_path(target: str | os.PathLike[str]) -> Iterator[Path]:
    """Yield a temporary path beside ``target``; rename it onto ``target`` on success.

    On an exception the temporary file is removed and ``target`` is untouched.
    """
    target = Path(target)
    target.parent.mkdir(parents=True, exist_ok=True)
    tmp_path: Path | None = None
    try:
        # inside the try: a Ctrl-C right after mkstemp must not leave the .part behind
        fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".part", dir=target.parent)
        tmp_path = Path(tmp)
        _ACTIVE.add(tmp_path)
        os.close(fd)
        # mkstemp makes 0600 files; give the result the permissions open() would.
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp_path, 0o666 & ~umask)
        yield tmp_path
        os.replace(tmp_path, target)
    except BaseException:
        if tmp_path is not None:
            with contextlib.suppress(FileNotFoundError):
                tmp_path.unlink()
        raise
    finally:
        if tmp_path is not None:
            _ACTIVE.discard(tmp_path)


def write_text_atomic(target: str | os.PathLike[str], text: str) -> None:
    """Write ``text`` (UTF-8) to ``target`` atomically."""
    with atomic_path(target) as tmp:
        tmp.write_text(text, encoding="utf-8")
