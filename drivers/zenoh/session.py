"""Opening Zenoh sessions for served devices: peers on explicit endpoints, never scouting.

A session must be closed (a process with an open subscriber session hangs at exit), so every
session here is opened with ``with zenoh.open(...)``, directly or through an ``ExitStack``.
"""

from __future__ import annotations

import contextlib
import json
import threading
from collections.abc import Callable, Sequence
from typing import Any, TypeVar

from drivers.errors import DriverError
from drivers.zenoh.keys import parse_token, publishers_of, topic_key


def zenoh_module() -> Any:
    try:
        import zenoh
    except ImportError as exc:  # it is a dependency; a broken install says so
        raise DriverError(f"transport: zenoh needs the eclipse-zenoh package ({exc})") from exc
    return zenoh


def peer_config(*, listen: Sequence[str] = (), connect: Sequence[str] = ()) -> Any:
    """A peer's configuration: listening on ``listen``, connecting to ``connect``, multicast
    scouting off (devices are found at the endpoints the hardware file names, not by search)."""
    zenoh = zenoh_module()
    conf = zenoh.Config()
    conf.insert_json5("mode", json.dumps("peer"))
    conf.insert_json5("scouting/multicast/enabled", "false")
    conf.insert_json5("listen/endpoints", json.dumps(list(listen)))
    conf.insert_json5("connect/endpoints", json.dumps(list(connect)))
    return conf


class ZenohLink:
    """One Zenoh session shared by the devices served from the same endpoints; closed with the last."""

    def __init__(self, endpoints: Sequence[str]) -> None:
        zenoh = zenoh_module()
        self.endpoints = list(endpoints)
        self._stack = contextlib.ExitStack()
        try:
            self.session = self._stack.enter_context(zenoh.open(peer_config(connect=self.endpoints)))
        except Exception as exc:  # zenoh raises its own ZError for a bad or unreachable endpoint
            self._stack.close()
            raise DriverError(f"zenoh: cannot open a session to {', '.join(self.endpoints)}: {exc}") from exc
        self._users = 0
        self._lock = threading.Lock()

    def hold(self) -> None:
        with self._lock:
            self._users += 1

    def release(self) -> None:
        with self._lock:
            self._users -= 1
            last = self._users <= 0
        if last:
            self._stack.close()


_Device = TypeVar("_Device")


def on_own_link(endpoints: Sequence[str], device: Callable[[ZenohLink], _Device]) -> _Device:
    """``device(link)`` on a session of its own to ``endpoints``, closed when the device closes
    (or at once, if opening it fails)."""
    link = ZenohLink(endpoints)
    link.hold()  # held while opening: the device's own hold keeps the session open after
    try:
        return device(link)
    finally:
        link.release()


class ServerPresence:
    """Whether a served device's publisher is alive, from its server's liveliness tokens."""

    def __init__(self, link: ZenohLink, topic: str, ros_type: str) -> None:
        self._alive: dict[str, str] = {}
        """Token key → serving host, of the tokens seen and not yet gone."""
        self.gone: str | None = None
        """Why the device is no longer served, once its last token went."""
        self._announced = threading.Event()
        self._lock = threading.Lock()
        self._subscriber = link.session.liveliness().declare_subscriber(
            publishers_of(topic, ros_type), self._on_token, history=True)

    def _on_token(self, sample: Any) -> None:
        key = str(sample.key_expr)
        with self._lock:
            if str(sample.kind).endswith("PUT"):
                try:
                    self._alive[key] = parse_token(key).host
                except ValueError:
                    return
                self.gone = None
                self._announced.set()
            elif key in self._alive:
                host = self._alive.pop(key)
                if not self._alive:
                    self.gone = (f"served by {host}: its liveliness token is gone (graspapp serve stopped, "
                                 "or the network is down)")

    def wait(self, timeout_s: float) -> bool:
        """Whether a server announced the device within ``timeout_s``."""
        return self._announced.wait(timeout_s)

    @property
    def hosts(self) -> list[str]:
        with self._lock:
            return sorted(set(self._alive.values()))

    def undeclare(self) -> None:
        undeclare(self._subscriber)


class RemoteDevice:
    """The workstation's side of one served device: the link it holds while open, its server's
    presence, and the entities (subscribers) it declared; ``close`` releases them all."""

    _link: ZenohLink | None = None
    _presence: ServerPresence | None = None
    _entities: tuple[Any, ...] = ()

    def _open(self, link: ZenohLink, device: str, topic: str, ros_type: str, timeout_s: float, plugged: str,
              on_sample: Callable[[Any], None] | None = None) -> None:
        """Hold ``link``, subscribe ``on_sample`` to ``topic``'s key (if given), and wait for the
        server's token: a DriverError naming ``device`` when none comes within ``timeout_s``.

        ``on_sample`` runs as zenoh-python's default has it, on a Python thread of zenoh-python's,
        not on the network thread that received the sample (``zenoh.handlers.Callback(...,
        indirect=False)``, an unstable option): that bought nothing measurable (docs/distributed.md,
        Latency, runs K, M, R, T against O, Q, S, U)."""
        self._link = link
        link.hold()
        try:
            if on_sample is not None:
                self._entities = (link.session.declare_subscriber(topic_key(topic, ros_type), on_sample),)
            self._presence = ServerPresence(link, topic, ros_type)
            if not self._presence.wait(timeout_s):
                raise DriverError(
                    f"{device}: no graspapp serve announces {topic} at {', '.join(link.endpoints)} within "
                    f"{timeout_s:g} s; start `graspapp serve CONFIG` on the computer {plugged}")
        except BaseException:
            self.close()
            raise

    @property
    def hosts(self) -> list[str]:
        """The hosts serving the device now."""
        return self._presence.hosts if self._presence is not None else []

    @property
    def gone(self) -> str | None:
        """Why the device is no longer served (its server's token went), or None."""
        return self._presence.gone if self._presence is not None else None

    def close(self) -> None:
        link, self._link = self._link, None
        if link is None:
            return
        undeclare(self._presence, *self._entities)
        link.release()


def undeclare(*entities: Any) -> None:
    """Undeclare zenoh entities (None skipped), each even if another fails: closing must go on."""
    for entity in entities:
        if entity is not None:
            with contextlib.suppress(Exception):
                entity.undeclare()
