"""Frequencies and angles of every kinematic source of a planetary stage.

With the ring fixed and the carrier driven, every shaft and mesh turns at a
fixed multiple of the carrier (the tooth counts set it), so a source is its
*ratio* to the carrier speed, and its angle is that ratio times the carrier
angle. The carrier angle is the integral of the measured main-shaft speed from
t = 0 (the run-file contract's phase origin), so varying speed is exact.
``docs/kinematics.md`` derives each ratio and states the sign conventions.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from orbitsr.exceptions import KinematicsError, did_you_mean
from orbitsr.run import Gearbox

if TYPE_CHECKING:
    import pandas as pd

    from orbitsr.run import Run

__all__ = ["FRAMES", "Kinematics", "Source", "alias_hz", "carrier_angle", "source_ratios"]

logger = logging.getLogger(__name__)

TWO_PI = 2.0 * math.pi
# Where the sun probes are mounted (the run file's /sun frame attribute).
FRAMES = ("carrier", "fixed")


def alias_hz(frequency_hz: float, sample_rate_hz: float) -> float:
    """Frequency at which a line is seen when sampled at ``sample_rate_hz``.

    |f − k·f_s| with k the nearest integer to f/f_s: in [0, f_s/2]. Without an
    anti-alias filter, a line above Nyquist is sampled exactly as this alias.
    """
    f = abs(frequency_hz)
    return abs(f - round(f / sample_rate_hz) * sample_rate_hz)


@dataclass(frozen=True)
class Source:
    """A kinematic source: a shaft or mesh whose speed is ``ratio`` × carrier speed.

    Attributes
    ----------
    name : str
        Key used throughout orbitsr (``"sun_rel_carrier"``).
    symbol : str
        Name of its angle in expressions (``"theta_SC"``).
    ratio : float
        Signed angular velocity over the carrier's.
    description : str
        What it is, in words.
    """

    name: str
    symbol: str
    ratio: float
    description: str


def source_ratios(gearbox: Gearbox) -> dict[str, Source]:
    """Every kinematic source of ``gearbox``, keyed by name.

    Parameters
    ----------
    gearbox : Gearbox

    Returns
    -------
    dict of str to Source
        ``carrier``, ``sun``, ``sun_rel_carrier``, ``planet_rel_carrier``,
        ``planet`` and ``mesh``.
    """
    r, p, s = gearbox.ring_teeth, gearbox.planet_teeth, gearbox.sun_teeth
    spin = -r / p  # planet spin in the carrier frame: opposite to the carrier
    items = [
        Source("carrier", "theta_C", 1.0, "carrier / main shaft (1p)"),
        Source("sun", "theta_S", 1.0 + r / s, "sun shaft, absolute"),
        Source("sun_rel_carrier", "theta_SC", r / s, "sun shaft relative to the carrier"),
        Source("planet_rel_carrier", "theta_PC", spin, "planet spin relative to the carrier"),
        Source("planet", "theta_P", 1.0 + spin, "planet spin, absolute"),
        Source("mesh", "theta_mesh", float(r), "tooth mesh (ring teeth per carrier turn)"),
    ]
    return {src.name: src for src in items}


def _fill_dropouts(speed: np.ndarray) -> np.ndarray:
    bad = np.isnan(speed)
    if not bad.any():
        return speed
    if bad.all():
        raise KinematicsError(
            "/speed/main_shaft is NaN at every sample: the kinematic angles need a speed"
        )
    idx = np.arange(speed.size)
    filled = speed.copy()
    filled[bad] = np.interp(idx[bad], idx[~bad], speed[~bad])
    logger.info("main-shaft speed: %d dropouts bridged by linear interpolation", bad.sum())
    return filled


def carrier_angle(speed_rad_s: np.ndarray | float, sample_rate_hz: float, n: int) -> np.ndarray:
    """Carrier angle θ_C(t) = ∫₀ᵗ ω_C dt, in rad, at the ``n`` sample times.

    Parameters
    ----------
    speed_rad_s : array of shape (n,) or float
        Carrier speed; a float means constant speed. NaN dropouts are bridged
        by linear interpolation.
    sample_rate_hz : float
    n : int

    Returns
    -------
    ndarray of shape (n,)
        0 at the first sample; trapezoidal integration of a varying speed.
    """
    dt = 1.0 / sample_rate_hz
    if np.ndim(speed_rad_s) == 0:
        return float(speed_rad_s) * np.arange(n) * dt
    w = _fill_dropouts(np.asarray(speed_rad_s, dtype=float))
    theta = np.empty(n)
    theta[0] = 0.0
    np.cumsum(0.5 * (w[1:] + w[:-1]) * dt, out=theta[1:])
    return theta


class Kinematics:
    """The kinematic sources of a run: their frequencies and angles.

    Parameters
    ----------
    gearbox : Gearbox
    carrier_speed : array of shape (n,) or float
        Main-shaft (carrier) speed, rad/s.
    sample_rate_hz : float
    n_samples : int
    frame : {"carrier", "fixed"}
        Where the sun probes are mounted: on the carrier (the orders of
        :func:`source_ratios`) or on the housing (each forward whirl one order
        up, each backward one down; ``docs/kinematics.md``).

    Examples
    --------
    >>> from orbitsr.run import Gearbox
    >>> grc = Gearbox(99, 39, 21, 3, 20.0)
    >>> k = Kinematics(grc, 22.1 * 2 * math.pi / 60, 100.0, 6000)
    >>> round(k.frequency_hz("mesh"), 2)
    36.47
    """

    def __init__(
        self,
        gearbox: Gearbox,
        carrier_speed: np.ndarray | float,
        sample_rate_hz: float,
        n_samples: int,
        frame: str = "carrier",
    ) -> None:
        if frame not in FRAMES:
            raise KinematicsError(
                f"unknown probe frame '{frame}': expected 'carrier' or 'fixed'."
                + did_you_mean(frame, FRAMES)
            )
        self.frame = frame
        self.gearbox = gearbox
        self.sample_rate_hz = float(sample_rate_hz)
        self.n_samples = int(n_samples)
        self.sources = source_ratios(gearbox)
        self.carrier_angle = carrier_angle(carrier_speed, self.sample_rate_hz, self.n_samples)
        # The mean speed over the run is the angle swept over the time spanned.
        span = (self.n_samples - 1) / self.sample_rate_hz
        if np.ndim(carrier_speed) == 0:
            self.carrier_speed_mean = float(carrier_speed)
        else:
            self.carrier_speed_mean = float(self.carrier_angle[-1] / span)

    @classmethod
    def from_run(cls, run: Run) -> Kinematics:
        """Kinematics of ``run`` from its gearbox and measured main-shaft speed."""
        speed = run.data["/speed/main_shaft"]
        w: np.ndarray | float = float(speed) if speed.ndim == 0 else speed
        return cls(run.gearbox, w, run.sample_rate_hz, run.n_samples, run.sun_frame)

    def source(self, name: str) -> Source:
        """The :class:`Source` called ``name``."""
        try:
            return self.sources[name]
        except KeyError:
            raise KinematicsError(
                f"unknown kinematic source '{name}': expected one of "
                f"{', '.join(self.sources)}." + did_you_mean(name, self.sources)
            ) from None

    def angle(self, name: str, harmonic: float = 1.0) -> np.ndarray:
        """Angle of ``harmonic`` × source ``name`` at every sample, rad (0 at t = 0)."""
        return harmonic * self.source(name).ratio * self.carrier_angle

    def angular_velocity(self, name: str) -> float:
        """Signed mean angular velocity of source ``name``, rad/s."""
        return self.source(name).ratio * self.carrier_speed_mean

    def frequency_hz(self, name: str, harmonic: float = 1.0) -> float:
        """Mean frequency (non-negative) of ``harmonic`` × source ``name``, Hz."""
        return abs(harmonic * self.angular_velocity(name)) / TWO_PI

    @property
    def carrier_hz(self) -> float:
        """Mean carrier frequency, Hz (signed: negative if the shaft turns backwards)."""
        return self.carrier_speed_mean / TWO_PI

    @property
    def carrier_rpm(self) -> float:
        """Mean main-shaft speed, rpm."""
        return self.carrier_speed_mean * 60.0 / TWO_PI

    def summary(self) -> dict[str, float]:
        """Mean frequencies of the sources the paper names, Hz (the JSON contract keys)."""
        f = self.frequency_hz
        return {
            "carrier_hz": f("carrier"),
            "carrier_2p_hz": f("carrier", 2),
            "sun_hz": f("sun"),
            "sun_2p_hz": f("sun", 2),
            "sun_rel_carrier_hz": f("sun_rel_carrier"),
            "planet_rel_carrier_hz": f("planet_rel_carrier"),
            "planet_hz": f("planet"),
            "mesh_hz": f("mesh"),
        }

    def table(self) -> pd.DataFrame:
        """One row per source: symbol, signed ratio, mean frequency, description."""
        import pandas as pd

        rows = [
            {
                "source": s.name,
                "symbol": s.symbol,
                "ratio_to_carrier": s.ratio,
                "frequency_hz": self.frequency_hz(s.name),
                "description": s.description,
            }
            for s in self.sources.values()
        ]
        return pd.DataFrame(rows).set_index("source")
