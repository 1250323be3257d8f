"""From what a test rig or simulator wrote (CSV, .mat, TDMS) to a run file.

A *map* (TOML) names, for each run-file path, the source channel and its
units, and gives the gearbox and the sample rate (or the time column to
derive it from)::

    [run]
    time = "Time_s"              # or: sample_rate_hz = 100.0
    source = "measured"
    [gearbox]
    ring_teeth = 99
    planet_teeth = 39
    sun_teeth = 21
    n_planets = 3
    pressure_angle_deg = 20.0
    [channels]
    "/sun/y" = { column = "SunProxY", units = "um" }
    "/sun/z" = { column = "SunProxZ", units = "um" }
    "/speed/main_shaft" = { column = "LSS_rpm", units = "rpm" }
    "/loads/torque" = { column = "Torque_kNm", units = "N·m", scale = 1000.0 }
    "/planet_bearing/tangential" = { columns = ["A_up_1", "…"], shape = [3, 2, 6] }

``suggest_map(source)`` (:mod:`orbitsr.suggest`) writes a starting map from the
channel names it sees.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from orbitsr.exceptions import GearboxError, RunFileError, did_you_mean
from orbitsr.io.limits import gearbox_problem
from orbitsr.io.sources import ConvertError, SourceTable, open_source
from orbitsr.io.tomlfile import read_toml
from orbitsr.run import CHANNELS, SOURCES, Gearbox, Run
from orbitsr.suggest import suggest_map
from orbitsr.units import QUANTITIES

__all__ = ["ConvertError", "convert", "load_map", "suggest_map"]

JITTER_RTOL = 1e-6
GAP_FACTOR = 1.5
_RUN_KEYS = {
    "time",
    "time_units",
    "sample_rate_hz",
    "source",
    "test_case",
    "non_torque_load_kN",
    "description",
}
_CHANNEL_KEYS = {"column", "columns", "units", "scale", "shape"}
_TIME_FACTORS = {"s": 1.0, "ms": 1e-3, "us": 1e-6, "min": 60.0}
# a uniform grid has at most this many samples per row of the source (--resample, gaps)
MAX_GRID_FACTOR = 10


def load_map(path: str | Path) -> dict[str, Any]:
    """Read a map file (TOML)."""
    return read_toml(path, "a TOML map file", ConvertError)


def _kind(value: Any) -> str:
    """The TOML name of ``value``'s type, for messages."""
    names = {bool: "a boolean", int: "an integer", float: "a float", str: "a string"}
    return names.get(type(value), "a table" if isinstance(value, dict) else "an array")


def _text(where: str, value: Any) -> str:
    if not isinstance(value, str):
        raise ConvertError(
            f"map {where} = {value!r} is {_kind(value)}: expected a string; write it in "
            f'quotes ({where.split()[-1]} = "{value}")'
        )
    return value


