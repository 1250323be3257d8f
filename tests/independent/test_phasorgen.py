"""Checks of the independent generator: contract, exact phasors, what each case kind means."""

from __future__ import annotations

import numpy as np
import pytest

import orbitsr
from tests.independent import phasorgen as pg

SECONDS = 40.0


def _theta(run: orbitsr.Run) -> np.ndarray:
    """Carrier angle: trapezoidal integral of the speed from 0 at t = 0 (the contract)."""
    omega = run.carrier_speed
    theta = np.zeros(run.n_samples)
    np.cumsum(0.5 * (omega[1:] + omega[:-1]) / run.sample_rate_hz, out=theta[1:])
    return theta


def fit(run: orbitsr.Run, labels) -> dict[str, np.ndarray]:
    """Least squares of ``z + i*y`` on ``exp(+-i*q*theta_C)`` columns (and a constant)."""
    w = run.sun_z + 1j * run.sun_y
    theta = _theta(run)
    cols, keys = [], []
    for lab in labels:
        q = pg.ORDERS[lab]
        if q == 0:
            cols.append(np.ones_like(theta))
            keys.append((lab, 0))
        else:
            cols += [np.exp(1j * q * theta), np.exp(-1j * q * theta)]
            keys += [(lab, 0), (lab, 1)]
    ok = np.isfinite(w)
    sol = np.linalg.lstsq(np.array(cols).T[ok], w[ok], rcond=None)[0]
    out = {lab: np.zeros(2, complex) for lab in labels}
    for (lab, k), x in zip(keys, sol, strict=True):
        out[lab][k] = x
    return out


@pytest.fixture(scope="module")
def quiet(tmp_path_factory):
    """Noise-free cases covering both file options (um storage, speed ripple)."""
    out = tmp_path_factory.mktemp("pg")
    ops = {"train": [pg.OperatingPoint(22.1, -200.0)], "heldout": [pg.OperatingPoint(14.7, 200.0)]}
    return {
        eff: pg.make_case("withheld", eff, 3, out, seconds=SECONDS, noise=False, **ops)
        for eff in ("structural_flexibility", "sun_spline_coupling", "planet_runout")
    }


def _pairs(cases):
    return [p for c in cases.values() for p in c.train + c.heldout]


def test_files_open_in_si(quiet):
    units, speeds = set(), set()
    for pair in _pairs(quiet):
        for side in ("measured", "simulated"):
            run = orbitsr.open_run(getattr(pair, side))
            info = pair.truth["files"][side]
            units.add(info["sun_units"])
            speeds.add(info["speed"])
            assert run.source == side
            assert run.n_samples == pair.truth["n_samples"]
            assert 1e-6 < np.nanmax(np.abs(run.sun_z)) < 1e-3  # m, whatever was stored
            w = pair.op.rpm * 2 * np.pi / 60
            assert np.mean(run.carrier_speed) == pytest.approx(w, rel=4e-3)
            assert run["/planet_bearing/tangential"].shape == (run.n_samples, 3, 2, 6)
            assert np.median(run["/loads/torque"]) == pytest.approx(pair.op.torque_kNm * 1e3)
    assert units == {"m", "um"} and speeds == {"constant", "fluctuating"}


def test_least_squares_recovers_truth(quiet):
    for pair in _pairs(quiet):
        comps = pair.truth["components"]
        for side in ("measured", "simulated"):
            got = fit(orbitsr.open_run(getattr(pair, side)), list(comps))
            scale = max(abs(x) for c in comps.values() for x in c[side])
            for lab, c in comps.items():
                err = np.abs(got[lab] - np.array(c[side]))
                assert np.all(err <= 1e-9 * scale), (pair.measured, side, lab, err / scale)
                # each line on its own too, down to the smallest sideband
                assert np.all(err <= 1e-7 * np.abs(c[side]) + 1e-15), (side, lab)


def test_contributions_sum_to_components(quiet):
    for pair in _pairs(quiet):
        for side, contrib in pair.truth["contributions"].items():
            total = {}
            for eff, labels in contrib.items():
                if eff == "structural_flexibility":
                    continue
                for lab, fb in labels.items():
                    total[lab] = total.get(lab, 0) + np.array(fb)
            for lab, c in pair.truth["components"].items():
                np.testing.assert_allclose(total.get(lab, 0), c[side], atol=1e-18)


