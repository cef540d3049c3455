"""A free TCP port on loopback, for a test's own Zenoh endpoint or server.

The port is handed to a child process that listens on it a second or more later. A port the
kernel picked with ``bind(0)`` comes from its ephemeral range, which is also where every outgoing
connection on the machine takes its source port (Zenoh peers, rosbridge clients, other tests'
workers): one of them can take it in that second, and the child then fails with "address in use".
So the port is taken below the ephemeral range, where the kernel never hands one out, in a block
of its own for each pytest-xdist worker (and offset by the process id, for two suites run at
once on one machine). It is still checked free by binding it.
"""

from __future__ import annotations

import itertools
import os
import socket
from pathlib import Path

_LOWEST = 20000
_BLOCK = 500  # ports per xdist worker
_RANGE_FILE = Path("/proc/sys/net/ipv4/ip_local_port_range")


def _ephemeral_floor() -> int:
    """The lowest port the kernel gives outgoing connections (Linux); 0 when it cannot be read."""
    try:
        return int(_RANGE_FILE.read_text().split()[0])
    except (OSError, ValueError, IndexError):
        return 0


def _worker_index() -> int:
    worker = os.environ.get("PYTEST_XDIST_WORKER", "gw0")  # "gw0", "gw1", ... under pytest -n
    digits = worker.removeprefix("gw")
    return int(digits) if digits.isdigit() else 0


def _candidates() -> itertools.cycle[int] | None:
    floor = _ephemeral_floor()
    blocks = (floor - _LOWEST) // _BLOCK
    if blocks < 1:
        return None
    first = _LOWEST + (_worker_index() % blocks) * _BLOCK
    start = os.getpid() % _BLOCK
    return itertools.cycle([first + (start + i) % _BLOCK for i in range(_BLOCK)])


_ports = _candidates()


def _is_free(port: int) -> bool:
    with socket.socket() as s:
        try:
            s.bind(("127.0.0.1", port))
        except OSError:
            return False
        return True


def free_port() -> int:
    """A port on 127.0.0.1 that nothing listens on now and that no other call of this process
    returns again before it has gone through its worker's whole block."""
    if _ports is not None:
        for _ in range(_BLOCK):
            port = next(_ports)
            if _is_free(port):
                return port
    with socket.socket() as s:  # no usable range below the ephemeral one: the kernel's pick
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]
