"""A simulation case and the function that turns it into a run and its truth."""

from __future__ import annotations

import logging
import math
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

from orbitsr.kinematics import Kinematics
from orbitsr.run import Gearbox, Run
from orbitsr.sim.sources import Component, Context, ErrorSource, Excitation, PlanetPositionError
from orbitsr.sim.stage import StageGeometry, StageStiffness, solve_stage
from orbitsr.sim.structure import Structure, total_moment

__all__ = ["Case", "GearboxSpec", "Operating", "Sensors", "Simulation", "StageSpec", "simulate"]

logger = logging.getLogger(__name__)

RPM = 2.0 * math.pi / 60.0
TRUTH_SCHEMA = "orbitsr.truth/1"


@dataclass
class GearboxSpec:
    """Tooth counts and gear geometry (GRC planetary stage by default)."""

    ring_teeth: int = 99
    planet_teeth: int = 39
    sun_teeth: int = 21
    n_planets: int = 3
    pressure_angle_deg: float = 20.0
    planet_angles_deg: list[float] | None = None
    planet_names: list[str] | None = None
    normal_module_mm: float = 10.0
    helix_deg: float = 7.5

    def gearbox(self) -> Gearbox:
        return Gearbox(
            self.ring_teeth,
            self.planet_teeth,
            self.sun_teeth,
            self.n_planets,
            self.pressure_angle_deg,
            None if self.planet_angles_deg is None else tuple(self.planet_angles_deg),
            None if self.planet_names is None else tuple(self.planet_names),
        )


@dataclass
class Operating:
    """Operating point: speed (optionally varying), torque, non-torque load."""

    rpm: float = 22.1
    torque_kNm: float = 325.0
    non_torque_load_kN: float = 0.0
    speed_variation: float = 0.0  # peak fraction of a sinusoidal speed change
    speed_period_s: float = 40.0


@dataclass
class Sensors:
    """What is measured, how often and how well."""

    sample_rate_hz: float = 100.0
    probe_noise_um: float = 0.0
    gauge_noise_N: float = 0.0
    bearings: bool = True
    rows: int = 2
    gauges_per_bearing: int = 6
    loads: bool = True
    dropout_fraction: float = 0.0
    dropout_burst: int = 5


@dataclass
class StageSpec:
    """Stiffness of the stage and the float of the sun."""

    sun_mesh_N_per_m: float = 3.0e9
    ring_mesh_N_per_m: float = 3.5e9
    bearing_N_per_m: float = 2.5e9
    support_N_per_m: float = 1.0e6
    float_clearance_um: float = math.inf
    stop_N_per_m: float = 2.0e10
    ring_radial_coupling: float = 0.0

    def stiffness(self) -> StageStiffness:
        return StageStiffness(
            sun_mesh=self.sun_mesh_N_per_m,
            ring_mesh=self.ring_mesh_N_per_m,
            bearing=self.bearing_N_per_m,
            support=self.support_N_per_m,
            float_clearance=self.float_clearance_um * 1e-6,
            stop=self.stop_N_per_m,
        )


@dataclass
class Case:
    """Everything that defines one simulated run (see ``sim/cases.toml``)."""

    name: str
    description: str = ""
    source: str = "synthetic"
    test_case: str | None = None
    seconds: float = 600.0
    seed: int = 0
    gearbox: GearboxSpec = field(default_factory=GearboxSpec)
    operating: Operating = field(default_factory=Operating)
    sensors: Sensors = field(default_factory=Sensors)
    stage: StageSpec = field(default_factory=StageSpec)
    structure: Structure = field(default_factory=Structure)
    sources: dict[str, ErrorSource] = field(default_factory=dict)


@dataclass
class Simulation:
    """A simulated run and its ground truth."""

    run: Run
    truth: dict[str, Any]


def _speed(op: Operating, fs: float, n: int) -> np.ndarray | float:
    w0 = op.rpm * RPM
    if op.speed_variation == 0.0:
        return w0
    t = np.arange(n) / fs
    return w0 * (1.0 + op.speed_variation * np.sin(2 * np.pi * t / op.speed_period_s))