def test_withheld_lines_absent_from_simulation(quiet):
    for pair in _pairs(quiet):
        sim = fit(orbitsr.open_run(pair.simulated), list(pair.truth["components"]))
        meas = fit(orbitsr.open_run(pair.measured), list(pair.truth["components"]))
        case = next(c for c in quiet.values() if pair in c.train + c.heldout)
        if case.withheld == "sun_spline_coupling":
            assert abs(sim["sun_2p"][0]) < 1e-14 < 1e-6 < abs(meas["sun_2p"][0])
        if case.withheld == "planet_runout":
            assert np.all(np.abs(sim["planet_runout"]) < 1e-14)
            assert np.all(np.abs(meas["planet_runout"]) > 1e-7)
        if case.withheld == "structural_flexibility":
            # rigid model: no 2p in the orbit, but the moment is still in /loads
            assert abs(sim["main_shaft_2p"][0]) < 1e-14 < 1e-6 < abs(meas["main_shaft_2p"][0])
            run = orbitsr.open_run(pair.simulated)
            assert np.ptp(run["/loads/bending_y"]) > 1e4
            assert "structural_flexibility" not in pair.truth["contributions"]["simulated"]


def test_offset_only_shifts_by_q_delta(tmp_path):
    case = pg.make_case(
        "offset_only",
        None,
        1,
        tmp_path,
        seconds=10.0,
        noise=False,
        train=[pg.OperatingPoint(22.1, 0.0)],
        heldout=[pg.OperatingPoint(14.7, 200.0)],
    )
    delta = case.truth["delta_rad"]
    assert np.deg2rad(10) <= abs(delta) <= np.deg2rad(25)
    for pair in case.train + case.heldout:
        for lab, c in pair.truth["components"].items():
            q = c["order"]
            for k, sign in ((0, -1), (1, +1)):
                m, s = c["measured"][k], c["simulated"][k]
                if abs(m) == 0:
                    continue
                assert abs(s / m) == pytest.approx(1.0, abs=0.021)
                d = np.angle(s / m * np.exp(-1j * sign * q * delta))
                assert abs(d) <= 0.0101, (lab, k, d)


def test_spurious_lines_drawn_per_pair(tmp_path):
    case = pg.make_case(
        "spurious_only",
        None,
        2,
        tmp_path,
        seconds=10.0,
        noise=False,
        train=[pg.OperatingPoint(22.1, 0.0)],
        heldout=[pg.OperatingPoint(14.7, 0.0)],
    )
    spur = [p.truth["model_errors"]["spurious"] for p in case.train + case.heldout]
    assert set(spur[0]) == {"main_shaft_4p", "main_shaft_6p", "main_shaft_8p"}
    for lab in spur[0]:
        assert 0.5e-6 <= abs(spur[0][lab][0]) <= 2e-6
        assert spur[0][lab][0] != spur[1][lab][0]
    # and they are in the simulated file: the 8p exists only there
    got = fit(orbitsr.open_run(case.train[0].simulated), list(case.train[0].truth["components"]))
    assert got["main_shaft_8p"][0] == pytest.approx(spur[0]["main_shaft_8p"][0], rel=1e-9)
    assert case.train[0].truth["components"]["main_shaft_8p"]["measured"] == (0j, 0j)


def test_measured_noise_is_coloured(tmp_path):
    case = pg.make_case(
        "withheld",
        "gravity",
        0,
        tmp_path,
        seconds=120.0,
        train=[pg.OperatingPoint(22.1, 0.0)],
        heldout=[],
    )
    pair = case.train[0]
    run = orbitsr.open_run(pair.measured)
    theta = _theta(run)
    w = run.sun_z + 1j * run.sun_y
    for lab, c in pair.truth["components"].items():
        e = np.exp(1j * pg.ORDERS[lab] * theta)
        w = w - c["measured"][0] * e - c["measured"][1] * np.conj(e)
    nz = pair.truth["noise"]["measured"]
    for k, x in enumerate((w.imag, w.real)):  # y, z
        x = x[np.isfinite(x)]
        sd = np.hypot(nz["white_m"][k], nz["ar1_sd_m"][k])
        assert np.std(x) == pytest.approx(sd, rel=0.15)
        # 0.1 s apart white noise is uncorrelated; the AR(1) part is not
        r = np.corrcoef(x[:-10], x[10:])[0, 1]
        assert r > 0.5 * nz["ar1_sd_m"][k] ** 2 / sd**2 * np.exp(-0.1 / nz["ar1_tau_s"])
