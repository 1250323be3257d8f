"""Run the time-step loop: static start, integration, and what it recorded.

numba is imported here, inside :func:`run`, the first time a dynamic run is
made (its compiled loop is cached on disk after that).
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np

from orbitsr.exceptions import OrbitsrError, SimulationError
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
    contact_open_steps: np.ndarray  # (n_mesh, 2) steps with the teeth apart / on the back flank
    n_steps: int
    steps_subdivided: int  # steps whose Newton failed whole and were redone in sub-steps
    finest_subdivision: int  # most sub-steps one step needed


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
        theta, omega, accel, sun_force, stage.grav, stage.torque, stage.cent, stage.spin, p[21],
        fe,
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
    max_halvings: int = 8,
    t0: float = 0.0,
) -> Record:
    """Integrate the stage over the given step grid (see ``kernel.integrate``).

    Raises
    ------
    SimulationError
        A step's Newton iteration did not converge even in 2**max_halvings
        sub-steps (no output is returned then: an unconverged iterate is not
        a state of the model). ``t0`` is step 0's time, for the message.
    """
    try:
        from orbitsr.sim.dynamic import kernel
    except ImportError as exc:  # pragma: no cover - numba is a dependency
        raise OrbitsrError(
            f"the dynamic model needs numba ({exc}); install it with `pip install numba`"
        ) from exc
    x0 = _static(
        stage, kernel, float(theta[0]), float(omega[0]), float(accel[0]), anchor[0], sun_force[0]
    )
    xs, ledger, fm, counts, status = kernel.integrate(
        x0, stage.mass, stage.k_lin, stage.k_cent, stage.c_lin, stage.g_unit, stage.grav,
        stage.torque, stage.cent, stage.packed(), stage.spin, theta, omega, accel, anchor,
        sun_force, dt, every, tol, max_iter, max_halvings,
    )  # fmt: skip
    fail = int(status[3])
    if fail >= 0:
        t_fail = t0 + fail * dt
        cause = (
            f"Newton did not converge in {max_iter} iterations (residual {status[5]:.3g} N)"
            if status[4] == 1.0
            else "the state became non-finite"
        )
        raise SimulationError(
            f"the dynamic model failed at step {fail} of {theta.size - 1} "
            f"(t = {t_fail:.6g} s), even split into {2**max_halvings} "
            f"sub-steps of {dt / 2**max_halvings:.3g} s: {cause}; check the case's "
            "[dynamic] stiffnesses, clearances and masses, or raise steps_per_mesh"
        )
    if not np.all(np.isfinite(xs)):
        raise SimulationError(
            "the dynamic model diverged (non-finite displacements); check the case's "
            "[dynamic] stiffnesses and masses, or raise steps_per_mesh"
        )
    return Record(
        x=xs,
        ledger=ledger,
        mesh_force=fm,
        newton_worst=int(status[0]),
        contact_open_steps=counts,
        n_steps=int(theta.size - 1),
        steps_subdivided=int(status[1]),
        finest_subdivision=int(2 ** status[2]),
    )
