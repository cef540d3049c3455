"""``graspapp run --foxglove``: the recording's channels served live to Foxglove.

A WebSocket server of the Foxglove SDK (``foxglove-sdk``, the ``[live]`` extra) inside the
app. It has no encoder of its own: the ``Recorder`` hands it its channels (topic, ROS 2
message definition, QoS metadata) and, as it writes them, the very CDR bytes it puts in the
MCAP (``Recorder(live=...)``), so Foxglove opens the live run as it opens the recording.

The topics the recorder writes once at the start (``messages.LATCHED``: the scene, the
fixed frames, the tree's XML) are kept and sent to each client that subscribes later, as a
transient-local ROS 2 publisher would. Sending is the SDK's (its own threads, a bounded
queue per client that drops the oldest data for a slow one), so a client cannot hold up
the run. A problem in the live server is logged once and turns it off; the run and its
recording go on.

As a run observer (after the recorder) it can hold the start of the run until a client
subscribes (``wait_s``): a simulated run is over in seconds, before Foxglove is opened.
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable, Iterable
from typing import Any

from app.recording import messages as m
from trees.stop import StopRequest

log = logging.getLogger(__name__)

INSTALL_HINT = "pip install -e '.[live]' in the graspapp checkout (or: pip install 'foxglove-sdk>=0.30,<0.31')"
DEFAULT_HOST, DEFAULT_PORT = "127.0.0.1", 8765
LINGER_S = 0.25
"""Before stopping, while a client is subscribed: time for the run's last messages to reach it. The
SDK's stop drops what is still queued and has no flush; on loopback 50 ms was enough."""
STOP_DEADLINE_S = 2.0
"""How long closing waits for the server to stop (``FoxgloveLive.close``)."""
_WAIT_POLL_S = 0.1
"""How often a wait for the first client looks at the stop request (Ctrl-C)."""


def _as_bytes(data: bytes | bytearray) -> bytes:
    """The SDK takes bytes only; the recorder's fast paths make bytearrays (a copy: messages are small)."""
    return data if type(data) is bytes else bytes(data)


class LiveServerError(Exception):
    """The live server could not start (the SDK missing, the port taken); the message says why."""


class _Listener:
    """The SDK's server listener: counts subscriptions and sends a late subscriber the latched messages."""

    def __init__(self, live: FoxgloveLive) -> None:
        self._live = live

    def on_subscribe(self, client: Any, channel: Any) -> None:  # noqa: ANN401 - the SDK's Client, ChannelView
        self._live._subscribed(client.id, channel.id)

    def on_unsubscribe(self, client: Any, channel: Any) -> None:  # noqa: ANN401
        self._live._unsubscribed(client.id, channel.id)


