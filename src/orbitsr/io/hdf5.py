"""Read and write run files (``shared/run-format.md``, format version 1).

This is the only module of orbitsr that imports h5py. The reader accepts
everything the contract allows and refuses everything else with a
:class:`~orbitsr.exceptions.RunFileError` naming the file, the HDF5 path and
the rule; anything the contract does not mention (a ``/truth`` group, extra
attributes) is ignored.
"""

from __future__ import annotations

import json
import logging
import math
import os
import secrets
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import h5py
import numpy as np

from orbitsr.exceptions import GearboxError, RunFileError, did_you_mean
from orbitsr.io.atomic import atomic_path
from orbitsr.io.guard import Hazard, check_dataset, check_paths, input_problem
from orbitsr.io.limits import SAMPLE_RATE_RANGE, VALUE_LIMITS, gearbox_problem
from orbitsr.run import CHANNELS, SOURCES, Gearbox, Run, check_lengths
from orbitsr.units import QUANTITIES

__all__ = ["FORMAT", "FORMAT_VERSION", "open_run", "read_truth", "run_length", "write_run"]

logger = logging.getLogger(__name__)

FORMAT = "orbitsr-run"
FORMAT_VERSION = 1
_HDF5_SIGNATURE = b"\x89HDF\r\n\x1a\n"
# more than this is not read at once (a file can claim any length at no cost)
MAX_READ_BYTES = int(os.environ.get("ORBITSR_MAX_READ_BYTES", 4 * 2**30))
_MISSING = object()


