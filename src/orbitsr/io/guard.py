"""Every link, virtual source and external file checked before HDF5 follows it.

HDF5 follows soft and external links, virtual-dataset sources and external
raw storage by itself, deep inside a read. A hostile file turns each into a
fault orbitsr cannot catch: a virtual dataset whose source is itself
segfaults, an external link to a FIFO blocks forever, a missing source reads
as zeros. So every one is resolved here first, with a depth limit and a
"regular file" test, and refused as a :class:`Hazard` naming the HDF5 path;
the callers (:mod:`orbitsr.io.hdf5`, the ``.mat`` v7.3 reader) retell it in
their own error class.
"""

from __future__ import annotations

import errno
import os
from pathlib import Path
from typing import Any

import h5py

from orbitsr.io.limits import not_a_regular_file

__all__ = ["MAX_LINK_DEPTH", "Hazard", "check_dataset", "check_paths", "input_problem"]

# links (soft, external, virtual sources) followed in a chain before it is called a loop
MAX_LINK_DEPTH = 16


class Hazard(Exception):
    """An HDF5 object that reading would crash on, block on, or read wrongly.

    Parameters
    ----------
    hdf5_path : str
        The object in the file the user gave (``/sun/y``).
    rule : str
        What is wrong and the fix.
    """

    def __init__(self, hdf5_path: str, rule: str) -> None:
        self.hdf5_path = hdf5_path
        self.rule = rule
        super().__init__(f"{hdf5_path} {rule}")


def input_problem(path: str | os.PathLike[str], expected: str = "a regular file") -> str | None:
    """Why ``path`` cannot be read as a file (a loop, a dangling link, a FIFO), or None.

    Never opens ``path``. A missing file or a folder is None: the callers have
    their own words (and a "Did you mean") for those.

    Parameters
    ----------
    path : path
    expected : str
        What the caller reads (``"a run file"``), named after a special file.

    Returns
    -------
    str or None
        E.g. ``"is a symbolic link that loops (a link to itself, or a ring of
        links): fix or remove the link"``.
    """
    try:
        os.stat(path)
    except OSError as exc:
        if exc.errno == errno.ELOOP:
            return (
                "is a symbolic link that loops (a link to itself, or a ring of links): "
                "fix or remove the link"
            )
        if os.path.islink(path):
            return (
                f"is a symbolic link to '{os.readlink(path)}', which does not exist: "
                "fix the link or give the file it should point to"
            )
        return None
    kind = not_a_regular_file(path)
    return f"is {kind}, not a regular file: expected {expected}" if kind else None


def _candidates(name: str, here: Path) -> list[Path]:
    """Where HDF5 looks for a file named by a link or a dataset, in its order."""
    p = Path(name)
    if p.is_absolute():
        return [p]
    folders = [
        Path(v)
        for key in ("HDF5_EXT_PREFIX", "HDF5_VDS_PREFIX", "HDF5_EXTFILE_PREFIX")
        if (v := os.environ.get(key))
    ]
    return [folder / p for folder in (*folders, here, Path.cwd())]


def _locate(name: str, here: Path, where: str, what: str) -> Path | None:
    """The regular file HDF5 would open for ``name``, or None if none exists.

    Raises :class:`Hazard` if a candidate is a loop, a dangling link or a
    special file (HDF5 would block on a FIFO, or read a device forever).
    """
    for candidate in _candidates(name, here):
        if not os.path.lexists(candidate):
            continue
        problem = input_problem(candidate)
        if problem:
            raise Hazard(
                where,
                f"{what} '{name}', which {problem.split(':')[0]}: HDF5 cannot read it "
                "safely; write the values into the run file",
            )
        if candidate.is_file():
            return candidate
    return None


def _same_file(f: h5py.File, path: Path) -> bool:
    try:
        return os.path.samefile(f.filename, path)
    except OSError:
        return False


def check_paths(f: h5py.File, paths: list[str], *, depth: int = 0) -> None:
    """Check every link on the way to each of ``paths`` (absolute HDF5 paths) in ``f``.

    Soft links are followed by hand with a depth limit; an external link's
    file must be a regular file, and the path inside it is checked the same
    way. After this, ``f.get(path)`` cannot hang or loop.

    Raises
    ------
    Hazard
        For a chain of links over :data:`MAX_LINK_DEPTH` (a loop), or an
        external link to a special file.
    """
    for path in paths:
        _check_path(f, path, depth, path)


