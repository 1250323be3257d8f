"""Selecting a law: no pole within twice the runs' span, s² from the selected law,
every scored law considered, and a flag when the runs cannot separate two laws.

The tables here are written with numpy from closed-form laws; every expected
value (pole position, reduced χ², the two laws' gap) is computed by hand or by
closed-form least squares, not by orbitsr."""

from __future__ import annotations

import math
import re

import numpy as np
import pytest
import sympy as sp

import orbitsr
from orbitsr.exceptions import LawError
from orbitsr.law.forms import n_symbols
from orbitsr.law.search import search_amplitude, search_phasor
from orbitsr.law.select import choose

UM = 1e-6
NAMES = ["non_torque_load_kN"]
F = sp.Symbol("non_torque_load_kN", real=True)


def _choose(f: np.ndarray, amp_m: np.ndarray, se_m: np.ndarray, cx: int = 9):  # type: ignore[no-untyped-def]
    x = f[:, None]
    amp = search_amplitude(x, amp_m, se_m, NAMES, cx)
    pha = search_phasor(x, amp_m.astype(complex), se_m**2, se_m, NAMES)
    return choose([amp, pha], x, se_m, NAMES, n_symbols(1)), [amp, pha]


def _no_pole(expr: sp.Expr, lo: float, hi: float) -> bool:
    fn = sp.lambdify(F, expr, "numpy")
    grid = np.linspace(lo, hi, 4001)
    with np.errstate(all="ignore"):
        v = np.broadcast_to(np.asarray(fn(grid), float), grid.shape)
    return bool(np.isfinite(v).all() and np.max(np.abs(v)) < 1e3 * np.max(np.abs(v[1000:3001])))


def test_a_law_with_a_pole_within_twice_the_span_is_never_selected() -> None:
    # the truth itself, a/(c′ + F²) with c′ = −1e5 kN², has poles at ±316.2 kN, inside
    # ±400 kN (twice the runs' ±200 kN): it describes the runs best, and must be dropped
    f = np.linspace(-200.0, 200.0, 9)
    amp = 6e5 / (1e5 - f**2) * UM  # 6 µm at 0, 10 µm at ±200
    se = np.full(f.size, 0.02 * UM)
    sel, _ = _choose(f, amp, se)
    assert sel.selected is not None
    assert _no_pole(sel.selected.expression, -400, 400), sel.selected.expression
    dropped = [c for c in sel.dropped if c.singular and "pole" in c.singular]
    assert dropped, sel.flags
    # the dropped truth names its pole: ±316.2 kN (grid step 0.5 kN)
    where = [abs(float(v)) for v in re.findall(r"F = (-?[\d.]+) kN", dropped[0].singular)]
    assert where and where[0] == pytest.approx(math.sqrt(1e5), abs=1.0)
    assert any("not selected" in fl and "pole" in fl for fl in sel.flags)


def test_scatter_factor_is_the_selected_laws_reduced_chi2() -> None:
    # a line whose runs scatter 1.56× more than their SEs say (z rms 1.56)
    rng = np.random.default_rng(11)
    f = np.linspace(-200.0, 200.0, 12)
    se = np.full(f.size, 0.05 * UM)
    amp = (8.0 + 0.03 * f) * UM + rng.normal(0, 1.56 * 0.05, f.size) * UM
    sel, _ = _choose(f, amp, se)
    expr = sel.selected.expression
    assert sp.Poly(expr, F).degree() == 1, expr
    # closed-form weighted line: its reduced χ²
    x = np.column_stack([np.ones(f.size), f])
    w = 1 / se**2
    coef = np.linalg.solve(x.T @ (x * w[:, None]), x.T @ (w * amp))
    chi2 = float(np.sum(w * (amp - x @ coef) ** 2))
    want = chi2 / (f.size - 2)
    assert want > 1.5  # the draw does scatter beyond its SEs
    assert sel.variance_factor == pytest.approx(want, rel=1e-3)


