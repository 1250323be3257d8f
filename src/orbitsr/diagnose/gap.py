"""``orbitsr.gap``: where a simulation departs from a measurement, why, and how far it shrinks.

1. *Where*: both runs on the same components; per channel and component the
   measured and simulated amplitude, the phase error and the share of the
   deterministic gap; the load share per planet; the broadband noise no model
   term can close; the gap in time windows.
2. *Which effect*: every effect of :data:`~orbitsr.diagnose.effects.EFFECTS`
   is fitted on the training pair and scored by how much of the held-out
   pair's gap it closes; an open search (discovery on measured − simulated)
   finds lines outside the library.
3. *How far*: the greedy combination of effects (fitted on the training
   pair; each step the effect that closes most gap on the worse of the two
   pairs, so only effects that carry over are recommended) and the gap
   before and after it, on both pairs.

The gap that is scored is the *relative* deterministic gap: the sum over
components of the squared difference over the component's own size, so a
wholly missing 0.8 µm mesh line counts as much as a wholly missing 50 µm
1p, and a 3 % gain error on the 1p counts 0.0009. Shrink = the fraction of it
closed. The absolute RMS orbit gap (m) is reported alongside.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from orbitsr.diagnose.effects import EFFECTS, Effect, base_label, orbit_gap, relative_gap
from orbitsr.diagnose.pair import (
    Pair,
    check_pair,
    decompose,
    overlap,
    split_in_time,
    terms_of,
)
from orbitsr.discover import discover
from orbitsr.io.jsonout import dump_json
from orbitsr.run import Run

__all__ = ["GAP_SCHEMA", "GapResult", "gap"]

GAP_SCHEMA = "orbitsr.gap/1"
# an effect joins the recommendation if it closes at least this share of the training gap
MIN_GAIN = 0.02
N_WINDOWS = 4


def _g(pair: Pair) -> float:
    return float(sum(relative_gap(pair).values()))


def _shrink(before: float, after: float) -> float:
    return 0.0 if before <= 0 else float(min(max(1.0 - after / before, 0.0), 1.0))


@dataclass
class GapResult:
    """What :func:`gap` found; ``to_dict()`` is the ``orbitsr.gap/1`` document."""

    where: list[dict[str, Any]]
    loadshare_where: list[dict[str, Any]]
    causes: list[dict[str, Any]]
    recommended: list[str]
    gap: dict[str, Any]
    open_search: list[dict[str, Any]]
    windows: list[dict[str, Any]]
    heldout: str
    notes: list[str] = field(default_factory=list)

    def to_dict(self) -> dict[str, Any]:
        return {
            "schema": GAP_SCHEMA,
            "where": self.where,
            "causes": self.causes,
            "recommended": self.recommended,
            "gap": self.gap,
            "loadshare_where": self.loadshare_where,
            "open_search": self.open_search,
            "windows": self.windows,
            "heldout": self.heldout,
            "notes": self.notes,
        }

    def to_json(self, path: str | Path | None = None) -> str:
        return dump_json(self.to_dict(), path)


def _where(pair: Pair) -> list[dict[str, Any]]:
    rows = []
    for k in pair.measured:
        (fm, bm), (fs, bs) = pair.measured[k], pair.simulated[k]
        for channel, zm, zs in (
            ("z", fm + np.conj(bm), fs + np.conj(bs)),
            ("y", fm - np.conj(bm), fs - np.conj(bs)),
        ):
            rows.append(
                {
                    "channel": channel,
                    "component": k,
                    "frequency_hz": pair.frequencies[k],
                    "measured_amplitude_m": abs(zm),
                    "simulated_amplitude_m": abs(zs),
                    "phase_error_rad": float(np.angle(zs / zm))
                    if abs(zm) > 0 and abs(zs) > 0
                    else 0.0,
                    "energy": abs(zm - zs) ** 2 / 2,
                }
            )
    total = sum(r["energy"] for r in rows) or 1.0
    for r in rows:
        r["gap_share"] = r.pop("energy") / total
    return sorted(rows, key=lambda r: -r["gap_share"])


def _loadshare_where(pair: Pair) -> list[dict[str, Any]]:
    rows = []
    for k, m in pair.load_m.items():
        if k in pair.load_s:
            s = pair.load_s[k]
            rows.append({"quantity": k, "measured": m, "simulated": s, "difference": m - s})
    return sorted(rows, key=lambda r: -abs(r["difference"]))


def _score(effect: Effect, train: Pair, held: Pair) -> dict[str, Any]:
    params = effect.fit(train)
    g_tr, g_ho = _g(train), _g(held)
    after_tr, after_ho = _g(effect.apply(train, params)), _g(effect.apply(held, params))
    return {
        "effect": effect.name,
        "description": effect.description,
        "components": sorted({base_label(k) for k in effect.keys(train)}),
        "parameters": effect.describe(params),
        "train_shrink": _shrink(g_tr, after_tr),
        "heldout_shrink": _shrink(g_ho, after_ho),
        "heldout_closed": g_ho - after_ho,
    }


def _greedy(train: Pair, held: Pair) -> tuple[list[str], Pair, Pair]:
    """Add effects one by one, each step the one that closes most gap on the worse pair.

    An effect must help on both pairs: one that fits the training pair but
    does not carry over to the held-out pair (more free constants than
    physics) is never recommended.
    """
    chosen: list[str] = []
    g0 = min(_g(train), _g(held))
    while True:
        best: Effect | None = None
        best_gain, best_params = MIN_GAIN * g0, {}
        g_train, g_held = _g(train), _g(held)
        for effect in EFFECTS:
            if effect.name in chosen or not effect.keys(train):
                continue
            params = effect.fit(train)
            gain = min(
                g_train - _g(effect.apply(train, params)),
                g_held - _g(effect.apply(held, params)),
            )
            if gain > best_gain:
                best, best_gain, best_params = effect, gain, params
        if best is None:
            return chosen, train, held
        chosen.append(best.name)
        train, held = best.apply(train, best_params), best.apply(held, best_params)


def _open_search(measured: Run, simulated: Run, covered: set[str]) -> list[dict[str, Any]]:
    """Discovery on measured − simulated: lines the library may not know."""
    w = (measured.sun_z + 1j * measured.sun_y) - (simulated.sun_z + 1j * simulated.sun_y)
    diff = measured.with_data(data={"/sun/y": w.imag, "/sun/z": w.real})
    diff.name = f"{measured.name} - {simulated.name}"
    found = discover(diff).to_dict()
    out = []
    for t in found["terms"]:
        comp = t["component"]
        amp = max(t["amplitude_m"], t["backward_amplitude_m"])
        row = {
            "component": comp,
            "frequency_hz": t["frequency_hz"],
            "amplitude_m": amp,
            "in_library": comp in covered,
        }
        if "nearest" in t:
            row["nearest"] = t["nearest"]
        out.append(row)
    return sorted(out, key=lambda r: -r["amplitude_m"])


def _windows(measured: Run, simulated: Run, terms: list) -> list[dict[str, Any]]:
    n = measured.n_samples
    size = n // N_WINDOWS
    out: list[dict[str, Any]] = []
    if size < 2:
        return out
    for k in range(N_WINDOWS):
        sl = slice(k * size, (k + 1) * size)
        pm = {p: (a if a.ndim == 0 else a[sl]) for p, a in measured.data.items()}
        ps = {p: (a if a.ndim == 0 else a[sl]) for p, a in simulated.data.items()}
        try:
            pair = decompose(measured.with_data(data=pm), simulated.with_data(data=ps), terms)
        except Exception:  # a window too short to fit every term
            continue
        out.append(
            {
                "start_s": k * size / measured.sample_rate_hz,
                "end_s": (k + 1) * size / measured.sample_rate_hz,
                "gap_m": orbit_gap(pair),
            }
        )
    return out


def gap(
    measured: Run,
    simulated: Run,
    *,
    heldout: tuple[Run, Run] | None = None,
    split: float = 0.6,
) -> GapResult:
    """Diagnose the gap between ``measured`` and ``simulated``.

    Parameters
    ----------
    measured, simulated : Run
        The same operating point, measured and modelled.
    heldout : (Run, Run), optional
        Another measured/simulated pair (another load or speed) on which the
        effects fitted here are judged. Without it, both runs are split in
        time: the first ``split`` trains, the rest judges.
    """
    notes: list[str] = []
    check_pair(measured, simulated)
    measured, simulated = overlap(measured, simulated, notes)
    if heldout is not None:
        hm, hs = heldout
        check_pair(hm, hs)
        hm, hs = overlap(hm, hs, notes)
        if measured.gearbox != hm.gearbox:
            check_pair(measured, hm)
        train_runs, held_runs, origin, label = (
            (measured, simulated),
            (hm, hs),
            0.0,
            "separate pair",
        )
    else:
        m1, m2, origin = split_in_time(measured, split)
        s1, s2, _ = split_in_time(simulated, split)
        train_runs, held_runs = (m1, s1), (m2, s2)
        label = f"split in time: first {split:.0%} trains, the rest judges"
        notes.append(f"no held-out pair given: the runs were {label}")
    terms = terms_of([*train_runs, *held_runs])
    train = decompose(*train_runs, terms)
    held = decompose(*held_runs, terms, origin=origin)
    causes = [_score(e, train, held) for e in EFFECTS if e.keys(train)]
    causes.sort(key=lambda c: -c["heldout_closed"])
    for c in causes:
        c.pop("heldout_closed")
    chosen, train_after, held_after = _greedy(train, held)
    whole = decompose(measured, simulated, terms)
    covered = {lab for e in EFFECTS for lab in map(base_label, e.keys(whole))}
    noise = math.hypot(whole.noise_m, whole.noise_s)
    return GapResult(
        where=_where(whole),
        loadshare_where=_loadshare_where(whole),
        causes=causes,
        recommended=chosen,
        gap={
            "train_before_m": orbit_gap(train),
            "train_after_m": orbit_gap(train_after),
            "heldout_before_m": orbit_gap(held),
            "heldout_after_m": orbit_gap(held_after),
            "noise_floor_m": noise,
            "train_relative_before": _g(train),
            "train_relative_after": _g(train_after),
            "heldout_relative_before": _g(held),
            "heldout_relative_after": _g(held_after),
            "heldout_shrink": _shrink(_g(held), _g(held_after)),
        },
        open_search=_open_search(measured, simulated, covered),
        windows=_windows(measured, simulated, terms),
        heldout=label,
        notes=notes,
    )
