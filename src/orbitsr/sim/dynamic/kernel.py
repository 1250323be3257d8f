"""The time-step loop: Newmark average acceleration with Newton on the contacts (numba).

The equations of motion in the carrier frame are

    M a + (C + G(Ω)) v + K x + f_nl(x, v, t) = f_ext(t)

with x the small displacements of every body (``docs/simulator.md``,
"Dynamic model"). The linear parts (supports, shafts, Coriolis, centrifugal
softening) are the matrices; ``f_nl`` holds the contacts: meshes with
time-varying stiffness and backlash, planet bearings with radial clearance and
the sun's stop. Average acceleration (γ = 1/2, β = 1/4) adds no numerical
damping, so the work ledger the loop keeps closes to the Newton tolerance; the
unresolved modes (0.1-2.1 kHz at 800 steps a second) stay bounded, and the
sliced helical mesh's continuous stiffness cycle leaves them driven only
quasi-statically by the < 50 Hz excitations. A step whose Newton iteration
does not converge is redone in sub-steps, never accepted.

This module (and :mod:`orbitsr.sim.dynamic.linalg`) imports numba; only
:mod:`orbitsr.sim.dynamic.integrate` imports it, inside a function, so
``import orbitsr`` stays free of numba.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from orbitsr.sim.dynamic.linalg import _dot, _mv, _solve

__all__ = ["SMOOTH", "integrate"]

SMOOTH = 1e-6  # m: contacts close over 1 µm (C1), so Newton converges through them


@njit(cache=True)
def _mesh_state(
    j: int,
    x: np.ndarray,
    v: np.ndarray,
    theta: float,
    omega: float,
    az: float,
    ay: float,
    adz: float,
    ady: float,
    w: np.ndarray,
    te_amp: np.ndarray,
    te_phase: np.ndarray,
    run_re: np.ndarray,
    run_im: np.ndarray,
    run_ratio: float,
    anc_re: np.ndarray,
    anc_im: np.ndarray,
    mesh_ratio: float,
    phase0: np.ndarray,
    duty: np.ndarray,
    k_hi: np.ndarray,
    k_lo: np.ndarray,
    overlap: np.ndarray,
) -> tuple[float, float, float]:
    """Deflection, its rate and the stiffness of mesh ``j`` at one instant.

    The helical mesh is sliced across its face: each thin slice is a spur
    mesh whose stiffness is the rectangular single/double contact cycle, and
    slice to slice the cycle is shifted by up to the face overlap ε_β
    (``overlap``, in mesh cycles). Summed over the face the stiffness is that
    cycle averaged over a window of ε_β cycles: continuous, so its jumps no
    longer excite the 0.1-2 kHz modes the step does not resolve (with the
    rectangular wave the probe signal moved by 1 µm rms between 1.25 ms and
    43 µs steps).
    """
    d = 0.0
    dd = 0.0
    for i in range(x.size):
        d += w[j, i] * x[i]
        dd += w[j, i] * v[i]
    # transmission error at the tooth-mesh angle
    arg = mesh_ratio * theta + te_phase[j]
    d += te_amp[j] * math.cos(arg)
    dd -= te_amp[j] * mesh_ratio * omega * math.sin(arg)
    # planet runout turning with the planet: Re(P e^{i rho theta})
    s = run_ratio * theta
    c, sn = math.cos(s), math.sin(s)
    d += run_re[j] * c - run_im[j] * sn
    dd += -(run_re[j] * sn + run_im[j] * c) * run_ratio * omega
    # ring centre offset (carrier runout + structure): Re(conj(A) a)
    d += anc_re[j] * az + anc_im[j] * ay
    dd += anc_re[j] * adz + anc_im[j] * ady
    # single/double tooth contact: a rectangular wave in the mesh cycle
    cyc = mesh_ratio * theta / (2.0 * math.pi) + phase0[j]
    wc = 0.5 * overlap[j]
    if wc <= 0.0:
        frac = cyc - math.floor(cyc)
        k = k_hi[j] if frac < duty[j] else k_lo[j]
        return d, dd, k
    # share of the window in double contact: R(c) = floor(c) d + min(frac(c), d)
    hi_end = cyc + wc
    lo_end = cyc - wc
    r_hi = math.floor(hi_end) * duty[j] + min(hi_end - math.floor(hi_end), duty[j])
    r_lo = math.floor(lo_end) * duty[j] + min(lo_end - math.floor(lo_end), duty[j])
    share = (r_hi - r_lo) / (2.0 * wc)
    k = k_lo[j] + (k_hi[j] - k_lo[j]) * share
    return d, dd, k


@njit(cache=True)
def _ramp(o: float, s: float) -> tuple[float, float, float]:
    """A contact's stretch past closure ``o``, rounded over the first ``s`` (C1).

    Returns (effective stretch g, dg/do, potential per unit stiffness). Past
    ``s`` the contact is linear, shifted by s/2; the rounding only lets Newton
    converge where a contact opens and closes (s is 1 µm against
    deflections of tens of µm).
    """
    if o <= 0.0:
        return 0.0, 0.0, 0.0
    if o < s:
        return 0.5 * o * o / s, o / s, o * o * o / (6.0 * s)
    return o - 0.5 * s, 1.0, 0.5 * o * o - 0.5 * s * o + s * s / 6.0


@njit(cache=True)
def _dead_zone(d: float, b: float, s: float) -> tuple[float, float, float, float]:
    """Backlash: (elastic force per unit k, its slope, potential per unit k, contact share).

    The front flank closes at d = 0, the back flank at d = −b; between them
    the teeth do not touch.
    """
    if d > -0.5 * b:
        g, slope, h = _ramp(d, s)
        return g, slope, h, slope
    g, slope, h = _ramp(-(d + b), s)
    return -g, slope, h, slope


@njit(cache=True)
def _forces(
    x: np.ndarray,
    v: np.ndarray,
    theta: float,
    omega: float,
    anchor: np.ndarray,
    p: tuple,  # the packed model (see integrate.py)
    f: np.ndarray,
    fd: np.ndarray,
    jk: np.ndarray,
    jc: np.ndarray,
    want_jac: bool,
) -> tuple[float, float, np.ndarray]:
    """Nonlinear spring forces ``f``, damping forces ``fd`` and their Jacobians.

    Returns the potential energy of the meshes and of the other contacts, and
    the spring part of each mesh force.
    """
    (
        w,
        kmean,
        cmesh,
        backlash,
        te_amp,
        te_phase,
        run_re,
        run_im,
        run_ratio,
        anc_re,
        anc_im,
        mesh_ratio,
        phase0,
        duty,
        k_hi,
        k_lo,
        bear,
        kb,
        cb,
        clear_b,
        pin,
        sun_iz,
        k_stop,
        clear_s,
        overlap,
    ) = p
    n = x.size
    f[:] = 0.0
    fd[:] = 0.0
    if want_jac:
        jk[:, :] = 0.0
        jc[:, :] = 0.0
    energy = 0.0
    e_mesh = 0.0
    n_mesh = w.shape[0]
    fmesh = np.zeros(n_mesh)
    az, ay, adz, ady = anchor[0], anchor[1], anchor[2], anchor[3]
    for j in range(n_mesh):
        d, dd, kf = _mesh_state(
            j, x, v, theta, omega, az, ay, adz, ady, w, te_amp, te_phase, run_re, run_im,
            run_ratio, anc_re, anc_im, mesh_ratio, phase0, duty, k_hi, k_lo, overlap,
        )  # fmt: skip
        k = kmean[j] * kf
        e, slope, h, share = _dead_zone(d, backlash[j], SMOOTH)
        # how the damping's fade-in changes with the deflection (inside the rounding)
        dshare = 0.0
        if 0.0 < share < 1.0:
            dshare = 1.0 / SMOOTH if d > -0.5 * backlash[j] else -1.0 / SMOOTH
        fs = k * e
        # damping acts while the teeth touch, faded in with the contact
        fdamp = cmesh[j] * dd * share
        fmesh[j] = fs
        e_mesh += k * h
        for i in range(n):
            f[i] += w[j, i] * fs
            fd[i] += w[j, i] * fdamp
        if want_jac and share > 0.0:
            for a in range(n):
                if w[j, a] != 0.0:
                    for b in range(n):
                        jk[a, b] += (k * slope + cmesh[j] * dd * dshare) * w[j, a] * w[j, b]
                        jc[a, b] += cmesh[j] * share * w[j, a] * w[j, b]
    # planet bearings: isotropic, radial clearance, contact on closure
    for i in range(bear.shape[0]):
        dz = -pin[i, 0]
        dy = -pin[i, 1]
        vz = 0.0
        vy = 0.0
        for a in range(n):
            dz += bear[i, 0, a] * x[a]
            dy += bear[i, 1, a] * x[a]
            vz += bear[i, 0, a] * v[a]
            vy += bear[i, 1, a] * v[a]
        r = math.sqrt(dz * dz + dy * dy)
        g, slope, h = _ramp(r - clear_b[i], SMOOTH)
        if slope == 0.0 or r == 0.0:
            continue
        uz, uy = dz / r, dy / r
        fz, fy = kb[i] * g * uz, kb[i] * g * uy
        energy += kb[i] * h
        for a in range(n):
            f[a] += bear[i, 0, a] * fz + bear[i, 1, a] * fy
            fd[a] += cb[i] * slope * (bear[i, 0, a] * vz + bear[i, 1, a] * vy)
        if want_jac:
            # d(g u)/dd = slope u u^T + (g / r)(I − u u^T)
            gr = g / r
            k2 = np.empty((2, 2))
            k2[0, 0] = kb[i] * (slope * uz * uz + gr * (1.0 - uz * uz))
            k2[1, 1] = kb[i] * (slope * uy * uy + gr * (1.0 - uy * uy))
            k2[0, 1] = kb[i] * (slope - gr) * uz * uy
            k2[1, 0] = k2[0, 1]
            # the damping's fade-in with the closure (inside the rounding)
            dsl = 1.0 / SMOOTH if slope < 1.0 else 0.0
            gz, gy = cb[i] * dsl * vz, cb[i] * dsl * vy
            for a in range(n):
                ba0, ba1 = bear[i, 0, a], bear[i, 1, a]
                if ba0 == 0.0 and ba1 == 0.0:
                    continue
                for b in range(n):
                    bb0, bb1 = bear[i, 0, b], bear[i, 1, b]
                    dr = uz * bb0 + uy * bb1  # d r / d x_b
                    jk[a, b] += (
                        ba0 * (k2[0, 0] * bb0 + k2[0, 1] * bb1)
                        + ba1 * (k2[1, 0] * bb0 + k2[1, 1] * bb1)
                        + (ba0 * gz + ba1 * gy) * dr
                    )
                    jc[a, b] += cb[i] * slope * (ba0 * bb0 + ba1 * bb1)
    # the sun's stop at the float clearance (radial, no damping)
    if k_stop > 0.0:
        sz, sy = x[sun_iz], x[sun_iz + 1]
        r = math.sqrt(sz * sz + sy * sy)
        g, slope, h = _ramp(r - clear_s, SMOOTH)
        if slope > 0.0:
            uz, uy = sz / r, sy / r
            f[sun_iz] += k_stop * g * uz
            f[sun_iz + 1] += k_stop * g * uy
            energy += k_stop * h
            if want_jac:
                gr = g / r
                jk[sun_iz, sun_iz] += k_stop * (slope * uz * uz + gr * (1.0 - uz * uz))
                jk[sun_iz + 1, sun_iz + 1] += k_stop * (slope * uy * uy + gr * (1.0 - uy * uy))
                jk[sun_iz, sun_iz + 1] += k_stop * (slope - gr) * uz * uy
                jk[sun_iz + 1, sun_iz] += k_stop * (slope - gr) * uz * uy
    return e_mesh, energy, fmesh


@njit(cache=True)
def _external(
    theta: float,
    omega: float,
    accel: float,
    load: np.ndarray,
    grav: np.ndarray,
    torque: np.ndarray,
    cent: np.ndarray,
    spin: np.ndarray,
    sun_iz: int,
    out: np.ndarray,
) -> None:
    """Gravity (turning backwards in the carrier frame), torques, frame forces, spline.

    ``cent`` holds m p0 (planets' nominal positions): centrifugal m Ω² p0 and,
    when the speed changes, the Euler force −m iΩ̇ p0; ``spin`` holds each
    rotation's inertia times its nominal speed ratio, whose nominal angular
    acceleration the torques must supply (−Ω̇ I r).
    """
    c, s = math.cos(theta), math.sin(theta)
    n = out.size
    for i in range(n):
        out[i] = torque[i] + omega * omega * cent[i] - accel * spin[i]
    for b in range(0, n, 3):
        # weight -m g e^{-i theta}: z = -m g cos, y = +m g sin
        out[b] += -grav[b] * c
        out[b + 1] += grav[b] * s
        # Euler force -i Ω̇ m p0: z gains +Ω̇ (m p0)_y, y gains -Ω̇ (m p0)_z
        out[b] += accel * cent[b + 1]
        out[b + 1] -= accel * cent[b]
    # the spline's force on the sun; the main-shaft moment on the carrier's
    # tilt, the last two coordinates
    out[sun_iz] += load[0]
    out[sun_iz + 1] += load[1]
    out[n - 2] += load[2]
    out[n - 1] += load[3]


@njit(cache=True)
def _newmark(
    x: np.ndarray,
    v: np.ndarray,
    a: np.ndarray,
    th: float,
    om: float,
    al: float,
    anc: np.ndarray,
    fe: np.ndarray,
    mass: np.ndarray,
    k_lin: np.ndarray,
    k_cent: np.ndarray,
    c_lin: np.ndarray,
    g_unit: np.ndarray,
    p: tuple,
    dt: float,
    tol: float,
    max_iter: int,
    f: np.ndarray,
    fd: np.ndarray,
    jk: np.ndarray,
    jc: np.ndarray,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, int, bool, float]:
    """One Newmark step of ``dt`` from (x, v, a), Newton on the contacts.

    Returns the new state, the Newton iterations, whether Newton converged
    (no coordinate moved by more than ``tol`` within ``max_iter``, all
    finite) and the last residual norm (N).
    """
    n = x.size
    beta, gamma = 0.25, 0.5
    inv_bdt2 = 1.0 / (beta * dt * dt)
    x1 = x + dt * v + 0.5 * dt * dt * a
    it = 0
    cuts = 0
    prev = np.inf
    norm = np.inf
    step = np.zeros(n)
    ok = False
    while True:
        a1 = (x1 - x - dt * v) * inv_bdt2 - (0.5 / beta - 1.0) * a
        v1 = v + dt * ((1.0 - gamma) * a + gamma * a1)
        _forces(x1, v1, th, om, anc, p, f, fd, jk, jc, True)
        kx = _mv(k_lin, x1) + om * om * _mv(k_cent, x1) + 0.5 * al * _mv(g_unit, x1)
        res = mass * a1 + _mv(c_lin, v1) + om * _mv(g_unit, v1) + kx + f + fd - fe
        norm = math.sqrt(_dot(res, res))
        if not math.isfinite(norm):
            break
        # a contact that opens or closes can make a full Newton step
        # overshoot: back off along it (halving) until the residual falls
        if norm > prev and norm > 1e-3 and cuts < 20:
            step *= 0.5
            x1 = x1 + step
            cuts += 1
            continue
        cuts = 0
        prev = norm
        jac = (
            k_lin
            + om * om * k_cent
            + 0.5 * al * g_unit
            + jk
            + (gamma / (beta * dt)) * (c_lin + om * g_unit + jc)
        )
        for i in range(n):
            jac[i, i] += mass[i] * inv_bdt2
        step = _solve(jac, res)
        x1 = x1 - step
        it += 1
        if np.max(np.abs(step)) < tol:
            ok = True
            for i in range(n):
                if not math.isfinite(x1[i]):
                    ok = False
            break
        if it >= max_iter:
            break
    a1 = (x1 - x - dt * v) * inv_bdt2 - (0.5 / beta - 1.0) * a
    v1 = v + dt * ((1.0 - gamma) * a + gamma * a1)
    return x1, v1, a1, it, ok, norm


@njit(cache=True)
def _open_count(x: np.ndarray, w: np.ndarray, p: tuple, th: float, om: float,
                anc: np.ndarray, counts: np.ndarray) -> None:  # fmt: skip
    """Add one to ``counts[j, 0]`` for every mesh j whose teeth do not touch, and
    to ``counts[j, 1]`` for every one on its back flank."""
    v0 = np.zeros(x.size)
    for j in range(w.shape[0]):
        d, _dd, _k = _mesh_state(
            j, x, v0, th, om, anc[0], anc[1], anc[2], anc[3], w, p[4], p[5], p[6], p[7],
            p[8], p[9], p[10], p[11], p[12], p[13], p[14], p[15], p[24],
        )  # fmt: skip
        if -p[3][j] < d <= 0.0:
            counts[j, 0] += 1
        elif d <= -p[3][j]:
            counts[j, 1] += 1


@njit(cache=True)
def integrate(
    x0: np.ndarray,
    mass: np.ndarray,
    k_lin: np.ndarray,
    k_cent: np.ndarray,
    c_lin: np.ndarray,
    g_unit: np.ndarray,
    grav: np.ndarray,
    torque: np.ndarray,
    cent: np.ndarray,
    p: tuple,
    spin: np.ndarray,
    theta: np.ndarray,
    omega: np.ndarray,
    accel: np.ndarray,
    anchor: np.ndarray,
    sun_force: np.ndarray,
    dt: float,
    every: int,
    tol: float,
    max_iter: int,
    max_halvings: int,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Integrate from ``x0`` (at rest) over ``theta.size - 1`` steps of ``dt``.

    A step whose Newton iteration does not converge is redone as 2, 4, …,
    2**max_halvings sub-steps (inputs interpolated linearly across it); if
    even the finest fails, the loop stops and says where (``status``).

    Parameters
    ----------
    k_cent : array (n, n)
        Centrifugal softening per Ω² (diagonal -m on translations).
    g_unit : array (n, n)
        Coriolis matrix per Ω (skew).
    spin : array (n,)
        Inertia × nominal speed ratio of each rotation (0 on translations).
    theta, omega, accel : arrays (n_steps + 1,)
        Carrier angle, speed and angular acceleration at every step.
    anchor : array (n_steps + 1, 4)
        Ring-centre offset in the carrier frame (z, y) and its rate.
    sun_force : array (n_steps + 1, 4)
        External loads: the force on the sun (the spline), N, z and y; the
        main-shaft moment on the carrier's tilt (the last two coordinates),
        N·m, as the generalised force i M.
    every : int
        Record every ``every``-th step (point sampling at the output rate).
    max_halvings : int
        How many times a failing step may be halved.

    Returns
    -------
    xs : array (n_out, n)
        Displacements at the recorded steps.
    ledger : array (n_out, 4)
        Stored energy E, and since the start the external work, the
        excitation work (the explicit time dependence of the mesh potentials)
        and the damping dissipation, J.
    fm : array (n_out, n_mesh)
        Spring part of each mesh force, N.
    counts : array (n_mesh, 2)
        Steps each mesh spent with its teeth apart, and on its back flank.
    status : array (6,)
        Most Newton iterations any (sub-)step took; steps that needed
        sub-steps; the finest sub-division used; the failing step (−1: none);
        its cause (1 Newton did not converge, 2 non-finite state); the
        residual norm there, N.
    """
    n = x0.size
    n_steps = theta.size - 1
    n_out = n_steps // every + 1
    xs = np.zeros((n_out, n))
    ledger = np.zeros((n_out, 4))
    n_mesh = p[0].shape[0]
    fm = np.zeros((n_out, n_mesh))
    counts = np.zeros((n_mesh, 2))
    status = np.zeros(6)
    status[3] = -1.0
    x = x0.copy()
    v = np.zeros(n)
    f = np.empty(n)
    fd = np.empty(n)
    jk = np.empty((n, n))
    jc = np.empty((n, n))
    fe = np.empty(n)
    # state at step 0
    em, eo, fmesh = _forces(x, v, theta[0], omega[0], anchor[0], p, f, fd, jk, jc, False)
    sun_iz = p[21]
    _external(
        theta[0], omega[0], accel[0], sun_force[0], grav, torque, cent, spin, sun_iz, fe,
    )  # fmt: skip
    kx = _mv(k_lin, x) + omega[0] ** 2 * _mv(k_cent, x) + 0.5 * accel[0] * _mv(g_unit, x)
    rhs = fe - kx - f - fd - _mv(c_lin, v) - omega[0] * _mv(g_unit, v)
    a = rhs / mass
    e_lin = 0.5 * _dot(x, _mv(k_lin, x)) + 0.5 * omega[0] ** 2 * _dot(x, _mv(k_cent, x))
    energy = 0.5 * _dot(v, mass * v) + e_lin + em + eo
    w_ext = 0.0
    w_exc = 0.0
    w_damp = 0.0
    f_damp_old = fd + _mv(c_lin, v)
    f_ext_old = fe.copy()
    fmesh_old = fmesh.copy()
    e_mesh_old = em
    xs[0] = x
    ledger[0, 0] = energy
    fm[0] = fmesh
    worst = 0
    wmat = p[0]
    anc = np.empty(4)
    load = np.empty(4)
    for s in range(1, n_steps + 1):
        # try the step whole, then in 2, 4, ... sub-steps from the same state
        level = 0
        while True:
            m = 1 << level
            h = dt / m
            xt, vt, at = x, v, a
            wt_ext, wt_exc, wt_damp = w_ext, w_exc, w_damp
            fdo, feo, fmo, emo = f_damp_old, f_ext_old, fmesh_old, e_mesh_old
            good = True
            for j in range(1, m + 1):
                r = j / m  # linear interpolation across the whole step
                th = theta[s - 1] + r * (theta[s] - theta[s - 1])
                om = omega[s - 1] + r * (omega[s] - omega[s - 1])
                al = accel[s - 1] + r * (accel[s] - accel[s - 1])
                for q in range(4):
                    anc[q] = anchor[s - 1, q] + r * (anchor[s, q] - anchor[s - 1, q])
                for q in range(4):
                    load[q] = sun_force[s - 1, q] + r * (sun_force[s, q] - sun_force[s - 1, q])
                _external(th, om, al, load, grav, torque, cent, spin, sun_iz, fe)
                x1, v1, a1, it, ok, norm = _newmark(
                    xt, vt, at, th, om, al, anc, fe, mass, k_lin, k_cent, c_lin, g_unit, p,
                    h, tol, max_iter, f, fd, jk, jc,
                )  # fmt: skip
                worst = max(worst, it)
                if not ok:
                    good = False
                    break
                em, eo, fmesh = _forces(x1, v1, th, om, anc, p, f, fd, jk, jc, False)
                dxs = x1 - xt
                f_damp = fd + _mv(c_lin, v1)
                # the work ledger, in the integrator's own discrete form
                wt_ext += 0.5 * _dot(dxs, fe + feo)
                wt_damp += 0.5 * _dot(dxs, f_damp + fdo)
                # what the mesh potentials changed beyond the work of their forces
                dmech = 0.0
                for jj in range(n_mesh):
                    wd = 0.0
                    for i in range(n):
                        wd += wmat[jj, i] * dxs[i]
                    dmech += wd * 0.5 * (fmesh[jj] + fmo[jj])
                wt_exc += em - emo - dmech
                xt, vt, at = x1, v1, a1
                fdo, feo, fmo, emo = f_damp, fe.copy(), fmesh.copy(), em
            if good:
                break
            if level >= max_halvings:
                status[0] = worst
                status[3] = s
                status[4] = 1.0 if math.isfinite(norm) else 2.0
                status[5] = norm
                return xs[: (s - 1) // every + 1], ledger, fm, counts, status
            level += 1
        if level > 0:
            status[1] += 1
            status[2] = max(status[2], level)
        x, v, a = xt, vt, at
        w_ext, w_exc, w_damp = wt_ext, wt_exc, wt_damp
        f_damp_old, f_ext_old, fmesh_old, e_mesh_old = fdo, feo, fmo, emo
        _open_count(x, wmat, p, theta[s], omega[s], anchor[s], counts)
        if s % every == 0:
            k = s // every
            xs[k] = x
            fm[k] = fmesh_old
            om = omega[s]
            e_lin = 0.5 * _dot(x, _mv(k_lin, x)) + 0.5 * om * om * _dot(x, _mv(k_cent, x))
            ledger[k, 0] = 0.5 * _dot(v, mass * v) + e_lin + em + eo
            ledger[k, 1] = w_ext
            ledger[k, 2] = w_exc
            ledger[k, 3] = w_damp
    status[0] = worst
    return xs, ledger, fm, counts, status