class _Reader:
    """One reading of one file; holds the name used in every message."""

    def __init__(self, name: str) -> None:
        self.name = name

    def fail(self, path: str | None, rule: str) -> RunFileError:
        return RunFileError(self.name, path, rule)

    # -- attribute helpers -------------------------------------------------
    def attr(self, obj: Any, key: str, where: str) -> Any:
        try:
            value = obj.attrs.get(key, _MISSING)
        except (OSError, RuntimeError, TypeError) as exc:
            raise self.fail(where, f"attribute '{key}' cannot be read ({exc})") from exc
        if isinstance(value, np.ndarray) and value.shape == (1,):
            value = value[0]  # MATLAB and others write scalars as 1-element arrays
        return value

    def string(self, value: Any, where: str) -> str:
        if isinstance(value, bytes | np.bytes_):
            try:
                return bytes(value).decode("utf-8")
            except UnicodeDecodeError as exc:
                raise self.fail(where, f"is not valid UTF-8 text ({exc})") from exc
        if isinstance(value, str):
            return value
        raise self.fail(where, f"is {value!r} ({type(value).__name__}): expected a string")

    def integer(self, value: Any, where: str) -> int:
        if isinstance(value, bool | np.bool_) or not isinstance(value, int | np.integer):
            raise self.fail(where, f"is {value!r} ({_type(value)}): expected an integer")
        return int(value)

    def real(self, value: Any, where: str) -> float:
        if isinstance(value, bool | np.bool_) or not isinstance(
            value, int | float | np.integer | np.floating
        ):
            raise self.fail(where, f"is {value!r} ({_type(value)}): expected a real number")
        out = float(value)
        if not math.isfinite(out):
            raise self.fail(where, f"is {out}: expected a finite number")
        return out

    # -- the parts of the file ---------------------------------------------
    def root(self, f: h5py.File) -> dict[str, Any]:
        fmt = self.attr(f, "format", "/")
        if fmt is _MISSING:
            raise self.fail(
                None,
                "has no root attribute 'format': a run file's root carries "
                f"format='{FORMAT}' (is this a run file?)",
            )
        fmt = self.string(fmt, "format")
        if fmt != FORMAT:
            raise self.fail("format", f"is '{fmt}': expected '{FORMAT}'")
        version = self.attr(f, "format_version", "/")
        if version is _MISSING:
            raise self.fail(None, "has no root attribute 'format_version': expected 1")
        version = self.integer(version, "format_version")
        if version != FORMAT_VERSION:
            raise self.fail(
                "format_version",
                f"is {version}: this orbitsr reads format version {FORMAT_VERSION}",
            )
        fs = self.attr(f, "sample_rate_hz", "/")
        if fs is _MISSING:
            raise self.fail(None, "has no root attribute 'sample_rate_hz' (required)")
        out: dict[str, Any] = {"sample_rate_hz": self.real(fs, "sample_rate_hz")}
        if out["sample_rate_hz"] <= 0:
            raise self.fail("sample_rate_hz", f"is {out['sample_rate_hz']}: it must be > 0")
        low, high = SAMPLE_RATE_RANGE
        if not low <= out["sample_rate_hz"] <= high:
            raise self.fail(
                "sample_rate_hz",
                f"is {out['sample_rate_hz']:g} Hz: expected {low:g} to {high:g} Hz (no probe "
                "samples slower or faster): check the writer's units",
            )
        for key in ("source", "test_case", "description"):
            value = self.attr(f, key, "/")
            if value is not _MISSING:
                out[key] = self.string(value, key)
        if "source" in out and out["source"] not in SOURCES:
            raise self.fail(
                "source",
                f"is '{out['source']}': expected one of {', '.join(SOURCES)}."
                + did_you_mean(out["source"], SOURCES),
            )
        load = self.attr(f, "non_torque_load_kN", "/")
        if load is not _MISSING:
            out["non_torque_load_kN"] = self.real(load, "non_torque_load_kN")
        return out

    def gearbox(self, f: h5py.File) -> Gearbox:
        group = f.get("/gearbox")
        if group is None:
            raise self.fail("/gearbox", "is missing: a run file needs the gearbox's attributes")
        if not isinstance(group, h5py.Group):
            raise self.fail("/gearbox", "is a dataset: expected a group with attributes")
        kwargs: dict[str, Any] = {}
        for key in ("ring_teeth", "planet_teeth", "sun_teeth", "n_planets"):
            value = self.attr(group, key, "/gearbox")
            if value is _MISSING:
                raise self.fail("/gearbox", f"has no attribute '{key}' (required)")
            kwargs[key] = self.integer(value, f"/gearbox/{key}")
        too_far = gearbox_problem(kwargs)
        if too_far:
            raise self.fail("/gearbox", f"{too_far}: is this the gearbox of the run?")
        alpha = self.attr(group, "pressure_angle_deg", "/gearbox")
        if alpha is _MISSING:
            raise self.fail("/gearbox", "has no attribute 'pressure_angle_deg' (required)")
        kwargs["pressure_angle_deg"] = self.real(alpha, "/gearbox/pressure_angle_deg")
        angles = self.attr(group, "planet_angles_deg", "/gearbox")
        if angles is not _MISSING:
            arr = np.atleast_1d(np.asarray(angles))
            if arr.dtype.kind not in "fiu" or arr.ndim != 1:
                raise self.fail(
                    "/gearbox/planet_angles_deg",
                    f"is {angles!r}: expected a 1-D array of angles in degrees",
                )
            kwargs["planet_angles_deg"] = tuple(float(a) for a in arr)
        names = self.attr(group, "planet_names", "/gearbox")
        if names is not _MISSING:
            arr = np.atleast_1d(np.asarray(names, dtype=object))
            kwargs["planet_names"] = tuple(
                self.string(x, "/gearbox/planet_names") for x in arr.ravel()
            )
        try:
            return Gearbox(**kwargs)
        except GearboxError as exc:
            raise self.fail("/gearbox", str(exc)) from exc

    def sun_frame(self, f: h5py.File) -> str:
        group = f.get("/sun")
        if group is None or not isinstance(group, h5py.Group):
            return "carrier"  # the missing datasets are reported by channel()
        frame = self.attr(group, "frame", "/sun")
        return "carrier" if frame is _MISSING else self.string(frame, "/sun frame")

    def bending_frame(self, f: h5py.File) -> str:
        group = f.get("/loads")
        if group is None or not isinstance(group, h5py.Group):
            return "rotating"
        frame = self.attr(group, "bending_frame", "/loads")
        return "rotating" if frame is _MISSING else self.string(frame, "/loads bending_frame")

    def channel(
        self, f: h5py.File, path: str, window: tuple[int, int] | None = None
    ) -> tuple[np.ndarray, str] | None:
        spec = CHANNELS[path]
        try:
            obj = f.get(path)
        except (KeyError, OSError, RuntimeError, TypeError) as exc:
            raise self.fail(path, f"cannot be opened ({exc})") from exc
        if obj is None:
            if spec.required:
                raise self.fail(path, f"is missing: every run needs {spec.meaning}")
            return None
        if not isinstance(obj, h5py.Dataset):
            raise self.fail(path, f"is a {type(obj).__name__}: expected a dataset")
        quantity = QUANTITIES[spec.quantity]
        units = self.attr(obj, "units", path)
        unit = None if units is _MISSING else self.string(units, f"{path} units")
        problem = quantity.check(unit)
        if problem:
            raise self.fail(path, problem)
        kind = obj.dtype.kind
        if kind == "c":
            raise self.fail(path, f"has complex dtype {obj.dtype}: values must be real")
        if kind != "f":
            raise self.fail(
                path,
                f"has dtype {obj.dtype}: expected floating-point values "
                "(convert counts to physical units before writing)",
            )
        if obj.shape is None:
            raise self.fail(path, "has no dataspace (an empty dataset): expected values")
        if len(obj.shape) not in spec.ndim:
            return self._shape_error(path, spec.ndim, obj.shape)
        self._check_storage(f, obj, path)
        try:
            raw = obj[()] if window is None or len(obj.shape) == 0 else obj[window[0] : window[1]]
        except (OSError, RuntimeError, ValueError) as exc:
            raise self.fail(
                path, f"cannot be read (the file may be truncated or corrupt): {exc}"
            ) from exc
        factor, si_unit = quantity.factor(unit), quantity.si
        values = np.asarray(raw, dtype=np.float64)
        if factor is None:
            si_unit = unit or quantity.default
        elif factor != 1.0:
            with np.errstate(over="ignore"):
                converted = values * factor
            overflow = np.isinf(converted) & np.isfinite(values)
            if overflow.any():
                k = int(np.flatnonzero(overflow.ravel())[0])
                raise self.fail(
                    path,
                    f"holds {values.ravel()[k]:g} {unit} (first at flat index {k}), which is "
                    f"too large to convert to {si_unit}: no measurement is that large; check "
                    "the writer (mark a missing sample with NaN)",
                )
            values = converted
        if path in VALUE_LIMITS and values.size and si_unit == VALUE_LIMITS[path][1]:
            limit, _ = VALUE_LIMITS[path]
            with np.errstate(invalid="ignore"):  # Inf is the contract's own error, below
                beyond = np.isfinite(values) & (np.abs(values) > limit)
            if beyond.any():
                k = int(np.flatnonzero(beyond.ravel())[0])
                raise self.fail(
                    path,
                    f"holds {values.ravel()[k]:g} {si_unit} (first at index {k}): no "
                    f"{spec.meaning} is beyond {limit:g} {si_unit}; check the units "
                    "attribute and the writer",
                )
        return values, si_unit

    def _check_storage(self, f: h5py.File, obj: h5py.Dataset, path: str) -> None:
        """Refuse values stored elsewhere that HDF5 would read wrongly, block on or crash on."""
        try:
            check_dataset(f, obj, path)
        except Hazard as exc:
            raise self.fail(exc.hdf5_path, exc.rule) from exc

    def _shape_error(self, path: str, ndim: tuple[int, ...], shape: tuple[int, ...]) -> Any:
        if ndim == (4,):
            want = "4-D (N, n_planets, n_rows, n_gauges)"
        elif 0 in ndim:
            want = "1-D (N,) or a scalar for constant speed"
        else:
            want = "1-D (N,)"
        raise self.fail(path, f"has shape {shape}: expected {want}")


