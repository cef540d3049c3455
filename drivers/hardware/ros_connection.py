"""Opening and closing a rosbridge connection with roslibpy, for the Sawyer arm and the IMU.

roslibpy (optional extra ``sawyer``) runs one Twisted reactor for the whole
process in a background thread and reconnects lost connections on its own.
A robot driver must not do that silently: messages published while the link
is down are queued and would be flushed on reconnect, replaying stale
commands. So the drivers here treat a lost connection as a fault and switch
reconnection off.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable
from types import ModuleType
from typing import Any

from drivers.errors import DeviceNotFound

LOG = logging.getLogger(__name__)


def import_roslibpy() -> ModuleType:
    """The roslibpy module, or DeviceNotFound saying how to install it."""
    try:
        import roslibpy
    except ImportError as exc:
        raise DeviceNotFound(
            f"roslibpy is not installed ({exc}); the Sawyer and ROS IMU drivers need it: pip install graspapp[sawyer]"
        ) from exc
    return roslibpy


def url(host: str, port: int) -> str:
    return f"ws://{host}:{port}"


def connect(host: str, port: int, timeout_s: float) -> Any:
    """A connected ``roslibpy.Ros``; DeviceNotFound when no rosbridge answers within ``timeout_s``."""
    roslibpy = import_roslibpy()
    ros = _new_ros(roslibpy, host, port)
    try:
        ros.run(timeout=timeout_s)
    except Exception as exc:  # roslibpy raises its own RosTimeoutError, or socket errors
        stop_reconnecting(ros)
        raise DeviceNotFound(
            f"no rosbridge server at {url(host, port)} within {timeout_s:g} s ({exc!r}); "
            "is rosbridge_server running on the robot's ROS machine and the port open?"
        ) from exc
    return ros


def _new_ros(roslibpy: ModuleType, host: str, port: int) -> Any:
    """``roslibpy.Ros(host, port)``, created on the reactor thread once the reactor runs.

    roslibpy starts connecting in its constructor; called from another thread
    while the shared reactor sleeps, that connect would wait for the reactor's
    next wake-up (up to a second).
    """
    try:
        from twisted.internet import reactor, threads
    except ImportError:  # another roslibpy transport: nothing to wake
        return roslibpy.Ros(host=host, port=port)
    if reactor.running:
        return threads.blockingCallFromThread(reactor, roslibpy.Ros, host=host, port=port)
    return roslibpy.Ros(host=host, port=port)


def wait_for_first(ros: Any, has_arrived: Callable[[], bool], timeout_s: float, missing: str) -> None:
    """Wait (polling, ≤ ``timeout_s``) until ``has_arrived()``; else close ``ros`` and raise
    DeviceNotFound with the ``missing`` description."""
    deadline = time.monotonic() + timeout_s
    while not has_arrived():
        if time.monotonic() > deadline:
            close(ros)
            raise DeviceNotFound(f"{missing} within {timeout_s:g} s")
        time.sleep(0.01)


def stop_reconnecting(ros: Any) -> None:
    """Tell roslibpy's reconnecting factory to give up (autobahn/twisted transport)."""
    factory = getattr(ros, "factory", None)
    stop = getattr(factory, "stopTrying", None)
    if stop is None:
        return
    try:
        from twisted.internet import reactor

        reactor.callFromThread(stop)
    except Exception:  # best effort while shutting down
        LOG.debug("could not stop roslibpy reconnecting", exc_info=True)


def close(ros: Any) -> None:
    """Stop reconnecting and close the connection; never stops the shared reactor."""
    stop_reconnecting(ros)
    try:
        if ros.is_connected:
            ros.close(timeout=2)
    except Exception:  # closing must not raise out of a rig shutdown
        LOG.debug("closing rosbridge connection failed", exc_info=True)
