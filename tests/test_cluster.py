"""Batch on a real Dask cluster: a `dask scheduler` and two `dask worker` processes on
loopback, started here. One worker is killed mid-batch; the rows must equal the local
pool's. An unreachable scheduler is one Error: line (how fast: bench/scheduler.py)."""

from __future__ import annotations

import importlib.util
import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from orbitsr.batch import batch
from orbitsr.io import write_run
from orbitsr.sim import load_case, simulate

pytestmark = [
    pytest.mark.slow,
    pytest.mark.skipif(
        importlib.util.find_spec("distributed") is None or shutil.which("dask") is None,
        reason="requires dask distributed and its `dask` command",
    ),
]


def _wait_for(path: Path, timeout: float) -> None:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if path.exists() and path.stat().st_size > 0:
            return
        time.sleep(0.2)
    raise TimeoutError(f"{path} did not appear within {timeout} s")


def _workers(scheduler_file: Path) -> int:
    from distributed import Client

    with Client(scheduler_file=str(scheduler_file), timeout="10s") as c:
        return len(c.scheduler_info()["workers"])


@pytest.fixture
def cluster(tmp_path: Path):
    env = {**os.environ, "OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1"}
    sched_file = tmp_path / "scheduler.json"
    dask = shutil.which("dask")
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
            env=env,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )
    ]
    try:
        _wait_for(sched_file, 300)  # a hang guard only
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
                    env=env,
                    stdout=subprocess.DEVNULL,
                    stderr=subprocess.DEVNULL,
                )
            )
        end = time.monotonic() + 300  # only a hang guard: loaded machines start slowly
        while _workers(sched_file) < 2:
            if time.monotonic() > end:
                raise TimeoutError("two workers did not join within 300 s")
            time.sleep(0.3)
        address = json.loads(sched_file.read_text())["address"]
        yield address, procs[1:]
    finally:
        for p in procs:
            if p.poll() is None:
                p.kill()
            p.wait(timeout=30)


def strip(rows: list[dict]) -> list[dict]:
    return json.loads(json.dumps(rows, default=str))


def test_a_worker_killed_mid_batch_changes_no_row(cluster, tmp_path: Path) -> None:
    address, workers = cluster
    run = write_run(simulate(load_case("grc-rated"), seconds=600.0, seed=4).run, tmp_path / "r.h5")
    local = batch([str(run)], window_s=30.0, workers=1)
    killed = []

    def tick(done: int, total: int) -> None:
        if done >= 3 and not killed:  # the batch is under way: kill one worker outright
            workers[0].send_signal(signal.SIGKILL)
            killed.append(done)

    remote = batch([str(run)], window_s=30.0, scheduler=address, progress=tick)
    assert killed and workers[0].wait(timeout=10) == -signal.SIGKILL
    assert len(remote.rows) == 20 and not remote.failures
    assert strip(remote.rows) == strip(local.rows)


def test_an_unreachable_scheduler_is_one_error_line(tmp_path: Path) -> None:
    run = write_run(simulate(load_case("grc-rated"), seconds=60.0).run, tmp_path / "r.h5")
    # the timeout only catches a hang; the connect time is bench/scheduler.py's
    res = subprocess.run(
        [
            sys.executable,
            "-m",
            "orbitsr.cli",
            "batch",
            str(run),
            "--scheduler",
            "tcp://127.0.0.1:9",
        ],
        capture_output=True,
        text=True,
        timeout=600,
    )
    lines = [ln for ln in res.stderr.splitlines() if ln.strip()]
    assert res.returncode == 2, res.stderr
    assert len(lines) == 1 and lines[0].startswith("Error: cannot reach the Dask scheduler")
