"""The interface every source-format reader implements: named 1-D channels."""

from __future__ import annotations

import abc
from pathlib import Path

import numpy as np

from orbitsr.exceptions import ConvertError, did_you_mean

__all__ = ["ConvertError", "SourceTable"]


class SourceTable(abc.ABC):
    """A file of named channels (columns, variables, TDMS group/channel)."""

    format_name: str = ""
    suffixes: tuple[str, ...] = ()

    def __init__(self, path: Path) -> None:
        self.path = path

    @property
    @abc.abstractmethod
    def channels(self) -> list[str]:
        """Every channel name the file has."""

    @abc.abstractmethod
    def _read(self, name: str) -> np.ndarray:
        """The values of channel ``name`` (exists)."""

    def get(self, name: str) -> np.ndarray:
        """Channel ``name`` as a float array; an error listing the channels if absent."""
        if name not in self.channels:
            raise ConvertError(
                f"{self.path}: no channel '{name}'. It has: {', '.join(self.channels)}."
                + did_you_mean(name, self.channels)
            )
        values = np.asarray(self._read(name))
        if values.dtype.kind not in "fiu":
            try:
                values = values.astype(float)
            except (TypeError, ValueError) as exc:
                raise ConvertError(
                    f"{self.path}: channel '{name}' is not numeric ({values.dtype})"
                ) from exc
        return np.asarray(values, dtype=float).ravel()
