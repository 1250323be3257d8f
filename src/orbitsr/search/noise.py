"""The residual's noise level near any frequency, for tests that hold with coloured noise.

A line is significant against the noise *at its frequency*: a white-noise
variance is too low where the noise is coloured (a probe's 1/f, an AR(1)
amplifier), and a test against it invents lines there. The level comes from
the Hann-windowed whirl periodogram of a residual (forward whirl at +f,
backward at −f), as the median over a band of bins around f with the line's
own main lobe left out; a median is robust to other lines in the band.
"""

from __future__ import annotations

import math

import numpy as np
from scipy import fft as sfft

from orbitsr.search.linear import Data

__all__ = ["NoiseSpectrum"]

# Half-width of the band, in resolution cells 1/T: ±100 cells give a median of
# 200 exponential bins, a level good to about 9 %.
BAND_CELLS = 100
# Left out around f: the Hann main lobe (±2 cells) and a little more.
GUARD_CELLS = 3
# Bins a band keeps on each side of f where the drift band would cut it: closer to
# 0 Hz the band is narrowed to stay symmetric (so a spectrum rising towards 0 Hz,
# 1/f, is judged at f and not by its quieter upper neighbours); with fewer than
# this many a side, the noise there cannot be told from a line (min_line_hz).
MIN_SIDE = 6
# median / mean of an exponential variable
_LN2 = math.log(2.0)


class NoiseSpectrum:
    """Noise E|n|² per sample around any frequency, estimated from a residual.

    Parameters
    ----------
    data : Data
        The samples (their times give the grid; dropouts are zeros in it).
    res : ndarray of complex
        The residual at those samples.
    sample_rate_hz : float
    floor_hz : float
        Bins at or below this |f| (the drift band) are left out of every band.

    For white noise, :meth:`level` is the residual's E|n|² at every f.
    """

    def __init__(self, data: Data, res: np.ndarray, sample_rate_hz: float, floor_hz: float):
        idx = np.round((data.t - data.t[0]) * sample_rate_hz).astype(np.int64)
        length = int(idx[-1]) + 1
        win = np.hanning(length)[idx]
        full = np.zeros(length, complex)
        full[idx] = res * win
        self.nfft = sfft.next_fast_len(length)
        self.power = np.abs(sfft.fft(full, self.nfft)) ** 2 / max(float(np.sum(win**2)), 1e-300)
        self.df = sample_rate_hz / self.nfft
        self.cell_hz = sample_rate_hz / length  # one resolution cell, 1/T
        freqs = sfft.fftfreq(self.nfft, 1.0 / sample_rate_hz)
        self._usable = np.abs(freqs) > floor_hz
        self._floor_bin = math.floor(floor_hz / self.df)
        self._tail = self._red_tail()  # (level at min_line_hz, slope) below it, or None
        # coarse levels for whitening a periodogram: medians of blocks of 2·BAND_CELLS
        order = np.argsort(freqs)
        width = max(round(2 * BAND_CELLS * self.cell_hz / self.df), 8)
        nb = max(self.nfft // width, 1)
        f_sorted = freqs[order][: nb * width].reshape(nb, width)
        p_sorted = np.where(self._usable[order], self.power[order], np.nan)
        blocks = p_sorted[: nb * width].reshape(nb, width)
        ok = np.isfinite(blocks).sum(axis=1) >= 8
        centres = f_sorted.mean(axis=1)[ok]
        levels = np.nanmedian(blocks[ok], axis=1) / _LN2 if ok.any() else np.ones(0)
        # near the drift band the blocks are too coarse for a rising spectrum: levels
        # of the narrowed symmetric bands there, on a log-spaced grid
        near = 2 * BAND_CELLS * self.cell_hz
        lo = self.min_line_hz
        if lo < near:
            grid = np.geomspace(lo, near, 24)
            grid = np.concatenate([-grid[::-1], grid])
            keep = np.abs(centres) >= near
            centres = np.concatenate([centres[keep], grid])
            levels = np.concatenate([levels[keep], [self.level(f) for f in grid]])
        order = np.argsort(centres)
        self._centres = centres[order] if centres.size else np.zeros(1)
        self._levels = levels[order] if levels.size else np.ones(1)

    @property
    def min_line_hz(self) -> float:
        """Lowest |f| whose band keeps MIN_SIDE bins on each side: a line sought
        without a kinematic source below it is drift (its noise is not measurable)."""
        guard = round(GUARD_CELLS * self.cell_hz / self.df)
        return (self._floor_bin + 1 + guard + MIN_SIDE) * self.df

    def level(self, frequency_hz: float) -> float:
        """E|n|² per sample of the noise near the signed frequency (whirl direction).

        Below :attr:`min_line_hz` no band is symmetric about f, and a one-sided
        one judges a spectrum rising towards 0 Hz by its quieter upper bins: the
        level is then also extrapolated down from the two lowest symmetric
        bands as a power law (slope 0 to 2, so white noise stays flat), and the
        larger of the two is taken.
        """
        out = self._band_level(frequency_hz)
        m = self.min_line_hz
        if self._tail is not None and 0 < abs(frequency_hz) < m:
            lo, slope = self._tail
            out = max(out, lo * (m / abs(frequency_hz)) ** slope)
        return out

    def _red_tail(self) -> tuple[float, float] | None:
        """Level at :attr:`min_line_hz` and the power-law slope down to it from 2×."""
        m = self.min_line_hz
        if 2 * m >= self.nfft * self.df / 2:
            return None
        lo = 0.5 * (self._band_level(m) + self._band_level(-m))
        hi = 0.5 * (self._band_level(2 * m) + self._band_level(-2 * m))
        slope = min(max(math.log2(lo / hi), 0.0), 2.0) if lo > 0 and hi > 0 else 0.0
        return lo, slope

    def _band_level(self, frequency_hz: float) -> float:
        k = round(frequency_hz / self.df)
        band = max(round(BAND_CELLS * self.cell_hz / self.df), 8)
        guard = round(GUARD_CELLS * self.cell_hz / self.df)
        room = abs(k) - self._floor_bin - 1  # bins between f and the drift band
        if room < band and room - guard >= MIN_SIDE:
            band = room  # symmetric about f
        offsets = np.concatenate([np.arange(-band, -guard), np.arange(guard + 1, band + 1)])
        bins = (k + offsets) % self.nfft
        bins = bins[self._usable[bins]]
        if bins.size < 8:
            return float(np.median(self.power)) / _LN2
        return float(np.median(self.power[bins])) / _LN2

    def whirl_level(self, frequency_hz: float) -> float:
        """The larger of the forward (+f) and backward (−f) levels: a term's noise."""
        return max(self.level(frequency_hz), self.level(-frequency_hz))

    def coarse(self, frequency_hz: np.ndarray) -> np.ndarray:
        """Block-median levels at many signed frequencies (for whitening a periodogram)."""
        return np.interp(frequency_hz, self._centres, self._levels)
