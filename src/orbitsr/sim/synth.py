"""Write a simulated case to a run file, with its truth inside and beside it."""

from __future__ import annotations

import json
import os
from pathlib import Path

from orbitsr.exceptions import CaseError, OrbitsrError
from orbitsr.io import write_run, write_text_atomic
from orbitsr.sim.cases import load_case
from orbitsr.sim.checks import check_size, check_value
from orbitsr.sim.model import Case, Simulation
from orbitsr.sim.model import simulate as simulate_quasi_static

__all__ = ["MODELS", "simulate", "synth", "truth_path"]

#: The two physics models a case runs in (``orbitsr synth --fidelity``).
MODELS = ("quasi-static", "dynamic")


def simulate(
    case: Case,
    *,
    fidelity: str = "quasi-static",
    seconds: float | None = None,
    seed: int | None = None,
    probe_noise_um: float | None = None,
) -> Simulation:
    """Simulate ``case`` with the quasi-static or the dynamic model.

    Parameters
    ----------
    case : Case
    fidelity : {"quasi-static", "dynamic"}
        ``quasi-static`` (default): the stage's load paths solved at every
        sample (:mod:`orbitsr.sim.model`). ``dynamic``: the nonlinear
        lumped-parameter model integrated in time (:mod:`orbitsr.sim.dynamic`).
    seconds, seed, probe_noise_um : optional
        Override the case's duration, random seed and probe noise (σ, µm).

    Raises
    ------
    OrbitsrError
        If ``fidelity`` is not one of :data:`MODELS`.
    """
    _check_run(case, fidelity, case.seconds if seconds is None else seconds, probe_noise_um)
    if fidelity == "quasi-static":
        return simulate_quasi_static(
            case, seconds=seconds, seed=seed, probe_noise_um=probe_noise_um
        )
    if fidelity == "dynamic":
        from orbitsr.sim import dynamic  # numba is imported only here

        return dynamic.simulate(case, seconds=seconds, seed=seed, probe_noise_um=probe_noise_um)
    raise OrbitsrError(
        f"model fidelity '{fidelity}' is not one of {', '.join(MODELS)}; "
        "use 'quasi-static' (fast, linear) or 'dynamic' (time-integrated, nonlinear)."
    )


def _check_run(case: Case, fidelity: str, seconds: float, probe_noise_um: float | None) -> None:
    """Refuse a duration, noise or speed the model cannot simulate, before any work."""
    where = f"case '{case.name}'"
    check_value(where, "seconds", seconds, "float")
    if probe_noise_um is not None:
        check_value(where, "probe_noise_um", probe_noise_um, "float")
    check_size(case.name, seconds, case.sensors.sample_rate_hz)
    if round(seconds * case.sensors.sample_rate_hz) < 2:
        raise CaseError(
            f"{where}: {seconds:g} s at {case.sensors.sample_rate_hz:g} Hz is fewer than 2 "
            "samples: give a longer --seconds"
        )
    if fidelity == "dynamic" and case.operating.rpm <= 0:
        raise CaseError(
            f"{where} [operating]: rpm = {case.operating.rpm:g}: the dynamic model drives the "
            "carrier at a speed and needs rpm > 0 (use --fidelity quasi-static for a "
            "stopped shaft)"
        )


def truth_path(run_path: str | os.PathLike[str]) -> Path:
    """Where the truth JSON of ``run_path`` goes: ``run.h5`` -> ``run.truth.json``."""
    p = Path(run_path)
    return p.with_name(p.stem + ".truth.json")


def synth(
    case: str,
    path: str | os.PathLike[str],
    *,
    seconds: float | None = None,
    seed: int | None = None,
    probe_noise_um: float | None = None,
    overwrite: bool = False,
    case_file: str | os.PathLike[str] | None = None,
    fidelity: str = "quasi-static",
) -> Simulation:
    """Simulate built-in (or ``case_file``) case ``case`` and write it to ``path``.

    The ground truth goes into the run file's ``/truth`` group and into
    ``<name>.truth.json`` beside it. Both files are written atomically.
    ``fidelity`` picks the physics model (see :func:`simulate`).

    Raises
    ------
    OrbitsrError
        If ``path`` exists and ``overwrite`` is false, or the case is unknown.
    """
    target = Path(path)
    truth_file = truth_path(target)
    for out in (target, truth_file) if not overwrite else ():
        if os.path.lexists(out):  # both are checked: the pair is written whole or not at all
            raise OrbitsrError(f"{out} exists; pass --force to overwrite it")
    from orbitsr.io.atomic import check_target

    for out in (target, truth_path(target)):  # before the simulation, not after it
        check_target(out)
    if seconds is not None and seconds <= 0:
        raise OrbitsrError(f"--seconds must be > 0, got {seconds}")
    if probe_noise_um is not None and probe_noise_um < 0:
        raise OrbitsrError(f"--noise must be >= 0, got {probe_noise_um}")
    result = simulate(
        load_case(case, case_file),
        fidelity=fidelity,
        seconds=seconds,
        seed=seed,
        probe_noise_um=probe_noise_um,
    )
    result.run.name = str(target)
    # The pair is written whole or not at all: a truth that cannot be written (no room,
    # or one that appeared meanwhile) takes the run file just written with it.
    # Without overwrite, neither replaces a file another synth wrote meanwhile.
    write_run(result.run, target, truth=result.truth, exclusive=not overwrite)
    try:
        write_text_atomic(
            truth_file,
            json.dumps(result.truth, indent=2, sort_keys=True) + "\n",
            exclusive=not overwrite,
        )
    except BaseException:
        target.unlink(missing_ok=True)
        raise
    return result
