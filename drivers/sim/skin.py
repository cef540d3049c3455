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

from drivers.base import Fingertip, FingertipFrame


@dataclass(frozen=True, slots=True)
class SkinContacts:
    """Contacts on one skin. Positions (m) and outward normals in the skin body frame."""

    pos: np.ndarray
    normal: np.ndarray
    force_n: np.ndarray
    slip_m_s: np.ndarray
    other: np.ndarray
    """The geom id touching the skin at each contact."""


EMPTY = SkinContacts(np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0), np.zeros(0), np.zeros(0, dtype=int))


class SkinReader:
    """Reads the skins' contacts from one model's data; the geom → skin lookup and the
    cone type are built once (they are constant for a model), not at every frame."""

    def __init__(self, model: mujoco.MjModel, skin_geoms: Sequence[int], skin_bodies: Sequence[int]) -> None:
        self._model = model
        self._n = len(skin_geoms)
        self._lut = np.full(model.ngeom, -1, dtype=np.int64)
        self._lut[np.asarray(skin_geoms, dtype=int)] = np.arange(self._n)
        self._bodies = [int(b) for b in skin_bodies]
        self._elliptic = model.opt.cone == mujoco.mjtCone.mjCONE_ELLIPTIC
        self._empty = [EMPTY] * self._n

    def read(self, data: mujoco.MjData, with_slip: bool = False) -> list[SkinContacts]:
        """One ``SkinContacts`` per skin geom (MuJoCo's order within a skin); ``with_slip`` also
        measures sliding speeds."""
        ncon = data.ncon
        if ncon == 0:
            return list(self._empty)
        contact = data.contact
        geom = contact.geom[:ncon]
        addr = contact.efc_address[:ncon]
        s0, s1 = self._lut[geom[:, 0]], self._lut[geom[:, 1]]
        # Either side is a skin (the lookup is −1 elsewhere), and the contact is active.
        idx = np.flatnonzero(((s0 >= 0) | (s1 >= 0)) & (addr >= 0))
        if idx.size == 0:
            return list(self._empty)
        first = s0[idx] >= 0
        finger = np.where(first, s0[idx], s1[idx])
        # frame row 0 is the normal from geom1 to geom2: outward from the skin when it is geom1.
        normal_w = contact.frame[idx, :3] * np.where(first, 1.0, -1.0)[:, None]
        force, slip = self.forces_and_slip(data, idx, addr[idx], with_slip)
        force = np.maximum(force, 0.0)
        pos_w = contact.pos[idx]
        other = np.where(first, geom[idx, 1], geom[idx, 0])
        out = list(self._empty)
        for k in np.flatnonzero(np.bincount(finger, minlength=self._n)).tolist():
            body = self._bodies[k]
            rot = data.xmat[body].reshape(3, 3)
            sel = finger == k
            out[k] = SkinContacts((pos_w[sel] - data.xpos[body]) @ rot, normal_w[sel] @ rot, force[sel], slip[sel],
                                  other[sel])
        return out

    def forces_and_slip(self, data: mujoco.MjData, idx: np.ndarray, rows: np.ndarray,
                        with_slip: bool) -> tuple[np.ndarray, np.ndarray]:
        """Normal force (N; with the elliptic cone not yet clipped at 0) and sliding speed (m/s;
        zeros unless ``with_slip``) of the contacts ``idx``, whose constraint rows are ``rows``."""
        if self._elliptic:
            force = data.efc_force[rows]
            if with_slip:
                # The contact's tangential constraint rows hold the sliding velocity (m/s)
                # of one surface over the other in the contact frame.
                vel = data.efc_vel
                return force, np.hypot(vel[rows + 1], vel[rows + 2])
            return force, np.zeros(idx.size)
        force = np.empty(idx.size)
        wrench = np.zeros(6)
        for k, i in enumerate(idx):
            mujoco.mj_contactForce(self._model, data, int(i), wrench)
            force[k] = max(wrench[0], 0.0)
        return force, np.zeros(idx.size)


@dataclass(frozen=True, slots=True)
class FlatContacts:
    """The skin contacts of ``n_frames`` consecutive frames, as flat arrays sorted by skin, then
    frame (MuJoCo's order within a frame): ``row`` = skin · n_frames + frame. Positions (m)
    and outward normals in each skin body's frame at its frame's physics state."""

    n_frames: int
    n_skins: int
    row: np.ndarray
    pos: np.ndarray
    normal: np.ndarray
    force_n: np.ndarray
    slip_m_s: np.ndarray
    other: np.ndarray


