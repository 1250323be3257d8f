"""The hostile-input attack of issue 29: what batch does when its workers or cluster fail.

Workers capped at the tasks, failures counted right, a foreign exception as
one line, SIGTERM ending the pool, a dead pool worker keeping the finished
rows, scheduler addresses that are empty, not tcp, or answer junk.
"""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from click.testing import CliRunner

from orbitsr.cli import main
from orbitsr.io import write_run
from orbitsr.sim import load_case, simulate
from tests.test_hostile_attack import one_error


@pytest.fixture(scope="module")
def pair(tmp_path_factory) -> tuple[Path, Path]:
    folder = tmp_path_factory.mktemp("pairs")
    measured = write_run(simulate(load_case("grc-rated"), seconds=30.0).run, folder / "m.h5")
    model = write_run(simulate(load_case("grc-flexible-model"), seconds=30.0).run, folder / "s.h5")
    return measured, model


# -- batch: workers, failures, signals (items 4, 10, 16, 17) ----------------------------------


def test_batch_caps_its_workers_at_its_tasks_and_counts_failures_right(tmp_path, pair):
    m, _ = pair
    broken = tmp_path / "broken.h5"
    broken.write_bytes(b"x")
    out = tmp_path / "b.json"
    result = CliRunner().invoke(
        main, ["batch", str(m), str(broken), "--workers", "40", "--json", str(out)]
    )
    assert result.exit_code == 1, result.stderr
    doc = json.loads(out.read_text())
    assert doc["scheduler"] == "local, 1 worker(s)"
    assert doc["notes"] == [
        "--workers 40 lowered to 1 (1 tasks; at most 64 processes)",
        "1 of 2 tasks failed; see their 'error'",
    ]


def test_a_foreign_exception_in_a_task_is_one_line_without_traceback(monkeypatch, pair):
    import orbitsr.batch as batch_module

    def boom(*args, **kwargs):
        raise ZeroDivisionError("float division by zero")

    monkeypatch.setattr(batch_module, "discover", boom)
    m, _ = pair
    result = CliRunner().invoke(main, ["batch", str(m), "--workers", "1"])
    assert one_error(result) == (
        "Error: every run failed; the first: unexpected ZeroDivisionError: float division by "
        "zero. This is a bug in orbitsr or an input it does not recognise as invalid; please "
        "report it"
    )


def test_an_empty_scheduler_address_is_refused_not_run_locally(pair):
    m, _ = pair
    result = CliRunner().invoke(main, ["batch", str(m), "--scheduler", ""])
    assert one_error(result) == (
        "Error: --scheduler is empty: give a Dask scheduler address (tcp://10.0.0.5:8786), or "
        "leave --scheduler out to run locally"
    )


def _children(pid: int) -> list[int]:
    path = Path(f"/proc/{pid}/task/{pid}/children")
    return [int(x) for x in path.read_text().split()] if path.exists() else []


@pytest.mark.skipif(not Path("/proc/self/task").exists(), reason="reads /proc for children")
def test_sigterm_to_batch_ends_its_pool_workers_too(pair):
    m, _ = pair
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "orbitsr.cli",
            "batch",
            str(m),
            str(m),
            "--workers",
            "2",
            "--window",
            "5",
        ],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
    )
    children: list[int] = []
    for _ in range(300):  # until the pool has started (at most 30 s)
        children = _children(proc.pid)
        if len(children) >= 2:
            break
        time.sleep(0.1)
    assert len(children) >= 2, "the pool did not start"
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=30)
    assert proc.returncode == 130 and "Interrupted" in err
    for _ in range(50):
        alive = [c for c in children if Path(f"/proc/{c}").exists()]
        if not alive:
            break
        time.sleep(0.1)
    assert not alive, f"pool workers {alive} outlived the batch"


def test_a_dead_pool_worker_keeps_the_finished_rows(monkeypatch, tmp_path, pair):
    """Item 18, local: a worker killed (its memory limit) is a failed row, exit 1."""
    from concurrent.futures.process import BrokenProcessPool

    import orbitsr.batch as batch_module
    from orbitsr.batch import Task, _local

    tasks = [Task("a.h5", 0, 100, 0, 100.0, 0.0), Task("b.h5", 0, 100, 1, 100.0, 0.0)]

    class Pool:
        def __init__(self, *args, **kwargs):
            pass

        def __enter__(self):
            return self

        def __exit__(self, *exc):
            return False

        def submit(self, fn, task):
            from concurrent.futures import Future

            fut: Future = Future()
            if task.window == 0:
                fut.set_result({"run": task.path, "window": 0, "error": None})
            else:
                fut.set_exception(BrokenProcessPool("A child process terminated abruptly"))
            return fut

    monkeypatch.setattr(batch_module, "ProcessPoolExecutor", Pool)
    rows = _local(tasks, 2, None)
    assert rows[0] == {"run": "a.h5", "window": 0, "error": None}
    assert rows[1]["error"] == (
        "a worker process died (BrokenProcessPool: A child process terminated abruptly); "
        "lower --workers or free memory"
    )


@pytest.mark.skipif(
    __import__("importlib").util.find_spec("distributed") is None, reason="needs distributed"
)
def test_scheduler_addresses_that_are_not_tcp_or_answer_junk(pair):
    import socket
    import threading

    m, _ = pair
    cli = CliRunner()
    # what Dask raises inside differs by version and by what is installed (ucx): the
    # message names the address and the fix, whatever the library's own words
    for address in ("tls://127.0.0.1:9", "ucx://127.0.0.1:9"):
        line = one_error(cli.invoke(main, ["batch", str(m), "--scheduler", address]))
        assert line.startswith(f"Error: cannot connect to the Dask scheduler at {address} (")
        assert line.endswith("orbitsr connects over tcp://HOST:PORT")
    server = socket.socket()
    server.bind(("127.0.0.1", 0))
    server.listen(1)
    port = server.getsockname()[1]

    def junk() -> None:  # every connection (the reachability probe's, then Dask's)
        while True:
            try:
                conn, _ = server.accept()
            except OSError:
                return
            with conn:
                conn.sendall(b"\xff" * 64 + b"junk" * 1000)
                time.sleep(0.5)

    threading.Thread(target=junk, daemon=True).start()
    try:
        line = one_error(
            cli.invoke(main, ["batch", str(m), "--scheduler", f"tcp://127.0.0.1:{port}"])
        )
    finally:
        server.close()
    # Dask's parser raises ValueError or AssertionError on junk, by version
    assert line.startswith(
        f"Error: tcp://127.0.0.1:{port} answered, but not as a Dask scheduler (its reply does "
        "not parse: "
    )
    assert line.endswith("): check the host and port")
    assert "memory" not in line