def _type(value: Any) -> str:
    return str(value.dtype) if isinstance(value, np.generic | np.ndarray) else type(value).__name__


# every object the reader opens; their links are checked before any is opened
_READ_PATHS = ["/gearbox", "/sun", "/loads", "/truth", *CHANNELS]


def _open(path: Path, name: str) -> h5py.File:
    problem = input_problem(path, "a run file")
    if problem:
        raise RunFileError(name, None, problem)
    if not path.exists():
        hint = ""
        if path.parent.is_dir():
            others = [p.name for p in path.parent.iterdir() if p.name != path.name]
            hint = did_you_mean(path.name, others)
        raise RunFileError(name, None, "does not exist." + hint)
    if path.is_dir():
        raise RunFileError(name, None, "is a directory: expected a run file (HDF5, run.h5)")
    try:
        with open(path, "rb") as fh:
            head = fh.read(8)
    except PermissionError as exc:
        raise RunFileError(name, None, "cannot be read: permission denied") from exc
    except OSError as exc:
        raise RunFileError(name, None, f"cannot be read: {exc.strerror or exc}") from exc
    if path.stat().st_size == 0:
        raise RunFileError(name, None, "is empty (0 bytes): expected an HDF5 run file")
    try:
        f = h5py.File(path, "r")
    except (OSError, ValueError) as exc:
        if isinstance(exc, BlockingIOError) or "unable to lock file" in str(exc).lower():
            why = (
                "is locked: another program has it open for writing. Wait until it has "
                "finished (or set HDF5_USE_FILE_LOCKING=FALSE to read it anyway)"
            )
        elif head == _HDF5_SIGNATURE:
            why = "is an HDF5 file that cannot be opened: it is truncated or corrupt"
        else:
            why = "is not an HDF5 file: a run file is HDF5 (see run-format.md)"
        raise RunFileError(name, None, why) from exc
    try:
        check_paths(f, _READ_PATHS)
    except Hazard as exc:
        f.close()
        raise RunFileError(name, exc.hdf5_path, exc.rule) from exc
    except BaseException:
        f.close()
        raise
    return f


