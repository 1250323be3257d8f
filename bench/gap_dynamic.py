"""The rig against its model: orbitsr's dynamic model measured, its quasi-static one simulated.

Used by ``bench/gap.py --generator dynamic``. The measured side of every case is
the dynamic lumped-parameter model of ``grc-rated`` (2 µm probe noise) at nine
operating points (three torques with their speeds × −200/0/+200 kN), simulated
once per seed; the simulated side is the quasi-static model of the same points.
The two model forms differ (docs/simulator.md), so every case carries
model-form error. Cases:

- ``withheld-<effect>``: the quasi-static case with one catalogued effect off;
- ``control``: nothing withheld;
- ``offset_only``: the quasi-static runs started 40 ms late (a start-time offset);
- ``spurious_only``: the quasi-static runs plus under-damped 4p and 6p lines;
- ``ooc-*``: the measured runs plus an effect outside the catalogue (electrical
  pickup at a fixed 40 Hz; a probe target's three lobes on the sun, order
  3·(1 + R/S); a bearing defect line at order 7.3 growing with the non-torque
  load; a housing mode at 27.3 Hz excited in proportion to torque^1.5).
"""

from __future__ import annotations

import argparse
from collections.abc import Iterator
from typing import Any

import numpy as np

from orbitsr.kinematics import Kinematics

EFFECTS = (
    "carrier_runout",
    "gravity",
    "main_shaft_bending",
    "structural_flexibility",
    "gear_coupling_misalignment",
    "planet_runout",
    "mesh_variation",
    "planet_position_error",
    "row_load_asymmetry",
)
POINTS = tuple(
    (rpm, torque, load)
    for rpm, torque in ((14.7, 200.0), (18.4, 260.0), (22.1, 325.0))
    for load in (-200.0, 0.0, 200.0)
)
OUT_OF_CATALOGUE = ("ooc-pickup-40hz", "ooc-target-lobes", "ooc-defect-7.3", "ooc-housing-27hz")


def _case(name: str, rpm: float, torque: float, load: float) -> Any:
    from orbitsr.sim import load_case

    c = load_case(name)
    c.operating.rpm, c.operating.torque_kNm, c.operating.non_torque_load_kN = rpm, torque, load
    return c


def _add(run: Any, w: np.ndarray, name: str) -> Any:
    return run.with_data(
        data={"/sun/y": run["/sun/y"] + w.imag, "/sun/z": run["/sun/z"] + w.real}, name=name
    )


def _ooc(kind: str, run: Any, torque: float, load: float, rng: np.random.Generator) -> Any:
    kin = Kinematics.from_run(run)
    t, th = run.time, kin.carrier_angle
    um = 1e-6
    if kind == "ooc-pickup-40hz":
        w = 1.5 * um * np.exp(1j * (2 * np.pi * 40.0 * t + 0.3))
    elif kind == "ooc-target-lobes":
        w = 2.0 * um * np.exp(1j * 3 * (1 + 99 / 21) * th)
    elif kind == "ooc-defect-7.3":
        w = (0.5 + 0.01 * abs(load)) * um * np.exp(1j * 7.3 * th)
    else:  # a lightly damped housing mode rung by broadband excitation ∝ torque^1.5
        from scipy import signal

        fs = kin.sample_rate_hz
        b, a = signal.iirpeak(27.3, 30.0, fs)
        e = rng.standard_normal((2, t.size))
        x = signal.lfilter(b, a, e, axis=1)
        x *= 1.5 * um * (torque / 325.0) ** 1.5 / np.std(x)
        w = x[0] + 1j * x[1]
    return _add(run, w, f"{run.name} + {kind}")


def dynamic_suite(args: argparse.Namespace) -> Iterator[tuple[dict[str, Any], list[Any]]]:
    """(truth, pairs) per case, in the shape bench/gap.py scores."""
    from orbitsr.sim.dynamic import simulate as dynamic
    from orbitsr.sim.model import simulate as quasi_static

    points = POINTS[: args.points]
    for seed in range(args.seeds):
        rng = np.random.default_rng(seed)
        measured = []
        for k, (rpm, torque, load) in enumerate(points):
            span = args.seconds * 22.1 / rpm
            m = dynamic(
                _case("grc-rated", rpm, torque, load),
                seconds=span,
                seed=seed * 100 + k,
                probe_noise_um=2.0,
                truth=False,
            ).run
            m.name = f"dyn-p{k}.h5"
            measured.append(m)

        def model(name: str, seed: int = seed) -> list[Any]:
            out = []
            for k, (rpm, torque, load) in enumerate(points):
                span = args.seconds * 22.1 / rpm
                s = quasi_static(_case(name, rpm, torque, load), seconds=span, seed=seed).run
                s.name = f"qs-p{k}.h5"
                out.append(s)
            return out

        plan: list[tuple[str, str, str | None]] = [
            *((f"withheld-{e}", "missing_effect", e) for e in EFFECTS),
            ("control", "control", None),
            ("offset_only", "offset_only", None),
            ("spurious_only", "spurious_only", None),
            *((o, "out_of_catalogue", o) for o in OUT_OF_CATALOGUE),
        ]
        for name, kind, withheld in plan:
            if args.only and not any(o in name for o in args.only):
                continue
            sims = model(name if kind == "missing_effect" else "grc-rated")
            meas = list(measured)
            if kind == "offset_only":
                lag = round(0.04 * sims[0].sample_rate_hz)
                sims = [
                    s.with_data(
                        data={
                            "/sun/y": np.roll(s["/sun/y"], lag),
                            "/sun/z": np.roll(s["/sun/z"], lag),
                        }
                    )
                    for s in sims
                ]
            elif kind == "spurious_only":
                sims = [
                    _add(
                        s,
                        sum(
                            a
                            * 1e-6
                            * np.exp(1j * (q * Kinematics.from_run(s).carrier_angle + 0.4))
                            for q, a in ((4, 3.0), (6, 2.0))
                        ),
                        s.name,
                    )
                    for s in sims
                ]
            elif kind == "out_of_catalogue":
                meas = [
                    _ooc(name, m, p[1], p[2], rng) for m, p in zip(measured, points, strict=True)
                ]
            truth = {
                "generator": "dynamic",
                "case": f"{name}-s{seed}",
                "kind": kind,
                "withheld": withheld,
                "catalogued": kind == "missing_effect",
            }
            yield truth, list(zip(meas, sims, strict=True))
