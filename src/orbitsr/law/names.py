"""Laws as an engineer writes them: µm against the variables' own units, short symbols.

``orbitsr.laws`` fits amplitudes in metres against kN, kN·m and rpm; printed
as they are (``1.1932e-9*(non_torque_load_kN + 45.811)**2 + 1.5584e-5``) they
cannot be pasted into a report. Here a law reads ``A = 0.0298·√(F² + 2.32e4) µm``
(F in kN), and a form ``a·√(F² + c)``.
"""

from __future__ import annotations

from typing import Any

import sympy as sp
from sympy.printing.str import StrPrinter

__all__ = [
    "SYMBOLS",
    "UNITS",
    "amplitude_symbol",
    "amplitude_text",
    "describe",
    "form_text",
    "law_text",
    "legend",
    "packed_letters",
    "pretty",
    "range_text",
    "symbol",
    "tree_text",
]

# each operating variable's symbol and unit
SYMBOLS = {
    "non_torque_load_kN": "F",
    "torque_kNm": "T",
    "speed_rpm": "n",
    "bending_1p_kNm": "M",
}
UNITS = {
    "non_torque_load_kN": "kN",
    "torque_kNm": "kN·m",
    "speed_rpm": "rpm",
    "bending_1p_kNm": "kN·m",
}
_SUPERSCRIPT = str.maketrans("0123456789-", "⁰¹²³⁴⁵⁶⁷⁸⁹⁻")


def symbol(name: str) -> str:
    return SYMBOLS.get(name, name)


class _Printer(StrPrinter):
    """sympy's str printer with ·, ², √(…), |…| and e^(…)."""

    def _print_Mul(self, expr: sp.Mul) -> str:
        return str(super()._print_Mul(expr)).replace("*", "·")

    def _print_Pow(self, expr: sp.Pow, rational: bool = False) -> str:
        base, exp = expr.as_base_exp()
        b = self.parenthesize(base, 100) if not base.is_Symbol else self._print(base)
        if exp == sp.Rational(1, 2):
            return f"√({self._print(base)})"
        if exp == -sp.Rational(1, 2):
            return f"1/√({self._print(base)})"
        if exp.is_Integer and exp > 0:
            return b + str(int(exp)).translate(_SUPERSCRIPT)
        if exp == -1:
            return f"1/{b}"
        if exp.is_Integer:
            return f"1/{b}{str(int(-exp)).translate(_SUPERSCRIPT)}"
        return str(super()._print_Pow(expr, rational))

    def _print_Abs(self, expr: sp.Abs) -> str:
        return f"|{self._print(expr.args[0])}|"

    def _print_exp(self, expr: sp.Expr) -> str:
        return f"e^({self._print(expr.args[0])})"

    def _print_Float(self, expr: sp.Float) -> str:
        return _number(float(expr))


def _number(v: float) -> str:
    """Four significant digits; powers of ten as ``2.32e4`` beyond 1e5 or below 1e-3."""
    a = abs(v)
    if a == 0 or 1e-3 <= a < 1e5:
        text = f"{v:.4g}"
        return f"{float(text):.0f}" if "e" in text else text
    mant, ex = f"{v:.3e}".split("e")
    return f"{float(mant):.4g}e{int(ex)}"


def pretty(expr: sp.Expr) -> str:
    """``expr`` in one line with ·, ², √ and |…|."""
    return str(_Printer().doprint(expr))


def _short_names(expr: sp.Expr, variables: list[str]) -> sp.Expr:
    sub = {}
    for v in variables:
        sub[sp.Symbol(v, real=True)] = sp.Symbol(symbol(v), real=True)
        sub[sp.Symbol(v)] = sp.Symbol(symbol(v), real=True)
    return expr.xreplace(sub)


def _in_um(expr_m: sp.Expr) -> sp.Expr:
    """``expr_m`` (m) in µm. A bare square root or absolute value takes the factor
    inside (``√(1.956e-4·F² − 0.02241·F + 0.6419)``, not ``1e6·√(1.956e-16·F² − …)``);
    anything else takes it outside, where a number distributes over a sum."""
    um = sp.Float(1e6, 15)
    if isinstance(expr_m, sp.Pow) and expr_m.exp == sp.Rational(1, 2):
        return sp.sqrt(sp.expand(um**2 * expr_m.base))
    if isinstance(expr_m, sp.Abs):
        return sp.Abs(sp.expand(um * expr_m.args[0]))
    return expr_m * um


def law_text(expr_m: sp.Expr, variables: list[str], digits: int = 4) -> str:
    """The law in µm with short variable names: ``0.0298·√(F² + 2.32e4)``."""
    um = _short_names(_in_um(expr_m), variables)
    um = um.xreplace({f: sp.Float(f, digits) for f in um.atoms(sp.Float)})
    return pretty(um)


