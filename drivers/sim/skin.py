"""Where and how hard each fingertip skin is touched, read from MuJoCo's contacts.

The sensor models (``biotac``, ``wts``) only see this: contact points and
normals in the skin body's own frame, normal forces (N), and how fast the
touched surface slides over the skin (m/s).
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import mujoco
import numpy as np

from drivers.base import Fingertip, FingertipFrame, FingertipKind


@dataclass(frozen=True, slots=True)
class SkinContacts:
    """Contacts on one skin. Positions (m) and outward normals in the skin body frame."""

    pos: np.ndarray
    normal: np.ndarray
    force_n: np.ndarray
    slip_m_s: np.ndarray
    other: np.ndarray
    """The geom id touching the skin at each contact."""

    @property
    def total_n(self) -> float:
        return float(self.force_n.sum())


EMPTY = SkinContacts(np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0), np.zeros(0), np.zeros(0, dtype=int))


def read_skins(model: mujoco.MjModel, data: mujoco.MjData, skin_geoms: Sequence[int],
               skin_bodies: Sequence[int], with_slip: bool = False) -> list[SkinContacts]:
    """One ``SkinContacts`` per skin geom; ``with_slip`` also measures sliding speeds."""
    ncon = data.ncon
    if ncon == 0:
        return [EMPTY for _ in skin_geoms]
    contact = data.contact
    geom = np.asarray(contact.geom[:ncon]).reshape(ncon, 2)
    addr = np.asarray(contact.efc_address[:ncon]).reshape(ncon)
    out: list[SkinContacts] = []
    for g, b in zip(skin_geoms, skin_bodies, strict=True):
        first = geom[:, 0] == g
        idx = np.flatnonzero((first | (geom[:, 1] == g)) & (addr >= 0))
        if idx.size == 0:
            out.append(EMPTY)
            continue
        frames = np.asarray(contact.frame[:ncon]).reshape(ncon, 9)[idx]
        world_pos = np.asarray(contact.pos[:ncon]).reshape(ncon, 3)[idx]
        # frame row 0 is the normal from geom1 to geom2: outward from the skin when it is geom1.
        normal_w = frames[:, :3] * np.where(first[idx], 1.0, -1.0)[:, None]
        if model.opt.cone == mujoco.mjtCone.mjCONE_ELLIPTIC:
            force = np.asarray(data.efc_force)[addr[idx]]
        else:
            force = np.empty(idx.size)
            wrench = np.zeros(6)
            for k, i in enumerate(idx):
                mujoco.mj_contactForce(model, data, int(i), wrench)
                force[k] = wrench[0]
        rot = data.xmat[b].reshape(3, 3)
        pos = (world_pos - data.xpos[b]) @ rot
        normal = normal_w @ rot
        slip = _slip_speeds(model, data, geom[idx], world_pos, normal_w, b) if with_slip else np.zeros(idx.size)
        other = np.where(first[idx], geom[idx, 1], geom[idx, 0])
        out.append(SkinContacts(pos, normal, np.maximum(force, 0.0), slip, other))
    return out


def _slip_speeds(model: mujoco.MjModel, data: mujoco.MjData, pairs: np.ndarray, points: np.ndarray,
                 normals: np.ndarray, skin_body: int) -> np.ndarray:
    """Tangential speed (m/s) of the other surface relative to the skin at each point."""
    speeds = np.zeros(len(points))
    vel = np.zeros(6)

    def point_velocity(body: int, point: np.ndarray) -> np.ndarray:
        mujoco.mj_objectVelocity(model, data, mujoco.mjtObj.mjOBJ_BODY, body, vel, 0)
        return vel[3:] + np.cross(vel[:3], point - data.xpos[body])

    for k, (pair, point, n) in enumerate(zip(pairs, points, normals, strict=True)):
        other = int(model.geom_bodyid[pair[1] if model.geom_bodyid[pair[0]] == skin_body else pair[0]])
        rel = point_velocity(other, point) - point_velocity(skin_body, point)
        speeds[k] = float(np.linalg.norm(rel - np.dot(rel, n) * n))
    return speeds


class FrameQueue(Fingertip):
    """A simulated fingertip: frames are pushed by the world as sim time passes and
    reach the host ``latency_s`` after they were sampled (the transport and
    forwarding delay of the real acquisition chain)."""

    def __init__(self, finger: str, kind: FingertipKind, latency_s: float, clock: Callable[[], float]) -> None:
        self.finger = finger
        self.kind = kind
        self._latency = float(latency_s)
        self._now = clock
        # Bounded like a driver's receive buffer: nobody polling must not grow memory.
        self._frames: deque[FingertipFrame] = deque(maxlen=4096)
        self._last: float | None = None
        self._closed = False

    def push(self, values: np.ndarray, t: float) -> None:
        if self._closed:
            return
        self._frames.append(FingertipFrame(self.finger, self.kind, values, t, t + self._latency))

    def poll(self) -> list[FingertipFrame]:
        """Frames whose host receive time has come (sampled ``latency_s`` earlier)."""
        now = self._now() + 1e-9
        frames: list[FingertipFrame] = []
        while self._frames and self._frames[0].receive_time_s <= now:
            frames.append(self._frames.popleft())
        if frames:
            self._last = frames[-1].receive_time_s
        return frames

    def last_receive_time(self) -> float | None:
        return self._last

    def close(self) -> None:
        self._closed = True
        self._frames.clear()
