"""Many runs and long runs: discovery of every run (or window), locally or on Dask.

The work is a list of :class:`Task` (a file and a sample window); each is
done by :func:`run_task`, a plain function of picklable arguments, so the same
work runs in a local process pool or on an existing Dask distributed cluster
(``orbitsr[distributed]``) with identical results. Windows are read from the
file one at a time (``open_run(..., window=...)``), so memory stays bounded
however long the run.

Phases are referred to each *run's* start (the window's own phase plus q
times the carrier angle at the window's start), so a phase trend across the
windows of one run is meaningful.
"""

from __future__ import annotations

import contextlib
import importlib.util
import logging
import math
import os
import time
import traceback
from collections.abc import Callable, Iterable
from concurrent.futures import ProcessPoolExecutor, as_completed
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from orbitsr.cluster import CONNECT_TIMEOUT_S, probe_scheduler
from orbitsr.discovery import discover
from orbitsr.exceptions import OrbitsrError
from orbitsr.io import open_run, run_length
from orbitsr.io.jsonout import dump_json
from orbitsr.kinematics import Kinematics

__all__ = ["BATCH_SCHEMA", "BatchResult", "Task", "batch", "plan", "run_task"]

logger = logging.getLogger(__name__)

BATCH_SCHEMA = "orbitsr.batch/1"
CHUNK = 1 << 20  # samples of speed read at a time when integrating the angle
Progress = Callable[[int, int], None]


@dataclass(frozen=True)
class Task:
    """One discovery: samples ``start:stop`` of ``path``."""

    path: str
    start: int
    stop: int
    window: int
    sample_rate_hz: float
    theta_start: float  # carrier angle at ``start``, rad, from the run's first sample
    engine: str = "embedded"
    max_terms: int = 10
    whole: bool = False  # the task covers the whole run: read it without a window


def _angle_at(path: str, starts: list[int], n: int) -> list[float]:
    """Carrier angle at each window start (trapezoids of the speed, read chunk by chunk)."""
    probe = open_run(path, window=(0, min(n, 2)))
    fs = probe.sample_rate_hz
    if probe.constant_speed:
        w = float(probe["/speed/main_shaft"])
        return [w * s / fs for s in starts]
    found: dict[int, float] = {}
    theta, pos = 0.0, 0  # the angle at sample ``pos``
    for s in sorted(set(starts)):
        while pos < s:
            stop = min(s, pos + CHUNK)
            speed = open_run(path, window=(pos, stop + 1)).carrier_speed
            speed = np.where(np.isnan(speed), np.nanmean(speed), speed)
            theta += float(np.sum(0.5 * (speed[1:] + speed[:-1]))) / fs
            pos = stop
        found[s] = theta
    return [found[s] for s in starts]


MIN_WINDOW_SAMPLES = 100
# Windows of one run a batch plans: 100 000 of 600 s are nearly two years. A file can
# claim 2^40 samples at no cost; planning (and the angle at each start) would never end.
MAX_WINDOWS = 100_000
# Local worker processes at most, whatever --workers says (each is a Python with numpy).
MAX_WORKERS = 64
# Seconds a Dask batch waits with no worker alive (or the scheduler gone) before it gives
# up on the unfinished tasks; the rows already finished are kept.
WORKERLESS_TIMEOUT_S = float(os.environ.get("ORBITSR_DASK_WORKERLESS_S", 30))


def plan(
    paths: Iterable[str | os.PathLike[str]],
    *,
    window_s: float | None = None,
    step_s: float | None = None,
    engine: str = "embedded",
    max_terms: int = 10,
    failed: list[dict[str, Any]] | None = None,
) -> list[Task]:
    """The tasks of a batch: every run whole, or every window of it.

    A file that cannot be planned (unreadable, too short) is appended to
    ``failed`` as a row with its error, if given; otherwise it raises.
    """
    if window_s is not None and (window_s <= 0 or (step_s is not None and step_s <= 0)):
        raise OrbitsrError("--window and --step must be > 0 seconds")
    tasks = []
    for p in paths:
        path = os.fspath(p)
        try:
            tasks.extend(_plan_one(path, window_s, step_s, engine, max_terms))
        except OrbitsrError as exc:
            if failed is None:
                raise
            failed.append(
                {"run": path, "window": 0, "start_s": 0.0, "end_s": 0.0, "error": str(exc)}
            )
    return tasks


