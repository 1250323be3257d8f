"""LabVIEW TDMS files through npTDMS (the optional extra ``orbitsr[tdms]``)."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np

from orbitsr.io.sources.base import ConvertError, SourceTable

__all__ = ["TdmsTable", "tdms_available"]


def tdms_available() -> bool:
    return importlib.util.find_spec("nptdms") is not None


class TdmsTable(SourceTable):
    format_name = "tdms"
    suffixes = (".tdms",)

    def __init__(self, path: Path) -> None:
        super().__init__(path)
        if not tdms_available():
            raise ConvertError(f"{path}: reading TDMS needs npTDMS: pip install 'orbitsr[tdms]'")
        from nptdms import TdmsFile

        try:
            tdms = TdmsFile.read(path)
        except Exception as exc:  # npTDMS raises many kinds on a bad file
            raise ConvertError(f"{path}: not a readable TDMS file ({exc})") from exc
        self.data = {f"{g.name}/{c.name}": c[:] for g in tdms.groups() for c in g.channels()}

    @property
    def channels(self) -> list[str]:
        return list(self.data)

    def _read(self, name: str) -> np.ndarray:
        return np.asarray(self.data[name])
