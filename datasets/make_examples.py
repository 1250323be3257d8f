"""Regenerate the bundled example runs: ``python datasets/make_examples.py``.

Interim: until the physics simulator (``orbitsr synth``) exists, the example is
the paper's three-term orbit (Eqs. 4-5) with GRC-like amplitudes plus white
probe noise, which is enough to show ``orbitsr inspect``. Deterministic: the
same command writes the same values.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from orbitsr import Gearbox, Run, write_run

HERE = Path(__file__).parent
RPM = 2 * math.pi / 60


def grc_rated(seconds: float = 60.0, fs: float = 100.0, seed: int = 0) -> Run:
    gb = Gearbox(99, 39, 21, 3, 20.0)
    rng = np.random.default_rng(seed)
    n = int(seconds * fs)
    t = np.arange(n) / fs
    wc = 22.1 * RPM
    ws = wc * gb.ratio
    alpha = gb.pressure_angle_rad
    # E_C cos(alpha), E_M, E_S in m; theta's in rad (illustrative values)
    terms = [(60e-6 * math.cos(alpha), wc, 0.4), (25e-6, 2 * wc, -1.1), (8e-6, 2 * ws, 2.0)]
    z = sum(a * np.cos(w * t + p) for a, w, p in terms) + rng.normal(0, 2e-6, n)
    y = sum(a * np.sin(w * t + p) for a, w, p in terms) + rng.normal(0, 2e-6, n)
    share = 1 + 0.04 * np.cos(wc * t[:, None] - gb.planet_angles_rad[None, :])
    rows = np.array([1.13, 0.87])  # upwind rows carry ~30 % more (the paper)
    bearing = 18e3 * share[:, :, None, None] * rows[None, None, :, None] * np.ones(6)
    return Run(
        gearbox=gb,
        sample_rate_hz=fs,
        data={
            "/sun/y": y,
            "/sun/z": z,
            "/speed/main_shaft": wc,
            "/loads/torque": np.full(n, 325e3),
            "/planet_bearing/tangential": bearing,
        },
        source="synthetic",
        test_case="rated power, assembled weight only (interim analytic example)",
        non_torque_load_kN=0.0,
        description="Eqs. 4-5 of LaCava et al. with illustrative amplitudes; not a simulation",
    )


if __name__ == "__main__":
    print(write_run(grc_rated(), HERE / "grc-rated.h5"))