def _plan_one(
    path: str, window_s: float | None, step_s: float | None, engine: str, max_terms: int
) -> list[Task]:
    n, fs = run_length(path)
    if window_s is None:
        starts, size = [0], n
    else:
        size = round(window_s * fs)
        step = round((step_s or window_s) * fs)
        if size < MIN_WINDOW_SAMPLES:
            raise OrbitsrError(
                f"--window {window_s:g} s holds {size} samples of {path} ({fs:g} Hz); a "
                f"discovery needs at least {MIN_WINDOW_SAMPLES}: give --window "
                f"{MIN_WINDOW_SAMPLES / fs:g} or more"
            )
        if step < 1:
            raise OrbitsrError(
                f"--step {step_s:g} s is less than one sample of {path} ({1 / fs:g} s at "
                f"{fs:g} Hz): give --step {1 / fs:g} or more"
            )
        if size > n:
            raise OrbitsrError(
                f"{path} lasts {n / fs:g} s: shorter than the --window of {window_s:g} s"
            )
        count = (n - size) // step + 1
        if count > MAX_WINDOWS:
            raise OrbitsrError(
                f"{path} claims {n} samples ({n / fs / 86400:.3g} days at {fs:g} Hz): "
                f"--window {window_s:g} s cuts it into {count} windows, more than the "
                f"{MAX_WINDOWS} a batch takes; is the file's length right? Otherwise give a "
                "longer --window or --step"
            )
        starts = list(range(0, n - size + 1, step))
    angles = _angle_at(path, starts, n)
    return [
        Task(path, s, s + size, k, fs, a, engine, max_terms, whole=size == n)
        for k, (s, a) in enumerate(zip(starts, angles, strict=True))
    ]


def run_task(task: Task) -> dict[str, Any]:
    """Discover one task; never raises (a failure is returned as a row)."""
    row: dict[str, Any] = {
        "run": task.path,
        "window": task.window,
        "start_s": task.start / task.sample_rate_hz,
        "end_s": task.stop / task.sample_rate_hz,
    }
    from threadpoolctl import threadpool_limits

    try:
        # One BLAS thread wherever the task runs (here, a pool, a Dask worker): a
        # threaded matrix product sums in another order, and the rows would differ
        # between --workers 1 and a cluster in the last digits.
        with threadpool_limits(1):
            run = open_run(task.path, window=None if task.whole else (task.start, task.stop))
            found = discover(run, engine=task.engine, max_terms=task.max_terms)
    except OrbitsrError as exc:
        row["error"] = str(exc)
        return row
    except Exception as exc:  # a bug must not stop the other runs; it is reported
        logger.debug("task %s failed:\n%s", task, traceback.format_exc())
        row["error"] = (
            f"unexpected {type(exc).__name__}: {exc}. This is a bug in orbitsr or an input it "
            "does not recognise as invalid; please report it"
        )
        return row
    kin = Kinematics.from_run(run)
    comps: dict[str, Any] = {}
    for k, term in enumerate(found.selected.terms):
        s = found.stats[k]
        shift = term.phase(np.array([task.theta_start]), np.array([0.0]))[0]
        if term.fixed_hz is not None:
            shift = 2 * math.pi * term.fixed_hz * row["start_s"]
        key = term.component if term.component not in comps else f"{term.component} ({term.name})"
        comps[key] = {
            "frequency_hz": term.frequency_hz(kin),
            "amplitude_m": abs(s.forward),
            "phase_rad": float(np.angle(s.forward * np.exp(-1j * shift))),
            "backward_amplitude_m": abs(s.backward),
            "backward_phase_rad": float(np.angle(s.backward * np.exp(1j * shift))),
            "amplitude_se_m": s.forward_se,
        }
    row.update(
        {
            "test_case": run.test_case,
            "non_torque_load_kN": run.non_torque_load_kN,
            # 12 significant digits: 22.1 rpm through rad/s and back is 22.099999999999998
            "rpm": float(f"{kin.carrier_rpm:.12g}"),
            "torque_Nm": float(np.nanmean(run["/loads/torque"]))
            if "/loads/torque" in run
            else None,
            "r2": found.goodness.r2,
            "noise_m": math.sqrt(found.noise_var / 2),
            "components": comps,
            "error": None,
        }
    )
    return row


