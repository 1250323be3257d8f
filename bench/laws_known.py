"""Known laws on data orbitsr did not make: tests/independent/lawgen.py, several seeds.

Usage: ``python bench/laws_known.py [--seeds N] [--seconds S]``. For every
case of the independent generator: whether the selected law has the true
form, the held-out prediction error (µm, at an operating point 50 % beyond
the fitted range) against the law's own leave-one-run-out error, and the
same for the naive law a user would fit by hand (a straight line through
the amplitudes), medians over seeds.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import tempfile
from pathlib import Path

import numpy as np
import sympy as sp

import orbitsr

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests" / "independent"))
import lawgen

CASES = ("constant", "linear", "phasor_sum", "quadratic", "saturating", "two_variables")


def same_form(case: str, expr: sp.Expr, sel_quantity: str) -> bool:
    f, t = sp.symbols("non_torque_load_kN torque_kNm", real=True)
    if case == "constant":
        return not expr.free_symbols
    if case == "linear":
        return sp.Poly(expr, f).degree() == 1 if expr.is_polynomial(f) else False
    if case == "phasor_sum":
        return sel_quantity == "phasor"
    if case == "quadratic":
        e = sp.expand(expr)
        return e.is_polynomial(f) and sp.Poly(e, f).degree() == 2
    if case == "saturating":
        num, den = sp.fraction(sp.together(expr))
        return num.is_polynomial(t) and den.is_polynomial(t) and sp.Poly(den, t).degree() == 1
    e = sp.expand(expr)
    return e.is_polynomial(f, t) and sp.Poly(e, f, t).total_degree() == 1


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--seeds", type=int, default=3)
    parser.add_argument("--seconds", type=float, default=120.0)
    args = parser.parse_args()
    print(f"{'case':14s} {'form ok':>8s} {'held-out err µm':>16s} {'LOO µm':>8s} {'line µm':>8s}")
    for case in CASES:
        law = lawgen.LAWS[case]
        ok, err, loo, naive = 0, [], [], []
        for seed in range(args.seeds):
            with tempfile.TemporaryDirectory() as tmp:
                files = lawgen.make_runs(case, tmp, seconds=args.seconds, seed=seed)
                fitted = [f for f in files if "heldout" not in f.name]
                res = orbitsr.laws(fitted, components=[law.target])
                sel = res.law(law.target).selected
                truth = json.loads(files[-1].with_suffix(".truth.json").read_text())
                op, amp = truth["operating_point"], truth["law"]["amplitude_m"]
                pred = res.predict(law.target, **{v: op[v] for v in res.variables})
                ok += same_form(case, sel.expression, sel.quantity)
                err.append(abs(pred - amp) * 1e6)
                loo.append(sel.loo_rmse_m * 1e6)
                # the hand fit: least squares line (plane) through the amplitudes
                data = res.law(law.target).data
                x = np.column_stack([np.ones(len(fitted)), res.table.matrix()])
                coef, *_ = np.linalg.lstsq(x, data.amplitude_m, rcond=None)
                xo = np.array([1.0, *[op[v] for v in res.variables]])
                naive.append(abs(float(xo @ coef) - amp) * 1e6)
        print(
            f"{case:14s} {ok:>4d}/{args.seeds:<3d} {statistics.median(err):16.3f} "
            f"{statistics.median(loo):8.3f} {statistics.median(naive):8.3f}"
        )


if __name__ == "__main__":
    main()
