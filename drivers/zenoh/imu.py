"""The hand's IMU served by ``graspapp serve`` on another computer, as a local ``Imu`` to the tree.

The server reads the IMU where it is (over the Sawyer's rosbridge) and publishes each sample on
``/imu`` as a ``sensor_msgs/Imu`` (CDR, rmw_zenoh's key and attachment), holding a liveliness
token while it does. Here the orientation becomes yaw and pitch as on a local IMU
(``drivers.hardware.ros_imu``), timed when this computer had it, on the rig's clock. ``fault()``
names the serving host once its token is gone (the tree's device-health guard then stops the
task in the safe stop), and says so when samples stop coming while the token is still there.
"""

from __future__ import annotations

import threading
from typing import Any

from drivers.base import Imu, ImuSample
from drivers.clock import Clock
from drivers.errors import DriverError
from drivers.hardware.config import ZENOH_CONNECT_TIMEOUT_S
from drivers.hardware.ros_imu import yaw_pitch_from_quaternion
from drivers.zenoh.session import RemoteDevice, ZenohLink, on_own_link
from drivers.zenoh.wire import IMU_TYPE, decoder

IMU_TOPIC = "/imu"
"""How long opening waits for the server's token and its first sample."""
STALE_AFTER_S = 1.0
"""Samples older than this are a fault (the server's own rosbridge IMU faults after 0.5 s, and its
token goes; this catches a network that is silent while the lease has not yet run out)."""


class ZenohImu(RemoteDevice, Imu):
    def __init__(self, link: ZenohLink, clock: Clock, connect_timeout_s: float = ZENOH_CONNECT_TIMEOUT_S,
                 stale_after_s: float = STALE_AFTER_S) -> None:
        self._clock, self._stale_after_s = clock, stale_after_s
        self._decode = decoder(IMU_TYPE)
        self._lock = threading.Lock()
        self._first = threading.Event()
        self._sample: ImuSample | None = None
        self._problem: str | None = None
        self._open(link, "imu", IMU_TOPIC, IMU_TYPE, connect_timeout_s,
                   "that reaches the IMU's rosbridge", self._on_sample)
        if not self._first.wait(connect_timeout_s):
            self.close()
            raise DriverError(f"imu: graspapp serve announces {IMU_TOPIC} at {', '.join(link.endpoints)} but sent "
                              f"no sample within {connect_timeout_s:g} s")

    def _on_sample(self, sample: Any) -> None:
        now = self._clock.now()
        try:
            q = self._decode(bytes(sample.payload.to_bytes())).orientation
            yaw, pitch = yaw_pitch_from_quaternion(q.x, q.y, q.z, q.w)
        except Exception as exc:  # noqa: BLE001 - a bad sample is named by fault() while none is good
            self._problem = f"a sample on {sample.key_expr} is not a {IMU_TYPE} with an orientation: {exc}"
            return
        with self._lock:
            self._sample = ImuSample(time_s=now, yaw_rad=yaw, pitch_rad=pitch)
        self._first.set()

    def read(self) -> ImuSample:
        with self._lock:
            assert self._sample is not None  # the constructor waited for the first sample
            return self._sample

    def fault(self) -> str | None:
        if self.gone:
            return self.gone
        age = self._clock.now() - self.read().time_s
        if age > self._stale_after_s:
            return (f"no {IMU_TOPIC} sample from {', '.join(self.hosts) or 'graspapp serve'} for {age:.2f} s"
                    + (f" ({self._problem})" if self._problem else ""))
        return None


def open_zenoh_imu(endpoints: list[str], clock: Clock, stale_after_s: float | None = None,
                   connect_timeout_s: float = ZENOH_CONNECT_TIMEOUT_S) -> ZenohImu:
    """The IMU served at ``endpoints``, on a session of its own."""
    stale = STALE_AFTER_S if stale_after_s is None else stale_after_s
    return on_own_link(endpoints, lambda link: ZenohImu(link, clock, connect_timeout_s, stale_after_s=stale))
