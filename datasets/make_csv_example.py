"""Write datasets/rig-example.csv: what a dynamometer's DAQ might export.

``python datasets/make_csv_example.py``: 40 s of the simulator's ``grc-rated``
case (seed 7), written the way rig software writes CSV: a time column from
the DAQ clock, semicolon-separated with decimal commas, sun probes in µm,
speed in rpm, torque in kN·m. ``rig-example.map.toml`` maps it to a run file.
"""

from __future__ import annotations

import math
from pathlib import Path

import pandas as pd

from orbitsr.sim import load_case, simulate

HERE = Path(__file__).parent


def main() -> None:
    run = simulate(load_case("grc-rated"), seconds=40.0, seed=7).run
    frame = pd.DataFrame(
        {
            "Time [s]": run.time + 3600.0,
            "SunProx_Y_um": run.sun_y * 1e6,
            "SunProx_Z_um": run.sun_z * 1e6,
            "LSS_rpm": float(run["/speed/main_shaft"]) * 60 / (2 * math.pi) + 0 * run.time,
            "Torque_kNm": run["/loads/torque"] / 1e3,
        }
    )
    frame.to_csv(HERE / "rig-example.csv", sep=";", decimal=",", index=False, float_format="%.9g")


if __name__ == "__main__":
    main()
