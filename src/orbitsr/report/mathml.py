"""Equations as MathML (rendered by the browser itself: no script, no CDN)."""

from __future__ import annotations

import sympy as sp
from markupsafe import Markup

__all__ = ["mathml", "paper_equations"]


def _round(expr: sp.Expr, digits: int) -> sp.Expr:
    return expr.xreplace({f: sp.Float(f, digits) for f in expr.atoms(sp.Float)})


def mathml(lhs: str, expr: sp.Expr, *, scale: float = 1.0, digits: int = 4) -> Markup:
    """``lhs = expr`` as a display MathML element; ``scale`` multiplies the expression."""
    body = sp.mathml(_round(sp.expand(expr * scale), digits), printer="presentation")
    head = sp.mathml(sp.Symbol(lhs), printer="presentation")
    return Markup(f'<math display="block">{head}<mo>=</mo>{body}</math>')


def paper_equations() -> list[Markup]:
    """The paper's Eqs. 4-5, symbolic."""
    e_c, e_m, e_s, alpha = sp.symbols("E_C E_M E_S alpha")
    th_c, th_m, th_s = sp.symbols("theta_C theta_M theta_S")
    w_c, w_s, t = sp.symbols("omega_C omega_S t")
    z = (
        e_c * sp.cos(alpha) * sp.cos(w_c * t + th_c)
        + e_m * sp.cos(2 * w_c * t + th_m)
        + e_s * sp.cos(2 * w_s * t + th_s)
    )
    y = (
        e_c * sp.cos(alpha) * sp.sin(w_c * t + th_c)
        + e_m * sp.sin(2 * w_c * t + th_m)
        + e_s * sp.sin(2 * w_s * t + th_s)
    )
    out = []
    for name, expr in (("Sun_Z", z), ("Sun_Y", y)):
        body = sp.mathml(expr, printer="presentation")
        head = sp.mathml(sp.Symbol(name), printer="presentation")
        out.append(Markup(f'<math display="block">{head}<mo>=</mo>{body}</math>'))
    return out
