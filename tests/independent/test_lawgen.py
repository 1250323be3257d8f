"""Self-checks of the independent law generator, with numpy and h5py only.

The files are read back with h5py (units converted here, not by orbitsr), the carrier
angle is integrated from the written speed, and the phasors are fitted by plain least
squares at the known orders. Only :func:`test_orbitsr_opens_every_file` calls orbitsr,
to prove the files follow the run-file contract.
"""

from __future__ import annotations

import json
from pathlib import Path

import h5py
import numpy as np
import pytest

from tests.independent import lawgen as lg

SECONDS = 120.0
NOISE_UM = 2.0
SUN_SCALE = {"m": 1.0, "um": 1e-6, "mm": 1e-3}
TORQUE_SCALE = {"N·m": 1.0, "kN·m": 1e3}
EXTRA_ORDERS = (3.0, 4.0)  # lines the generator never writes: must fit to ~0


def read(path: Path) -> dict:
    """Read a run file with h5py: SI sun displacements, speed (rpm), torque (N*m)."""
    with h5py.File(path, "r") as f:
        su = f["sun/y"].attrs["units"]
        assert f["sun/z"].attrs["units"] == su
        assert f["speed/main_shaft"].attrs["units"] == "rpm"
        return {
            "y": f["sun/y"][()] * SUN_SCALE[su],
            "z": f["sun/z"][()] * SUN_SCALE[su],
            "rpm": f["speed/main_shaft"][()],
            "torque_Nm": f["loads/torque"][()] * TORQUE_SCALE[f["loads/torque"].attrs["units"]],
            "fs": float(f.attrs["sample_rate_hz"]),
            "F": float(f.attrs["non_torque_load_kN"]),
        }


def fit(run: dict, labels) -> tuple[dict, np.ndarray]:
    """Least squares of ``z + i*y`` on ``exp(+-i*q*theta_C)`` (and a constant).

    Returns the ``(F, B)`` phasor per label (float keys for extra orders) and the
    complex residual.
    """
    w = run["z"] + 1j * run["y"]
    theta = lg.carrier_angle(run["rpm"], run["fs"])
    cols, keys = [np.ones_like(theta, complex)], [("dc", 0)]
    for lab in labels:
        q = lg.ORDERS.get(lab, lab)
        if q == 0:
            continue
        cols += [np.exp(1j * q * theta), np.exp(-1j * q * theta)]
        keys += [(lab, 0), (lab, 1)]
    a = np.array(cols)
    # normal equations by einsum (no multithreaded BLAS: fast on a busy machine too)
    gram = np.einsum("kn,jn->kj", a.conj(), a)
    sol = np.linalg.solve(gram, np.einsum("kn,n->k", a.conj(), w))
    out = {lab: np.zeros(2, complex) for lab, _ in keys}
    for (lab, k), x in zip(keys, sol, strict=True):
        out[lab][k] = x
    return out, w - np.einsum("k,kn->n", sol, a)


def truth_of(path: Path) -> dict:
    return json.loads(path.with_suffix(".truth.json").read_text())


def law_value(expr: str, op: dict) -> float:
    """Evaluate a law string with numpy (no sympy needed)."""
    return float(eval(expr, {"__builtins__": {}, "sqrt": np.sqrt, "exp": np.exp}, dict(op)))


@pytest.fixture(scope="module")
def written(tmp_path_factory) -> dict[str, list[Path]]:
    out = tmp_path_factory.mktemp("lawgen")
    return {
        case: lg.make_runs(case, out / case, seconds=SECONDS, noise_um=NOISE_UM, seed=1)
        for case in lg.LAWS
    }


@pytest.fixture(scope="module")
def fitted(written) -> dict[str, list[dict]]:
    """Per case and run: truth, fitted phasors and residual."""
    res = {}
    labels = [*lg.ORDERS, *EXTRA_ORDERS]
    for case, paths in written.items():
        res[case] = []
        for p in paths:
            ph, resid = fit(read(p), labels)
            res[case].append({"path": p, "truth": truth_of(p), "fit": ph, "resid": resid})
    return res


def test_law_strings_are_the_callables_and_the_phasors():
    rng = np.random.default_rng(0)
    for law in lg.LAWS.values():
        for _ in range(20):
            op = {
                "non_torque_load_kN": rng.uniform(-200, 300),  # amplitudes > 0 here
                "torque_kNm": rng.uniform(100, 550),
                "speed_rpm": rng.uniform(14.7, 29.0),
            }
            args = [op[v] for v in lg.VARIABLES]
            fw, bw = law.evaluate(op)[law.target]
            amp = abs(fw) if law.whirl == "forward" else abs(bw)
            assert (bw if law.whirl == "forward" else fw) == 0
            assert law_value(law.amplitude, op) == pytest.approx(amp, rel=1e-9)
            assert law.amplitude_fn(*args) == pytest.approx(amp, rel=1e-12)
            for lab, (f, b) in law.evaluate(op).items():
                for whirl, x in (("forward", f), ("backward", b)):
                    assert law_value(law.laws[lab][whirl], op) == pytest.approx(abs(x), rel=1e-9)


