"""Whether a Dask scheduler answers, decided in a moment and without importing Dask.

``distributed``'s client retries a refused connection until its timeout,
waits without end on a server that accepts and stays silent (distributed
2026.11), and takes seconds to import; a TCP connect to ``tcp://HOST:PORT``
tells at once that nothing listens there, and the first byte of the
handshake a Dask server sends on accepting tells within ``timeout_s`` that
something answers, so ``orbitsr batch --scheduler`` fails with one line
before it loads or reads anything.
"""

from __future__ import annotations

import importlib.util
import socket
import time

from orbitsr.exceptions import OrbitsrError

__all__ = ["CONNECT_TIMEOUT_S", "probe_scheduler"]

CONNECT_TIMEOUT_S = 4.0  # with start-up, one Error: line within 5 s (issue 28)


def probe_scheduler(address: str, timeout_s: float = CONNECT_TIMEOUT_S) -> None:
    """Raise if nothing accepts a TCP connection at a ``tcp://HOST:PORT`` ``address``.

    Other schemes, unparsable addresses and a machine without distributed are
    left to :func:`orbitsr.batch.batch` (and the client's own error).

    Raises
    ------
    OrbitsrError
        ``cannot reach the Dask scheduler at ADDRESS: ...`` with the reason
        (connection refused, no answer within ``timeout_s``) and the fix.
    """
    if importlib.util.find_spec("distributed") is None:
        return
    rest = address.removeprefix("tcp://")
    host, sep, port = rest.rpartition(":")
    if "://" in rest or not sep or not port.isdigit() or not host:
        return
    deadline = time.monotonic() + timeout_s
    try:
        with socket.create_connection((host.strip("[]"), int(port)), timeout=timeout_s) as sock:
            # a Dask server writes its handshake as soon as it accepts: silence means
            # a hung scheduler or something else (distributed's client would wait forever)
            sock.settimeout(max(0.01, deadline - time.monotonic()))
            if not sock.recv(1):
                raise OrbitsrError(
                    f"cannot reach the Dask scheduler at {address}: the server there closed "
                    "the connection without a word: give the address `dask scheduler` prints"
                )
    except TimeoutError as exc:
        raise OrbitsrError(
            f"cannot reach the Dask scheduler at {address}: no answer within {timeout_s:g} s "
            "(--connect-timeout): check the address, that the scheduler runs, the network "
            "and any firewall"
        ) from exc
    except OSError as exc:
        reason = (exc.strerror or str(exc) or type(exc).__name__).lower()
        raise OrbitsrError(
            f"cannot reach the Dask scheduler at {address}: {reason}: start the scheduler "
            "there (dask scheduler) or give the address it prints"
        ) from exc
