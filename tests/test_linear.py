"""The least-squares layer reuses one pass: a narrowed, widened or detrended Gram
matrix, a trial line and a cached column must give what a fresh pass over the data
gives (issue 16 item 9). Signals written here with numpy."""

from __future__ import annotations

import math

import numpy as np
import pytest

from orbitsr.library.base import Term
from orbitsr.library.custom import fixed_frequency_term
from orbitsr.search.augmented import Augmented
from orbitsr.search.data import ColumnCache, Data, design, drift_basis
from orbitsr.search.linear import Gram, residual

FS = 100.0
N = 30000  # 300 s
WC = 22.1 * 2 * math.pi / 60
SIGMA = 2e-6


def line(order: float, name: str) -> Term:
    return Term(name=f"{order}*theta_C", component=name, parts=(), order=order)


def slope(order: float, envelope: np.ndarray, t: np.ndarray) -> Term:
    return Term(
        name=f"{order}*theta_C*x",
        component=f"line_{order}",
        parts=(),
        order=order,
        covariate="torque",
        envelope=(t, envelope),
    )


@pytest.fixture(scope="module")
def data() -> Data:
    """Four lines, a drift of 20 µm over the run and 2 µm noise, at a speed that
    wanders (so carrier orders are not fixed frequencies)."""
    rng = np.random.default_rng(7)
    t = np.arange(N) / FS
    theta = WC * t + 0.4 * np.sin(2 * math.pi * t / 97.0)
    x = 2 * t / t[-1] - 1
    w = (
        (3e-6 - 1e-6j)
        + 45e-6 * np.exp(-1j * (theta - 0.3))
        + 18e-6 * np.exp(1j * (2 * theta - 1.5))
        + 4e-6 * np.exp(-1j * (6.6 * theta + 0.2))
        + 2e-6 * np.exp(2j * math.pi * 3.1 * t)
        + 20e-6 * (x**2 - 1j * x)
        + SIGMA * (rng.standard_normal(N) + 1j * rng.standard_normal(N))
    )
    return Data(w=w, theta_c=theta, t=t)


LINES = [line(1.0, "carrier_1p"), line(2.0, "main_shaft_2p"), line(6.6, "sun")]
OTHERS = [line(3.0, "main_shaft_3p"), line(4.4, "planet")]


def assert_same_gram(a: Gram, b: Gram) -> None:
    scale = max(abs(b.g).max(), 1.0)
    np.testing.assert_allclose(a.g, b.g, rtol=0, atol=1e-10 * scale)
    np.testing.assert_allclose(a.b, b.b, rtol=1e-10, atol=1e-10 * abs(b.b).max())
    assert a.ww == pytest.approx(b.ww, rel=1e-10)


def test_a_narrowed_and_widened_gram_matrix_is_the_one_a_fresh_pass_builds(data: Data) -> None:
    library = Gram(data, [*LINES, *OTHERS], drift_order=4)
    hz = fixed_frequency_term(3.1)
    terms = [LINES[2], hz, LINES[0]]  # reordered, one term the library lacks
    assert_same_gram(library.restrict(terms, 2), Gram(data, terms, 2))
    assert_same_gram(library.restrict(LINES), Gram(data, LINES))
    with pytest.raises(ValueError, match="drift order 5"):
        library.restrict(LINES, 5)


