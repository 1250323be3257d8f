"""Batch on a Dask cluster that fails: every worker killed, or the scheduler killed.

Issue 29 items 5, 9 and 18: batch used to wait forever with no worker left,
and lost every finished row (``unexpected FutureCancelledError``) when the
scheduler died. Now the finished rows are kept, the others are rows with
their error, and the wait for a workerless cluster is bounded.
"""

from __future__ import annotations

import importlib.util
import json
import os
import shutil
import signal
import subprocess
import time
from pathlib import Path

import pytest

import orbitsr.batch as batch_module
from orbitsr.batch import batch
from orbitsr.io import write_run
from orbitsr.sim import load_case, simulate
from tests.test_cluster import _wait_for, _workers

pytestmark = [
    pytest.mark.slow,
    pytest.mark.skipif(
        importlib.util.find_spec("distributed") is None or shutil.which("dask") is None,
        reason="requires dask distributed and its `dask` command",
    ),
]


@pytest.fixture
def cluster(tmp_path: Path):
    """(address, scheduler process, worker processes) on loopback."""
    env = {**os.environ, "OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1"}
    sched_file = tmp_path / "scheduler.json"
    dask = shutil.which("dask")
    quiet = {"env": env, "stdout": subprocess.DEVNULL, "stderr": subprocess.DEVNULL}
    procs = [
        subprocess.Popen(
            [
                dask,
                "scheduler",
                "--host",
                "127.0.0.1",
                "--port",
                "0",
                "--no-dashboard",
                "--scheduler-file",
                str(sched_file),
            ],
            **quiet,
        )
    ]
    try:
        _wait_for(sched_file, 60)
        for _ in range(2):
            procs.append(
                subprocess.Popen(
                    [
                        dask,
                        "worker",
                        "--scheduler-file",
                        str(sched_file),
                        "--nthreads",
                        "1",
                        "--no-nanny",
                        "--no-dashboard",
                        "--host",
                        "127.0.0.1",
                    ],
                    **quiet,
                )
            )
        end = time.monotonic() + 60
        while _workers(sched_file) < 2:
            if time.monotonic() > end:
                raise TimeoutError("two workers did not join within 60 s")
            time.sleep(0.3)
        yield json.loads(sched_file.read_text())["address"], procs[0], procs[1:]
    finally:
        for p in procs:
            if p.poll() is None:
                p.kill()
            p.wait(timeout=30)


@pytest.fixture
def long_run(tmp_path: Path) -> Path:
    return write_run(
        simulate(load_case("grc-rated"), seconds=600.0, seed=4).run, tmp_path / "r.h5"
    )


@pytest.mark.parametrize("kill", ["workers", "scheduler"])
def test_a_lost_cluster_keeps_the_finished_rows_and_names_the_others(
    cluster, long_run, monkeypatch, kill
):
    address, scheduler, workers = cluster
    monkeypatch.setattr(batch_module, "WORKERLESS_TIMEOUT_S", 5.0)
    killed: list[int] = []

    def tick(done: int, total: int) -> None:
        if done >= 3 and not killed:
            for p in workers if kill == "workers" else [scheduler]:
                p.send_signal(signal.SIGKILL)
            killed.append(done)

    result = batch([str(long_run)], window_s=30.0, scheduler=address, progress=tick)
    assert killed  # (the batch's own 30 s workerless limit ends it; no clock asserted)
    assert len(result.rows) == 20
    finished = [r for r in result.rows if not r.get("error")]
    assert len(finished) >= 3, [r.get("error") for r in result.rows]
    assert result.failures, "some tasks must have been lost"
    for row in result.failures:
        assert row["error"].startswith(("not finished: ", "the Dask cluster lost this task")), row
    assert f"{len(result.failures)} of 20 tasks failed; see their 'error'" in result.notes
