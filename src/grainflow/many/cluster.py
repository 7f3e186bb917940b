"""Where many runs run: a Dask client for a local or an existing cluster, and the signals that
stop a sweep.

:func:`connect` gives a client (and the :class:`dask.distributed.LocalCluster` it owns). Before
it talks Dask to an address, it checks that a Dask scheduler answers there: a Dask server sends
its handshake as soon as a connection opens (an 8-byte length, then the message), while a web
server, say, waits for a request or answers with text. Anything else is refused in one line,
where Dask itself would wait for ever or read the text as the length of a message of exabytes.

The worker processes of a local cluster are started with SIGINT ignored, so that a Ctrl-C at
the terminal (sent to the whole process group) reaches this process only: it stops the sweep
and closes the cluster, the workers print nothing. :func:`interruptible` turns SIGINT and
SIGTERM into :class:`Interrupted` while a sweep waits for its runs; a run going on in this
process handles them itself (:func:`grainflow.run.simulation.simulate`).
"""

from __future__ import annotations

import signal
import socket
import struct
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

from grainflow.errors import ScenarioError, one_line

__all__ = ["PROBE_SECONDS", "Interrupted", "check_address", "connect", "interruptible", "probe"]

#: How long a scheduler has to send its handshake.
PROBE_SECONDS = 5.0
#: Largest plausible handshake of a Dask server (it is some hundreds of bytes).
_MAX_HANDSHAKE = 1 << 20


class Interrupted(KeyboardInterrupt):
    """A sweep was stopped by a signal (``signum``: SIGINT or SIGTERM)."""

    def __init__(self, signum: int) -> None:
        super().__init__(signum)
        self.signum = signum


@contextmanager
def interruptible() -> Iterator[list[int]]:
    """Turn the first SIGINT or SIGTERM of a block into :class:`Interrupted`; later ones are
    noted (in the yielded list) but wait until the block has cleaned up.

    Outside the main thread, signals keep their usual meaning.
    """
    caught: list[int] = []
    if threading.current_thread() is not threading.main_thread():
        yield caught
        return

    def handler(signum: int, frame: Any) -> None:
        caught.append(signum)
        if len(caught) == 1:
            raise Interrupted(signum)

    old = {s: signal.signal(s, handler) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield caught
    finally:
        for s, h in old.items():
            signal.signal(s, h)


def check_address(address: str) -> None:
    """Refuse a scheduler address Dask cannot parse (e.g. one without a port), in one line."""
    from distributed.comm import parse_address, parse_host_port
    from distributed.comm.registry import backends

    try:
        protocol, location = parse_address(address)
        if protocol not in backends:
            raise ValueError(f"unknown protocol {protocol!r} (known: {', '.join(backends)})")
        if protocol in ("tcp", "tls", "ws", "wss"):
            parse_host_port(location)
    except (ValueError, TypeError) as exc:
        raise ScenarioError(f"cannot reach the Dask scheduler at {address!r} ({exc}; give an "
                            "address such as tcp://host:8786)") from None


def probe(address: str, seconds: float | None = None) -> None:
    """Check that a Dask scheduler answers at the ``tcp://`` ``address``.

    Raises
    ------
    ScenarioError
        If nothing listens there, or what listens does not send a Dask handshake within
        ``seconds`` (default :data:`PROBE_SECONDS`; one line saying what it sent).
    """
    from distributed.comm import parse_address, parse_host_port

    seconds = PROBE_SECONDS if seconds is None else seconds

    _protocol, location = parse_address(address)
    host, port = parse_host_port(location)
    deadline = time.monotonic() + seconds
    head = b""
    try:
        with socket.create_connection((host, port), timeout=seconds) as sock:
            while len(head) < 8:
                sock.settimeout(max(0.01, deadline - time.monotonic()))
                chunk = sock.recv(8 - len(head))
                if not chunk:
                    break
                head += chunk
    except TimeoutError:
        if not head:
            raise ScenarioError(
                f"{address!r} is not a Dask scheduler: it sent nothing within {seconds:g} s "
                "(a Dask scheduler greets every connection)"
            ) from None
    except OSError as exc:
        raise ScenarioError(f"cannot reach the Dask scheduler at {address!r} "
                            f"({exc.strerror or one_line(exc)})") from None
    if len(head) < 8:
        raise ScenarioError(f"{address!r} is not a Dask scheduler: it closed the connection "
                            f"after {len(head)} bytes")
    (length,) = struct.unpack("<Q", head)
    if not 0 < length <= _MAX_HANDSHAKE:
        raise ScenarioError(f"{address!r} is not a Dask scheduler: it answered {head!r}")


def connect(scheduler: str | None, workers: int | None, tasks: int) -> tuple[Any, Any]:
    """A Dask client (and the LocalCluster it owns, if any).

    The client is not made Dask's default one, so that nothing else in this process (such as
    xarray's file locks) tries to use it, or a client that failed to connect.

    Raises
    ------
    ScenarioError
        If the scheduler cannot be reached, is not a Dask scheduler, or the local cluster
        cannot be started (one line).
    """
    import logging

    from dask.distributed import Client, LocalCluster

    if scheduler is None:
        from grainflow.threads import available_cores

        n = workers if workers is not None else max(1, min(available_cores(), tasks))
        cluster = None
        main = threading.current_thread() is threading.main_thread()
        old = signal.signal(signal.SIGINT, signal.SIG_IGN) if main else None
        try:  # the workers start with SIGINT ignored (see the module notes)
            # no dashboard; the scheduler's HTTP routes on a free loopback port (its default,
            # 8787, is taken when two clusters run on one machine, and Dask warns about it)
            cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                                   dashboard_address="127.0.0.1:0",
                                   scheduler_kwargs={"dashboard": False},
                                   silence_logs=logging.CRITICAL)
            return Client(cluster, set_as_default=False), cluster
        except Exception as exc:  # whatever the cluster raises, it is one line for the user
            if cluster is not None:
                cluster.close()
            raise ScenarioError(f"cannot start a local Dask cluster of {n} workers "
                                f"({type(exc).__name__}: {one_line(exc)})") from None
        finally:
            if old is not None:
                signal.signal(signal.SIGINT, old)
    check_address(scheduler)
    if scheduler.startswith("tcp://") or "://" not in scheduler:
        probe(scheduler if "://" in scheduler else f"tcp://{scheduler}")
    try:
        return Client(scheduler, timeout="10s", set_as_default=False), None
    except Exception as exc:  # a bad address is a ValueError, an unreachable one an OSError
        raise ScenarioError(f"cannot reach the Dask scheduler at {scheduler!r} "
                            f"({one_line(exc)})") from None