def test_a_detrended_gram_matrix_fits_the_detrended_data(data: Data) -> None:
    terms = [*LINES, fixed_frequency_term(3.1)]
    gram = Gram(data, terms, drift_order=3)
    model = gram.fit(range(len(terms)))
    flat = gram.detrended(model.drift)
    direct = Gram(data.with_w(data.w - drift_basis(data.t, 3, data.span) @ model.drift), terms)
    assert_same_gram(flat, direct)
    # the normal equations: the lines fitted beside the drift are the lines of w - D d
    np.testing.assert_allclose(flat.fit(range(len(terms))).coef, model.coef, atol=1e-12)
    assert flat.fit(range(len(terms))).rss == pytest.approx(model.rss, rel=1e-9)
    # and they are the truth, within 5 Cramér-Rao SE (σ/√N per axis)
    crb = SIGMA / math.sqrt(N)
    assert abs(model.phasor(1)[0]) == pytest.approx(18e-6, abs=5 * crb)
    assert abs(model.phasor(2)[1]) == pytest.approx(4e-6, abs=5 * crb)
    assert abs(model.phasor(3)[0]) == pytest.approx(2e-6, abs=5 * crb)


def test_a_trial_line_and_an_added_one_refit_as_a_fresh_pass_would(data: Data) -> None:
    base = [LINES[0], LINES[1]]
    aug = Augmented(Gram(data, base, drift_order=2))
    trial = LINES[2]
    rss, coef, cond = aug.trial(trial)
    direct = Gram(data, [*base, trial], 2)
    fit = direct.fit(range(3))
    assert rss == pytest.approx(fit.rss, rel=1e-9)
    np.testing.assert_allclose(coef, fit.coef[5:7], rtol=1e-8)
    assert cond == pytest.approx(direct.cond(range(3)), rel=1e-6)
    aug.add(trial)
    hz = fixed_frequency_term(3.1)
    aug.add(hz)
    full = Gram(data, [*base, trial, hz], 2).fit(range(4))
    mine = aug.base_fit()
    np.testing.assert_allclose(mine.coef, full.coef, rtol=1e-8, atol=1e-15)
    np.testing.assert_allclose(mine.drift, full.drift, rtol=1e-8, atol=1e-15)
    np.testing.assert_allclose(aug.residual(), residual(data, full), atol=1e-14)
    # the residual is the noise: σ per axis within 2 % (N = 30 000)
    assert np.std(aug.residual().real) == pytest.approx(SIGMA, rel=0.02)


def test_an_empty_base_takes_its_first_line(data: Data) -> None:
    aug = Augmented(Gram(data, []))
    rss, coef, _ = aug.trial(LINES[0])
    fit = Gram(data, [LINES[0]]).fit([0])
    assert rss == pytest.approx(fit.rss, rel=1e-9)
    np.testing.assert_allclose(coef, fit.coef[1:], rtol=1e-8)


def test_the_column_cache_keeps_to_its_budget_and_changes_no_number(data: Data) -> None:
    terms = [*LINES, *OTHERS]
    uncached = design(terms, data.theta_c, data.t)
    tight = Data(data.w, data.theta_c, data.t, ColumnCache(2 * N * 16))
    roomy = Data(data.w, data.theta_c, data.t)
    for d in (tight, roomy):
        np.testing.assert_array_equal(d.design(terms), uncached)
        np.testing.assert_array_equal(d.design(terms, slice(100, 2000)), uncached[100:2000])
    assert tight.columns.nbytes == 2 * N * 16  # two columns kept, the rest recomputed
    assert roomy.columns.nbytes == len(terms) * N * 16
    assert_same_gram(Gram(tight, terms, 2), Gram(roomy, terms, 2))
    # data with other displacements share the columns, not copies of them
    assert roomy.with_w(-roomy.w).columns is roomy.columns


def test_slope_terms_equal_but_for_their_envelopes_get_their_own_columns(data: Data) -> None:
    ramp = np.linspace(-0.5, 0.5, N)
    a, b = slope(2.0, ramp, data.t), slope(2.0, -ramp, data.t)
    assert a == b  # the envelope is not part of a term's equality
    phi = data.design([a, b])
    np.testing.assert_allclose(phi[:, 1], -phi[:, 3], atol=1e-15)
    # a backward column is its forward one's conjugate, modulation included
    np.testing.assert_allclose(phi[:, 2], np.conj(phi[:, 1]), atol=1e-15)