@dataclass
class BatchResult:
    """Every task's row (in task order) and a summary of failures."""

    rows: list[dict[str, Any]]
    seconds: float
    scheduler: str
    notes: list[str] = field(default_factory=list)

    @property
    def failures(self) -> list[dict[str, Any]]:
        return [r for r in self.rows if r.get("error")]

    def trends(self) -> pd.DataFrame:
        """One row per (task, component): both whirls against time, load, speed, torque.

        Each whirl is named (``forward_amplitude_m``, ``backward_amplitude_m``,
        ...) and ``larger_whirl`` / ``larger_amplitude_m`` give the one the
        terminal and the report show: a carrier 1p is a backward whirl, and its
        forward amplitude alone (a few nm) would read as if the line were gone.
        """
        out = []
        for r in self.rows:
            for comp, c in (r.get("components") or {}).items():
                fwd, bwd = c["amplitude_m"], c["backward_amplitude_m"]
                out.append(
                    {
                        "run": r["run"],
                        "window": r["window"],
                        "start_s": r["start_s"],
                        "test_case": r.get("test_case"),
                        "non_torque_load_kN": r.get("non_torque_load_kN"),
                        "rpm": r.get("rpm"),
                        "torque_Nm": r.get("torque_Nm"),
                        "component": comp,
                        "frequency_hz": c["frequency_hz"],
                        "larger_whirl": "backward" if bwd > fwd else "forward",
                        "larger_amplitude_m": max(fwd, bwd),
                        "forward_amplitude_m": fwd,
                        "forward_amplitude_se_m": c["amplitude_se_m"],
                        "forward_phase_rad": c["phase_rad"],
                        "backward_amplitude_m": bwd,
                        "backward_phase_rad": c["backward_phase_rad"],
                    }
                )
        return pd.DataFrame(out)

    def to_dict(self) -> dict[str, Any]:
        return {
            "schema": BATCH_SCHEMA,
            "scheduler": self.scheduler,
            "provenance": {"seconds": self.seconds},
            "n_tasks": len(self.rows),
            "n_failed": len(self.failures),
            "rows": self.rows,
            "notes": self.notes,
        }

    def to_json(self, path: str | Path | None = None) -> str:
        return dump_json(self.to_dict(), path)


def _one_thread() -> None:
    """Each worker process uses one BLAS thread: N workers on N cores, not N²."""
    from threadpoolctl import threadpool_limits

    threadpool_limits(1)


def _local(tasks: list[Task], workers: int, progress: Progress | None) -> list[dict[str, Any]]:
    results: list[dict[str, Any] | None] = [None] * len(tasks)
    if workers <= 1:
        for k, t in enumerate(tasks):
            results[k] = run_task(t)
            if progress:
                progress(k + 1, len(tasks))
        return [r for r in results if r is not None]
    broken: BaseException | None = None
    try:
        with ProcessPoolExecutor(max_workers=workers, initializer=_one_thread) as pool:
            futures = {pool.submit(run_task, t): k for k, t in enumerate(tasks)}
            for done, fut in enumerate(as_completed(futures), 1):
                try:  # one future at a time: a dead worker's task never hides a finished one
                    results[futures[fut]] = fut.result()
                except (BrokenProcessPool, BlockingIOError) as exc:
                    broken = exc
                if progress:
                    progress(done, len(tasks))
    except (BrokenProcessPool, BlockingIOError) as exc:
        broken = exc
    if broken is not None:
        # a worker killed (out of memory, a process limit): keep what finished
        why = f"a worker process died ({type(broken).__name__}: {broken})"
        for k, t in enumerate(tasks):
            if results[k] is None:
                results[k] = _failed_row(t, why + "; lower --workers or free memory")
    return [r for r in results if r is not None]


