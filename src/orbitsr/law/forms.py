"""Every law up to a complexity, once: the enumeration of the embedded law engine.

In the spirit of Exhaustive Symbolic Regression (Bartlett, Desmond & Ferreira,
2023): every expression tree over the variables and free constants with the
operators + × ÷, square, sqrt, abs and exp is generated in order of
complexity (nodes, counted as PySR counts them). Duplicates are kept out while
generating rather than removed afterwards, by rules that each remove only
trees another tree already spans:

- a subtree of constants alone is one constant (``c·c`` and ``exp(c)`` are ``c``);
- + and × are flattened to the right and their operands sorted, with the
  constant first; a sum holds at most one constant summand and a product at
  most one constant factor (``c·(c·x)`` is ``c·x``);
- − is not generated: free constants carry every sign (``c + c·x``);
- ``x/c`` is ``c·x``, ``(c·h)/g`` is ``c·(h/g)``, ``(a/b)/d`` and ``a/(b/d)``
  are one quotient;
- unary operators do not nest where the result is another operator or the
  identity: ``sqrt(x²) = |x|``, ``(√x)² = |x|``, ``|x²|``, ``exp(exp)``, ``√(e^x)``;
  ``(c·h)²`` is ``c·h²``;
- exp takes only a scaled argument ``exp(c·h)``: its argument must be
  dimensionless, and the variables carry units (kN, kN·m, rpm);
- for the same reason a law is a sum of scaled terms ``c₀ + c₁·h₁ + …`` and
  within any inner sum at most one summand is unscaled (``x + c``, not
  ``x + x²``).

A law's constants are then either *outer* (the intercept and each term's
scale, solved exactly by weighted least squares) or *inner* (inside a term;
at most one per law, fitted by a global one-dimensional search). Sympy's
canonical form removes what the rules miss (:func:`skeleton`).
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
from collections.abc import Iterator
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path

import numpy as np
import sympy as sp

__all__ = ["C", "Form", "Tree", "cached_forms", "enumerate_forms", "n_symbols"]

# A tree is a tuple: ("c",) a free constant, ("x", i) variable i,
# ("u", op, child), ("b", op, left, right).  ("u", "inv", h) = 1/h appears only
# in a Form's terms (the term of a summand c/h), never in generated trees.
Tree = tuple
C: Tree = ("c",)
UNARY = ("sq", "sqrt", "abs", "exp")
BINARY = ("+", "*", "/")
MAX_INNER = 1  # inner (nonlinear) constants per law


def n_symbols(n_variables: int) -> int:
    """Symbols a tree's node is drawn from: operators, variables, the constant."""
    return len(UNARY) + len(BINARY) + n_variables + 1


def _key(t: Tree) -> str:
    return "" if t == C else repr(t)


def _has_var(t: Tree) -> bool:
    if t[0] == "x":
        return True
    if t[0] == "u":
        return _has_var(t[2])
    if t[0] == "b":
        return _has_var(t[2]) or _has_var(t[3])
    return False


def n_constants(t: Tree) -> int:
    """How many free constants ``t`` holds."""
    if t[0] == "c":
        return 1
    if t[0] == "x":
        return 0
    if t[0] == "u":
        return n_constants(t[2])
    return n_constants(t[2]) + n_constants(t[3])


def size(t: Tree) -> int:
    """Complexity: the number of nodes."""
    if t[0] in ("c", "x"):
        return 1
    if t[0] == "u":
        return 1 + size(t[2])
    return 1 + size(t[2]) + size(t[3])


def summands(t: Tree) -> Iterator[Tree]:
    """The operands of a right-flattened sum (``t`` itself if it is no sum)."""
    while t[0] == "b" and t[1] == "+":
        yield t[2]
        t = t[3]
    yield t


def _scaled(t: Tree) -> bool:
    """A constant, ``c·h`` or ``c/h``: a summand whose scale is a free constant."""
    return t == C or (t[0] == "b" and t[1] in "*/" and t[2] == C)


def _term(s: Tree) -> Tree:
    """The term of a scaled summand: ``h`` of ``c·h``, ``1/h`` of ``c/h``."""
    return s[3] if s[1] == "*" else ("u", "inv", s[3])


def _nonneg(t: Tree) -> bool:
    return t[0] == "u" and t[1] in ("sq", "sqrt", "abs", "exp")


def _unary_ok(op: str, a: Tree) -> bool:
    if not _has_var(a):
        return False
    inner = a[1] if a[0] == "u" else None
    if op == "sq" and inner in ("sqrt", "abs", "exp"):
        return False
    if op == "sqrt" and inner in ("sq", "sqrt", "exp", "abs"):
        return False
    if op == "abs" and (_nonneg(a) or _scaled(a)):  # |c·h| = c·|h|
        return False
    if op == "exp":
        return a[0] == "b" and a[1] == "*" and a[2] == C
    return not (op in ("sq", "sqrt") and _scaled(a))


