"""The kinematic library: harmonics of every shaft and the tooth mesh, and sidebands."""

from __future__ import annotations

from collections.abc import Mapping

from orbitsr.kinematics import Kinematics
from orbitsr.library.base import RegressorLibrary, Term, dedupe
from orbitsr.library.frames import probe_term, to_probe_frame

__all__ = [
    "DEFAULT_HARMONICS",
    "MODULATED_SOURCES",
    "KinematicLibrary",
    "component_label",
    "make_term",
    "sideband_term",
]

# Harmonics tried per source, in priority order: the paper's five sources first
# (carrier 1p, main-shaft 2p, sun 2p, planet runout, mesh), then the rest.
DEFAULT_HARMONICS: dict[str, tuple[int, ...]] = {
    "carrier": (1, 2, 3, 4, 5, 6),
    "sun": (2, 1, 4),
    "planet_rel_carrier": (1, 2),
    "mesh": (1, 2),
    "sun_rel_carrier": (1, 2),
    "planet": (1,),
}

# Sources whose primary line (first listed harmonic) gets ±k·1p modulation
# sidebands. Not the carrier: its harmonics ± 1p are its other harmonics.
# The mesh has its own (``sidebands``).
MODULATED_SOURCES = ("sun", "planet_rel_carrier", "sun_rel_carrier", "planet")

PAPER_COMPONENTS = ("carrier_1p", "main_shaft_2p", "sun_2p", "planet_runout", "mesh")


def component_label(source: str, harmonic: int) -> str:
    """Result label of ``harmonic`` × ``source``: the paper's names where it has one."""
    if source == "carrier":
        return {1: "carrier_1p", 2: "main_shaft_2p"}.get(harmonic, f"main_shaft_{harmonic}p")
    if source == "sun":
        return f"sun_{harmonic}p"
    if source == "planet_rel_carrier":
        return "planet_runout" if harmonic == 1 else f"planet_runout_{harmonic}x"
    if source == "mesh":
        return "mesh" if harmonic == 1 else f"mesh_{harmonic}x"
    if source == "sun_rel_carrier":
        return "sun_runout" if harmonic == 1 else f"sun_runout_{harmonic}x"
    return f"{source}_{harmonic}x"


def _angle_name(symbol: str, k: int) -> str:
    if k == 1:
        return symbol
    if k == -1:
        return f"-{symbol}"
    return f"{k}*{symbol}"


def _carrier_term(kin: Kinematics, source: str, harmonic: int) -> Term:
    src = kin.source(source)
    return Term(
        name=_angle_name(src.symbol, harmonic),
        component=component_label(source, harmonic),
        parts=((source, harmonic),),
        order=abs(src.ratio) * harmonic,
    )


def make_term(kin: Kinematics, source: str, harmonic: int, whirl: int = 1) -> Term:
    """The term ``harmonic`` × ``source`` (``cos(2*theta_S)``-style name).

    For housing-fixed probes (``kin.frame == "fixed"``) this is the column
    pair that carries the source's ``whirl`` (+1 forward, -1 backward): its
    order is one above (forward) or below (backward) the carrier-frame one.
    """
    term = _carrier_term(kin, source, harmonic)
    return probe_term(term, whirl, kin) if kin.frame == "fixed" else term


def sideband_term(kin: Kinematics, parent: Term, k: int) -> Term:
    """``parent`` ± k·1p: the sideband of a line whose amplitude follows the carrier."""
    carrier = kin.source("carrier")
    label = parent.component
    return Term(
        name=f"{parent.name} {'+' if k > 0 else '-'} " + _angle_name(carrier.symbol, abs(k)),
        component=f"{label}_sideband",
        parts=(*parent.parts, ("carrier", k)),
        order=parent.order + k,
        parent=label,
        sideband_order=k,
    )


class KinematicLibrary(RegressorLibrary):
    """Harmonics of the kinematic sources, plus mesh and modulation sidebands.

    For housing-fixed probes (``kin.frame == "fixed"``) the same physical
    terms are rebuilt in the probe frame, whirl by whirl (see
    :func:`orbitsr.library.frames.to_probe_frame`).

    Parameters
    ----------
    harmonics : mapping of source name to harmonics, optional
        Default :data:`DEFAULT_HARMONICS`.
    sidebands : int
        Mesh sidebands mesh ± k·(carrier 1p), k = 1..sidebands.
    modulation : int
        Sidebands ± k·1p, k = 1..modulation, of the primary line of each of
        :data:`MODULATED_SOURCES` (0: none).
    """

    def __init__(
        self,
        harmonics: Mapping[str, tuple[int, ...]] | None = None,
        sidebands: int = 2,
        modulation: int = 1,
    ) -> None:
        self.harmonics = harmonics
        self.sidebands = sidebands
        self.modulation = modulation

    def carrier_terms(self, kin: Kinematics) -> list[Term]:
        """The library as carrier-mounted probes see it."""
        harmonics = DEFAULT_HARMONICS if self.harmonics is None else self.harmonics
        out = [_carrier_term(kin, src, h) for src, hs in harmonics.items() for h in hs]
        mesh = _carrier_term(kin, "mesh", 1)
        for k in range(1, self.sidebands + 1):
            out += [sideband_term(kin, mesh, -k), sideband_term(kin, mesh, k)]
        for src in MODULATED_SOURCES:
            if not harmonics.get(src):
                continue
            parent = _carrier_term(kin, src, harmonics[src][0])
            for k in range(1, self.modulation + 1):
                for side in (-k, k):
                    if parent.order + side > 0:
                        out.append(sideband_term(kin, parent, side))
        # a sideband at another line's order is that line (planet runout - 1p
        # is the planet's absolute spin): dedupe keeps the earlier, the line
        return dedupe(out)

    def terms(self, kin: Kinematics) -> list[Term]:
        terms = self.carrier_terms(kin)
        return to_probe_frame(terms, kin) if kin.frame == "fixed" else terms
