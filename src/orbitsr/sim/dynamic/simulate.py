"""A case through the dynamic model: the run, its outputs and its truth.

The case's tables map onto the dynamic model as follows: ``[stage]``
stiffnesses are the mesh, bearing and sun-support springs and the float stop;
``[sources.*]`` are the error sources (each switches one mechanism);
``[structure]`` gives only its fidelity (``rigid``: the shaft's tilt does
not reach the planets) and the rows' split per moment: the main-shaft
moments load the carrier's tilt coordinate, a part of the model; ``[dynamic]``
is what only this model needs (:class:`~orbitsr.sim.dynamic.params.DynamicSpec`).
"""

from __future__ import annotations

import logging
import math
from collections.abc import Collection
from dataclasses import asdict, dataclass
from typing import Any, TypeVar

import numpy as np

from orbitsr.exceptions import CaseError
from orbitsr.kinematics import Kinematics
from orbitsr.run import Run
from orbitsr.sim.dynamic.assemble import (
    CARRIER,
    MECHANISMS,
    RING,
    SUN,
    Stage,
    assemble,
    dof,
    natural_frequencies,
)
from orbitsr.sim.dynamic.coupling import Coupling, reaction
from orbitsr.sim.dynamic.excite import (
    FINE,
    Grid,
    carrier_angle,
    spline_force,
)
from orbitsr.sim.dynamic.integrate import Record, run
from orbitsr.sim.dynamic.params import DynamicSpec
from orbitsr.sim.model import Case, Simulation, _dropouts
from orbitsr.sim.sources import (
    CarrierRunout,
    ErrorSource,
    Gravity,
    MainShaftBending,
    MeshVariation,
    PlanetPositionError,
    PlanetRunout,
    RowLoadAsymmetry,
    SunRunout,
)

__all__ = ["Response", "respond", "simulate"]

logger = logging.getLogger(__name__)

RPM = 2.0 * math.pi / 60.0
UM = 1e-6
TRUTH_SCHEMA = "orbitsr.truth/1"
S = TypeVar("S", bound=ErrorSource)


@dataclass
class Response:
    """The dynamic model's noise-free response at the output instants."""

    t: np.ndarray
    theta: np.ndarray  # carrier angle
    omega: np.ndarray
    probe: np.ndarray  # sun relative to the carrier, as the probes see it, complex m
    bearing: np.ndarray  # (N, planets) tangential bearing load, N
    row_excess: np.ndarray  # (N, planets) upwind minus downwind share
    torque: np.ndarray
    moment: np.ndarray  # main-shaft moment, carrier (= shaft) frame, complex N·m
    record: Record
    stage: Stage
    grid: Grid


def _source(case: Case, name: str, off: Collection[str], cls: type[S]) -> S | None:
    """The case's source ``name`` if it is on and not switched off, else None."""
    src = case.sources.get(name)
    if src is None or not src.enabled or name in off or not isinstance(src, cls):
        return None
    return src


def _per_planet(value: Any, n: int, what: str) -> np.ndarray:
    arr = np.atleast_1d(np.asarray(value, dtype=float))
    if arr.size == 1:
        return np.full(n, float(arr[0]))
    if arr.size != n:
        raise CaseError(f"{what} has {arr.size} values: expected one, or one per planet ({n})")
    return arr


def _coupling(spec: DynamicSpec, prefix: str, lever: float, seed: int) -> Coupling:
    return Coupling(
        teeth=int(getattr(spec, f"{prefix}_teeth")),
        pitch_radius_m=getattr(spec, f"{prefix}_pitch_radius_m"),
        friction=getattr(spec, f"{prefix}_friction"),
        friction_spread=getattr(spec, f"{prefix}_friction_spread"),
        load_spread=getattr(spec, f"{prefix}_load_spread"),
        load_modulation_per_mrad=getattr(spec, f"{prefix}_load_modulation_per_mrad"),
        lever_m=lever,
        slip_velocity_m_s=spec.coupling_slip_velocity_mm_s * 1e-3,
        seed=seed,
    )


