"""Reading and writing run files: the only place orbitsr touches h5py."""

from orbitsr.io.atomic import atomic_path, write_text_atomic
from orbitsr.io.hdf5 import FORMAT, FORMAT_VERSION, open_run, read_truth, run_length, write_run

__all__ = [
    "FORMAT",
    "FORMAT_VERSION",
    "atomic_path",
    "open_run",
    "read_truth",
    "run_length",
    "write_run",
    "write_text_atomic",
]
