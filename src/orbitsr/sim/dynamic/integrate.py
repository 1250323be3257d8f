"""Run the time-step loop: static start, integration, and what it recorded.

numba is imported here, inside :func:`run`, the first time a dynamic run is
made (its compiled loop is cached on disk after that).
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np

from orbitsr.exceptions import OrbitsrError
from orbitsr.sim.dynamic.assemble import Stage

__all__ = ["Record", "run"]

logger = logging.getLogger(__name__)


@dataclass
class Record:
    """What the loop recorded at every output instant."""

    x: np.ndarray  # (n_out, n) displacements
    ledger: np.ndarray  # (n_out, 4): E, external work, excitation work, damping
    mesh_force: np.ndarray  # (n_out, n_mesh) spring part of each mesh force, N
    newton_worst: int


def _static(stage: Stage, kernel: object, theta: float, omega: float, accel: float,
            anchor: np.ndarray, sun_force: np.ndarray) -> np.ndarray:  # fmt: skip
    """Static equilibrium at the first step (Newton on the contacts)."""
    n = stage.n
    x = np.zeros(n)
    f, fd = np.empty(n), np.empty(n)
    jk, jc = np.empty((n, n)), np.empty((n, n))
    fe = np.empty(n)
    p = stage.packed()
    kernel._external(  # type: ignore[attr-defined]
        theta, omega, accel, sun_force[0], sun_force[1], stage.grav, stage.torque, stage.cent,
        stage.spin, p[21], fe,
    )  # fmt: skip
    v = np.zeros(n)
    k_eff = stage.k_lin + omega**2 * stage.k_cent + 0.5 * accel * stage.g_unit
    # pseudo-transient Newton: the mass term keeps the matrix regular while
    # contacts are open, and fades as the iteration settles
    relax = stage.mass / 1e-3**2
    for it in range(400):
        kernel._forces(x, v, theta, omega, anchor, p, f, fd, jk, jc, True)  # type: ignore[attr-defined]
        res = k_eff @ x + f - fe
        jac = k_eff + jk + np.diag(relax * (0.5 ** min(it, 60)))
        dx = np.linalg.solve(jac, res)
        x = x - dx
        if np.abs(dx).max() < 1e-14 and it > 60:
            break
    return x


def run(
    stage: Stage,
    theta: np.ndarray,
    omega: np.ndarray,
    accel: np.ndarray,
    anchor: np.ndarray,
    sun_force: np.ndarray,
    dt: float,
    every: int,
    tol: float,
    max_iter: int = 30,
) -> Record:
    """Integrate the stage over the given step grid (see ``kernel.integrate``)."""
    try:
        from orbitsr.sim.dynamic import kernel
    except ImportError as exc:  # pragma: no cover - numba is a dependency
        raise OrbitsrError(
            f"the dynamic model needs numba ({exc}); install it with `pip install numba`"
        ) from exc
    x0 = _static(
        stage, kernel, float(theta[0]), float(omega[0]), float(accel[0]), anchor[0], sun_force[0]
    )
    xs, ledger, fm, worst = kernel.integrate(
        x0, stage.mass, stage.k_lin, stage.k_cent, stage.c_lin, stage.g_unit, stage.grav,
        stage.torque, stage.cent, stage.packed(), stage.spin, theta, omega, accel, anchor,
        sun_force, dt, every, tol, max_iter,
    )  # fmt: skip
    if worst >= max_iter:
        logger.warning("Newton took the maximum %d iterations at some step", max_iter)
    if not np.all(np.isfinite(xs)):
        raise OrbitsrError(
            "the dynamic model diverged (non-finite displacements); check the case's "
            "[dynamic] stiffnesses and masses, or raise steps_per_mesh"
        )
    return Record(x=xs, ledger=ledger, mesh_force=fm, newton_worst=int(worst))
