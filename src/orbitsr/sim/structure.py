"""Model fidelity: how main-shaft moments reach the sun.

``rigid`` stands for the paper's rigid SIMPACK model: housing, carrier and
shafts are rigid, so bending moments never move the sun. ``flexible`` stands
for the flexible model: main-shaft and carrier compliance turn each moment
harmonic into sun displacement through one structural mode,

    u_k = c · H(f_k) · M_k,   H(f) = 1 / (1 − (f/f_n)² + 2iζ f/f_n),

f_k the harmonic's signed frequency (a backward-turning moment excites the
mode backwards: H(−f) = conj H(f)). Light damping (small ζ) lets the even
harmonics 4p and 6p of the coupling through, as the paper's flexible model
showed and the measurement did not.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from orbitsr.exceptions import OrbitsrError, did_you_mean
from orbitsr.kinematics import Kinematics
from orbitsr.sim.sources import Component, Moment

__all__ = ["FIDELITIES", "Structure", "moment_label", "total_moment"]

FIDELITIES = ("rigid", "flexible")


def moment_label(order: int) -> str:
    """Component label of a main-shaft moment harmonic."""
    k = abs(order)
    return {1: "carrier_1p", 2: "main_shaft_2p"}.get(k, f"main_shaft_{k}p")


@dataclass
class Structure:
    """Structural path from main-shaft moments to the sun (probe frame).

    Attributes
    ----------
    fidelity : {"rigid", "flexible"}
    compliance_um_per_kNm : float
        Static sun displacement per kN·m of main-shaft moment (flexible only).
    natural_frequency_hz : float
        The carrier/main-shaft mode the moments excite.
    damping_ratio : float
    row_tilt_per_kNm : float
        Change of a planet's upwind/downwind split per kN·m of moment about its
        radial axis (the carrier tilts; bearing stiffness, any fidelity).
    """

    fidelity: str = "rigid"
    compliance_um_per_kNm: float = 0.0
    natural_frequency_hz: float = 1.9
    damping_ratio: float = 0.6
    row_tilt_per_kNm: float = 0.0

    def __post_init__(self) -> None:
        if self.fidelity not in FIDELITIES:
            raise OrbitsrError(
                f"model fidelity '{self.fidelity}' is not one of {', '.join(FIDELITIES)}."
                + did_you_mean(self.fidelity, FIDELITIES)
            )

    def transfer(self, frequency_hz: float) -> complex:
        """Dynamic amplification H at a signed frequency (1 at 0 Hz)."""
        r = frequency_hz / self.natural_frequency_hz
        return complex(1.0 / (1.0 - r * r + 2j * self.damping_ratio * r))

    def _gain(self, moment: Moment, kin: Kinematics) -> complex:
        if self.fidelity == "rigid":
            return 0j
        c = self.compliance_um_per_kNm * 1e-6 / 1e3  # m per N·m
        return c * self.transfer(moment.order * kin.carrier_hz)

    def sun_displacement(self, moments: list[Moment], kin: Kinematics) -> np.ndarray:
        """Sun displacement from all moments, complex (N,), m."""
        u = np.zeros(kin.n_samples, complex)
        if self.fidelity == "rigid":
            return u
        for m in moments:
            u += self._gain(m, kin) * m.amplitude * np.exp(1j * m.order * kin.carrier_angle)
        return u

    def components(self, moments: list[Moment], kin: Kinematics) -> list[Component]:
        """The truth of the moment-driven sun motion."""
        out = []
        for m in moments:
            phasor = self._gain(m, kin) * m.amplitude
            if phasor == 0:
                continue
            fwd, bwd = (
                (phasor, 0j)
                if m.order * math.copysign(1, kin.carrier_hz) > 0
                else (
                    0j,
                    phasor,
                )
            )
            out.append(
                Component(m.source, moment_label(m.order), "carrier", abs(m.order), fwd, bwd)
            )
        return out


def total_moment(moments: list[Moment], kin: Kinematics) -> np.ndarray:
    """Total main-shaft moment in the carrier frame, complex (N,), N·m."""
    total = np.zeros(kin.n_samples, complex)
    for m in moments:
        total += m.amplitude * np.exp(1j * m.order * kin.carrier_angle)
    return total