def _lengths(reader: _Reader, f: h5py.File) -> int:
    """Every time series' full length, checked equal without reading the data."""
    lengths: dict[str, int] = {}
    for path in CHANNELS:
        obj = f.get(path)
        if isinstance(obj, h5py.Dataset) and obj.shape:  # a scalar speed has shape ()
            lengths[path] = int(obj.shape[0])
    if "/sun/y" not in lengths:
        reader.channel(f, "/sun/y")  # raises the contract's error for it
    return check_lengths(reader.name, lengths)


def _check_size(reader: _Reader, f: h5py.File, window: tuple[int, int] | None) -> None:
    """Refuse to read more than MAX_READ_BYTES, before reading anything."""
    total = 0
    for path in CHANNELS:
        obj = f.get(path)
        if isinstance(obj, h5py.Dataset) and obj.shape:
            per_sample = int(np.prod(obj.shape[1:], dtype=np.int64)) * 8
            rows = obj.shape[0] if window is None else max(0, window[1] - window[0])
            total += per_sample * int(rows)
    if total > MAX_READ_BYTES:
        raise reader.fail(
            None,
            f"holds {total / 2**30:.1f} GiB of samples, more than orbitsr reads at once "
            f"({MAX_READ_BYTES / 2**30:.0f} GiB): read it in windows "
            "(orbitsr batch RUN --window 600, or open_run(path, window=(start, stop)))",
        )


def run_length(path: str | os.PathLike[str]) -> tuple[int, float]:
    """(number of samples, sample rate) of a run file, without reading its data."""
    name = os.fspath(path)
    reader = _Reader(name)
    with _open(Path(path), name) as f:
        root = reader.root(f)
        return _lengths(reader, f), root["sample_rate_hz"]


def open_run(path: str | os.PathLike[str], *, window: tuple[int, int] | None = None) -> Run:
    """Read a run file, check every rule of the contract, convert to SI.

    Parameters
    ----------
    path : str or path-like
        The ``run.h5`` file.
    window : (start, stop), optional
        Read only samples ``start:stop`` of every time series (for long runs:
        memory stays bounded). Lengths are checked on the whole file; values
        (finiteness, ``/time``) on the window read. Time restarts at 0.

    Returns
    -------
    Run
        Displacements in m, speeds in rad/s, moments in N·m, bearing loads in N
        (or microstrain, kept as such). NaN dropouts are kept, and reported by
        :attr:`Run.dropout_counts`.

    Raises
    ------
    RunFileError
        If the file is missing, unreadable, not HDF5, or breaks a rule; the
        message names the file, the HDF5 path and the rule.
    """
    name = os.fspath(path)
    reader = _Reader(name)
    with _open(Path(path), name) as f:
        try:
            root = reader.root(f)
            gearbox = reader.gearbox(f)
            frame = reader.sun_frame(f)
            bending_frame = reader.bending_frame(f)
            _check_size(reader, f, window)
            if window is not None:
                n = _lengths(reader, f)
                start, stop = window
                if not (0 <= start < stop <= n):
                    raise reader.fail(
                        None, f"has {n} samples: the window {start}:{stop} is outside it"
                    )
            data: dict[str, np.ndarray] = {}
            units: dict[str, str] = {}
            for channel in CHANNELS:
                got = reader.channel(f, channel, window)
                if got is not None:
                    data[channel], units[channel] = got
        except (OSError, RuntimeError) as exc:
            # HDF5 reports corruption from deep inside; keep the user's view simple.
            raise reader.fail(None, f"is truncated or corrupt ({exc})") from exc
    run = Run(
        gearbox=gearbox,
        data=data,
        units=units,
        sun_frame=frame,
        bending_frame=bending_frame,
        name=name,
        **root,
    )
    for channel, count in run.dropout_counts.items():
        if count:
            logger.info("%s: %s has %d dropouts (NaN)", name, channel, count)
    return run