def _failed_row(task: Task, error: str) -> dict[str, Any]:
    return {
        "run": task.path,
        "window": task.window,
        "start_s": task.start / task.sample_rate_hz,
        "end_s": task.stop / task.sample_rate_hz,
        "error": error,
    }


def _dask(
    tasks: list[Task],
    address: str,
    progress: Progress | None,
    connect_timeout_s: float = CONNECT_TIMEOUT_S,
) -> list[dict[str, Any]]:
    if importlib.util.find_spec("distributed") is None:
        raise OrbitsrError(
            "--scheduler needs Dask distributed: pip install 'orbitsr[distributed]'"
        )
    # batch() has probed the scheduler before reading any run (cluster.probe_scheduler)
    from distributed import Client
    from distributed.comm.addressing import parse_address, parse_host_port

    try:
        protocol, location = parse_address(address)
        if protocol in ("tcp", "tls"):
            parse_host_port(location)
    except ValueError as exc:  # not an address at all
        raise OrbitsrError(
            f"--scheduler {address!r} is not a Dask scheduler address ({exc}): give one like "
            "tcp://10.0.0.5:8786"
        ) from exc
    try:
        client = Client(address, timeout=f"{connect_timeout_s}s")
    except (ValueError, MemoryError) as exc:  # a port that answers junk: it does not parse
        raise OrbitsrError(
            f"{address} answered, but not as a Dask scheduler (its reply does not parse: "
            f"{type(exc).__name__}): check the host and port"
        ) from exc
    except (OSError, TimeoutError) as exc:
        raise OrbitsrError(f"cannot reach the Dask scheduler at {address}: {exc}") from exc
    except AssertionError as exc:
        if protocol != "tcp":
            raise OrbitsrError(
                f"cannot connect to the Dask scheduler at {address} (AssertionError: {exc}): "
                "orbitsr connects over tcp://HOST:PORT"
            ) from exc
        # the tcp probe had an answer: Dask's frame parser asserting on it is junk, too
        raise OrbitsrError(
            f"{address} answered, but not as a Dask scheduler (its reply does not parse: "
            "AssertionError): check the host and port"
        ) from exc
    except Exception as exc:  # tls:// without certificates, ucx:// without ucx, ...
        raise OrbitsrError(
            f"cannot connect to the Dask scheduler at {address} ({type(exc).__name__}: "
            f"{exc}): orbitsr connects over tcp://HOST:PORT"
        ) from exc
    quiet = logging.getLogger("distributed")
    level = quiet.level
    if not logger.isEnabledFor(logging.DEBUG):  # Dask logs tracebacks for a lost cluster
        quiet.setLevel(logging.CRITICAL)
    try:
        return _collect(client, tasks, progress)
    finally:
        with contextlib.suppress(Exception):
            client.close(timeout=5)
        quiet.setLevel(level)