def coupling_misalignment(spec: DynamicSpec, load_kN: float) -> complex:
    """The gear coupling's misalignment at non-torque load ``load_kN``, mrad (z + i y)."""
    g0, g1 = spec.coupling_misalignment_mrad, spec.coupling_misalignment_mrad_per_kN
    assert g0 is not None and g1 is not None  # set by DynamicSpec.__post_init__
    return complex(g0[0] + g1[0] * load_kN, g0[1] + g1[1] * load_kN)


def respond(
    case: Case,
    seconds: float,
    *,
    off: Collection[str] = (),
    spec: DynamicSpec | None = None,
) -> Response:
    """Integrate ``case`` for ``seconds`` with the mechanisms in ``off`` switched off.

    Parameters
    ----------
    case : Case
    seconds : float
    off : collection of str
        Names from :data:`~orbitsr.sim.dynamic.assemble.MECHANISMS`.
    spec : DynamicSpec, optional
        Default: the case's ``[dynamic]`` table.
    """
    unknown = set(off) - set(MECHANISMS)
    if unknown:
        raise CaseError(
            f"unknown mechanism(s) {sorted(unknown)} to switch off; known: {', '.join(MECHANISMS)}"
        )
    if spec is None:
        spec = getattr(case, "dynamic", None) or DynamicSpec()
    gb = case.gearbox.gearbox()
    fs = case.sensors.sample_rate_hz
    n = round(seconds * fs)
    if n < 2:
        raise CaseError(f"case '{case.name}': {seconds} s at {fs} Hz is under two samples")
    op = case.operating
    w0 = op.rpm * RPM
    psi = gb.planet_angles_rad
    npl = gb.n_planets
    alpha = gb.pressure_angle_rad
    mesh_hz = gb.ring_teeth * w0 / (2 * np.pi)
    grid = Grid.of(fs, mesh_hz, spec.steps_per_mesh, spec.warmup_s, n)
    ts = grid.step_times()
    theta, omega, accel = carrier_angle(ts, w0, op.speed_variation, op.speed_period_s)
    torque = op.torque_kNm * 1e3
    ratio = 1.0 + gb.ring_teeth / gb.sun_teeth
    load = op.non_torque_load_kN

    # -- main-shaft moments and the structure, on a fine slow grid --------------
    st = case.structure
    fine_fs = FINE * fs
    t0 = ts[0]
    tf = np.arange(t0, ts[-1] + 2.0 / fine_fs, 1.0 / fine_fs)
    thf, omf, _ = carrier_angle(tf, w0, op.speed_variation, op.speed_period_s)
    moment = np.zeros(tf.size, complex)
    bend = _source(case, "main_shaft_bending", off, MainShaftBending)
    if bend is not None:
        fixed = 1j * (bend.rotor_moment_Nm - 1e3 * load * bend.lever_arm_m)
        moment += fixed * np.exp(-1j * thf)
    if _source(case, "gear_coupling_misalignment", off, ErrorSource) is not None:
        cpl = _coupling(spec, "coupling", spec.coupling_lever_m, spec.coupling_seed)
        moment += reaction(cpl, thf, omf, torque, coupling_misalignment(spec, load))
    # the moment loads the main shaft's tilt (a generalised force i M, see
    # assemble); a rigid structure does not pass the tilt to the planets
    flexible = st.fidelity == "flexible"
    ring_offset = np.zeros(ts.size, complex)
    runout = _source(case, "carrier_runout", off, CarrierRunout)
    if runout is not None:
        d0 = runout.eccentricity_um * UM * np.exp(1j * math.radians(runout.angle_deg))
        ring_offset = ring_offset + d0 * np.exp(-1j * theta)
    rate = np.gradient(ring_offset, grid.dt)
    anchor = np.stack([ring_offset.real, ring_offset.imag, rate.real, rate.imag], axis=1)

    sun_force = np.zeros((ts.size, 4))
    shaft = 1j * moment
    sun_force[:, 2] = np.interp(ts, tf, shaft.real)
    sun_force[:, 3] = np.interp(ts, tf, shaft.imag)
    if _source(case, "sun_spline_coupling", off, ErrorSource) is not None:
        spl = _coupling(spec, "spline", spec.spline_length_m, spec.coupling_seed + 1)
        gs = spec.spline_misalignment_mrad
        assert gs is not None
        fsun = spline_force(
            spl, ratio * thf, ratio * omf, thf, torque / ratio, complex(gs[0], gs[1]),
            spec.spline_length_m,
        )  # fmt: skip
        sun_force[:, 0] = np.interp(ts, tf, fsun.real)
        sun_force[:, 1] = np.interp(ts, tf, fsun.imag)

    # -- the stage -----------------------------------------------------------------
    mv = _source(case, "mesh_variation", off, MeshVariation)
    te_amp = np.zeros(npl)
    te_phase = np.zeros(npl)
    variation = 0.0
    if mv is not None:
        te_amp = (
            _per_planet(mv.transmission_error_um, npl, "mesh_variation.transmission_error_um") * UM
        )
        te_phase = np.radians(_per_planet(mv.phase_deg, npl, "mesh_variation.phase_deg"))
        variation = float(mv.stiffness_variation)
    pr = _source(case, "planet_runout", off, PlanetRunout)
    e0 = np.zeros(npl, complex)
    if pr is not None:
        eps = _per_planet(pr.eccentricity_um, npl, "planet_runout.eccentricity_um") * UM
        beta = np.radians(_per_planet(pr.angle_deg, npl, "planet_runout.angle_deg"))
        e0 = eps * np.exp(1j * (beta + psi))
    pe = _source(case, "planet_position_error", off, PlanetPositionError)
    pin = np.zeros(npl)
    if pe is not None:
        pin = _per_planet(pe.tangential_um, npl, "planet_position_error.tangential_um") * UM
    grav = _source(case, "gravity", off, Gravity)
    weights = (spec.sun_mass_kg, spec.planet_mass_kg)
    if grav is not None:
        weights = (grav.sun_mass_kg, grav.planet_mass_kg)
    stiff = case.stage.stiffness()
    stage = assemble(
        teeth=(gb.ring_teeth, gb.planet_teeth, gb.sun_teeth),
        psi=psi,
        alpha=alpha,
        module_n=case.gearbox.normal_module_mm * 1e-3,
        helix_deg=case.gearbox.helix_deg,
        stiff={
            "sun_mesh": stiff.sun_mesh,
            "ring_mesh": stiff.ring_mesh,
            "bearing": stiff.bearing,
            "support": stiff.support,
            "float_clearance": stiff.float_clearance,
            "stop": stiff.stop,
        },
        spec=spec,
        torque_Nm=torque,
        weights=weights,
        te=(te_amp, te_phase),
        stiffness_variation=variation,
        planet_runout=e0,
        pinhole=pin,
        gravity_on=grav is not None,
        tilt_lever_m=spec.carrier_tilt_lever_m if flexible else 0.0,
    )
    rec = run(
        stage,
        theta,
        omega,
        accel,
        anchor,
        sun_force,
        grid.dt,
        grid.every,
        spec.newton_tol_m,
        max_iter=spec.newton_max_iter,
        max_halvings=spec.max_step_halvings,
        t0=float(ts[0]),
    )

    # -- outputs at the output instants from t = 0 -------------------------------------
    keep = slice(grid.n_warm, grid.n_warm + n)
    x = rec.x[keep]
    idx = np.arange(grid.n_warm, grid.n_warm + n) * grid.every
    t, th, om = ts[idx], theta[idx], omega[idx]
    sun = x[:, dof(SUN, 0)] + 1j * x[:, dof(SUN, 1)]
    tilt_state = x[:, stage.tilt] + 1j * x[:, stage.tilt + 1]
    # the probes sit on the carrier at the gear plane: its shift there is u_C + L φ
    carrier = x[:, dof(CARRIER, 0)] + 1j * x[:, dof(CARRIER, 1)] + stage.tilt_lever * tilt_state
    probe = sun - carrier
    sr = _source(case, "sun_runout", off, SunRunout)
    if sr is not None:
        e_s = sr.eccentricity_um * UM * np.exp(1j * math.radians(sr.angle_deg))
        probe = probe + e_s * np.exp(1j * (gb.ring_teeth / gb.sun_teeth) * th)
    bearing = bearing_loads(stage, x)
    # the moment the shaft's tilt carries (the applied moment, less what the
    # planets' bearings take back): the rows split by it
    tilt_t = -1j * stage.tilt_stiffness * tilt_state
    excess = st.row_tilt_per_kNm * np.real(
        np.conj(np.exp(1j * psi))[None, :] * tilt_t[:, None] / 1e3
    )
    rows = _source(case, "row_load_asymmetry", off, RowLoadAsymmetry)
    if rows is not None:
        excess = excess + rows.upwind_excess
    drive = torque - stage.drive_torsion * x[:, dof(CARRIER, 2)]
    mom = np.interp(t, tf, moment.real) + 1j * np.interp(t, tf, moment.imag)
    _ = RING
    return Response(
        t=t, theta=th, omega=om, probe=probe, bearing=bearing, row_excess=excess,
        torque=drive, moment=mom, record=rec, stage=stage, grid=grid,
    )  # fmt: skip


