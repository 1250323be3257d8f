"""Laws across runs: how each sun-orbit source depends on the operating point.

``orbitsr.laws(runs)`` tabulates every component's phasor in every run
(:mod:`orbitsr.law.table`), searches an amplitude front over every law up to a
complexity (:mod:`orbitsr.law.forms`, :mod:`orbitsr.law.fit`) and a phasor
front of complex-linear laws (:mod:`orbitsr.law.search`), and selects one law
per component by a quasi-BIC; each front member carries its
leave-one-run-out prediction error.
"""

from __future__ import annotations

import logging
import math
import numbers
import time
from collections.abc import Callable, Iterable, Sequence
from pathlib import Path

import numpy as np

from orbitsr.exceptions import LawError
from orbitsr.law.result import LAWS_SCHEMA, Law, Laws
from orbitsr.law.safety import check_box
from orbitsr.law.search import (
    leave_one_out,
    max_parameters,
    n_symbols,
    search_amplitude,
    search_phasor,
)
from orbitsr.law.select import Selection, choose
from orbitsr.law.table import VARIABLES, LawTable, law_table
from orbitsr.run import Run
from orbitsr.threads import one_blas_thread

__all__ = [
    "LAWS_SCHEMA",
    "VARIABLES",
    "Law",
    "LawTable",
    "Laws",
    "Selection",
    "check_box",
    "law_table",
    "laws",
    "support",
]

log = logging.getLogger(__name__)
ENGINES = ("embedded", "operon")


@one_blas_thread
def laws(
    runs: Sequence[Run | str | Path],
    variables: Sequence[str] | None = None,
    engine: str = "embedded",
    max_complexity: int = 9,
    components: Sequence[str] | None = None,
    window_s: float | None = None,
    progress: Callable[[int, int], None] | None = None,
    workers: int | None = None,
) -> Laws:
    """Discover each component's law across ``runs``.

    Parameters
    ----------
    runs : sequence of Run or path
        At least three runs of one gearbox at different operating points.
    variables : sequence of str, optional
        Operating variables (:data:`VARIABLES`); default: every one that varies.
    engine : str
        ``embedded``: the exhaustive enumeration. ``operon``: Operon's
        genetic programming proposes the forms, which are then refitted,
        scored and selected exactly as the embedded ones.
    max_complexity : int
        Largest law, in nodes as PySR counts them (3 to 11).
    components : sequence of str, optional
        Only these components (default: every one that stands clear of the
        noise in some run).
    window_s : float, optional
        Cut every run into windows of this many seconds, each a row with its
        own operating point (laws within a long run whose load varies).
    progress : callable, optional
        ``progress(done, total)`` after each component.
    workers : int, optional
        Processes the fits are shared between (default: two where two cores
        are free and this is not itself a worker process, else one).

    Returns
    -------
    Laws
    """
    from orbitsr.io import open_run

    if engine not in ENGINES:
        raise LawError(
            f"unknown law engine {engine!r}: expected one of {', '.join(ENGINES)} "
            "(PySR searches single runs in `orbitsr discover`, not law tables yet)"
        )
    if (
        isinstance(max_complexity, bool)
        or not isinstance(max_complexity, numbers.Integral)
        or not 3 <= int(max_complexity) <= 11
    ):
        raise LawError(
            f"max_complexity must be a whole number of nodes from 3 to 11, got "
            f"{max_complexity!r}: give e.g. 9 (the default)"
        )
    if window_s is not None and (
        isinstance(window_s, bool) or not isinstance(window_s, numbers.Real)
    ):
        raise LawError(
            f"window_s must be a positive number of seconds, got {window_s!r} "
            f"({type(window_s).__name__}): give e.g. 60.0"
        )
    if workers is not None and (
        isinstance(workers, bool) or not isinstance(workers, numbers.Integral) or workers < 1
    ):
        raise LawError(
            f"workers must be a whole number of processes, 1 or more, got {workers!r}: "
            "give e.g. 2, or None for two where two cores are free"
        )
    if isinstance(runs, (str, Path, Run)) or not isinstance(runs, Iterable):
        raise LawError(
            f"runs must be a list of three or more runs or run files, got {runs!r:.80}: "
            "give e.g. ['m200kN.h5', 'rated.h5', 'p200kN.h5']"
        )
    t0 = time.perf_counter()
    loaded = [r if isinstance(r, Run) else open_run(r) for r in runs]
    table = law_table(loaded, _names(variables, "variables"), window_s)
    comps = table.components
    wanted = _names(components, "components")
    if wanted == []:
        raise LawError(
            "components names no component: expected one or more names such as "
            f"{', '.join(c.component for c in comps[:3]) or 'carrier_1p'}; give None for "
            "every component"
        )
    if wanted is not None:  # a line's name stands for its every tabulated whirl
        picked = {c.component: c for name in wanted for c in table.of_line(name)}
        comps = list(picked.values())
    x = table.matrix()
    names = list(table.variables)
    found = []
    for i, data in enumerate(comps):
        if engine == "operon":
            from orbitsr.law.operon import operon_amplitude

            amp = operon_amplitude(x, data.amplitude_m, data.amplitude_se_m, names, max_complexity)
        else:
            amp = search_amplitude(
                x,
                data.amplitude_m,
                data.amplitude_se_m,
                names,
                max_complexity,
                n_workers=workers,
            )
        pha = search_phasor(x, data.phasor, data.var, data.amplitude_se_m, names)
        sel = choose([amp, pha], x, data.amplitude_se_m, names, n_symbols(len(names)))
        if sel.selected is not None and math.isnan(sel.selected.loo_rmse_m):
            sel.selected.loo_rmse_m = leave_one_out(
                sel.selected, x, data.phasor, data.var, data.amplitude_se_m
            )
        k = max_parameters(table.n_runs)
        if k < 4:
            sel.flags.append(
                f"{table.n_runs} runs determine laws of at most {k} constants: laws with more "
                f"were not tried (one more constant needs {table.n_runs + 1} runs)"
            )
        found.append(Law(data, [amp, pha], sel.selected, sel.variance_factor, sel, support(x)))
        log.debug(
            "%s: %s", data.component, None if sel.selected is None else sel.selected.expression
        )
        if progress is not None:
            progress(i + 1, len(comps))
    return Laws(table, found, engine, int(max_complexity), time.perf_counter() - t0)


def support(x: np.ndarray) -> np.ndarray:
    """(V, 2): each variable's smallest and largest value over the runs, the span a
    law is supported on."""
    return np.column_stack([x.min(axis=0), x.max(axis=0)])


def _names(value: str | Sequence[str] | None, what: str) -> list[str] | None:
    """Names as a list without repeats (first kept); a string is one comma-separated list."""
    if value is None:
        return None
    if isinstance(value, str):
        value = [v.strip() for v in value.split(",") if v.strip()]
    if not isinstance(value, Iterable):
        raise LawError(
            f"{what} must be a list of names, got {value!r} ({type(value).__name__}): "
            "give e.g. ['non_torque_load_kN']"
        )
    out: list[str] = []
    for v in value:
        if not isinstance(v, str):
            raise LawError(
                f"{what} must be names (str), got {v!r} ({type(v).__name__}) among them: "
                "give e.g. ['non_torque_load_kN']"
            )
        if v not in out:
            out.append(v)
    return out