def _number(where: str, value: Any, *, positive: bool = False, nonzero: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ConvertError(f"map {where} = {value!r} is {_kind(value)}: expected a number")
    number = float(value)
    if not math.isfinite(number):
        raise ConvertError(f"map {where} = {value!r}: expected a finite number")
    if positive and number <= 0:
        raise ConvertError(f"map {where} = {value!r}: expected a number > 0")
    if nonzero and number == 0:
        raise ConvertError(
            f"map {where} = {value!r}: a scale of 0 erases the channel; expected a number "
            "other than 0 (leave scale out for 1)"
        )
    return number


def _table(where: str, value: Any) -> dict[str, Any]:
    if not isinstance(value, dict):
        raise ConvertError(f"map {where} is {_kind(value)} ({value!r}): expected a table")
    return value


def _check_run(run_attrs: dict[str, Any]) -> None:
    """Refuse [run] values of the wrong type, before any reading (issue 19 item 12)."""
    for key in ("time", "time_units", "source", "test_case", "description"):
        if key in run_attrs:
            _text(f"[run] {key}", run_attrs[key])
    if "source" in run_attrs and run_attrs["source"] not in SOURCES:
        raise ConvertError(
            f"map [run] source = {run_attrs['source']!r}: expected one of "
            f"{', '.join(SOURCES)}." + did_you_mean(run_attrs["source"], SOURCES)
        )
    unit = run_attrs.get("time_units", "s")
    if unit not in _TIME_FACTORS:
        # never a silent factor of 1000 (units.py's rule)
        raise ConvertError(
            f"map: time_units = {unit!r} is not a time unit orbitsr knows: use one of "
            f"{', '.join(_TIME_FACTORS)}." + did_you_mean(str(unit), _TIME_FACTORS)
        )
    if "sample_rate_hz" in run_attrs:
        _number("[run] sample_rate_hz", run_attrs["sample_rate_hz"], positive=True)
    if "non_torque_load_kN" in run_attrs:
        _number("[run] non_torque_load_kN", run_attrs["non_torque_load_kN"])


def _gearbox(spec: dict[str, Any]) -> Gearbox:
    """The map's [gearbox], its integers checked and bounded before Gearbox sees them."""
    for key in ("ring_teeth", "planet_teeth", "sun_teeth", "n_planets"):
        value = spec.get(key)
        if value is not None and (isinstance(value, bool) or not isinstance(value, int)):
            raise ConvertError(
                f"map [gearbox] {key} = {value!r} is {_kind(value)}: expected an integer"
            )
    too_far = gearbox_problem(spec)
    if too_far:
        raise ConvertError(f"map [gearbox] {too_far}")
    if "pressure_angle_deg" in spec:
        _number("[gearbox] pressure_angle_deg", spec["pressure_angle_deg"])
    for key in ("planet_angles_deg", "planet_names"):
        if key in spec and not isinstance(spec[key], list):
            raise ConvertError(
                f"map [gearbox] {key} = {spec[key]!r} is {_kind(spec[key])}: expected an array"
            )
    for angle in spec.get("planet_angles_deg", []):
        _number("[gearbox] planet_angles_deg", angle)
    for planet in spec.get("planet_names", []):
        _text("[gearbox] planet_names", planet)
    try:
        return Gearbox(**spec)
    except (TypeError, GearboxError) as exc:
        raise ConvertError(f"map [gearbox]: {exc}") from exc


def _check_channel(path: str, spec: dict[str, Any]) -> None:
    where = f"[channels] '{path}'"
    if "column" in spec:
        _text(f"{where} column", spec["column"])
    if "columns" in spec:
        cols = spec["columns"]
        if not isinstance(cols, list) or not cols:
            raise ConvertError(f"map {where} columns = {cols!r}: expected a list of names")
        for c in cols:
            _text(f"{where} columns", c)
    if "units" in spec:
        _text(f"{where} units", spec["units"])
    if "scale" in spec:
        _number(f"{where} scale", spec["scale"], nonzero=True)
    if "shape" in spec:
        shape = spec["shape"]
        if not (
            isinstance(shape, list)
            and shape
            and all(isinstance(k, int) and not isinstance(k, bool) and k > 0 for k in shape)
        ):
            raise ConvertError(
                f"map {where} shape = {shape!r}: expected positive integers, "
                "[n_planets, n_rows, n_gauges]"
            )


def _check_keys(where: str, got: dict[str, Any], allowed: set[str]) -> None:
    for key in got:
        if key not in allowed:
            raise ConvertError(
                f"map {where}: unknown key '{key}'; known: {', '.join(sorted(allowed))}."
                + did_you_mean(key, allowed)
            )


def _time_grid(
    t: np.ndarray, rate: float | None, resample: float | None
) -> tuple[float, np.ndarray, list[str]]:
    """Sample rate and, per source sample, its index on the uniform grid (or -1)."""
    notes: list[str] = []
    if t.size < 2 or not np.all(np.isfinite(t)):
        raise ConvertError("the time column needs at least 2 finite values")
    with np.errstate(over="ignore"):
        dt = np.diff(t)
        span = t[-1] - t[0]
    if not (np.all(np.isfinite(dt)) and np.isfinite(span)):
        raise ConvertError(
            f"the time column spans {t[0]:g} to {t[-1]:g}: a step between two rows is too "
            "large for a float; check the time column and its time_units"
        )
    if np.any(dt <= 0):
        k = int(np.flatnonzero(dt <= 0)[0])
        raise ConvertError(
            f"the time column goes from {t[k]!r} to {t[k + 1]!r} at row {k + 1}: it must increase"
        )
    nominal = float(np.median(dt)) if rate is None else 1.0 / rate
    gaps = dt > GAP_FACTOR * nominal
    jitter = float(np.max(np.abs(dt[~gaps] / nominal - 1.0))) if (~gaps).any() else 0.0
    if resample is None and jitter > JITTER_RTOL:
        raise ConvertError(
            f"the time column is not uniform: steps vary by {jitter:.3g} of the median step "
            f"{nominal:.6g} s; pass --resample HZ to interpolate onto a uniform grid"
        )
    if gaps.any():
        notes.append(f"{int(gaps.sum())} gaps in the time column become NaN dropouts")
    fs = resample if resample is not None else 1.0 / nominal
    if resample is None and abs(fs - round(fs)) < 1e-6 * fs:
        fs = float(round(fs))  # 1 / 0.0100000000001 is 100 Hz
    return fs, dt, notes


def _resample(t: np.ndarray, values: np.ndarray, grid: np.ndarray, nominal: float) -> np.ndarray:
    out = np.interp(grid, t, values, left=np.nan, right=np.nan)
    # a grid point farther than a step from any source sample is in a gap
    idx = np.clip(np.searchsorted(t, grid), 1, t.size - 1)
    nearest = np.minimum(np.abs(grid - t[idx - 1]), np.abs(t[idx] - grid))
    out[nearest > GAP_FACTOR * nominal / 2 + 1e-12] = np.nan
    return out


def convert(
    source: str | Path | SourceTable,
    mapping: dict[str, Any],
    *,
    resample_hz: float | None = None,
    name: str = "<converted>",
) -> tuple[Run, list[str]]:
    """Build a run from ``source`` as ``mapping`` says (see the module docstring).

    Returns
    -------
    (Run, notes)
    """
    _check_keys("top level", mapping, {"run", "gearbox", "channels"})
    run_attrs = dict(_table("[run]", mapping.get("run", {})))
    _check_keys("[run]", run_attrs, _RUN_KEYS)
    _check_run(run_attrs)
    if "gearbox" not in mapping:
        raise ConvertError(
            "map has no [gearbox] table: give the tooth counts, n_planets and pressure_angle_deg"
        )
    gearbox = _gearbox(_table("[gearbox]", mapping["gearbox"]))
    chans = _table("[channels]", mapping.get("channels", {}))
    for path in chans:
        if path not in CHANNELS:
            raise ConvertError(
                f"map [channels]: '{path}' is not a run-file path; known: {', '.join(CHANNELS)}."
                + did_you_mean(path, CHANNELS)
            )
    for required in ("/sun/y", "/sun/z", "/speed/main_shaft"):
        if required not in chans:
            raise ConvertError(f"map [channels] has no '{required}': every run needs it")

    data: dict[str, np.ndarray] = {}
    length: tuple[str, int] | None = None
    for path, spec in chans.items():
        _table(f"[channels] '{path}'", spec)
        _check_keys(f"[channels] '{path}'", spec, _CHANNEL_KEYS)
        _check_channel(path, spec)
        problem = QUANTITIES[CHANNELS[path].quantity].check(spec.get("units"))
        if problem:
            raise ConvertError(f"map [channels] '{path}' {problem}")
    # the map is checked whole before the source is read (a large file takes a while)
    table = source if isinstance(source, SourceTable) else open_source(source)

    for path, spec in chans.items():
        quantity = QUANTITIES[CHANNELS[path].quantity]
        unit = spec.get("units")
        factor = quantity.factor(unit)
        scale = float(spec.get("scale", 1.0)) * (1.0 if factor is None else factor)
        if "columns" in spec:
            cols = [table.get(c) for c in spec["columns"]]
            shape = tuple(
                spec.get("shape", (gearbox.n_planets, 1, len(cols) // gearbox.n_planets))
            )
            if math.prod(shape) != len(cols):
                raise ConvertError(
                    f"map [channels] '{path}': {len(cols)} columns do not fill shape {list(shape)}"
                )
            values = np.stack(cols, axis=1).reshape(-1, *shape)
        elif "column" in spec:
            values = table.get(spec["column"])
        else:
            raise ConvertError(f"map [channels] '{path}': give 'column' (or 'columns' for gauges)")
        if length is not None and values.shape[0] != length[1]:
            raise ConvertError(
                f"{table.path}: '{path}' has {values.shape[0]} rows, "
                f"'{length[0]}' has {length[1]}: "
                "every channel must have the same length"
            )
        length = length or (path, values.shape[0])
        with np.errstate(over="ignore"):  # checked just below, never a RuntimeWarning
            scaled = values * scale
        overflow = np.isinf(scaled) & np.isfinite(values)
        if overflow.any():
            k = int(np.flatnonzero(overflow.ravel())[0])
            raise ConvertError(
                f"{table.path}: '{path}' value {values.ravel()[k]:g} times {scale:g} (its units "
                "and scale) is too large for a float: check the column and the map's scale"
            )
        data[path] = scaled

    notes: list[str] = []
    rate = run_attrs.get("sample_rate_hz")
    if "time" in run_attrs:
        t = table.get(run_attrs["time"]) * _TIME_FACTORS[run_attrs.get("time_units", "s")]
        fs, _, tnotes = _time_grid(t, rate, resample_hz)
        notes += tnotes
        n_grid = math.floor((t[-1] - t[0]) * fs + 1e-6) + 1
        if n_grid > MAX_GRID_FACTOR * t.size + 1000:
            raise ConvertError(
                f"{table.path}: the time column spans {t[-1] - t[0]:.6g} s: at {fs:g} Hz that "
                f"is {n_grid} samples from {t.size} rows; orbitsr makes at most "
                f"{MAX_GRID_FACTOR} per row: "
                + (
                    "give a --resample rate near the source's own"
                    if resample_hz is not None
                    else "check the time column (and time_units)"
                )
            )
        grid = t[0] + np.arange(n_grid) / fs
        nominal = 1.0 / fs if resample_hz is None else float(np.median(np.diff(t)))
        for path, values in data.items():
            flat = values.reshape(values.shape[0], -1)
            cols = [_resample(t, flat[:, j], grid, nominal) for j in range(flat.shape[1])]
            data[path] = np.stack(cols, axis=1).reshape(grid.size, *values.shape[1:])
        if resample_hz is not None:
            notes.append(f"resampled onto a uniform {resample_hz:g} Hz grid")
        rate = fs
    elif rate is None:
        raise ConvertError(
            "map [run] needs 'sample_rate_hz' or the 'time' column to derive it from"
        )
    elif resample_hz is not None:
        raise ConvertError("--resample needs a time column ([run] time = ...)")
    for path in list(data):
        if CHANNELS[path].ndim == (1,) or path == "/speed/main_shaft" or path == "/speed/sun":
            data[path] = data[path].reshape(-1)
    try:
        run = _build(gearbox, rate, data, chans, run_attrs, name)
    except RunFileError as exc:
        # the source's values broke a rule (Inf, ...): blame them, not the output
        column = chans.get(exc.hdf5_path or "", {}).get("column")
        mapped = f" (column '{column}')" if column else ""
        where = f"{exc.hdf5_path}{mapped} " if exc.hdf5_path else ""
        raise ConvertError(f"{table.path}: {where}{exc.rule}") from exc
    return run, notes


def _build(
    gearbox: Gearbox,
    rate: float,
    data: dict[str, np.ndarray],
    chans: dict[str, Any],
    run_attrs: dict[str, Any],
    name: str,
) -> Run:
    return Run(
        gearbox=gearbox,
        sample_rate_hz=float(rate),
        data=data,
        units={
            p: "microstrain"
            for p in data
            if QUANTITIES[CHANNELS[p].quantity].factor(chans[p].get("units")) is None
        },
        source=run_attrs.get("source"),
        test_case=run_attrs.get("test_case"),
        non_torque_load_kN=run_attrs.get("non_torque_load_kN"),
        description=run_attrs.get("description"),
        name=name,
    )
