"""The in-memory run: one stretch of steady operation of one gearbox.

:class:`Run` and :class:`Gearbox` hold what a run file holds, converted to SI.
They know the rules of the run-file contract (``shared/run-format.md``) that
concern values (lengths, finiteness, the time axis, tooth counts), so a run
built in Python obeys the same rules as one read from disk. Reading and writing
files is :mod:`orbitsr.io`'s job.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any

import numpy as np

from orbitsr.exceptions import GearboxError, RunFileError, did_you_mean
from orbitsr.units import QUANTITIES

__all__ = [
    "CHANNELS",
    "SOURCES",
    "SUN_FRAMES",
    "ChannelSpec",
    "Gearbox",
    "Run",
    "check_lengths",
    "require_carrier_frame",
    "require_same_stage",
]

SOURCES = ("measured", "simulated", "synthetic")
SUN_FRAMES = ("carrier", "fixed")
BENDING_FRAMES = ("rotating", "fixed")


@dataclass(frozen=True)
class ChannelSpec:
    """One row of the contract's dataset table."""

    path: str
    quantity: str
    required: bool
    ndim: tuple[int, ...]
    meaning: str


# The contract's dataset table, in its order. ``ndim`` lists the allowed ranks:
# time series are 1-D; the main-shaft speed may be a scalar (constant speed);
# bearing gauges are (N, n_planets, n_rows, n_gauges).
CHANNELS: dict[str, ChannelSpec] = {
    s.path: s
    for s in (
        ChannelSpec("/sun/y", "length", True, (1,), "sun radial displacement, horizontal"),
        ChannelSpec("/sun/z", "length", True, (1,), "sun radial displacement, vertical"),
        ChannelSpec("/speed/main_shaft", "angular_speed", True, (0, 1), "main-shaft speed"),
        ChannelSpec("/speed/sun", "angular_speed", False, (0, 1), "measured sun-shaft speed"),
        ChannelSpec("/time", "time", False, (1,), "sample times"),
        ChannelSpec("/loads/torque", "moment", False, (1,), "main-shaft torque"),
        ChannelSpec("/loads/bending_y", "moment", False, (1,), "main-shaft bending, Y"),
        ChannelSpec("/loads/bending_z", "moment", False, (1,), "main-shaft bending, Z"),
        ChannelSpec(
            "/planet_bearing/tangential",
            "bearing_load",
            False,
            (4,),
            "planet-bearing tangential load (N, planets, rows, gauges)",
        ),
    )
}

# Relative tolerance between /time and 1/sample_rate_hz (the contract's 1e-6).
TIME_RTOL = 1e-6


def check_lengths(file: str, lengths: Mapping[str, int]) -> int:
    """The contract's rule that every time series has /sun/y's length; returns it.

    Shared by runs built in Python and by the reader, which applies it to the
    file's dataset shapes before reading a window.
    """
    n = lengths["/sun/y"]
    for path, length in lengths.items():
        if length != n:
            raise RunFileError(
                file,
                path,
                f"has {length} samples, /sun/y has {n}: "
                "every time series must have the same length",
            )
    return n


def _planet_letters(n: int) -> tuple[str, ...]:
    letters = []
    for i in range(n):
        name, k = "", i
        while True:
            name = chr(ord("A") + k % 26) + name
            k = k // 26 - 1
            if k < 0:
                break
        letters.append(name)
    return tuple(letters)


