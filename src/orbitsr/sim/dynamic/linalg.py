"""Small dense linear algebra for the step loop, written out (numba).

Plain loops rather than BLAS and LAPACK, so that a run's rounding is the same
on every machine (no dispatch to CPU-specific kernels): the bundled dynamic
run is regenerated and compared bit for bit. For the 18 × 18 systems of the
GRC stage they are also faster than the library calls' overhead.
"""

from __future__ import annotations

import numpy as np
from numba import njit

__all__ = ["_dot", "_mv", "_solve"]


@njit(cache=True)
def _mv(a: np.ndarray, x: np.ndarray) -> np.ndarray:
    """a @ x by plain loops: the same rounding on every machine (no BLAS dispatch)."""
    n = x.size
    out = np.zeros(a.shape[0])
    for i in range(a.shape[0]):
        acc = 0.0
        for j in range(n):
            acc += a[i, j] * x[j]
        out[i] = acc
    return out


@njit(cache=True)
def _dot(a: np.ndarray, b: np.ndarray) -> float:
    acc = 0.0
    for i in range(a.size):
        acc += a[i] * b[i]
    return acc


@njit(cache=True)
def _solve(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Gaussian elimination with partial pivoting (a is overwritten).

    Written out rather than LAPACK so that a run regenerates bit for bit on
    any machine (the bundled dataset's test compares them exactly).
    """
    n = b.size
    x = b.copy()
    for k in range(n):
        piv = k
        big = abs(a[k, k])
        for i in range(k + 1, n):
            if abs(a[i, k]) > big:
                big = abs(a[i, k])
                piv = i
        if piv != k:
            for j in range(n):
                a[k, j], a[piv, j] = a[piv, j], a[k, j]
            x[k], x[piv] = x[piv], x[k]
        inv = 1.0 / a[k, k]
        for i in range(k + 1, n):
            m = a[i, k] * inv
            if m != 0.0:
                for j in range(k + 1, n):
                    a[i, j] -= m * a[k, j]
                x[i] -= m * x[k]
    for k in range(n - 1, -1, -1):
        acc = x[k]
        for j in range(k + 1, n):
            acc -= a[k, j] * x[j]
        x[k] = acc / a[k, k]
    return x
