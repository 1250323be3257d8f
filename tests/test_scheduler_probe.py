"""`batch --scheduler` decides at once whether a Dask scheduler is there (orbitsr.cluster).

distributed's client retries a refused port until its timeout and waits forever
on a server that accepts and stays silent; the probe names each case in one
line. How fast: bench/scheduler.py. A real scheduler passing the probe is
tests/test_batch.py's LocalCluster test and tests/test_cluster.py's (both go
through it).
"""

from __future__ import annotations

import importlib.util
import socket
import threading

import pytest

from orbitsr.cluster import probe_scheduler
from orbitsr.exceptions import OrbitsrError

pytestmark = pytest.mark.skipif(
    importlib.util.find_spec("distributed") is None, reason="requires dask distributed"
)


def _listener() -> socket.socket:
    s = socket.socket()
    s.bind(("127.0.0.1", 0))
    s.listen(8)
    return s


def test_a_port_where_nothing_listens_is_refused():
    s = socket.socket()
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    with pytest.raises(OrbitsrError) as info:
        probe_scheduler(f"tcp://127.0.0.1:{port}", 5.0)
    assert str(info.value).startswith(f"cannot reach the Dask scheduler at tcp://127.0.0.1:{port}")
    assert "connection refused" in str(info.value)


def test_a_silent_server_is_no_answer_within_the_timeout():
    with _listener() as s:
        port = s.getsockname()[1]
        with pytest.raises(OrbitsrError, match=r"no answer within 0\.5 s \(--connect-timeout\)"):
            probe_scheduler(f"tcp://127.0.0.1:{port}", 0.5)


def test_a_server_that_hangs_up_is_named():
    with _listener() as s:
        port = s.getsockname()[1]

        def hang_up() -> None:
            conn, _ = s.accept()
            conn.close()

        t = threading.Thread(target=hang_up)
        t.start()
        with pytest.raises(OrbitsrError, match="closed the connection without a word"):
            probe_scheduler(f"127.0.0.1:{port}", 5.0)
        t.join()


def test_a_server_that_speaks_first_passes():
    # what a Dask scheduler does on accepting: it writes its handshake at once
    with _listener() as s:
        port = s.getsockname()[1]

        greeted = []

        def greet() -> None:
            conn, _ = s.accept()
            conn.sendall(b"\x00")
            greeted.append(True)
            conn.close()

        t = threading.Thread(target=greet)
        t.start()
        assert probe_scheduler(f"tcp://127.0.0.1:{port}", 5.0) is None  # no OrbitsrError
        t.join()
        assert greeted == [True]  # the probe really connected and read the greeting


@pytest.mark.parametrize("address", ["garbage", "tls://127.0.0.1:1", "inproc://x", "tcp://h:port"])
def test_addresses_it_cannot_probe_are_left_to_the_client(address):
    # no OrbitsrError and no connection attempt: the client's own error names these
    assert probe_scheduler(address, 0.1) is None
