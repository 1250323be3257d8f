"""MATLAB .mat files: v5 (scipy.io) and the HDF5-based v7.3 (h5py, in orbitsr.io)."""

from __future__ import annotations

from pathlib import Path

import h5py
import numpy as np
import scipy.io

from orbitsr.io.sources.base import ConvertError, SourceTable

__all__ = ["MatTable"]


def _flatten(prefix: str, value: object, out: dict[str, np.ndarray]) -> None:
    if isinstance(value, np.ndarray) and value.dtype.names:  # a struct
        for field in value.dtype.names:
            _flatten(f"{prefix}.{field}", value[field].squeeze()[()], out)
    elif isinstance(value, np.ndarray) and value.dtype.kind in "fiub":
        out[prefix] = value
    elif isinstance(value, int | float):
        out[prefix] = np.asarray(value)


class MatTable(SourceTable):
    format_name = "mat"
    suffixes = (".mat",)

    def __init__(self, path: Path) -> None:
        super().__init__(path)
        self.vars: dict[str, np.ndarray] = {}
        if h5py.is_hdf5(path):  # v7.3
            with h5py.File(path, "r") as f:

                def visit(name: str, obj: object) -> None:
                    if isinstance(obj, h5py.Dataset) and obj.dtype.kind in "fiu":
                        self.vars[name.replace("/", ".")] = obj[()]

                f.visititems(visit)
            self.version = "7.3"
        else:
            try:
                raw = scipy.io.loadmat(path, squeeze_me=True, struct_as_record=True)
            except (ValueError, NotImplementedError, OSError) as exc:
                raise ConvertError(f"{path}: not a readable MATLAB file ({exc})") from exc
            for key, value in raw.items():
                if not key.startswith("__"):
                    _flatten(key, value, self.vars)
            self.version = "5"

    @property
    def channels(self) -> list[str]:
        return sorted(self.vars)

    def _read(self, name: str) -> np.ndarray:
        return self.vars[name]
