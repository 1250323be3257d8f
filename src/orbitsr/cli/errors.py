"""What the CLI says about faults that are not orbitsr's own errors: the file system, memory.

:func:`os_error_message` turns any :class:`OSError` into one plain line that
names the file the user gave (never a temporary ``.part`` file), what went
wrong and the fix; :func:`memory_error_message` gives advice that fits the
command that ran out of memory. ``_Group.invoke`` in :mod:`orbitsr.cli.app`
prints either as ``Error: ...`` with exit code 2.
"""

from __future__ import annotations

import errno
import os
import sys
from pathlib import Path

__all__ = ["memory_error_message", "os_error_message"]


def _folder(path: Path) -> str:
    return str(path.parent) if str(path.parent) not in ("", ".") else "the current folder"


def _why(code: int | None, target: Path, refused: Path) -> str:
    """What went wrong with ``target`` (the system refused ``refused``) and the fix."""
    folder = _folder(target)
    if code in (errno.EACCES, errno.EPERM):
        return (
            f"permission denied in {folder}: write to a folder you may write to, "
            "or ask for write permission on it"
        )
    if code == errno.EROFS:
        return f"{folder} is on a read-only file system: write to another disk"
    if code == errno.ENOSPC:
        return f"no space left on the disk holding {folder}: free some space or write elsewhere"
    if code == errno.EDQUOT:
        return f"the disk quota for {folder} is used up: free some space or write elsewhere"
    if code == errno.EFBIG:
        return (
            "the file would be larger than this system allows (a file-size limit such as "
            "ulimit -f, or the file system's largest file): raise the limit, write to "
            "another file system, or write less (a shorter run)"
        )
    if code == errno.ENAMETOOLONG:
        from orbitsr.io.atomic import NAME_MAX  # an error path: the I/O layer may load now

        for part in (refused, *refused.parents):
            size = len(part.name.encode("utf-8", "surrogateescape"))
            if size > NAME_MAX:
                whose = "its name" if part == target else f"the folder name {part.name!r}"
                return (
                    f"{whose} is {size} bytes long; a file or folder name may have at most "
                    f"{NAME_MAX}: give a shorter name"
                )
        return "the path is longer than this system allows: write to a shorter path"
    if code in (errno.ENOTDIR, errno.EEXIST) and refused != target:
        return f"{refused} is a file, not a folder: write to another folder or move that file"
    if code == errno.EISDIR:
        return f"it is a folder: give a file name, e.g. {target / 'out'}"
    if code == errno.ENOENT:
        if target.parent.is_dir():
            return f"{folder} does not accept new files (a system folder?): write elsewhere"
        return f"the folder {folder} does not exist (was it removed?): create it and try again"
    if code == errno.ELOOP:
        return "a symbolic link on the way loops: fix or remove the link"
    if code in (errno.EBUSY, errno.ETXTBSY):
        return "it is in use by another program: close that program and try again"
    if code == errno.EIO:
        return (
            "the disk reported an input/output error: check the disk (or network share) "
            "and try again"
        )
    if code == errno.EMFILE or code == errno.ENFILE:
        return "too many files are open: close other programs and try again"
    text = os.strerror(code) if code else "the system refused it"
    return f"{text.lower()} (errno {code})" if code else text


def os_error_message(exc: OSError) -> str:
    """One plain line for ``exc``: the file the user gave, what went wrong, the fix.

    Parameters
    ----------
    exc : OSError
        An :class:`~orbitsr.io.atomic.OutputError` (writing an output failed)
        or any other OSError (its ``filename``, when set, is named).

    Returns
    -------
    str
        E.g. ``cannot write out/run.h5: no space left on the disk holding out:
        free some space or write elsewhere``.
    """
    # by the class the writer raised, when the writer has been loaded: mapping an error
    # never imports the HDF5 layer (an OutputError cannot exist before its module does)
    atomic = sys.modules.get("orbitsr.io.atomic")
    if atomic is not None and isinstance(exc, atomic.OutputError):
        refused = Path(exc.filename) if exc.filename else exc.target
        return f"cannot write {exc.target}: {_why(exc.errno, exc.target, refused)}"
    if exc.filename is not None:
        path = Path(os.fsdecode(exc.filename))
        if exc.errno in (errno.EACCES, errno.EPERM):
            return f"{path}: permission denied: check its permissions (and its folder's)"
        if exc.errno == errno.EISDIR:
            return f"{path}: is a folder: give a file"
        if exc.errno == errno.ENOENT:
            return f"{path}: does not exist: check the name"
        return f"{path}: {_why(exc.errno, path, path)}"
    reason = exc.strerror or str(exc) or type(exc).__name__
    return f"the system refused an operation: {reason} (errno {exc.errno}); run with --debug"


# Commands that can read a long run in windows, and how.
_WINDOWED = ("discover", "batch", "gap", "compare", "loadshare", "report", "inspect")


def memory_error_message(command: str | None) -> str:
    """Out-of-memory advice that fits ``command`` (the subcommand's name, or None)."""
    if command == "synth":
        return "out of memory: simulate a shorter run (--seconds) or on a larger machine"
    if command == "convert":
        return (
            "out of memory: the source file is too large to convert at once; split it into "
            "shorter files and convert each"
        )
    if command in _WINDOWED:
        return "out of memory: read long runs in windows (orbitsr batch RUN --window 600)"
    return "out of memory: work on shorter runs or on a larger machine"