class FoxgloveLive:
    """A Foxglove WebSocket server publishing what the recorder writes. ``start`` makes one."""

    def __init__(self, context: Any, foxglove: Any, host: str, wait_s: float = 0.0,  # noqa: ANN401
                 stop: StopRequest | None = None, notice: Callable[[str], None] | None = None) -> None:
        self._server: Any = None
        self._context, self._fg = context, foxglove
        self.host, self.port = host, 0
        self.wait_s = wait_s
        self._stop = stop
        self._notice = notice
        self._log: dict[int, Any] = {}  # recorder channel id -> the SDK channel's log(data, time, sink)
        self._fg_ids: dict[int, int] = {}  # SDK channel id -> recorder channel id
        self._latched: dict[int, tuple[bytes, int] | None] = {}  # latched channel id -> its last message
        self._latched_clients: dict[int, set[int]] = {}  # latched channel id -> the clients subscribed to it
        self._latched_lock = threading.Lock()  # the recorder's thread and the SDK's callbacks
        self._first_subscription = threading.Event()
        self.subscriptions = 0
        """Subscriptions open now, over all clients (the SDK's threads count them)."""
        self.error: str | None = None
        self.published = 0
        """Messages handed to the SDK (it sends them to the subscribed clients)."""

    @classmethod
    def start(cls, host: str = DEFAULT_HOST, port: int = DEFAULT_PORT, *, name: str = "graspapp",
              wait_s: float = 0.0, stop: StopRequest | None = None,
              notice: Callable[[str], None] | None = None) -> FoxgloveLive:
        """Start the server on ``host:port`` (0: any free port); ``LiveServerError`` if it cannot.
        ``notice`` is told when the run waits for a client (``wait_s``)."""
        try:
            import foxglove
        except ImportError as exc:
            raise LiveServerError(f"the Foxglove SDK (foxglove-sdk) is not installed: {INSTALL_HINT}") from exc
        context = foxglove.Context()  # our channels only, not the SDK's global ones
        live = cls(context, foxglove, host, wait_s, stop, notice)
        try:
            live._server = foxglove.start_server(name=name, host=host, port=port, context=context,
                                                 server_listener=_Listener(live))
        except (RuntimeError, ValueError) as exc:  # the SDK's FoxgloveError: bind failures, a bad host
            text = str(exc)
            if "in use" in text:
                raise LiveServerError(f"port {port} on {host} is in use (another Foxglove server or graspapp "
                                      "run?); choose another with --foxglove-port (0: any free port)") from exc
            raise LiveServerError(f"cannot serve on {host}:{port}: {text}") from exc
        live.port = live._server.port  # the one chosen when asked for 0
        return live

    @property
    def url(self) -> str:
        """The address to open in Foxglove ("Open connection", Foxglove WebSocket)."""
        return f"ws://{self.host}:{self.port}"

    # -- the recorder's side ----------------------------------------------------------------
    def add_channels(self, channels: Iterable[tuple[int, str, str, dict[str, str]]]) -> None:
        """The recorder's channels: (its channel id, topic, message type, metadata)."""
        fg = self._fg
        try:
            for channel_id, topic, kind, metadata in channels:
                schema = fg.Schema(name=kind, encoding="ros2msg", data=m.SCHEMAS[kind].encode())
                channel = fg.Channel(topic, schema=schema, message_encoding="cdr", context=self._context,
                                     metadata=metadata)
                self._log[channel_id] = channel.base.log  # the SDK's own call, without the wrapper's checks
                self._fg_ids[channel.id()] = channel_id
                if topic in m.LATCHED:
                    self._latched[channel_id] = None
                    self._latched_clients[channel_id] = set()
        except Exception as exc:  # noqa: BLE001 - the recording goes on without the live server
            self._fail(exc)

    def publish(self, messages: Iterable[tuple[int, int, bytes]]) -> None:
        """Send ``(channel id, log time ns, CDR bytes)`` to the subscribed clients."""
        if self.error is not None:
            return
        try:
            send, latched, n = self._log, self._latched, 0
            for channel_id, ns, data in messages:
                if channel_id in latched:
                    self._publish_latched(channel_id, _as_bytes(data), ns)
                else:
                    send[channel_id](_as_bytes(data), ns, None)
                n += 1
            self.published += n
        except Exception as exc:  # noqa: BLE001 - the run and its recording go on (module docstring)
            self._fail(exc)

    def _publish_latched(self, channel_id: int, data: bytes, ns: int) -> None:
        """Keep a latched message and send it to each client subscribed to it, one by one.

        Not broadcast: a client subscribing while it is published would get it twice, once from
        the broadcast and once from ``_subscribed`` (seen in CI). Under the lock, each client is
        sent it exactly once: here if its subscription came first, there if it came after."""
        with self._latched_lock:
            self._latched[channel_id] = (data, ns)
            for client_id in self._latched_clients[channel_id]:
                self._log[channel_id](data, ns, client_id)  # a client's id is its sink id

    def _subscribed(self, client_id: int, fg_channel_id: int) -> None:
        self.subscriptions += 1  # the GIL makes it one step; only the SDK's callbacks change it
        self._first_subscription.set()
        channel_id = self._fg_ids.get(fg_channel_id)
        if channel_id not in self._latched:
            return
        with self._latched_lock:
            self._latched_clients[channel_id].add(client_id)
            kept = self._latched[channel_id]
            if kept is None or self.error is not None:
                return
            try:
                self._log[channel_id](kept[0], kept[1], client_id)
            except Exception as exc:  # noqa: BLE001 - called on the SDK's thread: never raise into it
                self._fail(exc)

    def _unsubscribed(self, client_id: int, fg_channel_id: int) -> None:
        self.subscriptions -= 1
        channel_id = self._fg_ids.get(fg_channel_id)
        if channel_id in self._latched:
            with self._latched_lock:
                self._latched_clients[channel_id].discard(client_id)

    def _fail(self, exc: Exception) -> None:
        if self.error is None:
            self.error = f"{type(exc).__name__}: {exc}"
            log.error("the Foxglove live server stopped publishing: %s", self.error)

    # -- RunObserver: hold the start until a client subscribes ------------------------------
    def on_start(self, loaded, rig, compiled) -> None:  # noqa: ANN001 - RunObserver protocol
        if self.wait_s > 0:
            if self._notice is not None:  # said now, not at the server's start: Ctrl-C is handled from here
                self._notice(f"foxglove: waiting for a client to subscribe at {self.url}, at most "
                             f"{self.wait_s:g} s (Ctrl-C stops the run)")
            self.wait_for_client(self.wait_s)

    def on_tick(self, now_s: float, state) -> None:  # noqa: ANN001 - RunObserver protocol
        pass

    def on_finish(self, result) -> None:  # noqa: ANN001 - RunObserver protocol
        pass

    def wait_for_client(self, timeout_s: float) -> bool:
        """Wait until a client has subscribed to a channel, at most ``timeout_s`` or until a stop
        is requested; whether one did."""
        deadline = time.monotonic() + timeout_s
        while not self._first_subscription.is_set():
            left = deadline - time.monotonic()
            if left <= 0 or (self._stop is not None and self._stop.requested):
                break
            self._first_subscription.wait(min(left, _WAIT_POLL_S))
        return self._first_subscription.is_set()

    def close(self, deadline_s: float = STOP_DEADLINE_S) -> None:
        """Stop the server (clients are disconnected); safe to call more than once.

        The SDK's stop waits for every client to take the close: one that stopped reading (a
        frozen app, a peer gone from the network) held it for as long as its connection lived
        (49 s in a test). So it runs on a thread, waited for ``deadline_s``; the process still
        ends at once after that (the SDK's runtime does not keep it)."""
        server, self._server = self._server, None
        if server is None:
            return
        if self.subscriptions > 0:
            time.sleep(LINGER_S)  # no condition to wait on: the SDK tells nothing of its queues
        stopping = threading.Thread(target=server.stop, name="foxglove-stop", daemon=True)
        stopping.start()
        stopping.join(deadline_s)
        if stopping.is_alive():
            log.warning("the Foxglove live server did not stop within %g s (a client that does not read?); "
                        "leaving it to the end of the process", deadline_s)
