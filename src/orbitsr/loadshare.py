"""Planet load share from the planet-bearing gauges: the paper's Eq. 6 and ISO 6336's Kγ.

``docs/loadshare.md`` states both definitions. With gauges ε of shape
(N, planets, rows, gauges):

- per bearing (Eq. 6): Kγ_{i,r}(t) = Σ_x ε_{i,r,x} / ((1/n) Σ_j Σ_y ε_{j,r,y}),
  the bearing's gauges over the mean across planets of the same row;
- per planet (ISO 6336-1 style): Kγ_i(t) = Σ_{r,x} ε_{i,r,x} / ((1/n) Σ_j Σ_{r,y} ε_{j,r,y}).

Each is summarised by its mean, max, min and its once-per-revolution cycle
Kγ ≈ Kγ̄ + A cos(θ_C + φ) fitted by least squares on the carrier angle.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from orbitsr.exceptions import LoadShareError
from orbitsr.io.jsonout import dump_json
from orbitsr.kinematics import Kinematics
from orbitsr.run import Run

__all__ = ["LOADSHARE_SCHEMA", "LoadShare", "LoadShareError", "load_share", "row_names"]

LOADSHARE_SCHEMA = "orbitsr.loadshare/1"


def row_names(n_rows: int) -> list[str]:
    """``upwind``, ``downwind`` for two rows; ``row1`` … ``rowN`` otherwise."""
    return ["upwind", "downwind"] if n_rows == 2 else [f"row{k + 1}" for k in range(n_rows)]


def _summary(k: np.ndarray, theta: np.ndarray) -> dict[str, Any]:
    ok = np.isfinite(k)
    a = np.stack([np.ones(ok.sum()), np.cos(theta[ok]), np.sin(theta[ok])], axis=1)
    coef, *_ = np.linalg.lstsq(a, k[ok], rcond=None)
    # k ≈ c0 + c1 cos θ + c2 sin θ = c0 + A cos(θ + φ), A = |c1 - i c2|
    cyc = complex(coef[1], -coef[2])
    return {
        "mean": float(np.mean(k[ok])),
        "max": float(np.max(k[ok])),
        "min": float(np.min(k[ok])),
        "cyclic_1p": {"amplitude": abs(cyc), "phase_rad": float(np.angle(cyc))},
    }


@dataclass
class LoadShare:
    """Load share of a run.

    Attributes
    ----------
    planets, rows : list of str
    bearing : ndarray (N, planets, rows)
        Eq. 6's Kγ of each planet bearing at each sample (NaN where a gauge
        dropped out).
    planet : ndarray (N, planets)
        ISO-style Kγ of each planet.
    row_loads : ndarray (rows,)
        Mean total load of each row over all planets (gauge units).
    carrier_angle : ndarray (N,)
    units : str
        Units of the gauges (N or microstrain).
    """

    run_name: str
    planets: list[str]
    rows: list[str]
    bearing: np.ndarray
    planet: np.ndarray
    row_loads: np.ndarray
    carrier_angle: np.ndarray
    units: str
    distribution: np.ndarray  # (planets, rows, gauges): mean gauge loads (axial pin-load profile)

    @property
    def upwind_over_downwind(self) -> float | None:
        """Mean upwind-row load over mean downwind-row load (two rows only)."""
        if len(self.rows) != 2 or self.row_loads[1] == 0:
            return None
        return float(self.row_loads[0] / self.row_loads[1])

    def to_dict(self) -> dict[str, Any]:
        """The ``orbitsr.loadshare/1`` JSON document."""
        theta = self.carrier_angle
        kg = {
            p: {r: _summary(self.bearing[:, i, j], theta) for j, r in enumerate(self.rows)}
            for i, p in enumerate(self.planets)
        }
        kp = {p: _summary(self.planet[:, i], theta) for i, p in enumerate(self.planets)}
        worst = max(self.planets, key=lambda p: kp[p]["max"])
        return {
            "schema": LOADSHARE_SCHEMA,
            "run": self.run_name,
            "units": self.units,
            "planets": self.planets,
            "rows": self.rows,
            "kgamma": kg,
            "kgamma_planet": kp,
            "upwind_over_downwind": self.upwind_over_downwind,
            "row_mean_load": {r: float(v) for r, v in zip(self.rows, self.row_loads, strict=True)},
            "worst_planet": worst,
            "distribution": {
                p: {
                    r: [float(v) for v in self.distribution[i, j]] for j, r in enumerate(self.rows)
                }
                for i, p in enumerate(self.planets)
            },
        }

    def to_json(self, path: str | Path | None = None) -> str:
        """The JSON document; written atomically to ``path`` if given."""
        return dump_json(self.to_dict(), path)


def load_share(run: Run) -> LoadShare:
    """Kγ per bearing (Eq. 6) and per planet (ISO) from ``run``'s bearing gauges.

    Raises
    ------
    LoadShareError
        If the run has no ``/planet_bearing/tangential``, or no sample where
        every gauge is valid, or rows that carry no load on average.
    """
    path = "/planet_bearing/tangential"
    if path not in run:
        raise LoadShareError(
            f"{run.name} has no {path}: load share needs the planet-bearing gauges "
            "(N, planets, rows, gauges)"
        )
    g = run[path]
    sums = g.sum(axis=3)  # (N, planets, rows); NaN if any gauge of the bearing dropped out
    valid = np.isfinite(sums).all(axis=(1, 2))
    if not valid.any():
        raise LoadShareError(f"{run.name}: {path} has a dropout in every sample")
    row_mean = np.nanmean(sums, axis=1, keepdims=True)  # mean across planets of each row
    if np.any(np.abs(np.nanmean(row_mean, axis=0)) <= 0):
        raise LoadShareError(f"{run.name}: a bearing row carries no load on average")
    with np.errstate(invalid="ignore", divide="ignore"):
        bearing = np.where(valid[:, None, None], sums / row_mean, np.nan)
        totals = sums.sum(axis=2)
        planet = np.where(valid[:, None], totals / totals.mean(axis=1, keepdims=True), np.nan)
    kin = Kinematics.from_run(run)
    rows = row_names(g.shape[2])
    return LoadShare(
        run_name=run.name,
        planets=list(run.planets),
        rows=rows,
        bearing=bearing,
        planet=planet,
        row_loads=np.nanmean(sums[valid].sum(axis=1), axis=0),
        carrier_angle=kin.carrier_angle,
        units=run.units[path],
        distribution=np.nanmean(g[valid], axis=0),
    )
