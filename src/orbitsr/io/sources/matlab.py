"""MATLAB .mat files: v5 (scipy.io) and the HDF5-based v7.3 (h5py, in orbitsr.io)."""

from __future__ import annotations

from pathlib import Path

import h5py
import numpy as np
import scipy.io

from orbitsr.io.guard import Hazard, check_dataset
from orbitsr.io.hdf5 import MAX_READ_BYTES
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
            self._read_v73(path)
            self.version = "7.3"
        else:
            try:
                for name, shape, _ in scipy.io.whosmat(path):
                    self._check_size(name, shape, 8)  # before loadmat allocates it
                raw = scipy.io.loadmat(path, squeeze_me=True, struct_as_record=True)
            except ConvertError:
                raise
            except MemoryError:
                raise
            except Exception as exc:  # a corrupt file breaks scipy's parser in many ways
                raise ConvertError(
                    f"{path}: not a readable MATLAB file ({type(exc).__name__}: {exc}): is it "
                    "a .mat file, and whole? Save it again from MATLAB"
                ) from exc
            for key, value in raw.items():
                if not key.startswith("__"):
                    _flatten(key, value, self.vars)
            self.version = "5"

    def _check_size(self, name: str, shape: tuple[int, ...], itemsize: int) -> None:
        """Refuse an array larger than the reader reads at once, before allocating it."""
        size = int(np.prod(shape, dtype=object)) * itemsize
        if size > MAX_READ_BYTES:
            raise ConvertError(
                f"{self.path}: variable '{name}' declares shape {tuple(shape)}, "
                f"{size / 2**30:.3g} GiB, more than orbitsr reads at once "
                f"({MAX_READ_BYTES / 2**30:.0f} GiB); the file is {self.path.stat().st_size} "
                "bytes: is it corrupt? (a real array that large: split the recording)"
            )

    def _read_v73(self, path: Path) -> None:
        with h5py.File(path, "r") as f:
            found: list[tuple[str, h5py.Dataset]] = []

            def visit(name: str, obj: object) -> None:
                if isinstance(obj, h5py.Dataset) and obj.dtype.kind in "fiu":
                    found.append((name, obj))

            f.visititems(visit)
            for name, obj in found:
                try:
                    check_dataset(f, obj, "/" + name)
                except Hazard as exc:
                    raise ConvertError(
                        f"{path}: variable '{name.replace('/', '.')}' {exc.rule}"
                    ) from exc
                self._check_size(name.replace("/", "."), obj.shape or (), obj.dtype.itemsize)
                try:
                    self.vars[name.replace("/", ".")] = obj[()]
                except (OSError, RuntimeError, ValueError) as exc:
                    raise ConvertError(
                        f"{path}: variable '{name}' cannot be read (truncated or corrupt): {exc}"
                    ) from exc

    @property
    def channels(self) -> list[str]:
        return sorted(self.vars)

    def _read(self, name: str) -> np.ndarray:
        return self.vars[name]