def bearing_loads(stage: Stage, x: np.ndarray) -> np.ndarray:
    """Tangential load each pin puts on its planet, (N, planets), N."""
    d = np.einsum("pkn,tn->tpk", stage.bear, x) - stage.pin[None, :, :]
    r = np.hypot(d[..., 0], d[..., 1])
    over = np.clip(r - stage.clear_b[None, :], 0.0, None)
    scale = np.where(r > 0, stage.kb[None, :] * over / np.where(r > 0, r, 1.0), 0.0)
    force = -(d[..., 0] + 1j * d[..., 1]) * scale  # on the planet
    tangent = 1j * np.exp(1j * stage.psi)
    return np.real(np.conj(tangent)[None, :] * force)


def contact_loss(resp: Response) -> dict[str, Any]:
    """Share of the integration steps each mesh spent with its teeth apart.

    Counted at every step from the start of the warm-up (``open``: in the
    backlash; ``back_flank``: driven on the back flank), and the time that
    makes, s.
    """
    rec = resp.record
    npl = resp.stage.n_planets
    names = [f"sun_mesh_{i}" for i in range(npl)] + [f"ring_mesh_{i}" for i in range(npl)]
    steps = max(rec.n_steps, 1)
    out: dict[str, Any] = {
        name: {
            "open_fraction": float(rec.contact_open_steps[j, 0] / steps),
            "back_flank_fraction": float(rec.contact_open_steps[j, 1] / steps),
        }
        for j, name in enumerate(names)
    }
    lost = rec.contact_open_steps.sum(axis=1)
    out["worst_mesh_time_s"] = float(lost.max() * resp.grid.dt) if lost.size else 0.0
    out["steps"] = int(rec.n_steps)
    return out


