"""Signal processing of the sun orbit: spectra, filters, order tracking."""

from orbitsr.signal.filters import band_filter
from orbitsr.signal.order import needs_order_tracking, order_track
from orbitsr.signal.spectra import (
    BANDS_HZ,
    Spectra,
    Spectrum,
    amplitude_spectrum,
    label_peaks,
    spectra,
    welch,
)

__all__ = [
    "BANDS_HZ",
    "Spectra",
    "Spectrum",
    "amplitude_spectrum",
    "band_filter",
    "label_peaks",
    "needs_order_tracking",
    "order_track",
    "spectra",
    "welch",
]
