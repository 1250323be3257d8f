"""What is in a run: the facts ``orbitsr inspect`` prints, as a plain dict."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from orbitsr.kinematics import Kinematics
from orbitsr.run import CHANNELS, Run

__all__ = ["INSPECT_SCHEMA", "describe"]

INSPECT_SCHEMA = "orbitsr.inspect/1"
RAD_S_TO_RPM = 60.0 / (2.0 * math.pi)


def describe(run: Run) -> dict[str, Any]:
    """Summarise ``run``: duration, rate, channels, dropouts, speed, kinematics.

    Parameters
    ----------
    run : Run

    Returns
    -------
    dict
        JSON-ready, with ``schema`` = ``"orbitsr.inspect/1"``; the keys
        ``sample_rate_hz``, ``n_samples`` and ``kinematics`` (``carrier_hz``,
        ``sun_hz``, ``sun_rel_carrier_hz``, ``planet_rel_carrier_hz``,
        ``mesh_hz``, ...) are a contract other tools read.
    """
    kin = Kinematics.from_run(run)
    counts = run.dropout_counts
    speed = run.carrier_speed
    channels = []
    for path, values in run.data.items():
        channels.append(
            {
                "path": path,
                "meaning": CHANNELS[path].meaning,
                "units": run.units[path],
                "shape": list(values.shape),
                "dropouts": counts.get(path, 0),
            }
        )
    return {
        "schema": INSPECT_SCHEMA,
        "run": run.name,
        "source": run.source,
        "test_case": run.test_case,
        "non_torque_load_kN": run.non_torque_load_kN,
        "sample_rate_hz": run.sample_rate_hz,
        "n_samples": run.n_samples,
        "duration_s": run.duration_s,
        "time_offset_s": run.time_offset_s,
        "sun_frame": run.sun_frame,
        "gearbox": run.gearbox.to_dict(),
        "channels": channels,
        "speed": {
            "constant": run.constant_speed,
            "mean_rpm": kin.carrier_rpm,
            "min_rpm": float(np.nanmin(speed)) * RAD_S_TO_RPM,
            "max_rpm": float(np.nanmax(speed)) * RAD_S_TO_RPM,
        },
        "kinematics": kin.summary(),
    }
