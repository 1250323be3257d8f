"""`orbitsr inspect`: what a run holds and where each kinematic source should appear."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import click

from orbitsr.cli.app import (
    _console,
    _write_json,
    json_option,
    main,
)


@main.command()
@click.argument("run", type=click.Path(path_type=Path))
@json_option("Also write the summary as JSON (schema orbitsr.inspect/1) to this file.")
def inspect(run: Path, json_path: Path | None) -> None:
    """Show what RUN holds: duration, channels, dropouts, speed and kinematics.

    The kinematic table lists, for the run's mean main-shaft speed and the
    gearbox's tooth counts, the frequency at which each source turns: the
    carrier (1p), the sun (absolute and relative to the carrier), the planets
    and the tooth mesh.

    \b
    Example:
        orbitsr inspect datasets/grc-rated.h5 --json inspect.json
    """
    from orbitsr.description import describe
    from orbitsr.io import open_run

    info = describe(open_run(run))
    if json_path is not None:
        _write_json(json_path, info)
    _render_inspect(info)


def _render_inspect(info: dict[str, Any]) -> None:
    from rich.markup import escape
    from rich.table import Table

    con = _console()
    gb = info["gearbox"]
    con.print(
        f"[bold]{escape(info['run'])}[/bold]  ({escape(info['source'] or 'source not stated')})"
    )
    if info["test_case"]:
        con.print(f"test case: {escape(info['test_case'])}")
    if info["non_torque_load_kN"] is not None:
        con.print(f"non-torque load: {info['non_torque_load_kN']:g} kN")
    con.print(
        f"{info['n_samples']} samples at {info['sample_rate_hz']:g} Hz = "
        f"{info['duration_s']:.6g} s; sun probes in the {info['sun_frame']} frame"
    )
    con.print(
        f"gearbox: ring {gb['ring_teeth']}, planet {gb['planet_teeth']}, sun {gb['sun_teeth']}, "
        f"{gb['n_planets']} planets ({escape(', '.join(gb['planet_names']))}), "
        f"pressure angle {gb['pressure_angle_deg']:g}°"
    )
    sp = info["speed"]
    kind = "constant" if sp["constant"] else f"{sp['min_rpm']:.4g} to {sp['max_rpm']:.4g} rpm"
    con.print(f"main-shaft speed: mean {sp['mean_rpm']:.4g} rpm ({kind})")

    channels = Table(title="channels", title_justify="left")
    channels.add_column("path", no_wrap=True)
    channels.add_column("meaning", ratio=1)
    channels.add_column("units", no_wrap=True)
    channels.add_column("shape", no_wrap=True)
    channels.add_column("dropouts", justify="right", no_wrap=True)
    for ch in info["channels"]:
        channels.add_row(
            escape(ch["path"]),
            escape(ch["meaning"]),
            escape(ch["units"]),
            "×".join(map(str, ch["shape"])) or "scalar",
            str(ch["dropouts"]),
        )
    con.print(channels)

    kin = Table(title="kinematic frequencies at the mean speed", title_justify="left")
    kin.add_column("source")
    kin.add_column("Hz", justify="right")
    labels = {
        "carrier_hz": "carrier / main shaft, 1p",
        "carrier_2p_hz": "main shaft, 2p",
        "sun_hz": "sun shaft, absolute",
        "sun_2p_hz": "sun shaft, 2p",
        "sun_rel_carrier_hz": "sun relative to the carrier",
        "planet_rel_carrier_hz": "planet spin relative to the carrier",
        "planet_hz": "planet spin, absolute",
        "mesh_hz": "tooth mesh",
    }
    for key, label in labels.items():
        kin.add_row(label, f"{info['kinematics'][key]:.4f}")
    con.print(kin)