def _collect(client: Any, tasks: list[Task], progress: Progress | None) -> list[dict[str, Any]]:
    """Every task's row; a task the cluster lost is a row with its error, never a hang."""
    from distributed import wait

    futures = client.map(run_task, tasks, pure=False)
    order = {f.key: k for k, f in enumerate(futures)}
    results: list[dict[str, Any] | None] = [None] * len(tasks)
    pending, done_count = set(futures), 0
    idle_since = time.monotonic()
    lost = ""
    while pending and not lost:
        try:
            done, pending = wait(pending, timeout=2, return_when="FIRST_COMPLETED")
        except TimeoutError:
            done = set()
        except Exception as exc:  # the scheduler went away mid-wait
            lost = f"the Dask scheduler was lost ({type(exc).__name__})"
            break
        for fut in done:
            k = order[fut.key]
            if fut.status == "finished":
                try:
                    results[k] = fut.result(timeout=30)
                except Exception as exc:
                    # finished, but on a worker that died before handing the result over
                    results[k] = _failed_row(
                        tasks[k],
                        f"the Dask cluster lost this task (its result was on a worker that "
                        f"went away: {type(exc).__name__}: {exc})",
                    )
            else:
                why = fut.exception(timeout=5) if fut.status == "error" else None
                name = type(why).__name__ if why is not None else fut.status
                results[k] = _failed_row(
                    tasks[k],
                    f"the Dask cluster lost this task ({name}: {why or 'cancelled'}); a "
                    "worker may have died (its memory limit?)",
                )
            done_count += 1
            if progress:
                progress(done_count, len(tasks))
        if done:
            idle_since = time.monotonic()
        elif time.monotonic() - idle_since > WORKERLESS_TIMEOUT_S:
            lost = _cluster_problem(client)
            if not lost:
                idle_since = time.monotonic()  # workers are alive: the task is just long
    for k, t in enumerate(tasks):
        if results[k] is None:
            results[k] = _failed_row(t, f"not finished: {lost or 'the cluster was lost'}")
    return [r for r in results if r is not None]


def _cluster_problem(client: Any) -> str:
    """Why the cluster cannot finish the work (no worker, no scheduler), or ''."""
    try:
        workers = client.sync(client.scheduler.identity, callback_timeout=10)["workers"]
    except Exception as exc:
        return f"the Dask scheduler stopped answering ({type(exc).__name__})"
    if not workers:
        return f"no Dask worker was alive for {WORKERLESS_TIMEOUT_S:g} s"
    return ""


def batch(
    paths: Iterable[str | os.PathLike[str]],
    *,
    window_s: float | None = None,
    step_s: float | None = None,
    workers: int | None = None,
    scheduler: str | None = None,
    engine: str = "embedded",
    max_terms: int = 10,
    progress: Progress | None = None,
    connect_timeout_s: float = CONNECT_TIMEOUT_S,
) -> BatchResult:
    """Discover every run (or every window of every run) and tabulate the components.

    Parameters
    ----------
    paths : run files
    window_s, step_s : float, optional
        Cut each run into windows of ``window_s`` seconds every ``step_s``
        (default: ``window_s``, no overlap).
    workers : int, optional
        Local processes; default the number of cores.
    scheduler : str, optional
        ``tcp://HOST:PORT`` of an existing Dask distributed scheduler.
    connect_timeout_s : float
        How long to wait for the scheduler to answer before giving up.
    progress : callable(done, total), optional
    """
    start = time.perf_counter()
    if scheduler:
        probe_scheduler(scheduler, connect_timeout_s)  # before reading any run
    failed: list[dict[str, Any]] = []
    tasks = plan(
        paths, window_s=window_s, step_s=step_s, engine=engine, max_terms=max_terms, failed=failed
    )
    notes = []
    if scheduler is not None:
        if not scheduler.strip():
            raise OrbitsrError(
                "--scheduler is empty: give a Dask scheduler address (tcp://10.0.0.5:8786), "
                "or leave --scheduler out to run locally"
            )
        rows = _dask(tasks, scheduler, progress, connect_timeout_s)
        where = f"dask {scheduler}"
    else:
        asked = workers or os.cpu_count() or 1
        n = max(1, min(asked, len(tasks), MAX_WORKERS))
        if workers is not None and n < workers:
            notes.append(
                f"--workers {workers} lowered to {n} ({len(tasks)} tasks; at most "
                f"{MAX_WORKERS} processes)"
            )
        rows, where = _local(tasks, n, progress), f"local, {n} worker(s)"
    result = BatchResult(
        rows=rows + failed, seconds=time.perf_counter() - start, scheduler=where, notes=notes
    )
    if result.failures:
        result.notes.append(
            f"{len(result.failures)} of {len(result.rows)} tasks failed; see their 'error'"
        )
    return result
