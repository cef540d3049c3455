"""The test ports handed to child processes: free, outside the kernel's ephemeral range, not repeated."""

from __future__ import annotations

import socket

import pytest

from tests import loopback


def test_ports_are_free_distinct_and_below_the_ephemeral_range() -> None:
    floor = loopback._ephemeral_floor()
    if floor <= loopback._LOWEST + loopback._BLOCK:
        pytest.skip("no room below this machine's ephemeral range: the kernel's pick is used")
    ports = [loopback.free_port() for _ in range(20)]
    assert len(set(ports)) == len(ports)
    assert all(loopback._LOWEST <= p < floor for p in ports)
    with socket.socket() as s:
        s.bind(("127.0.0.1", ports[-1]))  # nothing holds it


def test_a_port_in_use_is_skipped(monkeypatch: pytest.MonkeyPatch) -> None:
    if loopback._ports is None:
        pytest.skip("no room below this machine's ephemeral range")
    with socket.socket() as held:
        held.bind(("127.0.0.1", loopback.free_port()))
        held.listen()
        taken = held.getsockname()[1]
        block = [taken, taken, taken + 1]
        monkeypatch.setattr(loopback, "_ports", iter(block))
        assert loopback.free_port() == taken + 1


def test_without_a_range_below_the_ephemeral_one_the_kernel_picks(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(loopback, "_ports", None)
    port = loopback.free_port()
    with socket.socket() as s:
        s.bind(("127.0.0.1", port))
