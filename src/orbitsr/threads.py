"""One BLAS thread for the heavy calls.

orbitsr's linear algebra is tall and skinny (a Gram matrix Φᴴ Φ of a few dozen
columns over a million samples), where a second BLAS thread buys nothing on
an idle machine and, on a shared one, costs a lot: OpenBLAS threads that spin
while another process holds the other core made a 1 h ``discover`` take
16.5 s instead of 2.5 s here (2 cores, another job running). The batch runs
every task this way already.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from typing import ParamSpec, TypeVar

__all__ = ["one_blas_thread"]

P = ParamSpec("P")
R = TypeVar("R")


def one_blas_thread(fn: Callable[P, R]) -> Callable[P, R]:
    """Run ``fn`` with BLAS limited to one thread (restored afterwards)."""

    @functools.wraps(fn)
    def wrapper(*args: P.args, **kwargs: P.kwargs) -> R:
        from threadpoolctl import threadpool_limits

        with threadpool_limits(limits=1, user_api="blas"):
            return fn(*args, **kwargs)

    return wrapper