def _dropouts(rng: np.random.Generator, n: int, fraction: float, burst: int) -> np.ndarray:
    mask = np.zeros(n, bool)
    if fraction <= 0:
        return mask
    starts = rng.choice(n, size=max(1, int(fraction * n / max(burst, 1))), replace=False)
    for s in starts:
        mask[s : s + burst] = True
    return mask


def _component_json(c: Component, kin: Kinematics) -> dict[str, Any]:
    return {
        "source": c.source,
        "component": c.component,
        "kinematic_source": c.kinematic,
        "harmonic": c.harmonic,
        "frequency_hz": kin.frequency_hz(c.kinematic, c.harmonic),
        "forward_amplitude_m": abs(c.forward),
        "forward_phase_rad": float(np.angle(c.forward)),
        "backward_amplitude_m": abs(c.backward),
        "backward_phase_rad": float(np.angle(c.backward)),
    }


def _static_state(
    ctx: Context, sources: list[ErrorSource], total: float
) -> tuple[complex, np.ndarray]:
    """Static sun offset and path forces from the constant errors (pinholes)."""
    errors = np.zeros(ctx.n_planets)
    for src in sources:
        if isinstance(src, PlanetPositionError):
            errors += src.path_errors(ctx)
    k = np.full((1, ctx.n_planets), ctx.path_stiffness)
    stiff = StageStiffness(support=ctx.support_stiffness)
    u, force = solve_stage(
        ctx.geometry, k, errors[None, :], np.zeros(1, complex), np.array([total]), stiff
    )
    return complex(u[0]), force[0]


def simulate(
    case: Case,
    *,
    seconds: float | None = None,
    seed: int | None = None,
    probe_noise_um: float | None = None,
) -> Simulation:
    """Simulate ``case``: the sun orbit, loads and bearing gauges, and their truth.

    Parameters
    ----------
    case : Case
    seconds, seed, probe_noise_um : optional
        Override the case's duration, random seed and probe noise (σ, µm).

    Returns
    -------
    Simulation
        ``run`` (an in-memory :class:`~orbitsr.run.Run`) and ``truth``: every
        source's parameters and the analytic sun motion each should produce.
    """
    seconds = case.seconds if seconds is None else seconds
    seed = case.seed if seed is None else seed
    noise = case.sensors.probe_noise_um if probe_noise_um is None else probe_noise_um
    rng = np.random.default_rng(seed)
    gb = case.gearbox.gearbox()
    fs = case.sensors.sample_rate_hz
    n = round(seconds * fs)
    speed = _speed(case.operating, fs, n)
    kin = Kinematics(gb, speed, fs, n)
    geometry = StageGeometry.of(gb, case.gearbox.normal_module_mm * 1e-3, case.gearbox.helix_deg)
    stiff = case.stage.stiffness()
    kp = stiff.path(geometry.alpha)
    torque = case.operating.torque_kNm * 1e3
    ctx = Context(
        gearbox=gb,
        geometry=geometry,
        kin=kin,
        path_stiffness=kp,
        support_stiffness=stiff.support,
        ring_radial_coupling=case.stage.ring_radial_coupling,
        non_torque_load_kN=case.operating.non_torque_load_kN,
        carrier_torque_Nm=torque,
        sun_mesh_stiffness=stiff.sun_mesh,
    )
    active = [s for s in case.sources.values() if s.enabled]
    exc = Excitation.zeros(n, gb.n_planets)
    for src in active:
        src.apply(ctx, exc)

    # the sun mesh stiffness varies with the mesh; the path is that mesh in series
    k_sun = stiff.sun_mesh * exc.mesh_stiffness_factor
    c = 2.0 * math.cos(geometry.alpha)
    k_path = 1.0 / (1.0 / k_sun + 1.0 / stiff.ring_mesh + c * c / stiff.bearing)
    total = torque / gb.ratio / geometry.sun_base_radius
    u_gear, force = solve_stage(
        geometry, k_path, exc.path_error, exc.sun_force, np.full(n, total), stiff
    )
    u = u_gear + case.structure.sun_displacement(exc.moments, kin) + exc.probe
    if noise:
        u = u + noise * 1e-6 * (rng.standard_normal(n) + 1j * rng.standard_normal(n))
    y, z = u.imag.copy(), u.real.copy()
    sens = case.sensors
    y[_dropouts(rng, n, sens.dropout_fraction, sens.dropout_burst)] = np.nan
    z[_dropouts(rng, n, sens.dropout_fraction, sens.dropout_burst)] = np.nan

    data: dict[str, Any] = {"/sun/y": y, "/sun/z": z, "/speed/main_shaft": speed}
    moment = total_moment(exc.moments, kin)
    if sens.loads:
        data["/loads/torque"] = np.full(n, torque)
        data["/loads/bending_y"] = moment.imag
        data["/loads/bending_z"] = moment.real
    if sens.bearings:
        data["/planet_bearing/tangential"] = _bearing_gauges(ctx, case, force, exc, moment, rng)
    run = Run(
        gearbox=gb,
        sample_rate_hz=fs,
        data=data,
        source=case.source,
        test_case=case.test_case,
        non_torque_load_kN=case.operating.non_torque_load_kN,
        description=f"orbitsr synth {case.name}: {case.description}".strip(),
        name=case.name,
    )
    truth = _truth(case, ctx, active, exc, kin, seconds, seed, noise, total)
    return Simulation(run=run, truth=truth)