def _ordered(op: str, a: Tree, b: Tree) -> bool:
    """Strictly sorted operands of a flattened sum or product, constant first
    (``h + h`` is one scaled ``h``; ``h·h`` is ``h²``)."""
    nxt = b[2] if b[0] == "b" and b[1] == op else b
    return _key(a) < _key(nxt)


def _binary_ok(op: str, a: Tree, b: Tree) -> bool:
    va, vb = _has_var(a), _has_var(b)
    if not (va or vb) or (not va and a != C) or (not vb and b != C):
        return False
    if op == "+":
        if a[0] == "b" and a[1] == "+":
            return False
        terms = [a, *summands(b)]
        if sum(not _scaled(s) for s in terms) > 1 or terms.count(C) > 1:
            return False
        return _ordered("+", a, b)
    if op == "*":
        if b == C or (a[0] == "b" and a[1] == "*"):
            return False
        if b[0] == "b" and b[1] == "*" and b[2] == C:
            return False  # the constant leads the product
        if a == C and b[0] == "b" and (b[1] == "+" or (b[1] == "/" and _scaled(b[2]))):
            return False  # c·(sum) is a sum of scaled terms; c·(c/h) is c/h
        return _ordered("*", a, b)
    # "/"
    if b == C or a == b or _scaled(b) or (_scaled(a) and a != C):
        return False
    if b[0] == "u" and b[1] == "exp":
        return False  # c/exp(c·h) is c·exp(c·h)
    return not ((a[0] == "b" and a[1] == "/") or (b[0] == "b" and b[1] == "/"))


def _inner_constants(t: Tree) -> int:
    """Constants that are not the intercept or a term's scale."""
    total = 0
    for s in summands(t):
        if s == C:
            continue
        total += n_constants(s[3] if _scaled(s) else s)
    return total


@dataclass(frozen=True)
class Form:
    """A law's shape: ``intercept + Σ scale_j · term_j``, with free constants.

    Attributes
    ----------
    tree : Tree
        The whole expression.
    intercept : bool
        Whether it has a constant summand.
    terms : tuple of Tree
        Each scaled summand's term ``h_j`` (its scale is an outer constant).
    complexity : int
        Nodes of the tree.
    """

    tree: Tree
    intercept: bool
    terms: tuple[Tree, ...]
    complexity: int

    @cached_property
    def n_inner(self) -> int:
        return sum(n_constants(h) for h in self.terms)

    @property
    def n_parameters(self) -> int:
        return int(self.intercept) + len(self.terms) + self.n_inner

    def sympy(self, names: list[str]) -> sp.Expr:
        """The form with constants ``c0, c1, …`` numbered left to right."""
        counter = iter(range(10**6))
        symbols = [sp.Symbol(n, real=True) for n in names]
        return to_sympy(self.tree, symbols, lambda: sp.Symbol(f"c{next(counter)}", real=True))


def _as_form(t: Tree) -> Form | None:
    parts = list(summands(t))
    if not all(_scaled(s) for s in parts):
        return None  # units: every term needs a scale
    intercept = C in parts
    terms = tuple(_term(s) for s in parts if s != C)
    return Form(t, intercept, terms, size(t))


def enumerate_forms(n_variables: int, max_complexity: int, max_parameters: int) -> list[Form]:
    """Every law of at most ``max_complexity`` nodes and ``max_parameters`` constants.

    Bottom-up by size; subtrees with more constants than a law may hold, or
    more than :data:`MAX_INNER` inner constants, are never grown.
    """
    by_size: dict[int, list[Tree]] = {1: [C, *(("x", i) for i in range(n_variables))]}
    for n in range(2, max_complexity + 1):
        grown: list[Tree] = []
        for a in by_size[n - 1]:
            if n_constants(a) > MAX_INNER:
                continue
            grown += [("u", op, a) for op in UNARY if _unary_ok(op, a)]
        for i in range(1, n - 1):
            for a in by_size[i]:
                ka = n_constants(a)
                for b in by_size[n - 1 - i]:
                    if ka + n_constants(b) > max_parameters:
                        continue
                    grown += [("b", op, a, b) for op in BINARY if _binary_ok(op, a, b)]
        by_size[n] = [t for t in grown if _inner_constants(t) <= MAX_INNER]
    forms, seen = [], set()
    probe = _probe_points(n_variables)
    for trees in by_size.values():
        for t in trees:
            form = _as_form(t)
            if form is None or form.n_parameters > max_parameters:
                continue
            key = _family(form, probe)
            if key not in seen:  # smallest first: a later equal family is a duplicate
                seen.add(key)
                forms.append(form)
    return forms