@dataclass(frozen=True)
class Gearbox:
    """A planetary stage with a fixed ring, driven carrier and output sun.

    Parameters
    ----------
    ring_teeth, planet_teeth, sun_teeth : int
        Tooth counts; they must mesh: ``ring = sun + 2 * planet``.
    n_planets : int
        Number of planets (at least 1).
    pressure_angle_deg : float
        Transverse pressure angle α in degrees, in (0, 90).
    planet_angles_deg : sequence of float, optional
        Planet positions φ_i in degrees; default ``360 * (i - 1) / n_planets``
        (the paper's Eq. 3).
    planet_names : sequence of str, optional
        Default ``A``, ``B``, ``C``, ...
    """

    ring_teeth: int
    planet_teeth: int
    sun_teeth: int
    n_planets: int
    pressure_angle_deg: float
    planet_angles_deg: tuple[float, ...] | None = None
    planet_names: tuple[str, ...] | None = None

    def __post_init__(self) -> None:
        for name in ("ring_teeth", "planet_teeth", "sun_teeth", "n_planets"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < 1:
                raise GearboxError(f"{name} must be a positive integer, got {value!r}")
            object.__setattr__(self, name, int(value))
        r, p, s = self.ring_teeth, self.planet_teeth, self.sun_teeth
        if r != s + 2 * p:
            raise GearboxError(
                f"ring_teeth={r}, planet_teeth={p}, sun_teeth={s} cannot mesh: "
                f"a planetary stage needs ring = sun + 2*planet ({s} + 2*{p} = {s + 2 * p})"
            )
        alpha = float(self.pressure_angle_deg)
        if not (0.0 < alpha < 90.0):
            raise GearboxError(
                "pressure_angle_deg must be between 0 and 90 degrees, "
                f"got {self.pressure_angle_deg!r}"
            )
        object.__setattr__(self, "pressure_angle_deg", alpha)
        n = self.n_planets
        if self.planet_angles_deg is None:
            angles = tuple(360.0 * i / n for i in range(n))
        else:
            angles = tuple(float(a) for a in self.planet_angles_deg)
            if len(angles) != n:
                raise GearboxError(
                    f"planet_angles_deg has {len(angles)} values, expected one per planet "
                    f"(n_planets={n})"
                )
            if not all(math.isfinite(a) for a in angles):
                raise GearboxError(f"planet_angles_deg must be finite, got {angles}")
        object.__setattr__(self, "planet_angles_deg", angles)
        if self.planet_names is None:
            names = _planet_letters(n)
        else:
            names = tuple(str(x) for x in self.planet_names)
            if len(names) != n:
                raise GearboxError(
                    f"planet_names has {len(names)} names, expected one per planet (n_planets={n})"
                )
            if len(set(names)) != n or any(not x for x in names):
                raise GearboxError(f"planet_names must be unique and non-empty, got {names}")
        object.__setattr__(self, "planet_names", names)

    @property
    def ratio(self) -> float:
        """Sun speed over carrier speed, ``1 + ring/sun`` (5.714 for the GRC)."""
        return 1.0 + self.ring_teeth / self.sun_teeth

    @property
    def pressure_angle_rad(self) -> float:
        """Pressure angle α in radians."""
        return math.radians(self.pressure_angle_deg)

    @property
    def planet_angles_rad(self) -> np.ndarray:
        """Planet positions φ_i in radians."""
        return np.radians(np.asarray(self.planet_angles_deg, dtype=float))

    def difference(self, other: Gearbox) -> tuple[str, Any, Any] | None:
        """The first attribute that differs: (name, value here, value there), or None."""
        a, b = self.to_dict(), other.to_dict()
        return next(((k, a[k], b[k]) for k in a if a[k] != b[k]), None)

    def to_dict(self) -> dict[str, Any]:
        """The ``/gearbox`` attributes as plain Python values."""
        return {
            "ring_teeth": self.ring_teeth,
            "planet_teeth": self.planet_teeth,
            "sun_teeth": self.sun_teeth,
            "n_planets": self.n_planets,
            "pressure_angle_deg": self.pressure_angle_deg,
            "planet_angles_deg": list(self.planet_angles_deg or ()),
            "planet_names": list(self.planet_names or ()),
        }


@dataclass(eq=False)
class Run:
    """One test run, in SI units, validated against the run-file contract.

    Parameters
    ----------
    gearbox : Gearbox
    sample_rate_hz : float
        Uniform rate of every time series, > 0.
    data : mapping of str to array
        Channels keyed by their run-file path (``"/sun/y"``), in SI (see
        :data:`CHANNELS`); NaN marks a dropout. ``/speed/main_shaft`` may be a
        scalar (constant speed).
    units : mapping of str to str, optional
        Units of the values in ``data``; default SI. Only bearing gauges read
        in ``microstrain`` are not SI.
    source, test_case, non_torque_load_kN, description : optional
        The root attributes of the contract.
    sun_frame : {"carrier", "fixed"}
        Where the sun probes are mounted.
    bending_frame : {"rotating", "fixed"}
        Frame of ``/loads/bending_*``: gauges on the turning main shaft (the
        default; a fixed rotor moment shows at 1p) or fixed in the housing.
    name : str
        Used in messages; the file name for runs read from disk.

    Notes
    -----
    Arrays are stored as read-only float64 copies. Time is ``k / sample_rate_hz``
    from 0 at the first sample (the contract's phase origin); an absolute
    ``/time`` start is kept in :attr:`time_offset_s`.
    """

    gearbox: Gearbox
    sample_rate_hz: float
    data: Mapping[str, np.ndarray]
    units: Mapping[str, str] = field(default_factory=dict)
    source: str | None = None
    test_case: str | None = None
    non_torque_load_kN: float | None = None
    description: str | None = None
    sun_frame: str = "carrier"
    name: str = "<memory>"
    bending_frame: str = "rotating"

    def __post_init__(self) -> None:
        self._validate()

    # -- validation --------------------------------------------------------
    def _fail(self, path: str | None, rule: str) -> RunFileError:
        return RunFileError(self.name, path, rule)

    def _validate(self) -> None:
        fs = self.sample_rate_hz
        if isinstance(fs, bool) or not isinstance(fs, int | float | np.number):
            raise self._fail("sample_rate_hz", f"must be a number, got {fs!r}")
        fs = float(fs)
        if not (math.isfinite(fs) and fs > 0):
            raise self._fail("sample_rate_hz", f"is {fs}: it must be a finite number > 0")
        self.sample_rate_hz = fs
        if self.source is not None and self.source not in SOURCES:
            raise self._fail(
                "source",
                f"is '{self.source}': expected one of {', '.join(SOURCES)}."
                + did_you_mean(self.source, SOURCES),
            )
        if self.sun_frame not in SUN_FRAMES:
            raise self._fail(
                "/sun frame",
                f"is '{self.sun_frame}': expected 'carrier' or 'fixed'."
                + did_you_mean(self.sun_frame, SUN_FRAMES),
            )
        if self.bending_frame not in BENDING_FRAMES:
            raise self._fail(
                "/loads bending_frame",
                f"is '{self.bending_frame}': expected 'rotating' or 'fixed'."
                + did_you_mean(self.bending_frame, BENDING_FRAMES),
            )
        if self.non_torque_load_kN is not None:
            load = float(self.non_torque_load_kN)
            if not math.isfinite(load):
                raise self._fail("non_torque_load_kN", f"is {load}: it must be finite")
            self.non_torque_load_kN = load

        data: dict[str, np.ndarray] = {}
        for path, spec in CHANNELS.items():
            if path in self.data:
                data[path] = self._check_array(path, spec, self.data[path])
            elif spec.required:
                raise self._fail(path, f"is missing: every run needs {spec.meaning}")
        unknown = set(self.data) - set(CHANNELS)
        if unknown:
            path = sorted(unknown)[0]
            raise self._fail(
                path,
                "is not a run-file channel; known: "
                + ", ".join(CHANNELS)
                + "."
                + did_you_mean(path, CHANNELS),
            )

        n = check_lengths(self.name, {p: a.shape[0] for p, a in data.items() if a.ndim >= 1})
        if n < 2:
            raise self._fail("/sun/y", f"has {n} samples: a time series needs at least 2")

        bearing = data.get("/planet_bearing/tangential")
        if bearing is not None and bearing.shape[1] != self.gearbox.n_planets:
            raise self._fail(
                "/planet_bearing/tangential",
                f"has shape {bearing.shape}: axis 1 must count the planets "
                f"(n_planets={self.gearbox.n_planets})",
            )
        if bearing is not None and (bearing.shape[2] < 1 or bearing.shape[3] < 1):
            raise self._fail(
                "/planet_bearing/tangential",
                f"has shape {bearing.shape}: it needs at least one row and one gauge",
            )

        time = data.get("/time")
        if time is not None:
            self._check_time(time)

        self.units = {
            p: dict(self.units).get(p) or QUANTITIES[CHANNELS[p].quantity].si for p in data
        }
        self.data = MappingProxyType(data)

    def _check_array(self, path: str, spec: ChannelSpec, value: Any) -> np.ndarray:
        arr = np.asarray(value)
        if arr.dtype.kind not in "fiu":
            raise self._fail(
                path, f"has dtype {arr.dtype}: expected a floating-point array of real values"
            )
        if arr.ndim not in spec.ndim:
            want = " or ".join(
                {0: "a scalar", 1: "1-D", 4: "4-D (N, planets, rows, gauges)"}[d]
                for d in spec.ndim
            )
            raise self._fail(path, f"has shape {arr.shape}: expected {want}")
        arr = np.array(arr, dtype=np.float64)  # a private copy
        if np.isinf(arr).any():
            k = int(np.flatnonzero(np.isinf(arr.ravel()))[0])
            raise self._fail(
                path,
                f"contains Inf (first at flat index {k}): values must be finite; "
                "mark a missing sample with NaN",
            )
        if arr.ndim == 0 and np.isnan(arr):
            raise self._fail(path, "is a NaN scalar: a constant speed must be a number")
        if path == "/time" and np.isnan(arr).any():
            raise self._fail(path, "contains NaN: sample times cannot drop out")
        arr.setflags(write=False)
        return arr

    def _check_time(self, time: np.ndarray) -> None:
        steps = np.diff(time)
        bad = np.flatnonzero(steps <= 0)
        if bad.size:
            k = int(bad[0])
            raise self._fail(
                "/time",
                f"goes from {time[k]!r} to {time[k + 1]!r} at sample {k + 1}: "
                "/time must be strictly increasing",
            )
        rel = np.abs(steps * self.sample_rate_hz - 1.0)
        worst = int(np.argmax(rel))
        if rel[worst] > TIME_RTOL:
            raise self._fail(
                "/time",
                f"step {steps[worst]!r} s at sample {worst + 1} differs from "
                f"1/sample_rate_hz = {1.0 / self.sample_rate_hz!r} s by {rel[worst]:.3g} "
                f"(relative): /time must agree with sample_rate_hz to {TIME_RTOL:g}",
            )

    # -- access ------------------------------------------------------------
    def __getitem__(self, path: str) -> np.ndarray:
        try:
            return self.data[path]
        except KeyError:
            present = ", ".join(self.data)
            raise KeyError(
                f"{self.name} has no channel {path!r}; it has {present}."
                + did_you_mean(path, self.data)
            ) from None

    def __contains__(self, path: object) -> bool:
        return path in self.data

    def __repr__(self) -> str:
        return (
            f"Run({self.name!r}, {self.n_samples} samples at {self.sample_rate_hz:g} Hz, "
            f"{self.duration_s:g} s, channels={list(self.data)})"
        )

    @property
    def n_samples(self) -> int:
        """Number of samples N of every time series."""
        return int(self.data["/sun/y"].shape[0])

    @property
    def duration_s(self) -> float:
        """N / sample_rate_hz: the span the samples cover."""
        return self.n_samples / self.sample_rate_hz

    @property
    def time(self) -> np.ndarray:
        """Sample times from 0 at the first sample, in s."""
        return np.arange(self.n_samples) / self.sample_rate_hz

    @property
    def time_offset_s(self) -> float:
        """``/time`` at the first sample (0 when the run has no ``/time``)."""
        t = self.data.get("/time")
        return 0.0 if t is None else float(t[0])

    @property
    def sun_y(self) -> np.ndarray:
        """Horizontal sun displacement, m (NaN = dropout)."""
        return self.data["/sun/y"]

    @property
    def sun_z(self) -> np.ndarray:
        """Vertical sun displacement, m (NaN = dropout)."""
        return self.data["/sun/z"]

    @property
    def constant_speed(self) -> bool:
        """True when ``/speed/main_shaft`` is a scalar."""
        return self.data["/speed/main_shaft"].ndim == 0

    @property
    def carrier_speed(self) -> np.ndarray:
        """Main-shaft (carrier) speed at every sample, rad/s (NaN = dropout)."""
        w = self.data["/speed/main_shaft"]
        return np.full(self.n_samples, float(w)) if w.ndim == 0 else w

    @property
    def dropouts(self) -> dict[str, np.ndarray]:
        """Boolean NaN masks, per channel, of the same shape as the data."""
        return {p: np.isnan(a) for p, a in self.data.items() if a.ndim >= 1}

    @property
    def dropout_counts(self) -> dict[str, int]:
        """Number of NaN values per channel."""
        return {p: int(m.sum()) for p, m in self.dropouts.items()}

    @property
    def planets(self) -> tuple[str, ...]:
        """Planet names, in gearbox order."""
        return tuple(self.gearbox.planet_names or ())

    def with_data(self, **changes: Any) -> Run:
        """A copy with some fields replaced (``data`` entries are merged)."""
        fields: dict[str, Any] = {
            "gearbox": self.gearbox,
            "sample_rate_hz": self.sample_rate_hz,
            "data": dict(self.data),
            "units": dict(self.units),
            "source": self.source,
            "test_case": self.test_case,
            "non_torque_load_kN": self.non_torque_load_kN,
            "description": self.description,
            "sun_frame": self.sun_frame,
            "name": self.name,
            "bending_frame": self.bending_frame,
        }
        new_data = changes.pop("data", None)
        if new_data:
            fields["data"].update(new_data)
        fields.update(changes)
        return Run(**fields)


def require_same_stage(
    reference: Run,
    other: Run,
    error: type[Exception],
    role: str,
    fix: str,
    sample_rate: bool = True,
) -> None:
    """Refuse ``other`` if its gearbox (or, with ``sample_rate``, its sample rate)
    differs from ``reference``'s, naming the field and the values.

    ``role`` names the reference in the message ("the baseline", "the
    measurement"); ``fix`` says what to do about a gearbox mismatch.
    """
    diff = reference.gearbox.difference(other.gearbox)
    if diff is not None:
        key, mine, theirs = diff
        raise error(
            f"{other.name} is another gearbox than {reference.name}: /gearbox {key} is "
            f"{theirs} there and {mine} in {role}; {fix}"
        )
    if sample_rate and reference.sample_rate_hz != other.sample_rate_hz:
        raise error(
            f"{other.name} is sampled at {other.sample_rate_hz:g} Hz, {role} "
            f"{reference.name} at {reference.sample_rate_hz:g} Hz: resample one so they match"
        )


def require_carrier_frame(run: Run, error: type[Exception], what: str) -> None:
    """Refuse a run whose sun probes are housing-fixed (``/sun`` frame = fixed).

    Seen from the housing, a carrier-fixed line of order q shows at q ± 1 and
    a backward 1p becomes the constant offset, so one line's two whirls are two
    terms and the carrier 1p is no line at all: ``what`` (the gap diagnosis,
    the laws) would tabulate them under repeated or missing names. Discovery
    handles the frame; these do not yet.
    """
    if run.sun_frame != "carrier":
        raise error(
            f"{run.name} has housing-fixed sun probes (/sun frame = {run.sun_frame!r}): {what} "
            "works in the carrier frame only so far (there a backward carrier 1p is a line, "
            "not the constant offset): discover the run with `orbitsr discover`, which "
            "handles the frame"
        )
