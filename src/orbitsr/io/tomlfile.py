"""Read a TOML file the user gave (a case file, a convert map) without hanging or crashing.

A FIFO blocks ``open`` until a writer comes, ``/dev/zero`` reads until memory
runs out, a file nested 200 000 levels deep overflows tomllib's recursion, a
non-UTF-8 file raises a decoding error. Each becomes one message naming the
file, raised as the caller's error class.
"""

from __future__ import annotations

import os
import tomllib
from pathlib import Path
from typing import Any

from orbitsr.exceptions import OrbitsrError
from orbitsr.io.guard import input_problem

__all__ = ["MAX_TOML_BYTES", "read_toml"]

# A case file or a map is a few kB; more is not a hand-written TOML file.
MAX_TOML_BYTES = 1 << 20


def read_toml(
    path: str | os.PathLike[str], what: str, error: type[OrbitsrError]
) -> dict[str, Any]:
    """The tables of TOML file ``path``, or ``error`` with one line saying why not.

    Parameters
    ----------
    path : path
    what : str
        What the file is, for messages ("a TOML case file").
    error : OrbitsrError subclass
        Raised with the message (``CaseError``, ``ConvertError``).
    """
    p = Path(path)
    problem = input_problem(p, what)
    if problem:
        raise error(f"{p}: {problem}")
    if p.is_dir():
        raise error(f"{p}: is a directory: expected {what}")
    try:
        with open(p, "rb") as fh:
            raw = fh.read(MAX_TOML_BYTES + 1)
    except OSError as exc:
        raise error(f"{p}: cannot be read ({exc.strerror or exc})") from exc
    if len(raw) > MAX_TOML_BYTES:
        raise error(
            f"{p}: is larger than {MAX_TOML_BYTES // 1024} KiB: expected {what} of a few kB "
            "(is it the right file?)"
        )
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise error(
            f"{p}: is not UTF-8 text (byte {exc.start} is {raw[exc.start]:#04x}): save it as UTF-8"
        ) from exc
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise error(f"{p}: is not valid TOML ({exc})") from exc
    except RecursionError as exc:
        raise error(f"{p}: is nested too deeply to be {what}") from exc