def cached_forms(n_variables: int, max_complexity: int, max_parameters: int) -> list[Form]:
    """:func:`enumerate_forms`, kept on disk between processes.

    Enumerating 8 653 forms of three variables takes seconds, every call of a
    new process; the result depends only on the arguments and this module, so
    it is stored (as JSON trees, keyed by a hash of this file) under
    ``$ORBITSR_CACHE`` or ``~/.cache/orbitsr`` (``ORBITSR_CACHE=off``: never).
    A cache that cannot be read or written is ignored.
    """
    path = _cache_path(n_variables, max_complexity, max_parameters)
    if path is not None:
        with contextlib.suppress(OSError, ValueError, TypeError, KeyError):
            trees = json.loads(path.read_text())
            forms = [f for t in trees if (f := _as_form(_tuple(t))) is not None]
            if len(forms) == len(trees):
                return forms
    forms = enumerate_forms(n_variables, max_complexity, max_parameters)
    if path is not None:
        with contextlib.suppress(OSError):
            path.parent.mkdir(parents=True, exist_ok=True)
            tmp = path.with_suffix(f".{os.getpid()}.tmp")
            tmp.write_text(json.dumps([f.tree for f in forms]))
            os.replace(tmp, path)
    return forms


def _tuple(t: object) -> Tree:
    if isinstance(t, list):
        return tuple(_tuple(v) for v in t)
    if isinstance(t, (str, int)):
        return t  # type: ignore[return-value]
    raise TypeError(f"not a tree node: {t!r}")


def _cache_path(n_variables: int, max_complexity: int, max_parameters: int) -> Path | None:
    base = os.environ.get("ORBITSR_CACHE")
    if base == "off":
        return None
    if not base:
        xdg = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
        base = os.path.join(xdg, "orbitsr")
    digest = hashlib.blake2b(Path(__file__).read_bytes(), digest_size=8).hexdigest()
    return Path(base) / f"forms-{digest}-{n_variables}-{max_complexity}-{max_parameters}.json"


def _probe_points(n_variables: int) -> np.ndarray:
    rng = np.random.default_rng(12345)
    mag = rng.uniform(0.3, 2.0, size=(24, n_variables))
    return mag * np.where(np.arange(24)[:, None] % 3 == 0, -1.0, 1.0)


def _family(form: Form, probe: np.ndarray) -> tuple[object, ...]:
    """What the form spans, numerically: the rules' blind spots (``x/√x`` is
    ``√x``) give equal keys. Each term is evaluated at probe points (both
    signs, inner constant at two values), normalised up to its scale."""
    cols = []
    with np.errstate(all="ignore"):
        for h in form.terms:
            v = np.concatenate([evaluate(h, probe, 0.7), evaluate(h, probe, -1.3)])
            v = np.broadcast_to(v, (2 * probe.shape[0],)).astype(float)
            finite = np.isfinite(v)
            scale = np.max(np.abs(v[finite])) if finite.any() else 1.0
            v = np.where(finite, v / (scale or 1.0), 9.0)
            first = v[np.flatnonzero(np.abs(v) > 1e-9)[:1]]
            if first.size and first[0] < 0:
                v = -v
            cols.append(tuple(np.round(v, 4)))
    return (form.intercept, tuple(sorted(cols)))


def to_sympy(t: Tree, symbols: list[sp.Symbol], constant: object) -> sp.Expr:
    """``t`` as a sympy expression; ``constant()`` gives each constant in turn."""
    kind = t[0]
    if kind == "c":
        return constant()  # type: ignore[operator]
    if kind == "x":
        return symbols[t[1]]
    if kind == "u":
        a = to_sympy(t[2], symbols, constant)
        ops = {"sq": a**2, "sqrt": sp.sqrt(a), "abs": sp.Abs(a), "exp": sp.exp(a), "inv": 1 / a}
        return ops[t[1]]
    a = to_sympy(t[2], symbols, constant)
    b = to_sympy(t[3], symbols, constant)
    return {"+": a + b, "*": a * b, "/": a / b}[t[1]]


def evaluate(t: Tree, x: np.ndarray, theta: np.ndarray | float) -> np.ndarray:
    """``t`` at the columns of ``x`` (runs × variables), its one constant = ``theta``.

    ``theta`` may be an array of shape (G, 1), giving a (G, runs) result: every
    grid value at once.
    """
    kind = t[0]
    if kind == "c":
        return np.asarray(theta, float)
    if kind == "x":
        return x[:, t[1]]
    if kind == "u":
        a = evaluate(t[2], x, theta)
        op = t[1]
        if op == "sq":
            return a * a
        if op == "sqrt":
            return np.sqrt(a)  # nan below zero: that constant is not in the law's domain
        if op == "abs":
            return np.abs(a)
        if op == "inv":
            return 1.0 / a
        return np.exp(np.clip(a, -700.0, 700.0))
    a = evaluate(t[2], x, theta)
    b = evaluate(t[3], x, theta)
    if t[1] == "+":
        return a + b
    if t[1] == "*":
        return a * b
    return a / b
