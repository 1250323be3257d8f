"""Equations as MathML (rendered by the browser itself: no script, no CDN)."""

from __future__ import annotations

import html

import sympy as sp
from markupsafe import Markup

__all__ = ["mathml", "paper_equations"]


def _round(expr: sp.Expr, digits: int) -> sp.Expr:
    return expr.xreplace({f: sp.Float(f, digits) for f in expr.atoms(sp.Float)})


def _names(expr: sp.Expr) -> tuple[sp.Expr, dict[str, str]]:
    """``expr`` with each variable sympy would misread replaced by a placeholder.

    sympy prints ``a_b`` as a with subscript b, right for ``theta_C``, wrong for
    ``non_torque_load_kN`` ("non" with the subscript "torque_load_kN") or
    ``rpm2``; such a name is written whole, upright (placeholder -> MathML).
    """
    out: dict[str, str] = {}
    swap = {}
    for k, sym in enumerate(sorted(expr.free_symbols, key=str)):
        name = str(sym)
        head, _, sub = name.partition("_")
        subscripted = sub and "_" not in sub and len(head) <= 5 and head.isalpha()
        if subscripted or (name.isalpha() and len(name) <= 5):
            continue
        token = "Zorbitsrname" + "abcdefghijklmnopqrstuvwxyz"[k % 26] * (1 + k // 26)
        swap[sym] = sp.Symbol(token, **sym.assumptions0)
        out[f"<mi>{token}</mi>"] = f'<mi mathvariant="normal">{html.escape(name)}</mi>'
    return (expr.xreplace(swap) if swap else expr), out


def _print(expr: sp.Expr, names: dict[str, str]) -> str:
    text = sp.mathml(expr, printer="presentation")
    for token, whole in names.items():
        text = text.replace(token, whole)
    return text


def _inline(body: str) -> str:
    return f'<math display="inline">{body}</math>'


def mathml(lhs: str, expr: sp.Expr, *, scale: float = 1.0, digits: int = 4) -> Markup:
    """``lhs = expr`` as MathML that wraps: one inline element per term.

    Browsers never break a MathML line, so a ten-term equation in one
    ``<math>`` is wider than the page; separate elements (``= a``, ``+ b``,
    ``− c``) break between terms like words. ``scale`` multiplies the expression.
    """
    expr, names = _names(sp.sympify(expr))
    expanded = _round(sp.expand(expr * scale), digits)
    head = sp.mathml(sp.Symbol(lhs), printer="presentation")
    parts = []
    terms = expanded.as_ordered_terms() if isinstance(expanded, sp.Add) else [expanded]
    for k, term in enumerate(terms):  # the order sympy prints them in
        negative = term.could_extract_minus_sign()
        body = _print(-term if negative else term, names)
        sign = "−" if negative else ("+" if k else "")
        prefix = f"{head}<mo>=</mo>" if k == 0 else ""
        parts.append(_inline(f"{prefix}{f'<mo>{sign}</mo>' if sign else ''}{body}"))
    return Markup(f'<span class="terms">{" ".join(parts)}</span>')


def paper_equations() -> list[Markup]:
    """The paper's Eqs. 4-5, symbolic."""
    e_c, e_m, e_s, alpha = sp.symbols("E_C E_M E_S alpha")
    th_c, th_m, th_s = sp.symbols("theta_C theta_M theta_S")
    w_c, w_s, t = sp.symbols("omega_C omega_S t")
    # lists, not sums: sympy would reorder the terms; the paper's order is E_C, E_M, E_S
    z = [
        e_c * sp.cos(alpha) * sp.cos(w_c * t + th_c),
        e_m * sp.cos(2 * w_c * t + th_m),
        e_s * sp.cos(2 * w_s * t + th_s),
    ]
    y = [
        e_c * sp.cos(alpha) * sp.sin(w_c * t + th_c),
        e_m * sp.sin(2 * w_c * t + th_m),
        e_s * sp.sin(2 * w_s * t + th_s),
    ]
    out = []
    for name, terms in (("Sun_Z", z), ("Sun_Y", y)):
        head = sp.mathml(sp.Symbol(name), printer="presentation") + "<mo>=</mo>"
        parts = [
            _inline(f"{'<mo>+</mo>' if k else head}{sp.mathml(term, printer='presentation')}")
            for k, term in enumerate(terms)
        ]
        out.append(Markup(f'<span class="terms">{" ".join(parts)}</span>'))
    return out
