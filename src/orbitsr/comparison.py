"""Test-case comparison (the paper's Table 2): each source's amplitude and its change.

Every run is discovered; the kinematic components any run holds are then
estimated in every run by least squares on the same terms (so a line absent
from one run reads near zero there rather than missing), and each is compared
with the baseline run. Terms are orders of the carrier, so runs at different
speeds compare by order, not by Hz. Lines no source explains are not compared
(their frequency is not tied to the shaft).

The amplitude of a component is its whirl magnitude √(|F|² + |B|²): the
forward and backward whirls together, whatever their mix.
"""

from __future__ import annotations

import csv
import io
import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from orbitsr.discovery import Discovery, discover, orbit_data
from orbitsr.exceptions import CompareError
from orbitsr.io import write_text_atomic
from orbitsr.io.jsonout import dump_json
from orbitsr.kinematics import Kinematics
from orbitsr.library.base import Term, display_name
from orbitsr.run import Run, require_same_stage
from orbitsr.search.linear import fit

__all__ = ["COMPARE_SCHEMA", "CompareError", "Comparison", "compare"]

COMPARE_SCHEMA = "orbitsr.compare/1"


def _label(run: Run) -> str:
    if run.test_case:
        return run.test_case
    if run.non_torque_load_kN is not None:
        return f"{run.non_torque_load_kN:+g} kN"
    return Path(run.name).stem


def _check_compatible(base: Run, other: Run) -> None:
    require_same_stage(base, other, CompareError, "the baseline", "compare like with like")


@dataclass
class Comparison:
    """Amplitudes of every component in every run, and changes from the baseline."""

    baseline: str
    runs: list[dict[str, Any]]
    components: list[str]

    def to_dict(self) -> dict[str, Any]:
        """The ``orbitsr.compare/1`` JSON document."""
        return {"schema": COMPARE_SCHEMA, "baseline": self.baseline, "runs": self.runs}

    def to_json(self, path: str | Path | None = None) -> str:
        return dump_json(self.to_dict(), path)

    def to_csv(self, path: str | Path | None = None) -> str:
        """One row per run and component: amplitude (m), its SE and % change."""
        buf = io.StringIO()
        writer = csv.writer(buf, lineterminator="\n")
        writer.writerow(
            [
                "run",
                "label",
                "non_torque_load_kN",
                "component",
                "amplitude_m",
                "amplitude_se_m",
                "pct_change",
            ]
        )
        for r in self.runs:
            for comp in self.components:
                c = r["components"][comp]
                writer.writerow(
                    [
                        r["run"],
                        r["label"],
                        r["non_torque_load_kN"],
                        comp,
                        c["amplitude_m"],
                        c["amplitude_se_m"],
                        c["pct_change"],
                    ]
                )
        text = buf.getvalue()
        if path is not None:
            write_text_atomic(path, text)
        return text


def _keys(terms: Sequence[Term]) -> list[str]:
    """Component labels as discovery and the gap diagnosis name them
    (``mesh_sideband_plus_1p``); any label still shared gets the term's angle."""
    labels = [display_name(t) for t in terms]
    return [
        c if labels.count(c) == 1 else f"{c} [{t.name}]"
        for c, t in zip(labels, terms, strict=True)
    ]


def _amplitudes(
    run: Run, terms: Sequence[Term], noise_var: float
) -> dict[str, tuple[float, float]]:
    kin = Kinematics.from_run(run)
    data = orbit_data(run, kin)
    model = fit(data, terms)
    out = {}
    for k, key in enumerate(_keys(terms)):
        f, b = model.phasor(k)
        amp = math.hypot(abs(f), abs(b))
        se = model.phasor_se(k, noise_var)[0]
        out[key] = (amp, se)
    return out


def compare(
    baseline: Run, runs: Sequence[Run], *, discoveries: Sequence[Discovery] | None = None
) -> Comparison:
    """Table 2 for ``runs`` against ``baseline``.

    Parameters
    ----------
    baseline : Run
    runs : sequence of Run
        The other runs (the baseline may be repeated among them).
    discoveries : sequence of Discovery, optional
        Already-made discoveries of ``[baseline, *runs]``, to save the work.
    """
    if not runs:
        raise CompareError("compare needs a baseline and at least one other run")
    everything = [baseline, *runs]
    for other in runs:
        _check_compatible(baseline, other)
    found = list(discoveries) if discoveries is not None else [discover(r) for r in everything]
    by_order: dict[float, Term] = {}
    for d in found:
        for t in d.selected.terms:
            if t.component != "unexplained":
                by_order.setdefault(round(t.order, 9), t)
    chosen = list(by_order.values())
    amps = [_amplitudes(r, chosen, d.noise_var) for r, d in zip(everything, found, strict=True)]
    base = amps[0]
    rows = []
    for run, a in zip(everything, amps, strict=True):
        comps = {}
        for comp, (amp, se) in a.items():
            ref = base[comp][0]
            pct = 100.0 * (amp / ref - 1.0) if ref > 0 else float("nan")
            comps[comp] = {"amplitude_m": amp, "amplitude_se_m": se, "pct_change": pct}
        rows.append(
            {
                "run": run.name,
                "label": _label(run),
                "non_torque_load_kN": run.non_torque_load_kN,
                "rpm": Kinematics.from_run(run).carrier_rpm,
                "components": comps,
            }
        )
    return Comparison(baseline=baseline.name, runs=rows, components=_keys(chosen))
