"""The kinematic library: harmonics of every shaft and the tooth mesh, and sidebands."""

from __future__ import annotations

from collections.abc import Mapping

from orbitsr.kinematics import Kinematics
from orbitsr.library.base import RegressorLibrary, Term, dedupe

__all__ = ["DEFAULT_HARMONICS", "KinematicLibrary", "component_label", "make_term"]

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


def make_term(kin: Kinematics, source: str, harmonic: int) -> Term:
    """The term ``harmonic`` × ``source`` (``cos(2*theta_S)``-style name)."""
    src = kin.source(source)
    return Term(
        name=_angle_name(src.symbol, harmonic),
        component=component_label(source, harmonic),
        parts=((source, harmonic),),
        order=abs(src.ratio) * harmonic,
    )


class KinematicLibrary(RegressorLibrary):
    """Harmonics of the kinematic sources, plus mesh ± k·carrier sidebands.

    Parameters
    ----------
    harmonics : mapping of source name to harmonics, optional
        Default :data:`DEFAULT_HARMONICS`.
    sidebands : int
        Mesh sidebands mesh ± k·(carrier 1p), k = 1..sidebands.
    """

    def __init__(
        self, harmonics: Mapping[str, tuple[int, ...]] | None = None, sidebands: int = 2
    ) -> None:
        self.harmonics = harmonics
        self.sidebands = sidebands

    def terms(self, kin: Kinematics) -> list[Term]:
        harmonics = DEFAULT_HARMONICS if self.harmonics is None else self.harmonics
        out = [make_term(kin, src, h) for src, hs in harmonics.items() for h in hs]
        mesh = kin.source("mesh")
        carrier = kin.source("carrier")
        for k in range(1, self.sidebands + 1):
            for sign in (-1, 1):
                out.append(
                    Term(
                        name=f"{mesh.symbol} {'+' if sign > 0 else '-'} "
                        + _angle_name(carrier.symbol, k),
                        component="mesh_sideband",
                        parts=(("mesh", 1), ("carrier", sign * k)),
                        order=abs(mesh.ratio) + sign * k,
                    )
                )
        return dedupe(out)
