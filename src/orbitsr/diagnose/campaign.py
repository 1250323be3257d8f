"""A test campaign: measured and simulated runs matched by operating point, grouped.

A campaign is many operating points (loads, torques, speeds), each measured
and simulated. Pairs at the same operating point (repeats) form one group, so
that leave-one-operating-point-out never fits on a repeat of the point it judges.
"""

from __future__ import annotations

from pathlib import Path

from orbitsr.diagnose.decompose import OperatingPoint, operating_point
from orbitsr.exceptions import GapError
from orbitsr.run import Run

__all__ = ["group_points", "match_campaign", "same_point"]

SPEED_TOL = 0.01  # relative
TORQUE_TOL = 0.02  # relative
LOAD_TOL_KN = 1.0


def same_point(a: OperatingPoint, b: OperatingPoint) -> bool:
    """Whether two runs were taken at one operating point (speed 1 %, torque 2 %, load 1 kN)."""
    if abs(a.speed_rpm - b.speed_rpm) > SPEED_TOL * max(abs(a.speed_rpm), 1e-9):
        return False
    ta, tb = a.torque_kNm, b.torque_kNm
    if (ta is None) != (tb is None):
        return False
    if ta is not None and tb is not None and abs(ta - tb) > TORQUE_TOL * max(abs(ta), 1.0):
        return False
    fa, fb = a.non_torque_load_kN, b.non_torque_load_kN
    if (fa is None) != (fb is None):
        return False
    return fa is None or fb is None or abs(fa - fb) <= LOAD_TOL_KN


def group_points(ops: list[OperatingPoint]) -> list[tuple[int, ...]]:
    """Indices grouped by operating point, in first-seen order."""
    groups: list[list[int]] = []
    for i, op in enumerate(ops):
        for g in groups:
            if same_point(ops[g[0]], op):
                g.append(i)
                break
        else:
            groups.append([i])
    return [tuple(g) for g in groups]


def _describe(op: OperatingPoint) -> str:
    parts = [f"{op.speed_rpm:.2f} rpm"]
    if op.torque_kNm is not None:
        parts.append(f"{op.torque_kNm:.0f} kN·m")
    if op.non_torque_load_kN is not None:
        parts.append(f"{op.non_torque_load_kN:+.0f} kN")
    return ", ".join(parts)


def _runs(folder: Path, side: str) -> list[Path]:
    if not folder.is_dir():
        raise GapError(
            f"the {side} campaign folder {folder} is not a folder: give a folder of run files "
            "(*.h5), e.g. --campaign measured/ simulated/"
        )
    files = sorted(p for p in folder.iterdir() if p.suffix in (".h5", ".hdf5") and p.is_file())
    if not files:
        raise GapError(
            f"the {side} campaign folder {folder} holds no run files (*.h5): expected one per "
            "operating point"
        )
    return files


def match_campaign(measured_dir: Path, simulated_dir: Path, open_run) -> list[tuple[Run, Run]]:
    """Pairs of a campaign: same file name first, then the same operating point.

    Raises
    ------
    GapError
        Where a run on one side has no partner on the other, naming it, its
        operating point, and the nearest run on the other side.
    """
    ms, ss = _runs(Path(measured_dir), "measured"), _runs(Path(simulated_dir), "simulated")
    m_runs = {p.name: open_run(p) for p in ms}
    s_runs = {p.name: open_run(p) for p in ss}
    pairs: list[tuple[Run, Run]] = []
    for name in [n for n in m_runs if n in s_runs]:
        pairs.append((m_runs.pop(name), s_runs.pop(name)))
    ops_s = {n: operating_point(r) for n, r in s_runs.items()}
    for name, run in list(m_runs.items()):
        op = operating_point(run)
        hit = next((n for n, o in ops_s.items() if same_point(op, o)), None)
        if hit is not None:
            pairs.append((m_runs.pop(name), s_runs.pop(hit)))
            ops_s.pop(hit)
    if m_runs or s_runs:
        side, runs = ("measured", m_runs) if m_runs else ("simulated", s_runs)
        lines = [f"{n} ({_describe(operating_point(r))})" for n, r in runs.items()]
        raise GapError(
            f"{len(runs)} {side} run(s) match no run on the other side by name or operating "
            f"point: {'; '.join(lines)}. Give each measured run a simulated run of the same "
            "name, or at the same speed (1 %), torque (2 %) and non-torque load (1 kN)"
        )
    return pairs
