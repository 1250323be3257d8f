"""Spectra of the sun orbit, with every peak labelled by its kinematic source.

Amplitude spectra are scaled so a sinusoid of amplitude A reads A at its
frequency (Blackman-Harris window, coherent gain corrected), as the paper's
Fig. 5 reads.
The whirl spectrum of w = z + i·y separates forward (positive frequency) from
backward (negative) whirl, as rotordynamics engineers read orbits. When the
speed varies enough to smear a line over more than half a bin, spectra are
computed in orders after resampling to the carrier angle (:mod:`.order`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd
from scipy import signal as sps

from orbitsr.kinematics import Kinematics
from orbitsr.library.base import Term
from orbitsr.library.kinematic import KinematicLibrary
from orbitsr.run import Run
from orbitsr.signal.order import needs_order_tracking, order_track

__all__ = ["BANDS_HZ", "Spectrum", "amplitude_spectrum", "label_peaks", "spectra", "welch"]

# The paper's Fig. 5 bands.
BANDS_HZ = ((0.0, 7.0), (25.0, 40.0))


@dataclass(frozen=True)
class Spectrum:
    """An amplitude spectrum: ``amplitude[k]`` (m) at ``frequency[k]``.

    ``unit`` is ``"Hz"`` or ``"order"`` (cycles per carrier revolution).
    For a whirl spectrum, negative frequencies are backward whirl.
    """

    frequency: np.ndarray
    amplitude: np.ndarray
    unit: str
    channel: str


def fill_gaps(x: np.ndarray) -> np.ndarray:
    """Bridge NaN dropouts by linear interpolation (for spectra only)."""
    bad = np.isnan(x)
    if not bad.any():
        return x
    idx = np.arange(x.size)
    out = x.copy()
    out[bad] = np.interp(idx[bad], idx[~bad], x[~bad])
    return out


def amplitude_spectrum(
    x: np.ndarray, rate: float, *, zero_pad: int = 4
) -> tuple[np.ndarray, np.ndarray]:
    """Long-FFT amplitude spectrum of a real or complex signal sampled at ``rate``.

    Returns frequencies (two-sided, sorted, for complex input; one-sided for
    real input) and amplitudes in the signal's unit.
    """
    n = x.size
    # 4-term Blackman-Harris: sidelobes at -92 dB, so a 50 µm line leaves no
    # spurious micrometre peaks beside it (Hann's -31 dB would)
    window = sps.windows.blackmanharris(n, sym=False)
    gain = window.sum()
    nfft = 1 << int(np.ceil(np.log2(zero_pad * n)))
    x = x - x.mean()
    if np.iscomplexobj(x):
        spec = np.fft.fftshift(np.fft.fft(x * window, nfft))
        freq = np.fft.fftshift(np.fft.fftfreq(nfft, 1.0 / rate))
        return freq, np.abs(spec) / gain
    spec = np.fft.rfft(x * window, nfft)
    return np.fft.rfftfreq(nfft, 1.0 / rate), 2.0 * np.abs(spec) / gain


def welch(x: np.ndarray, rate: float, segment: float = 60.0) -> tuple[np.ndarray, np.ndarray]:
    """Welch power spectral density (m²/Hz) with ``segment``-long Hann segments, half overlap."""
    nper = int(min(x.size, max(16, round(segment * rate))))
    return sps.welch(x - x.mean(), fs=rate, nperseg=nper, window="hann")


def label_peaks(
    spec: Spectrum,
    kin: Kinematics,
    terms: list[Term],
    *,
    threshold: float,
    tolerance: float,
) -> pd.DataFrame:
    """Local maxima above ``threshold``, each labelled by the nearest library line.

    A peak within ``tolerance`` (same unit as the spectrum) of a term's
    frequency takes that term's label; others are ``unexplained``.
    """
    amp = spec.amplitude
    idx, _ = sps.find_peaks(amp, height=threshold)
    scale = 1.0 if spec.unit == "Hz" else abs(kin.carrier_hz)
    lines = [(t, t.frequency_hz(kin) / scale) for t in terms]
    rows = []
    for i in idx:
        f = float(spec.frequency[i])
        best = min(lines, key=lambda tl: abs(tl[1] - abs(f)), default=None)
        match = best is not None and abs(best[1] - abs(f)) <= tolerance
        rows.append(
            {
                "channel": spec.channel,
                "frequency": f,
                "unit": spec.unit,
                "frequency_hz": abs(f) * scale,
                "amplitude_m": float(amp[i]),
                "component": best[0].component if match and best else "unexplained",
                "whirl": "backward" if f < 0 else "forward" if spec.channel == "whirl" else "",
            }
        )
    cols = ["channel", "frequency", "unit", "frequency_hz", "amplitude_m", "component", "whirl"]
    return pd.DataFrame(rows, columns=cols)


@dataclass
class Spectra:
    """Spectra of a run's two sun channels and their whirl, with labelled peaks."""

    z: Spectrum
    y: Spectrum
    whirl: Spectrum
    welch_z: tuple[np.ndarray, np.ndarray]
    welch_y: tuple[np.ndarray, np.ndarray]
    peaks: pd.DataFrame
    order_tracked: bool


def spectra(run: Run, *, threshold_m: float | None = None) -> Spectra:
    """Long-FFT, Welch and whirl spectra of ``run``'s sun orbit, peaks labelled.

    Parameters
    ----------
    run : Run
    threshold_m : float, optional
        Smallest peak to label; default 8 × the median amplitude of the whirl
        spectrum (a robust noise floor), and at least 10⁻³ of its largest line.
    """
    kin = Kinematics.from_run(run)
    fs = run.sample_rate_hz
    z, y = fill_gaps(run.sun_z), fill_gaps(run.sun_y)
    tracked = needs_order_tracking(kin, run.duration_s)
    if tracked:
        per_rev, (z, y) = order_track(kin, [z, y])
        rate, unit = per_rev, "order"
        tolerance = 1.5 / (kin.carrier_angle[-1] / (2 * np.pi))
    else:
        rate, unit = fs, "Hz"
        tolerance = 1.5 / run.duration_s
    fz, az = amplitude_spectrum(z, rate)
    fy, ay = amplitude_spectrum(y, rate)
    fw, aw = amplitude_spectrum(z + 1j * y, rate)
    sz, sy = Spectrum(fz, az, unit, "z"), Spectrum(fy, ay, unit, "y")
    sw = Spectrum(fw, aw, unit, "whirl")
    if threshold_m is None:
        # a robust noise floor, and -60 dB of the largest line for noise-free runs
        threshold_m = max(8.0 * float(np.median(aw)), 1e-3 * float(aw.max()))
    terms = KinematicLibrary().terms(kin)
    peaks = pd.concat(
        [
            label_peaks(s, kin, terms, threshold=threshold_m, tolerance=tolerance)
            for s in (sz, sy, sw)
        ],
        ignore_index=True,
    )
    return Spectra(
        sz,
        sy,
        sw,
        welch(run.sun_z if not np.isnan(run.sun_z).any() else z, fs),
        welch(run.sun_y if not np.isnan(run.sun_y).any() else y, fs),
        peaks,
        tracked,
    )
