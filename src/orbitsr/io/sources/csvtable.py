"""CSV and TSV tables (pandas): header row, delimiter and decimal comma sniffed."""

from __future__ import annotations

import csv as std_csv
import re
from pathlib import Path

import numpy as np
import pandas as pd

from orbitsr.io.sources.base import ConvertError, SourceTable

__all__ = ["CsvTable"]


class CsvTable(SourceTable):
    format_name = "csv"
    suffixes = (".csv", ".tsv", ".txt", ".dat")

    def __init__(self, path: Path) -> None:
        super().__init__(path)
        try:
            head = path.read_text(encoding="utf-8", errors="replace")[:8192]
        except OSError as exc:
            raise ConvertError(f"{path}: cannot be read ({exc})") from exc
        lines = [ln for ln in head.splitlines() if ln.strip()][:20]
        if not lines:
            raise ConvertError(f"{path}: is empty: expected a header row and data")
        try:
            dialect = std_csv.Sniffer().sniff("\n".join(lines), delimiters=",;\t ")
            sep = dialect.delimiter
        except std_csv.Error:
            sep = ","
        # a decimal comma: "1,25" inside ';'- or tab-separated data
        body = "\n".join(lines[1:])
        decimal = "," if sep in ";\t" and any(c.isdigit() for c in body) and "," in body else "."
        try:
            self.frame = pd.read_csv(path, sep=sep, decimal=decimal, engine="python")
        except (pd.errors.ParserError, UnicodeDecodeError, ValueError) as exc:
            raise ConvertError(f"{path}: not a readable CSV table ({exc})") from exc
        self.frame.columns = [str(c).strip() for c in self.frame.columns]

    @property
    def channels(self) -> list[str]:
        return list(self.frame.columns)

    def _read(self, name: str) -> np.ndarray:
        raw = self.frame[name]
        values = pd.to_numeric(raw, errors="coerce")
        # pandas already read empty cells and NaN/NA spellings as NaN: those are dropouts.
        # Anything else that is not a number is refused, never silently made NaN.
        bad = np.flatnonzero(values.isna().to_numpy() & raw.notna().to_numpy())
        if bad.size:
            first = str(raw.iloc[bad[0]])
            shown = first if len(first) <= 40 else first[:40] + "…"
            hint = ""
            if re.fullmatch(r"\s*[-+]?\d+,\d+\s*", first):
                hint = (
                    " (a decimal comma: separate the columns with ';' or a tab, "
                    "and orbitsr reads '1,5' as 1.5)"
                )
            raise ConvertError(
                f"{self.path}: column '{name}' has "
                + (
                    "1 cell that is not a number"
                    if bad.size == 1
                    else f"{bad.size} cells that are not numbers"
                )
                + ", the first in data row "
                + f"{int(bad[0]) + 1} (line {int(bad[0]) + 2} if the header is one line): "
                f"{shown!r}{hint}. Empty cells and NaN are read as dropouts: "
                "blank or fix the others"
            )
        return values.to_numpy(dtype=float)
