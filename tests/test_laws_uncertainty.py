"""Uncertainties of the laws' constants: known answers from closed-form weighted
least squares and from Monte Carlo, not from the code under test."""

from __future__ import annotations

import numpy as np
import pytest

from orbitsr.law.fit import fit_form, polish
from orbitsr.law.forms import enumerate_forms
from orbitsr.law.search import search_amplitude

UM = 1e-6


def _form(shape: str, n_vars: int = 1, cx: int = 7, k: int = 3):  # type: ignore[no-untyped-def]
    names = ["x", "y", "z"][:n_vars]
    return next(f for f in enumerate_forms(n_vars, cx, k) if str(f.sympy(names)) == shape)


def test_outer_constant_ses_are_in_metres_like_their_values() -> None:
    # y = 8 µm + 0.03 µm/kN · F at five loads, SE 0.05 µm: WLS gives the SEs in closed form
    f = np.array([-200.0, -100.0, 0.0, 100.0, 200.0])
    se = np.full(5, 0.05 * UM)
    rng = np.random.default_rng(3)
    amp = (8.0 + 0.03 * f) * UM + rng.normal(0, 0.05, 5) * UM
    front = search_amplitude(f[:, None], amp, se, ["non_torque_load_kN"], 5)
    line = next(m for m in front.members if m.n_parameters == 2 and m.complexity == 5)
    x = np.column_stack([np.ones(5), f])
    cov = np.linalg.inv(x.T @ (x / se[:, None] ** 2))  # m², m²/kN²
    want = np.sqrt(np.diag(cov))
    got = {p["name"]: p for p in line.parameters}
    assert got["c0"]["se"] == pytest.approx(want[0], rel=1e-4)  # 0.0224 µm, in m
    assert got["c1"]["se"] == pytest.approx(want[1], rel=1e-4)
    assert got["c0"]["value"] == pytest.approx(8.0 * UM, abs=0.1 * UM)
    assert 1e-9 < got["c0"]["se"] < 1e-7  # metres, not µm


def test_inner_constant_se_is_the_monte_carlo_scatter() -> None:
    # a·T/(T + θ), θ = 617.7 kN·m: an unscaled covariance gave an SE of 1e-14 here
    t = np.linspace(100.0, 400.0, 9)
    truth = 30.0 * t / (t + 617.7)  # µm
    sigma = 0.05
    w = np.full(t.size, 1 / sigma**2)
    form = _form("c0*x/(c1 + x)")
    fitted = fit_form(form, t[:, None], truth, w)
    assert fitted is not None
    _, cov = polish(fitted, t[:, None], truth, w)
    se_theta = float(np.sqrt(cov[-1, -1]))
    rng = np.random.default_rng(7)
    thetas = []
    for _ in range(300):
        y = truth + rng.normal(0, sigma, t.size)
        fi = fit_form(form, t[:, None], y, w)
        assert fi is not None
        thetas.append(polish(fi, t[:, None], y, w)[0].theta)
    spread = float(np.std(thetas))
    # linearised SE against the sampling scatter of θ̂ (300 draws: ±4 % on a std; the
    # law is mildly nonlinear in θ, so 15 %)
    assert se_theta == pytest.approx(spread, rel=0.15)
    assert se_theta > 1.0
