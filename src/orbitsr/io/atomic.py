"""Write-then-rename, so a failed or interrupted command never leaves half a file.

Every :class:`OSError` on the way (a folder that cannot be made, a read-only
disk, a full one, a name too long) comes out as an :class:`OutputError` that
names the file the caller asked for, never the temporary ``.part`` file.
"""

from __future__ import annotations

import contextlib
import errno
import os
import secrets
from collections.abc import Iterator
from pathlib import Path

from orbitsr.exceptions import OrbitsrError

__all__ = [
    "NAME_MAX",
    "OutputError",
    "TargetExistsError",
    "atomic_path",
    "check_target",
    "remove_partial_files",
    "write_text_atomic",
]

# Bytes in one file name on every file system orbitsr expects (ext4, xfs, btrfs, APFS, NTFS).
NAME_MAX = 255
_PART = ".part"
_RANDOM = 8  # characters of randomness in a temporary name

# Temporary files being written now, for a signal handler to remove.
_ACTIVE: set[Path] = set()


class TargetExistsError(OrbitsrError):
    """An output that appeared while it was being written, without ``--force``."""

    def __init__(self, target: Path) -> None:
        super().__init__(
            f"{target} appeared while this command was writing it (another command wrote it "
            "meanwhile?): it is left as it is; pass --force to replace it"
        )
        self.target = target


class OutputError(OSError):
    """Writing an output failed; nothing was left behind.

    Parameters
    ----------
    code : int
        The system's error number (``errno.ENOSPC``, ...).
    target : path
        The file the caller asked to write.
    path : path, optional
        The path the system refused, when it is not ``target`` itself: the
        folder that cannot be made, or the file standing where a folder must be.

    Attributes
    ----------
    target : Path
        As given.
    filename : str
        ``path`` if given, else ``target``; never the temporary file.
    """

    def __init__(
        self,
        code: int,
        target: str | os.PathLike[str],
        path: str | os.PathLike[str] | None = None,
    ) -> None:
        self.target = Path(target)
        super().__init__(code, os.strerror(code), os.fspath(path if path is not None else target))


def remove_partial_files() -> None:
    """Remove every temporary file an unfinished :func:`atomic_path` holds."""
    for path in list(_ACTIVE):
        with contextlib.suppress(OSError):
            path.unlink()
        _ACTIVE.discard(path)


def _temporary_name(name: str) -> str:
    """``.NAME.xxxxxxxx.part``, NAME shortened so the whole fits in :data:`NAME_MAX` bytes."""
    room = NAME_MAX - len(".") - len(".") - _RANDOM - len(_PART)
    short = name.encode("utf-8", "surrogateescape")[:room].decode("utf-8", "ignore")
    return f".{short}.{secrets.token_hex(_RANDOM // 2)}{_PART}"


def _blocking_file(folder: Path) -> Path | None:
    """The nearest existing ancestor of ``folder`` (itself included) if it is not a folder."""
    for p in (folder, *folder.parents):
        if os.path.lexists(p):
            return None if p.is_dir() else p
    return None


def check_target(target: str | os.PathLike[str]) -> None:
    """Refuse, before anything is written, a target that can never be written.

    A caller about to do long work for an output (or several) can call this
    first, so that a name too long or a file where a folder must be fails at once.

    Raises
    ------
    OutputError
        If a part of the path is longer than :data:`NAME_MAX` bytes, ``target``
        is a folder, or a file stands where one of its folders must be.
    """
    target = Path(target)
    for part in (target, *target.parents):
        if len(part.name.encode("utf-8", "surrogateescape")) > NAME_MAX:
            raise OutputError(errno.ENAMETOOLONG, target, None if part == target else part)
    if target.is_dir():
        raise OutputError(errno.EISDIR, target)
    blocking = _blocking_file(target.parent)
    if blocking is not None:
        raise OutputError(errno.ENOTDIR, target, blocking)


def _as_output_error(exc: OSError, target: Path, tmp_path: Path | None) -> OSError:
    """``exc`` retold about ``target``; an error about another file is returned unchanged."""
    if isinstance(exc, OutputError):
        return exc
    code = exc.errno or errno.EIO
    filename = None if exc.filename is None else Path(os.fsdecode(exc.filename))
    if filename is None or filename in (tmp_path, target):
        return OutputError(code, target)
    if filename in (target.parent, *target.parent.parents):
        return OutputError(code, target, filename)
    return exc  # about some other file the body touched


@contextlib.contextmanager
def atomic_path(target: str | os.PathLike[str], *, exclusive: bool = False) -> Iterator[Path]:
    """Yield a temporary path beside ``target``; rename it onto ``target`` on success.

    On an exception the temporary file is removed and ``target`` is untouched.
    With ``exclusive`` the finished file is linked to ``target`` only if no file
    is there (an atomic no-clobber): of two writers started at once without
    ``--force``, one wins and the other fails instead of replacing it.

    Raises
    ------
    OutputError
        If the folder cannot be made, the file cannot be created, written or
        renamed (permission, read-only or full disk, a name over
        :data:`NAME_MAX` bytes, a file where a folder must be, ...).
    """
    target = Path(target)
    tmp_path: Path | None = None  # the temporary file, once made
    candidate: Path | None = None  # the name being tried for it
    try:
        check_target(target)
        target.parent.mkdir(parents=True, exist_ok=True)
        # inside the try: a Ctrl-C right after the file is made must not leave the .part behind
        for _ in range(100):
            candidate = target.parent / _temporary_name(target.name)
            _ACTIVE.add(candidate)  # before it exists: a signal may come at any moment
            try:
                # permissions as the umask says, as open() would give the final file
                fd = os.open(candidate, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666)
            except FileExistsError:
                _ACTIVE.discard(candidate)
                continue
            except BaseException:
                _ACTIVE.discard(candidate)
                raise
            tmp_path = candidate
            os.close(fd)
            break
        else:
            raise OutputError(errno.EEXIST, target)
        yield tmp_path
        if exclusive:
            try:
                os.link(tmp_path, target)
            except FileExistsError:
                raise TargetExistsError(target) from None
            except OSError as exc:
                if exc.errno not in (errno.EPERM, errno.EOPNOTSUPP, errno.EXDEV):
                    raise
                # no hard links here (some network filesystems): check, then rename
                if target.exists():
                    raise TargetExistsError(target) from None
                os.replace(tmp_path, target)
            else:
                tmp_path.unlink()
        else:
            os.replace(tmp_path, target)
    except BaseException as exc:
        if tmp_path is not None:
            with contextlib.suppress(OSError):
                tmp_path.unlink()
        if isinstance(exc, OSError):
            told = _as_output_error(exc, target, candidate)
            if told is not exc:
                raise told from exc
        raise
    finally:
        if tmp_path is not None:
            _ACTIVE.discard(tmp_path)


def write_text_atomic(
    target: str | os.PathLike[str], text: str, *, exclusive: bool = False
) -> None:
    """Write ``text`` (UTF-8) to ``target`` atomically (never over a file, if ``exclusive``)."""
    with atomic_path(target, exclusive=exclusive) as tmp:
        tmp.write_text(text, encoding="utf-8")
