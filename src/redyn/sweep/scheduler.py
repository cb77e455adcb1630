"""A Dask scheduler's address, checked before any model is built, every wait bounded.

``check_address`` parses ``tcp://host:port`` (or ``host:port``, or ``tls://``) and refuses
anything else at once (an ``http://`` address is a dashboard, not a scheduler).
``probe`` then opens a TCP connection (``CONNECT_TIMEOUT``) and waits for the greeting a
Dask scheduler sends as soon as a client connects (``GREETING_TIMEOUT``): a closed port
fails in milliseconds, a service that is not Dask (a web server waiting for a request)
within the greeting timeout, instead of Dask's own unbounded handshake. ``wait_for_workers``
bounds the wait for a scheduler that has no worker (``WORKER_TIMEOUT``).
"""

from __future__ import annotations

import re
import socket
import time

from redyn.errors import InputError

CONNECT_TIMEOUT = 5.0       # s to open the TCP connection
GREETING_TIMEOUT = 5.0      # s for the scheduler's first bytes
WORKER_TIMEOUT = 30.0       # s for a scheduler without workers to get one
SCHEMES = ("tcp", "tls")
_ADDRESS = re.compile(r"^(?:(?P<scheme>[A-Za-z][A-Za-z0-9+.-]*)://)?(?P<host>\[[0-9A-Fa-f:.]+\]|"
                      r"[A-Za-z0-9_.-]+):(?P<port>[0-9]{1,5})/?$")


def check_address(address: str) -> tuple[str, str, int]:
    """(scheme, host, port) of a scheduler address; InputError naming it otherwise."""
    if not isinstance(address, str):
        raise InputError(f"scheduler must be an address, a Client or a cluster, got "
                         f"{address!r}")
    m = _ADDRESS.match(address.strip())
    example = "give tcp://HOST:PORT (Dask's default port is 8786)"
    if m is None:
        raise InputError(f"--scheduler '{address}': not a scheduler address; {example}")
    scheme, host, port = (m.group("scheme") or "tcp").lower(), m.group("host"), int(m.group("port"))
    if scheme in ("http", "https"):
        raise InputError(f"--scheduler '{address}': an {scheme} address is a web page (the "
                         f"dashboard?), not a Dask scheduler; {example}")
    if scheme not in SCHEMES:
        raise InputError(f"--scheduler '{address}': unknown protocol '{scheme}' (one of "
                         f"{', '.join(SCHEMES)}); {example}")
    if not 1 <= port <= 65535:
        raise InputError(f"--scheduler '{address}': port {port} is not in 1..65535")
    return scheme, host.strip("[]"), port


def probe(address: str, connect_timeout: float = CONNECT_TIMEOUT,
          greeting_timeout: float = GREETING_TIMEOUT) -> None:
    """InputError unless a Dask scheduler answers at ``address`` within the timeouts (a
    tls:// address is only connected to: its greeting comes after the TLS handshake)."""
    scheme, host, port = check_address(address)
    start = time.perf_counter()
    try:
        sock = socket.create_connection((host, port), timeout=connect_timeout)
    except socket.timeout:
        raise InputError(f"--scheduler '{address}': no answer within {connect_timeout:g} s "
                         "(a firewall, or no such host?)") from None
    except OSError as exc:
        raise InputError(f"--scheduler '{address}': cannot connect "
                         f"({exc.strerror or exc}); is the scheduler running?") from None
    try:
        if scheme != "tcp":
            return
        sock.settimeout(greeting_timeout)
        try:
            first = sock.recv(8)
        except socket.timeout:
            first = None
        except OSError as exc:
            raise InputError(f"--scheduler '{address}': the connection failed "
                             f"({exc.strerror or exc})") from None
        if not first:
            waited = time.perf_counter() - start
            raise InputError(f"--scheduler '{address}': the service there is not a Dask "
                             f"scheduler (it sent no Dask greeting within {waited:.1f} s; "
                             "an HTTP port such as the dashboard's?)")
    finally:
        sock.close()


def wait_for_workers(client, address: str, timeout: float = WORKER_TIMEOUT) -> None:
    """InputError if the scheduler has no worker after ``timeout`` s."""
    try:
        client.wait_for_workers(1, timeout=timeout)
    except (TimeoutError, OSError):
        raise InputError(f"--scheduler '{address}': the scheduler has no worker (waited "
                         f"{timeout:g} s); start workers with `dask worker {address}`") \
            from None