def _bearing_gauges(
    ctx: Context,
    case: Case,
    force: np.ndarray,
    exc: Excitation,
    moment: np.ndarray,
    rng: np.random.Generator,
) -> np.ndarray:
    """Tangential gauge loads (N, planets, rows, gauges), N."""
    sens = case.sensors
    alpha = ctx.geometry.alpha
    # the bearing carries the tangential parts of both mesh forces
    planet = 2.0 * math.cos(alpha) * force + exc.bearing_tangential
    tilt = case.structure.row_tilt_per_kNm * np.real(
        np.conj(ctx.geometry.radial)[None, :] * moment[:, None] / 1e3
    )
    excess = exc.row_excess + tilt
    rows = sens.rows
    # upwind row first: share ∝ 1 + excess · (1 − 2j/(rows − 1)), mean 1
    lever = np.ones(1) if rows == 1 else 1.0 - 2.0 * np.arange(rows) / (rows - 1)
    share = (1.0 + excess[:, :, None] * lever[None, None, :]) / rows
    per_row = planet[:, :, None] * share
    gauges = np.repeat(per_row[..., None] / sens.gauges_per_bearing, sens.gauges_per_bearing, -1)
    if sens.gauge_noise_N:
        gauges = gauges + sens.gauge_noise_N * rng.standard_normal(gauges.shape)
    return gauges


def _truth(
    case: Case,
    ctx: Context,
    active: list[ErrorSource],
    exc: Excitation,
    kin: Kinematics,
    seconds: float,
    seed: int,
    noise: float,
    total: float,
) -> dict[str, Any]:
    offset, mean_force = _static_state(ctx, active, total)
    ctx.static_force = mean_force
    components = [c for src in active for c in src.components(ctx)]
    components += case.structure.components(exc.moments, kin)
    names = ctx.gearbox.planet_names or ()
    return {
        "schema": TRUTH_SCHEMA,
        "case": case.name,
        "seed": seed,
        "seconds": seconds,
        "sample_rate_hz": case.sensors.sample_rate_hz,
        "fidelity": case.structure.fidelity,
        "probe_noise_m": noise * 1e-6,
        "path_stiffness_N_per_m": ctx.path_stiffness,
        "kinematics": kin.summary(),
        "operating": asdict(case.operating),
        "stage": {k: (None if v == math.inf else v) for k, v in asdict(case.stage).items()},
        "structure": asdict(case.structure),
        "sources": {name: src.parameters() for name, src in case.sources.items()},
        "components": [
            _component_json(c, kin) for c in components if abs(c.forward) + abs(c.backward) > 1e-15
        ],
        "static_offset_m": {"z": offset.real, "y": offset.imag},
        "kgamma_planet_mean": {
            str(p): float(f / mean_force.mean()) for p, f in zip(names, mean_force, strict=True)
        },
    }