def form_text(form_expr: sp.Expr, variables: list[str]) -> str:
    """A form with constants c0, c1, … written a, b, c, d: ``a·√(F² + c)``."""
    letters = {
        sp.Symbol(f"c{i}", real=True): sp.Symbol("abcdefgh"[i], real=True) for i in range(8)
    }
    return pretty(_short_names(form_expr.xreplace(letters), variables))


def range_text(name: str, lo: float, hi: float) -> str:
    """``F from −200 to 200 kN``."""
    return f"{symbol(name)} from {_number(lo)} to {_number(hi)} {UNITS.get(name, '')}".strip()


def legend(variables: list[str]) -> str:
    """``F = non_torque_load_kN (kN), T = torque_kNm (kN·m)``."""
    return ", ".join(f"{symbol(v)} = {v} ({UNITS.get(v, '?')})" for v in variables)


def tree_text(tree: tuple, variables: list[str], values: list[float] | None = None) -> str:
    """A form's tree as written, constants a, b, c, … in order: ``a + b·F²``; with
    ``values`` (in that order) the law itself: ``7.991 + 5.003e-4·F²``."""
    letters = iter("abcdefgh" if values is None else [_number(v) for v in values])

    def atom(t: tuple) -> bool:
        return t[0] in ("c", "x") or (t[0] == "u" and t[1] in ("sqrt", "abs", "exp"))

    def go(t: tuple) -> str:
        kind = t[0]
        if kind == "c":
            return next(letters)
        if kind == "x":
            return symbol(variables[t[1]])
        if kind == "u" and t[1] == "sq" and t[2][0] == "u" and t[2][1] == "sq":
            base = t[2][2]
            return f"{go(base)}⁴" if atom(base) else f"({go(base)})⁴"
        if kind == "u":
            inner = go(t[2])
            wrapped = inner if atom(t[2]) else f"({inner})"
            return {
                "sq": f"{wrapped}²",
                "sqrt": f"√({inner})",
                "abs": f"|{inner}|",
                "exp": f"e^({inner})",
                "inv": f"1/{wrapped}",
            }[t[1]]
        left, right = go(t[2]), go(t[3])
        if t[1] == "+":
            return f"{left} + {right}"
        par = lambda s, sub, ops: f"({s})" if sub[0] == "b" and sub[1] in ops else s  # noqa: E731
        if t[1] == "*":
            return f"{par(left, t[2], '+')}·{par(right, t[3], '+')}"
        return f"{par(left, t[2], '+')}/{par(right, t[3], '+*/')}"

    return go(tree)


def packed_letters(form: Any) -> list[str]:
    """The letter :func:`tree_text` gives each constant, in the packed order of the
    fit (intercept, each term's scale, then the inner constant)."""
    from orbitsr.law.forms import C, n_constants, summands

    letters = iter("abcdefgh")
    intercept: list[str] = []
    scales: list[str] = []
    inner: list[str] = []
    for part in summands(form.tree):
        if part == C:
            intercept.append(next(letters))
            continue
        scales.append(next(letters))
        inner += [next(letters) for _ in range(n_constants(part[3]))]
    return intercept + scales + inner


def amplitude_text(fitted: Any, variables: list[str], unit: float = 1.0) -> str:
    """A fitted form's law in µm as its tree reads: ``7.991 + 5.003e-4·F²`` (the
    form is fitted in µm; ``unit`` multiplies its outer constants)."""
    letters = packed_letters(fitted.form)
    packed = list(fitted.packed)
    n_outer = len(fitted.outer)
    by_letter = {
        letter: v * (unit if k < n_outer else 1.0)
        for k, (letter, v) in enumerate(zip(letters, packed, strict=True))
    }
    return tree_text(fitted.form.tree, variables, [by_letter[c] for c in sorted(by_letter)])


def describe(cand: Any, variables: list[str]) -> str:
    """A candidate's form in words for a message: its form if it has one, else the law."""
    fitted = getattr(cand, "fitted", None)
    if fitted is not None:
        return tree_text(fitted.form.tree, variables)
    if getattr(cand, "quantity", "") == "phasor" and cand.exponents is not None:
        monos = [
            sp.Mul(
                *[sp.Symbol(symbol(v), real=True) ** e for v, e in zip(variables, ex, strict=True)]
            )
            for ex in cand.exponents
        ]
        inner = " + ".join(
            f"{'abcdef'[i].upper()}{'·' + pretty(m) if m != 1 else ''}"
            for i, m in enumerate(monos)
        )
        return f"|{inner}| (complex A, B, C)"
    return law_text(cand.expression, variables)


def amplitude_symbol(law: dict[str, Any]) -> str:
    """``A_2p`` for a line's law, ``A_2p,backward`` for its smaller whirl's."""
    line = law.get("line", law["component"])
    tail = "" if law["component"] == line else f",{law['whirl']}"
    return "A_" + line.split("_")[-1] + tail
