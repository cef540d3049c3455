"""The AR10 served by ``graspapp serve`` on another computer, as a local ``Hand`` to the tree.

- Commands: ``sensor_msgs/JointState`` on ``/hand/targets`` (``position``: the six targets,
  Maestro units), published at once by ``set_targets`` and repeated every ``HEARTBEAT_S`` by a
  thread, so the stream goes on while the tree waits on other things. When the stream stops
  (this process killed, network down), the serving side holds the hand where it is; it does not
  send it home.
- ``positions``, ``is_moving`` and ``set_speed``: Zenoh queries to the server on
  ``/hand/joint_states`` (a round trip, as the Maestro's serial request is), answered with a
  JointState: the measured positions in ``position``; for ``?what=moving`` 1.0 in every
  ``velocity`` while moving; ``?what=speed`` carries a JointState (``velocity``: speed,
  ``effort``: acceleration) and returns once the Maestro has it, so that later targets move at it.
- Liveliness: the server's token for the hand; when it goes, ``fault()`` names the host.
"""

from __future__ import annotations

import os
import threading
import time
from typing import Any

import numpy as np

from drivers.base import HAND_JOINTS, MAESTRO_MAX, MAESTRO_MIN, Hand, hand_limits, hand_targets
from drivers.errors import DriverError
from drivers.hardware.config import ZENOH_CONNECT_TIMEOUT_S
from drivers.zenoh.keys import pack_attachment, topic_key
from drivers.zenoh.session import RemoteDevice, ZenohLink, on_own_link
from drivers.zenoh.wire import JOINT_STATE_TYPE, decoder, encoder, stamp

COMMAND_TOPIC = "/hand/targets"
STATE_TOPIC = "/hand/joint_states"
HEARTBEAT_S = 0.05
"""The command stream's period while no new target is set (20 Hz)."""
QUERY_TIMEOUT_S = 1.0


def joint_state(position: Any = (), velocity: Any = (), effort: Any = ()) -> dict[str, Any]:
    """A JointState of the six hand joints, stamped now."""
    return {"header": {"stamp": stamp(time.time_ns()), "frame_id": "hand"}, "name": list(HAND_JOINTS),
            "position": [float(v) for v in position], "velocity": [float(v) for v in velocity],
            "effort": [float(v) for v in effort]}


class ZenohHand(RemoteDevice, Hand):
    def __init__(self, link: ZenohLink, connect_timeout_s: float = ZENOH_CONNECT_TIMEOUT_S) -> None:
        self._encode, self._decode = encoder(JOINT_STATE_TYPE), decoder(JOINT_STATE_TYPE)
        self._state_key = topic_key(STATE_TOPIC, JOINT_STATE_TYPE)
        self._lo, self._hi = np.full(6, float(MAESTRO_MIN)), np.full(6, float(MAESTRO_MAX))
        self._targets: np.ndarray | None = None
        self._sequence = 0
        self._gid = os.urandom(16)
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._open(link, "hand", STATE_TOPIC, JOINT_STATE_TYPE, connect_timeout_s, "the hand is plugged into")
        try:
            self._command = link.session.declare_publisher(topic_key(COMMAND_TOPIC, JOINT_STATE_TYPE), express=True)
            self._entities = (self._command,)
            self._thread = threading.Thread(target=self._heartbeat, name="zenoh hand commands", daemon=True)
            self._thread.start()
        except BaseException:
            self.close()
            raise

    def _send(self, targets: np.ndarray) -> None:
        with self._lock:
            self._sequence += 1
            attachment = pack_attachment(self._sequence, time.time_ns(), self._gid)
        self._command.put(self._encode(joint_state(targets)), attachment=attachment)

    def _heartbeat(self) -> None:
        while not self._stop.wait(HEARTBEAT_S):
            targets = self._targets
            if targets is not None:
                self._send(targets)

    def set_limits(self, s_min: np.ndarray, s_max: np.ndarray) -> None:
        self._lo, self._hi = hand_limits(s_min, s_max)

    def set_targets(self, targets: np.ndarray) -> None:
        t = np.round(np.clip(hand_targets(targets), self._lo, self._hi))
        self._targets = t
        self._send(t)

    def targets(self) -> np.ndarray:
        if self._targets is None:
            return self.positions()
        return self._targets.copy()

    def _query(self, what: str, payload: bytes | None = None) -> Any:
        replies = list(self._link.session.get(f"{self._state_key}?what={what}", payload=payload,
                                              timeout=QUERY_TIMEOUT_S))
        for reply in replies:
            if reply.ok is not None:
                return self._decode(bytes(reply.ok.payload.to_bytes()))
            raise DriverError(f"hand: the server could not read {what}: {bytes(reply.err.payload.to_bytes())!r}")
        raise DriverError(f"hand: no answer from graspapp serve at {', '.join(self._link.endpoints)} "
                          f"within {QUERY_TIMEOUT_S:g} s" + (f" ({self.fault()})" if self.fault() else ""))

    def positions(self) -> np.ndarray:
        return np.asarray(self._query("positions").position, dtype=float)

    def is_moving(self) -> bool:
        return any(v != 0.0 for v in self._query("moving").velocity)

    def set_speed(self, speed: int, acceleration: int) -> None:
        self._query("speed", self._encode(joint_state(velocity=[speed] * 6, effort=[acceleration] * 6)))

    def fault(self) -> str | None:
        return self.gone

    def close(self) -> None:
        """Stops the command stream: the serving side then holds the hand where it is."""
        self._stop.set()
        if self._thread is not None and self._thread is not threading.current_thread():
            self._thread.join(2.0)
        super().close()


def open_zenoh_hand(endpoints: list[str], connect_timeout_s: float = ZENOH_CONNECT_TIMEOUT_S) -> ZenohHand:
    """The hand served at ``endpoints``, on a session of its own."""
    return on_own_link(endpoints, lambda link: ZenohHand(link, connect_timeout_s))