def write_run(
    run: Run,
    path: str | os.PathLike[str],
    *,
    truth: Mapping[str, Any] | None = None,
    exclusive: bool = False,
) -> Path:
    """Write ``run`` to ``path`` as a run file (SI units, format version 1).

    The file is written beside ``path`` under a temporary name and renamed, so
    an existing file is replaced whole or not at all.

    Parameters
    ----------
    run : Run
    path : str or path-like
    truth : mapping, optional
        JSON-serialisable ground truth (the simulator's), stored as the
        ``json`` attribute of a ``/truth`` group, which readers ignore.
    exclusive : bool
        Never replace a file: if one appeared at ``path`` while writing, fail
        (:class:`~orbitsr.io.atomic.TargetExistsError`) and leave it.

    Returns
    -------
    Path
        ``path``.

    Raises
    ------
    orbitsr.io.atomic.OutputError
        If ``path`` cannot be written (a full or read-only disk, permissions,
        a name too long, ...); nothing is left behind.
    """
    target = Path(path)
    # Built in memory, then written by Python: HDF5 never meets a full disk itself,
    # where it floods stderr from its destructors and can crash (issue 19 item 9).
    with atomic_path(target, exclusive=exclusive) as tmp:
        image = _file_image(run, truth)
        with open(tmp, "wb") as fh:
            fh.write(image)
            fh.flush()
            os.fsync(fh.fileno())
    return target


def _file_image(run: Run, truth: Mapping[str, Any] | None) -> bytes:
    """The bytes of ``run``'s run file, built by HDF5 in memory."""
    name = f"orbitsr-{secrets.token_hex(8)}.h5"  # names nothing on disk; unique per write
    with h5py.File(name, "w", driver="core", backing_store=False, track_order=False) as f:
        f.attrs["format"] = FORMAT
        f.attrs["format_version"] = np.int64(FORMAT_VERSION)
        f.attrs["sample_rate_hz"] = np.float64(run.sample_rate_hz)
        for key in ("source", "test_case", "description"):
            value = getattr(run, key)
            if value is not None:
                f.attrs[key] = value
        if run.non_torque_load_kN is not None:
            f.attrs["non_torque_load_kN"] = np.float64(run.non_torque_load_kN)
        g = f.create_group("gearbox")
        gb = run.gearbox
        for key in ("ring_teeth", "planet_teeth", "sun_teeth", "n_planets"):
            g.attrs[key] = np.int64(getattr(gb, key))
        g.attrs["pressure_angle_deg"] = np.float64(gb.pressure_angle_deg)
        g.attrs["planet_angles_deg"] = np.asarray(gb.planet_angles_deg, dtype=np.float64)
        g.attrs["planet_names"] = np.array(
            list(gb.planet_names or ()), dtype=h5py.string_dtype("utf-8")
        )
        for channel, values in run.data.items():
            kwargs: dict[str, Any] = {}
            if values.ndim >= 1 and values.size >= 1024:
                kwargs = {"compression": "gzip", "compression_opts": 4, "shuffle": True}
            ds = f.create_dataset(channel, data=values, dtype=np.float64, **kwargs)
            ds.attrs["units"] = run.units[channel]
        if run.sun_frame != "carrier":
            f["sun"].attrs["frame"] = run.sun_frame
        if run.bending_frame != "rotating" and "loads" in f:
            f["loads"].attrs["bending_frame"] = run.bending_frame
        if truth is not None:
            t = f.create_group("truth")
            t.attrs["json"] = json.dumps(truth, sort_keys=True, default=_json_default)
        f.flush()
        return bytes(f.id.get_file_image())


def read_truth(path: str | os.PathLike[str]) -> dict[str, Any] | None:
    """The ``/truth`` JSON a simulator stored in a run file, or None."""
    name = os.fspath(path)
    with _open(Path(path), name) as f:
        group = f.get("/truth")
        if not isinstance(group, h5py.Group) or "json" not in group.attrs:
            return None
        text = group.attrs["json"]
        return dict(json.loads(text.decode() if isinstance(text, bytes) else text))


def _json_default(value: Any) -> Any:
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    raise TypeError(f"{type(value).__name__} is not JSON serialisable")
