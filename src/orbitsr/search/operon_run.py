"""One pyoperon fit that can be interrupted, reports its progress, and speaks in our words.

pyoperon's ``fit`` runs its whole search in C++ (with the GIL released) and
returns only at the end: called in the main thread, it keeps Python's signal
handlers from running, so Ctrl-C and SIGTERM wait for the search to finish
(52 minutes on one hour of data, issue 28). Here the fit runs in a worker
thread while the calling thread waits in short joins: a signal handler runs
within :data:`POLL_S` (the CLI's exits 130 at once), and a
:class:`KeyboardInterrupt` reaches the caller, after which the worker stops at
its next generation.

Progress: pyoperon 0.6.2's ``fit`` passes no callback to the algorithm's
``Run``, although ``Run`` takes one (called after each generation, with the
GIL). While a fit runs, the algorithm class ``pyoperon.sklearn`` looks up is
wrapped so that it passes ours, which logs one INFO record per generation
(``extra={"progress": ...}``: channel, generation, best R², elapsed) and, when
asked to stop, sets the run's generation budget to the current generation.
If pyoperon is laid out otherwise, the fit still runs and is still
interruptible, without progress.

pyoperon's warnings become log records of this module: "Model contains no
variables" (the constant model every Pareto front starts with) at DEBUG, any
other at WARNING, prefixed ``operon:``.
"""

from __future__ import annotations

import contextlib
import logging
import threading
import time
import warnings
from collections.abc import Callable, Iterator
from typing import Any

__all__ = ["POLL_S", "fit", "model_string"]

logger = logging.getLogger(__name__)

POLL_S = 0.1  # how often the waiting thread wakes, so a signal handler can run

# One fit at a time may wrap pyoperon.sklearn's algorithm classes.
_WRAP_LOCK = threading.Lock()
_ALGORITHMS = ("NSGA2Algorithm", "GeneticProgrammingAlgorithm")


def _relog(caught: list[warnings.WarningMessage], label: str) -> None:
    for w in caught:
        text = str(w.message)
        if "no variables" in text:
            logger.debug("operon (%s): a model on the front is a constant (%s)", label, text)
        else:
            logger.warning("operon (%s): %s", label, text)


class _Module:
    """``pyoperon`` as ``pyoperon.sklearn`` sees it, with the algorithms wrapped."""

    def __init__(self, real: Any, report: Callable[[Any], None]) -> None:
        self._real, self._report = real, report

    def __getattr__(self, name: str) -> Any:
        value = getattr(self._real, name)
        if name not in _ALGORITHMS:
            return value
        report = self._report

        def make(*args: Any, **kwargs: Any) -> Any:
            algorithm = value(*args, **kwargs)
            return _Algorithm(algorithm, report)

        return make


class _Algorithm:
    """An algorithm whose ``Run`` calls ``report(algorithm)`` after each generation."""

    def __init__(self, algorithm: Any, report: Callable[[Any], None]) -> None:
        self._algorithm, self._report = algorithm, report

    def __getattr__(self, name: str) -> Any:
        return getattr(self._algorithm, name)

    def __setattr__(self, name: str, value: Any) -> None:
        if name.startswith("_"):
            object.__setattr__(self, name, value)
        else:
            setattr(self._algorithm, name, value)

    def Run(self, rng: Any, callback: Any = None, *args: Any) -> Any:
        algorithm, report = self._algorithm, self._report

        def each_generation() -> None:
            if callback is not None:
                callback()
            report(algorithm)

        return algorithm.Run(rng, each_generation, *args)


@contextlib.contextmanager
def _reporting(report: Callable[[Any], None]) -> Iterator[None]:
    """While inside, ``pyoperon.sklearn``'s algorithms call ``report`` every generation."""
    import pyoperon.sklearn as sk

    real = getattr(sk, "op", None)
    if real is None or not all(hasattr(real, a) for a in _ALGORITHMS):
        yield  # another pyoperon layout: no progress, still interruptible
        return
    with _WRAP_LOCK:
        sk.op = _Module(real, report)
        try:
            yield
        finally:
            sk.op = real


def _best_r2(algorithm: Any) -> float | None:
    """The best R² on the current front (pyoperon minimises −R² as objective 0)."""
    try:
        front = algorithm.BestFront or [algorithm.BestModel]
        return -min(float(ind.GetFitness(0)) for ind in front)
    except Exception:  # a layout without these: progress without the loss
        return None


def _ask_to_stop(algorithm: Any) -> None:
    """End the run after this generation: its generation budget set to the current one.

    Not by raising in the callback: pyoperon 0.6.2 then ends that run but also
    every later one after its first generation (state it keeps). If the config
    cannot be changed, the search runs out its budget in the background.
    """
    with contextlib.suppress(Exception):
        algorithm.Config.Generations = int(algorithm.Generation)


def fit(reg: Any, x: Any, y: Any, *, label: str, generations: int | None = None) -> Any:
    """``reg.fit(x, y)``, interruptible, logging progress and pyoperon's warnings.

    Parameters
    ----------
    reg : pyoperon.sklearn.SymbolicRegressor
    x, y : arrays
        As ``reg.fit`` takes them (writable).
    label : str
        What is being fitted, for the progress and warning records (e.g. ``"z"``).
    generations : int, optional
        The generation budget, shown with the progress.

    Returns
    -------
    reg, fitted.

    Raises
    ------
    KeyboardInterrupt
        If the calling thread is interrupted; the search stops at its next
        generation (a signal handler that exits, like the CLI's, ends it at once).
    """
    stop = threading.Event()
    start = time.perf_counter()
    outcome: dict[str, Any] = {}

    def report(algorithm: Any) -> None:
        if stop.is_set():
            _ask_to_stop(algorithm)
            return
        gen = int(getattr(algorithm, "Generation", 0))
        r2 = _best_r2(algorithm)
        of = f"/{generations}" if generations else ""
        best = "" if r2 is None else f", best R² {r2:.4f}"
        logger.info(
            "operon %s: generation %d%s%s, %.0f s",
            label,
            gen,
            of,
            best,
            time.perf_counter() - start,
            extra={"progress": {"channel": label, "generation": gen, "best_r2": r2}},
        )

    def work() -> None:
        try:
            with warnings.catch_warnings(record=True) as caught:
                warnings.simplefilter("always")
                with _reporting(report):
                    reg.fit(x, y)
            outcome["warnings"] = caught
        except BaseException as exc:  # handed to the caller's thread
            outcome["error"] = exc

    worker = threading.Thread(target=work, name=f"operon-{label}", daemon=True)
    worker.start()
    try:
        while worker.is_alive():
            worker.join(POLL_S)
    except BaseException:
        stop.set()  # the worker ends at its next generation
        raise
    if "error" in outcome:
        raise outcome["error"]
    _relog(outcome.get("warnings", []), label)
    return reg


def model_string(reg: Any, tree: Any, precision: int, names: list[str], label: str) -> str:
    """``reg.get_model_string``, its warnings (a constant model) logged, not shown raw."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        text = str(reg.get_model_string(tree, precision, names))
    _relog(caught, label)
    return text