def test_law_strings_parse_in_sympy():
    sympy = pytest.importorskip("sympy")
    names = set(lg.VARIABLES)
    for law in lg.LAWS.values():
        expr = sympy.sympify(law.amplitude)
        used = {sym.name for sym in expr.free_symbols}
        assert used == (set() if law.name == "constant" else set(law.varies))
        assert used <= names


def test_amplitudes_are_plausible_and_positive():
    for law in lg.LAWS.values():
        for op in [*lg.default_loads(law.name, 8), lg._op(law.heldout)]:
            a = law.amplitude_fn(*(op[v] for v in lg.VARIABLES))
            assert 1e-6 <= a <= 60e-6, (law.name, op, a)


def test_files_follow_the_plan(written):
    for case, paths in written.items():
        assert len(paths) == 9
        assert [p.name for p in paths[:-1]] == [f"{case}_{k:02d}.h5" for k in range(8)]
        assert "heldout" in paths[-1].name
        law = lg.LAWS[case]
        for p in paths:
            t = truth_of(p)
            assert t["heldout"] == (p is paths[-1])
            with h5py.File(p) as f:
                assert f.attrs["format"] == "orbitsr-run"
                assert f.attrs["format_version"] == 1
                assert f["gearbox"].attrs["ring_teeth"] == 99
                assert f["sun"].attrs["frame"] == "carrier"
                assert case in f.attrs["test_case"]
            assert t["law"]["amplitude"] == law.amplitude
        ops = [truth_of(p)["operating_point"] for p in paths]
        outside = False
        for v in lg.VARIABLES:
            vals = [o[v] for o in ops[:-1]]
            if v in law.varies:  # spread over the whole fitted range
                lo, hi = law.varies[v]
                assert min(vals) == lo and max(vals) == hi
                outside |= not lo <= ops[-1][v] <= hi
            else:
                assert set(vals) == {lg.DEFAULT_OP[v]} == {ops[-1][v]}
        assert outside  # the held-out point lies outside the fitted box


def test_operating_channels(written):
    """Speed within +-0.2 % of the run's rpm, torque noisy around its mean, load attr."""
    for paths in written.values():
        for p in paths:
            op = truth_of(p)["operating_point"]
            r = read(p)
            assert np.all(np.abs(r["rpm"] / op["speed_rpm"] - 1) < 2.5e-3)
            assert np.ptp(r["rpm"]) > 1e-3 * op["speed_rpm"]
            tq = r["torque_Nm"] / 1e3
            assert np.mean(tq) == pytest.approx(op["torque_kNm"], rel=1e-3)
            assert np.std(tq) == pytest.approx(0.005 * op["torque_kNm"], rel=0.05)
            assert r["F"] == op["non_torque_load_kN"]


def test_phasors_recovered(fitted):
    """Every written phasor comes back to well within the noise; unwritten lines are ~0."""
    worst = 0.0
    for runs in fitted.values():
        for run in runs:
            comps = run["truth"]["components"]
            for lab in lg.ORDERS:
                c = comps.get(lab)
                true = (
                    np.zeros(2, complex)
                    if c is None
                    else np.array(
                        [complex(c[w]["re"], c[w]["im"]) for w in ("forward", "backward")]
                    )
                )
                err = np.abs(run["fit"][lab] - true)
                worst = max(worst, err.max())
            for q in EXTRA_ORDERS:
                assert np.abs(run["fit"][q]).max() < 0.5e-6
    # the AR(1) noise (sd 2 um, rho 0.8) gives standard errors ~0.1 um at 1p, 2 min runs
    assert worst < 0.5e-6


def test_noise_is_coloured_ar1(fitted):
    for runs in fitted.values():
        for run in runs:
            for x in (run["resid"].real, run["resid"].imag):
                assert np.std(x) == pytest.approx(NOISE_UM * 1e-6, rel=0.1)
                rho = np.corrcoef(x[1:], x[:-1])[0, 1]
                assert rho == pytest.approx(lg.RHO, abs=0.03)


def _amplitudes(runs, law) -> tuple[np.ndarray, np.ndarray, list[dict]]:
    k = 0 if law.whirl == "forward" else 1
    meas = np.array([abs(r["fit"][law.target][k]) for r in runs])
    ops = [r["truth"]["operating_point"] for r in runs]
    true = np.array([law_value(law.amplitude, o) for o in ops])
    return meas, true, ops