def _loop(shown: str) -> Hazard:
    return Hazard(
        shown,
        f"is reached through more than {MAX_LINK_DEPTH} links (soft, external or virtual) "
        "in a chain: they loop. Fix the links, or write the values into the file",
    )


def _check_path(f: h5py.File, path: str, depth: int, shown: str) -> None:
    if depth > MAX_LINK_DEPTH:
        raise _loop(shown)
    group: Any = f["/"]
    walked = ""
    for part in [p for p in path.split("/") if p]:
        walked += "/" + part
        if not isinstance(group, h5py.Group):
            return  # the reader says what it found instead of a group
        try:
            link = group.get(part, getlink=True)
        except (KeyError, OSError, RuntimeError, ValueError):
            return  # the reader's own f.get says the object cannot be opened
        if link is None:
            return
        if isinstance(link, h5py.SoftLink):
            target = link.path if link.path.startswith("/") else f"{group.name}/{link.path}"
            _check_path(f, target, depth + 1, shown)
        elif isinstance(link, h5py.ExternalLink):
            _check_external_link(f, link, depth + 1, shown)
        try:
            group = group.get(part)
        except (KeyError, OSError, RuntimeError, ValueError):
            return
        if group is None:
            return


def _check_external_link(f: h5py.File, link: h5py.ExternalLink, depth: int, shown: str) -> None:
    here = Path(f.filename).parent
    found = _locate(link.filename, here, shown, "is an external link to the file")
    if found is None:
        return  # HDF5 reports the object missing; the reader says so
    if depth > MAX_LINK_DEPTH:
        raise _loop(shown)
    try:
        other = h5py.File(found, "r")
    except (OSError, ValueError):
        return  # not HDF5: HDF5 will not follow it either
    with other:
        _check_path(other, link.path, depth, shown)


def check_dataset(f: h5py.File, obj: h5py.Dataset, shown: str, *, depth: int = 0) -> None:
    """Refuse a dataset whose values live elsewhere and cannot be read right.

    External raw files must exist and be regular files; a virtual dataset's
    every source must exist (else HDF5 reads its fill value, zeros), be a
    regular file, and not lead back to itself (HDF5 segfaults on that).

    Raises
    ------
    Hazard
        Naming ``shown`` (the path the user's file calls it).
    """
    here = Path(f.filename).parent
    try:
        external = obj.external or []
        virtual = obj.virtual_sources() if obj.is_virtual else []
    except (OSError, RuntimeError, ValueError) as exc:
        raise Hazard(shown, f"cannot be opened ({exc})") from exc
    for entry in external:
        name = os.fsdecode(entry[0])
        if _locate(name, here, shown, "keeps its values in the external file") is None:
            raise Hazard(
                shown,
                f"keeps its values in the external file '{name}', which does not exist: "
                "put it beside the run file, or write the values into the run file",
            )
    for source in virtual:
        if depth >= MAX_LINK_DEPTH:
            raise _loop(shown)
        name = source.file_name
        if name == ".":
            found = Path(f.filename)
        else:
            located = _locate(name, here, shown, "is a virtual dataset whose source file is")
            if located is None:
                raise Hazard(
                    shown,
                    f"is a virtual dataset whose source file '{name}' does not exist "
                    "(HDF5 would read zeros): put it beside the run file, or write the "
                    "values into the run file (h5repack -l CONTI)",
                )
            found = located
        in_this_file = name == "." or _same_file(f, found)
        target = "/" + source.dset_name.lstrip("/")
        if in_this_file and target == obj.name:
            raise Hazard(
                shown,
                "is a virtual dataset whose source is itself (HDF5 crashes reading it): "
                "write the values into the run file",
            )
        other = f if in_this_file else _open_quietly(found)
        if other is None:
            raise Hazard(
                shown,
                f"is a virtual dataset whose source file '{name}' is not an HDF5 file "
                "(HDF5 would read zeros): write the values into the run file",
            )
        try:
            _check_path(other, target, depth + 1, shown)
            src = other.get(target)
            if not isinstance(src, h5py.Dataset):
                where = "this file" if in_this_file else f"'{name}'"
                raise Hazard(
                    shown,
                    f"is a virtual dataset of '{source.dset_name}', which {where} lacks: "
                    "HDF5 would read its fill value (zeros) instead",
                )
            check_dataset(other, src, shown, depth=depth + 1)
        finally:
            if other is not f:
                other.close()


def _open_quietly(path: Path | None) -> h5py.File | None:
    if path is None:
        return None
    try:
        return h5py.File(path, "r")
    except (OSError, ValueError):
        return None