def _gauges(resp: Response, case: Case, rng: np.random.Generator) -> np.ndarray:
    sens = case.sensors
    rows = sens.rows
    lever = np.ones(1) if rows == 1 else 1.0 - 2.0 * np.arange(rows) / (rows - 1)
    share = (1.0 + resp.row_excess[:, :, None] * lever[None, None, :]) / rows
    per_row = resp.bearing[:, :, None] * share
    gauges = np.repeat(per_row[..., None] / sens.gauges_per_bearing, sens.gauges_per_bearing, -1)
    if sens.gauge_noise_N:
        gauges = gauges + sens.gauge_noise_N * rng.standard_normal(gauges.shape)
    return gauges


def simulate(
    case: Case,
    *,
    seconds: float | None = None,
    seed: int | None = None,
    probe_noise_um: float | None = None,
    truth: bool = True,
) -> Simulation:
    """Simulate ``case`` with the dynamic model: the run and its truth.

    Parameters
    ----------
    case : Case
        Any case; its ``[dynamic]`` table (defaults if absent) holds what only
        this model needs.
    seconds, seed, probe_noise_um : optional
        Override the case's duration, random seed and probe noise (σ, µm).
    truth : bool
        Find each mechanism's contribution by switching it off on a stretch of
        ``[dynamic] truth_revolutions`` carrier revolutions (the expensive part);
        False gives only the operating point and load share.

    Returns
    -------
    Simulation
        The run (same contract as the quasi-static model's) and its truth.
    """
    from orbitsr.sim.dynamic.truth import truth_of

    seconds = case.seconds if seconds is None else seconds
    seed = case.seed if seed is None else seed
    noise = case.sensors.probe_noise_um if probe_noise_um is None else probe_noise_um
    rng = np.random.default_rng(seed)
    resp = respond(case, seconds)
    n = resp.t.size
    u = resp.probe
    if noise:
        u = u + noise * UM * (rng.standard_normal(n) + 1j * rng.standard_normal(n))
    y, z = u.imag.copy(), u.real.copy()
    sens = case.sensors
    y[_dropouts(rng, n, sens.dropout_fraction, sens.dropout_burst)] = np.nan
    z[_dropouts(rng, n, sens.dropout_fraction, sens.dropout_burst)] = np.nan
    speed: np.ndarray | float = resp.omega if case.operating.speed_variation else resp.omega[0]
    data: dict[str, Any] = {"/sun/y": y, "/sun/z": z, "/speed/main_shaft": speed}
    if sens.loads:
        data["/loads/torque"] = resp.torque
        data["/loads/bending_y"] = resp.moment.imag
        data["/loads/bending_z"] = resp.moment.real
    if sens.bearings:
        data["/planet_bearing/tangential"] = _gauges(resp, case, rng)
    gb = case.gearbox.gearbox()
    run_ = Run(
        gearbox=gb,
        sample_rate_hz=sens.sample_rate_hz,
        data=data,
        source="simulated" if case.source == "synthetic" else case.source,
        test_case=case.test_case,
        non_torque_load_kN=case.operating.non_torque_load_kN,
        description=f"orbitsr synth {case.name} --fidelity dynamic: {case.description}".strip(),
        name=case.name,
    )
    kin = Kinematics(gb, case.operating.rpm * RPM, sens.sample_rate_hz, n)
    info = truth_of(case, resp, kin, switch=truth)
    f_top = float(natural_frequencies(resp.stage)[-1])
    info.update(
        {
            "schema": TRUTH_SCHEMA,
            "model": "dynamic",
            "case": case.name,
            "seed": seed,
            "seconds": seconds,
            "sample_rate_hz": sens.sample_rate_hz,
            "fidelity": case.structure.fidelity,
            "probe_noise_m": noise * UM,
            "kinematics": kin.summary(),
            "operating": asdict(case.operating),
            "stage": {k: (None if v == math.inf else v) for k, v in asdict(case.stage).items()},
            "structure": asdict(case.structure),
            "dynamic": (getattr(case, "dynamic", None) or DynamicSpec()).parameters(),
            "sources": {name: src.parameters() for name, src in case.sources.items()},
            "integration": {
                "step_s": resp.grid.dt,
                "steps_per_output_sample": resp.grid.every,
                "steps_per_mesh_period": 1.0 / (resp.grid.dt * kin.frequency_hz("mesh")),
                "newton_iterations_worst": resp.record.newton_worst,
                "steps_subdivided": resp.record.steps_subdivided,
                "finest_subdivision": resp.record.finest_subdivision,
                "highest_mode_hz": f_top,
                "steps_per_period_of_highest_mode": 1.0 / (resp.grid.dt * f_top),
                "contact_loss": contact_loss(resp),
                "output": "point sampling of the integrated state (no anti-alias filter, "
                "like the GRC DAQ)",
                **resp.stage.info,
            },
        }
    )
    return Simulation(run=run_, truth=info)