@pytest.mark.parametrize("case", sorted(lg.LAWS))
def test_amplitude_law_holds_within_noise(fitted, case):
    """The measured amplitudes follow the law string, held-out point included."""
    law = lg.LAWS[case]
    runs = fitted[case]
    meas, true, ops = _amplitudes(runs, law)
    for r, t in zip(runs, true, strict=True):
        assert r["truth"]["law"]["amplitude_m"] == pytest.approx(t, rel=1e-9)
    resid = meas - true
    assert np.max(np.abs(resid)) < 0.4e-6, resid
    # ... and the law is identifiable: a constant amplitude misses by far more
    if case != "constant":
        assert np.max(np.abs(meas[:-1] - meas[:-1].mean())) > 20 * np.max(np.abs(resid))
    x = {v: np.array([o[v] for o in ops[:-1]]) for v in lg.VARIABLES}
    m = meas[:-1]
    ones = np.ones_like(m)
    # refit the law's own family on the 8 fitted runs: coefficients come back
    if case == "linear":
        coef = np.polyfit(x["non_torque_load_kN"], m, 1)[::-1]
        assert coef == pytest.approx([20e-6, 0.05e-6], rel=0.02)
    elif case == "quadratic":
        coef = np.linalg.lstsq(np.c_[ones, x["non_torque_load_kN"] ** 2], m, rcond=None)[0]
        assert coef == pytest.approx([8e-6, 5e-10], rel=0.02)
    elif case == "two_variables":
        coef = np.linalg.lstsq(np.c_[x["torque_kNm"], x["non_torque_load_kN"]], m, rcond=None)[0]
        assert coef == pytest.approx([0.08e-6, 0.03e-6], rel=0.02)
    elif case == "speed_squared":
        coef = np.linalg.lstsq(np.c_[ones, x["speed_rpm"] ** 2], m, rcond=None)[0]
        assert coef == pytest.approx([5e-6, 1.5e-8], rel=0.05)
    elif case == "saturating":  # a*T/(T + b) <=> 1/A = 1/a + (b/a)/T
        inv = np.polyfit(1 / x["torque_kNm"], 1 / m, 1)
        assert 1 / inv[1] == pytest.approx(30e-6, rel=0.03)
        assert inv[0] / inv[1] == pytest.approx(150.0, rel=0.05)
    elif case == "phasor_sum":  # the complex phasor is affine in F: P = A + B*F
        k = 1
        p = np.array([r["fit"][law.target][k] for r in runs[:-1]])
        a, b = np.linalg.lstsq(np.c_[ones, x["non_torque_load_kN"]], p, rcond=None)[0]
        assert abs(a - 40e-6 * np.exp(0.6j)) < 0.2e-6
        assert abs(b - 0.12e-6 * np.exp(2.6j)) < 0.002e-6
    elif case == "constant":
        assert np.ptp(meas) < 0.5e-6


def test_phases_comparable_across_runs(fitted):
    """Runs start at carrier angle 0: a constant phasor has the same phase in every run."""
    for runs in fitted.values():
        b1 = [r["fit"]["sun_2p"][0] for r in runs]
        if runs[0]["truth"]["law"]["component"] == "sun_2p":
            b1 = [r["fit"]["carrier_1p"][1] for r in runs]
        assert np.ptp(np.angle(b1)) < 0.03


def test_noise_free_is_exact(tmp_path):
    paths = lg.make_runs("two_variables", tmp_path, n_runs=3, seconds=20, noise_um=0.0)
    for p in paths:
        ph, resid = fit(read(p), lg.ORDERS)
        assert np.abs(resid).max() < 1e-12
        c = truth_of(p)["components"]["main_shaft_2p"]["forward"]
        assert abs(ph["main_shaft_2p"][0] - complex(c["re"], c["im"])) < 1e-13


def test_arguments_and_determinism(tmp_path):
    loads = [{"non_torque_load_kN": -50}, {"non_torque_load_kN": 50, "torque_kNm": 200}]
    a = lg.make_runs("linear", tmp_path / "a", loads=loads, seconds=5, heldout=False)
    b = lg.make_runs("linear", tmp_path / "b", loads=loads, seconds=5, heldout=False)
    assert [p.name for p in a] == ["linear_00.h5", "linear_01.h5"]
    with h5py.File(a[1]) as fa, h5py.File(b[1]) as fb:
        assert np.array_equal(fa["sun/z"][()], fb["sun/z"][()])
    assert truth_of(a[1])["operating_point"]["torque_kNm"] == 200
    c = lg.make_runs("linear", tmp_path / "c", n_runs=2, seconds=5, heldout={"speed_rpm": 15})
    assert c[-1].name == "linear_heldout.h5"
    assert truth_of(c[-1])["operating_point"]["speed_rpm"] == 15
    with pytest.raises(ValueError, match="unknown case"):
        lg.make_runs("nope", tmp_path)
    with pytest.raises(ValueError, match="unknown operating"):
        lg.make_runs("linear", tmp_path, loads=[{"load": 1.0}])
    assert lg.main(["constant", str(tmp_path / "cli"), "--runs", "2", "--seconds", "3"]) == 0
    assert len(list((tmp_path / "cli").glob("*.h5"))) == 3


def test_orbitsr_opens_every_file(written):
    """The only orbitsr call: the contract's reader accepts every file, in SI."""
    import orbitsr

    for paths in written.values():
        for p in paths:
            run = orbitsr.open_run(p)
            mine = read(p)
            assert run.n_samples == mine["z"].size
            np.testing.assert_allclose(run.sun_z, mine["z"], rtol=1e-12, atol=0)
            np.testing.assert_allclose(run.sun_y, mine["y"], rtol=1e-12, atol=0)