class SkinLog:
    """Collects the skins' contacts frame by frame and hands them over all at once.

    ``capture`` runs at every fingertip frame (at its physics step) and only copies out the
    skin contacts' raw data; ``take`` turns all frames since the last call into skin-frame
    contacts in one vectorised pass. The values equal ``SkinReader.read`` at each frame:
    the same element-wise arithmetic, and each contact's rotation into its skin frame as a
    stacked (1, 3) @ (3, 3) product (``tests/test_sim_batched_frames.py`` checks both).
    At the WTS-FT's 400 frames/s it saves 10–15 % of a can_850g trial's CPU time against
    ``SkinReader.read`` at every frame (bench/bench_twins.py, docs/speed.md).
    """

    def __init__(self, reader: SkinReader) -> None:
        self._r = reader
        self._bodies = np.asarray(reader._bodies, dtype=int)
        self._lut = reader._lut.tolist()
        self._clear()

    def _clear(self) -> None:
        self._frames = 0
        self._which: list[int] = []
        self._parts: list[tuple[np.ndarray, ...]] = []

    def capture(self, data: mujoco.MjData, with_slip: bool = False) -> None:
        """Keep this physics state's skin contacts as the next frame's."""
        frame = self._frames
        self._frames += 1
        ncon = data.ncon
        if ncon == 0:
            return
        contact = data.contact
        geom = contact.geom[:ncon]
        addr = contact.efc_address[:ncon]
        # Either side a skin, the contact active: a few contacts, so plain Python beats numpy calls.
        lut, active = self._lut, addr.tolist()
        picked = [(i, lut[a], lut[b]) for i, (a, b) in enumerate(geom.tolist())
                  if (lut[a] >= 0 or lut[b] >= 0) and active[i] >= 0]
        if not picked:
            return
        idx = np.array([i for i, _, _ in picked], dtype=np.intp)
        skin = np.array([(a, b) for _, a, b in picked], dtype=np.int64).reshape(len(picked), 2)
        rows = addr[idx]
        force, slip = self._r.forces_and_slip(data, idx, rows, with_slip)
        self._which.append(frame)
        self._parts.append((skin, geom[idx], contact.pos[idx], contact.frame[idx, :3], force, slip,
                            data.xpos[self._bodies], data.xmat[self._bodies]))

    def take(self) -> FlatContacts:
        """Everything captured since the last call (then starts over)."""
        n_frames, n_skins = self._frames, self._r._n
        which, parts = self._which, self._parts
        self._clear()
        if not parts:
            z = np.zeros(0)
            return FlatContacts(n_frames, n_skins, np.zeros(0, dtype=np.int64), np.zeros((0, 3)), np.zeros((0, 3)),
                                z, z, np.zeros(0, dtype=int))
        counts = [len(p[2]) for p in parts]
        if len(parts) == 1:
            skin, geom, pos_w, frame_w, force, slip, xpos, xmat = parts[0]
            cap = np.zeros(counts[0], dtype=np.int64)
        else:
            skin, geom, pos_w, frame_w, force, slip = (np.concatenate([p[j] for p in parts]) for j in range(6))
            xpos, xmat = np.stack([p[6] for p in parts]), np.stack([p[7] for p in parts])
            cap = np.repeat(np.arange(len(parts)), counts)
        xpos = xpos.reshape(-1, n_skins, 3)
        xmat = xmat.reshape(-1, n_skins, 3, 3)
        first = skin[:, 0] >= 0
        finger = np.where(first, skin[:, 0], skin[:, 1])
        row = finger * n_frames + np.asarray(which)[cap]
        if row.size > 1 and (row[1:] < row[:-1]).any():
            order = np.argsort(row, kind="stable")
            row, first, finger, cap = row[order], first[order], finger[order], cap[order]
            geom, pos_w, frame_w, force, slip = geom[order], pos_w[order], frame_w[order], force[order], slip[order]
        # frame row 0 is the normal from geom1 to geom2: outward from the skin when it is geom1.
        normal_w = frame_w * np.where(first, 1.0, -1.0)[:, None]
        rot = xmat[cap, finger]  # (n, 3, 3)
        pos = np.matmul((pos_w - xpos[cap, finger])[:, None, :], rot)[:, 0, :]
        normal = np.matmul(normal_w[:, None, :], rot)[:, 0, :]
        other = np.where(first, geom[:, 1], geom[:, 0])
        return FlatContacts(n_frames, n_skins, row, pos, normal, np.maximum(force, 0.0), slip, other)


class FrameQueue(Fingertip):
    """A simulated fingertip: frames are pushed by the world as sim time passes and
    reach the host ``latency_s`` after they were sampled (the transport and
    forwarding delay of the real acquisition chain)."""

    def __init__(self, finger: str, kind: str, latency_s: float, clock: Callable[[], float]) -> None:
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

    def push_many(self, values: np.ndarray, times: Sequence[float]) -> None:
        """Queue one frame per row of ``values`` (k, n), sampled at ``times`` (s)."""
        if self._closed:
            return
        finger, kind, latency, frame = self.finger, self.kind, self._latency, FingertipFrame
        self._frames.extend([frame(finger, kind, v, t, t + latency) for v, t in zip(values, times, strict=True)])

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