def test_every_scored_law_is_longer_than_the_selected_or_singular() -> None:
    # a·T/(T + c) at eight torques: the proof that no pruned law could have won
    t = np.linspace(100.0, 400.0, 8)
    se = np.full(t.size, 0.05 * UM)
    rng = np.random.default_rng(2)
    amp = (30 * t / (t + 150) + rng.normal(0, 0.05, t.size)) * UM
    sel, fronts = _choose(t, amp, se)
    best = sel.selected.bic
    n = t.size
    for f in fronts:
        for s in f.all_scored():
            if not math.isfinite(s.chi2):
                continue
            cand = s._built[0] if s._built else None
            if cand is not None and cand.singular is not None:
                continue
            mdl = s.chi2 / sel.variance_factor + s.n_parameters * math.log(n)
            mdl += 2 * s.complexity * math.log(n_symbols(1))
            assert mdl >= best - 1e-9, (s, mdl, best)
    _, den = sp.fraction(sp.together(sel.selected.expression))
    pole = float(sp.solve(den, F)[0])
    assert pole == pytest.approx(-150, rel=0.15)


def test_three_runs_that_cannot_separate_two_laws_are_flagged() -> None:
    # a·√(F² + c) at −200, 0, 200 kN: a + b·F² passes through the same three points,
    # and at ±400 kN they differ by 28 % (12.75 against 16.35 µm, by hand)
    f = np.array([-200.0, 0.0, 200.0])
    amp = 0.0298 * np.sqrt(f**2 + 2.32e4) * UM
    se = np.full(3, 0.05 * UM)
    sel, _ = _choose(f, amp, se)
    assert not sel.identifiable
    flag = next(fl for fl in sel.flags if "cannot separate" in fl)
    assert flag.startswith("3 runs cannot separate"), flag
    # the run that would separate them lies beyond the runs, within 1.5× their span
    at = re.search(r"add a run at F = (-?[\d.]+) kN", flag)
    assert at is not None and 200 < abs(float(at.group(1))) <= 300, flag
    gap = re.search(r"differ by (\d+)%", flag)
    assert gap is not None and int(gap.group(1)) >= 10, flag
    # a 2-constant law of 3 runs has a leave-one-run-out error (it was "n/a"): leaving
    # out ±200 kN, the other two runs fix a + b·F², which predicts the left-out run
    # exactly (by symmetry); leaving out 0 kN, the runs at ±200 kN cannot fix a and b
    # apart, so the error is infinite, as it should read
    from orbitsr.law.search import leave_one_out

    assert sel.selected.fitted is not None
    loo = leave_one_out(sel.selected, f[:, None], amp.astype(complex), se**2, se)
    assert loo == math.inf


def _steady_run(i: int, torque_knm: float, rng: np.random.Generator) -> orbitsr.Run:
    """60 s at 100 Hz written with numpy: a 40 µm carrier 1p, 2 µm probe noise, and a
    torque with coloured noise (AR(1), ρ = 0.999: a 10 s time constant, 0.5 %)."""
    fs, n = 100.0, 6000
    wc = 22.1 * 2 * math.pi / 60
    theta = wc * np.arange(n) / fs
    w = 40e-6 * np.exp(1j * (theta + 0.4)) + 2e-6 * (
        rng.standard_normal(n) + 1j * rng.standard_normal(n)
    )
    e = rng.standard_normal(n) * math.sqrt(1 - 0.999**2)
    ar = np.zeros(n)
    ar[0] = rng.standard_normal()
    for k in range(1, n):
        ar[k] = 0.999 * ar[k - 1] + e[k]
    torque = torque_knm * (1 + 0.005 * ar) * 1e3
    data = {
        "/sun/z": w.real,
        "/sun/y": w.imag,
        "/speed/main_shaft": np.full(n, wc),
        "/loads/torque": torque,
    }
    gb = orbitsr.Gearbox(99, 39, 21, 3, 20.0)
    return orbitsr.Run(gb, fs, data, name=f"steady{i}")


def test_a_variable_varies_only_beyond_its_own_scatter() -> None:
    rng = np.random.default_rng(4)
    same = [_steady_run(i, 300.0, rng) for i in range(3)]
    means = [float(np.mean(r["/loads/torque"])) / 1e3 for r in same]
    # the runs' mean torques differ by more than the 0.1 % that counted as "varying" …
    assert np.ptp(means) / 300 > 1e-3
    # … but by less than the torque's scatter within a run: one operating point
    with pytest.raises(LawError, match="share one operating point"):
        orbitsr.laws(same)
    with pytest.raises(LawError, match="within its own scatter"):
        orbitsr.laws(same, variables=["torque_kNm"])
    # three torques 100 kN·m apart do vary
    apart = [_steady_run(i, t, rng) for i, t in enumerate((200.0, 300.0, 400.0))]
    assert orbitsr.law.law_table(apart).variables.keys() == {"torque_kNm"}
