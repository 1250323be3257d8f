"""Readers of what test rigs and simulators write, one module per format.

``open_source(path)`` picks the reader by suffix; a new format is one module
with a :class:`SourceTable` subclass added to :data:`READERS`.
"""

from __future__ import annotations

from pathlib import Path

from orbitsr.exceptions import did_you_mean
from orbitsr.io.limits import not_a_regular_file
from orbitsr.io.sources.base import ConvertError, SourceTable
from orbitsr.io.sources.csvtable import CsvTable
from orbitsr.io.sources.matlab import MatTable
from orbitsr.io.sources.tdms import TdmsTable, tdms_available

__all__ = ["READERS", "ConvertError", "SourceTable", "open_source", "readers"]

READERS: list[type[SourceTable]] = [CsvTable, MatTable, TdmsTable]


def readers() -> dict[str, str]:
    """Format name -> "usable" or why not (for `orbitsr convert --help` and errors)."""
    return {
        r.format_name: "usable"
        if r is not TdmsTable or tdms_available()
        else "needs pip install 'orbitsr[tdms]'"
        for r in READERS
    }


def open_source(path: str | Path) -> SourceTable:
    """The reader for ``path``, chosen by its suffix."""
    p = Path(path)
    if not p.exists():
        raise ConvertError(f"{p}: does not exist")
    if p.is_dir():
        raise ConvertError(f"{p}: is a directory: expected a CSV, .mat or .tdms file")
    kind = not_a_regular_file(p)
    if kind:
        raise ConvertError(
            f"{p}: is {kind}, not a regular file: convert reads a CSV, .mat or .tdms file "
            "(save the stream to a file first)"
        )
    suffix = p.suffix.lower()
    for reader in READERS:
        if suffix in reader.suffixes:
            return reader(p)
    known = [s for r in READERS for s in r.suffixes]
    raise ConvertError(
        f"{p}: unknown format '{suffix}': orbitsr converts {', '.join(known)}."
        + did_you_mean(suffix, known)
    )
