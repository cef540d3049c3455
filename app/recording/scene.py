"""The simulated scene in a recording: every body on ``/tf``, the geoms as a Foxglove
``SceneUpdate``.

Every MuJoCo body is a TF frame named after the body (the world body is ``world``), its
transform relative to its parent body, so Foxglove's 3D panel composes the chain as ROS
does. Bodies without a joint never move against their parent: they go on ``/tf_static`` once.
A moving body is written on ``/tf`` on the ticks its pose changed by more than ``RESOLUTION``
(most of a run moves only the arm or only the fingers). Each relative pose is a function of
its body's joint alone, so ``JointsFromTf`` puts a run back into a ``qpos`` (``graspapp
render``): a hinge's angle from the rotation, a slide's travel from the translation, a free
body's pose as it is.

The recorder copies ``qpos`` at each tick (a few hundred bytes) and turns many ticks into
messages at once (``PoseBatcher``): each body's relative pose is a closed form of its one joint
(``JointPoses``: a hinge's is cos/sin of its angle against constants of the model), for all
ticks and bodies in a few numpy operations, and the messages are laid out as rows of one byte
table (tests compare the poses with MuJoCo's kinematics and the bytes with the checking
encoder's).
"""

from __future__ import annotations

import struct
from typing import Any

import mujoco
import numpy as np

from app.recording.batch_writer import MESSAGE_FIELDS, MESSAGE_OPCODE, Block

RESOLUTION = 1e-4
"""A body's pose counts as changed when a translation (m) or quaternion component moved by this
(0.1 mm, about 0.01°: below what a viewer or a video shows, above the skins' jitter)."""

WORLD_FRAME = "world"

def body_names(model: mujoco.MjModel) -> list[str]:
    """Each body's TF frame name (``world`` for body 0; ``body<N>`` for an unnamed one)."""
    out = []
    for b in range(model.nbody):
        name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, b)
        out.append(WORLD_FRAME if b == 0 else (name or f"body{b}"))
    return out


def free_bodies(model: mujoco.MjModel) -> list[int]:
    """Bodies on a free joint (the object): their pose is their ``/tf`` frame in ``world``."""
    return [int(model.jnt_bodyid[j]) for j in range(model.njnt)
            if int(model.jnt_type[j]) == int(mujoco.mjtJoint.mjJNT_FREE)]


class TfEncoder:
    """CDR bytes of a ``tf2_msgs/TFMessage`` of some of a fixed set of frames, fast.

    Each ``TransformStamped`` is a fixed run of bytes but for its stamp and seven doubles;
    where its doubles start depends on whether it starts at an offset of 4 or 0 modulo 8
    (CDR aligns a double to 8), so each frame's pieces are made once for both.
    """

    _STAMP = struct.Struct("<iI")

    def __init__(self, frames: list[tuple[str, str]]) -> None:
        """``frames``: (parent frame, child frame) per index."""
        self._pieces = [(self._prefix(parent, child, 4), self._prefix(parent, child, 0)) for parent, child in frames]

    @staticmethod
    def _prefix(parent: str, child: str, start: int) -> bytes:
        """Frame id, child frame id and the padding before the doubles, for a block at ``start`` mod 8
        (the 8 stamp bytes come first)."""
        out = bytearray()
        for s in (parent, child):
            raw = s.encode() + b"\x00"
            out += struct.pack("<I", len(raw)) + raw
            out += b"\x00" * (-(start + 8 + len(out)) % 4)
        out += b"\x00" * (-(start + 8 + len(out)) % 8)
        return bytes(out)

    def encode(self, sec: int, nsec: int, index: np.ndarray | list[int], poses: np.ndarray) -> bytes:
        """``poses``: (len(index), 7) float64 rows: translation x y z (m), rotation x y z w."""
        stamp = self._STAMP.pack(sec, nsec)
        parts = [b"\x00\x01\x00\x00", struct.pack("<I", len(index))]
        # The first block starts at 4 mod 8, every later one at 0 mod 8.
        for k, (i, row) in enumerate(zip(index, np.asarray(poses, dtype="<f8"), strict=True)):
            parts += (stamp, self._pieces[int(i)][min(k, 1)], row.tobytes())
        return b"".join(parts)


def _cross(a: tuple[np.ndarray, ...], b: tuple[np.ndarray, ...]) -> tuple[np.ndarray, ...]:
    """Cross product of vectors given as their three component arrays (far cheaper than np.cross
    on small arrays)."""
    return a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]


def relative_poses(xpos: np.ndarray, xquat: np.ndarray, parent: np.ndarray) -> np.ndarray:
    """(..., nbody, 7): each body's pose in its parent's frame, from world poses (MuJoCo w x y z
    quaternions) to translation + ROS x y z w quaternion."""
    pp, pq = xpos[..., parent, :], xquat[..., parent, :]
    w = pq[..., 0]
    v = (-pq[..., 1], -pq[..., 2], -pq[..., 3])  # the parent's conjugate rotation
    d = xpos - pp
    dv = (d[..., 0], d[..., 1], d[..., 2])
    # p_rel = conj(pq) (p - pp): v' = d + 2w (v x d) + 2 v x (v x d)
    t = tuple(2.0 * c for c in _cross(v, dv))
    vt = _cross(v, t)
    out = np.empty((*xpos.shape[:-1], 7))
    for k in range(3):
        out[..., k] = dv[k] + w * t[k] + vt[k]
    # q_rel = conj(pq) * q (Hamilton product), stored x y z w
    qw = xquat[..., 0]
    qv = (xquat[..., 1], xquat[..., 2], xquat[..., 3])
    vq = _cross(v, qv)
    for k in range(3):
        out[..., 3 + k] = w * qv[k] + qw * v[k] + vq[k]
    out[..., 6] = w * qw - (v[0] * qv[0] + v[1] * qv[1] + v[2] * qv[2])
    return out


def _qmul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    out = np.empty(4)
    mujoco.mju_mulQuat(out, np.asarray(a, dtype=float), np.asarray(b, dtype=float))
    return out


def _rotate(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    out = np.empty(3)
    mujoco.mju_rotVecQuat(out, np.asarray(v, dtype=float), np.asarray(q, dtype=float))
    return out


class JointPoses:
    """Relative poses of bodies with one joint each, straight from ``qpos`` (no kinematics).

    Against its parent a body sits at ``body_pos``/``body_quat`` and its joint moves it from
    there: a hinge by angle θ about an axis through the joint's anchor, so its rotation is
    ``cos(θ/2) u + sin(θ/2) v`` and its translation ``c0 + cos θ c1 + sin θ c2`` with constant
    vectors of the model; a slide by its travel along its axis; a free joint's ``qpos`` is the
    pose in the world. ValueError for a body with no joint, several, or a ball joint.
    """

    def __init__(self, model: mujoco.MjModel, bodies: np.ndarray) -> None:
        jt = mujoco.mjtJoint
        groups: dict[int, list[tuple[int, int, int]]] = {int(jt.mjJNT_HINGE): [], int(jt.mjJNT_SLIDE): [],
                                                         int(jt.mjJNT_FREE): []}
        for k, b in enumerate(int(b) for b in bodies):
            j, count = int(model.body_jntadr[b]), int(model.body_jntnum[b])
            kind = int(model.jnt_type[j]) if count == 1 else -1
            if kind not in groups:
                raise ValueError(f"body {b}: {count} joint(s) (type {kind}): its pose is not one joint's")
            groups[kind].append((k, j, b))
        self.n = len(bodies)
        hinges, slides, frees = (groups[int(t)] for t in (jt.mjJNT_HINGE, jt.mjJNT_SLIDE, jt.mjJNT_FREE))
        self._hk = np.array([k for k, _, _ in hinges], dtype=np.intp)
        self._hq = np.array([int(model.jnt_qposadr[j]) for _, j, _ in hinges], dtype=np.intp)
        u, v, c0, c1, c2 = [], [], [], [], []
        for _, j, b in hinges:
            rest, a, p = model.body_quat[b], model.jnt_axis[j], model.jnt_pos[j]
            w = p - a * np.dot(a, p)
            u.append(rest)
            v.append(_qmul(rest, np.array([0.0, *a])))
            c0.append(model.body_pos[b] + _rotate(rest, w))
            c1.append(-_rotate(rest, w))
            c2.append(-_rotate(rest, np.cross(a, p)))
        self._u, self._v = np.array(u).reshape(-1, 4), np.array(v).reshape(-1, 4)
        self._c0, self._c1, self._c2 = (np.array(c).reshape(-1, 3) for c in (c0, c1, c2))
        self._sk = np.array([k for k, _, _ in slides], dtype=np.intp)
        self._sq = np.array([int(model.jnt_qposadr[j]) for _, j, _ in slides], dtype=np.intp)
        self._spos = np.array([model.body_pos[b] for _, _, b in slides]).reshape(-1, 3)
        self._sdir = np.array([_rotate(model.body_quat[b], model.jnt_axis[j]) for _, j, b in slides]).reshape(-1, 3)
        self._squat = np.array([model.body_quat[b] for _, _, b in slides]).reshape(-1, 4)
        self._fk = np.array([k for k, _, _ in frees], dtype=np.intp)
        self._fq = np.array([int(model.jnt_qposadr[j]) for _, j, _ in frees], dtype=np.intp)

    def __call__(self, qpos: np.ndarray) -> np.ndarray:
        """(N, nq) -> (N, bodies, 7): translation x y z (m), rotation x y z w."""
        n = len(qpos)
        out = np.empty((n, self.n, 7))
        if len(self._hk):
            theta = qpos[:, self._hq]
            half = 0.5 * theta
            q = np.cos(half)[..., None] * self._u + np.sin(half)[..., None] * self._v
            out[:, self._hk, 3:6], out[:, self._hk, 6] = q[..., 1:], q[..., 0]
            out[:, self._hk, :3] = self._c0 + np.cos(theta)[..., None] * self._c1 + np.sin(theta)[..., None] * self._c2
        if len(self._sk):
            out[:, self._sk, :3] = self._spos + qpos[:, self._sq][..., None] * self._sdir
            out[:, self._sk, 3:6], out[:, self._sk, 6] = self._squat[:, 1:], self._squat[:, 0]
        for k, adr in zip(self._fk.tolist(), self._fq.tolist(), strict=True):
            out[:, k, :3] = qpos[:, adr:adr + 3]
            out[:, k, 3:6], out[:, k, 6] = qpos[:, adr + 4:adr + 7], qpos[:, adr + 3]
        return out


_TF_HEAD_SIZE = 39
"""A ``/tf`` message record's first bytes: the MCAP message record header (31), the CDR header and
the number of transforms."""


def _tf_head(row_size: int) -> np.dtype:
    """The fields of a ``/tf`` record's first bytes, in a row of ``row_size`` bytes."""
    return np.dtype({"names": ["length", "channel", "log", "publish", "count"],
                     "formats": ["<u8", "<u2", "<u8", "<u8", "<u4"], "offsets": [1, 9, 15, 23, 35],
                     "itemsize": row_size})


class PoseBatcher:
    """Turns the body poses of many ticks into ``/tf`` messages at once.

    The messages of a batch are laid out as rows of one byte table filled by numpy, so the cost
    per tick is a few slices. Each ``/tf`` message starts with the first moving body (the object,
    free bodies come first), moved or not: then every other body's block starts at 0 mod 8 and
    has one fixed layout (``TfEncoder``).
    """

    BATCH = 128
    """Ticks gathered before the numpy work runs (its fixed cost is large against one tick's)."""

    def __init__(self, model: mujoco.MjModel, batch: int = BATCH) -> None:
        self.model = model
        self.batch = max(1, int(batch))
        self.names = body_names(model)
        self.parent = np.asarray(model.body_parentid, dtype=np.intp)
        jointed = np.zeros(model.nbody, dtype=bool)
        jointed[np.asarray(model.jnt_bodyid, dtype=np.intp)] = True
        jointed[0] = False
        # Bodies with a joint: their frame on ``/tf``; the others go on ``/tf_static``. Free bodies
        # (the object) first: one of them leads every message, and the object moves most often.
        free = set(free_bodies(model))
        self.moving = np.array(sorted(np.flatnonzero(jointed).tolist(), key=lambda b: (b not in free, b)),
                               dtype=np.intp)
        self.fixed = np.array([b for b in range(1, model.nbody) if not jointed[b]], dtype=np.intp)
        self._tf = TfEncoder([(self.names[int(self.parent[b])], self.names[b]) for b in range(model.nbody)])
        # The /tf row: the first moving body's block (variant 0), then every other one's (variant 1).
        pieces = [self._tf._pieces[int(self.moving[0])][0]] + [self._tf._pieces[int(b)][1] for b in self.moving[1:]]
        # The row starts with the record's head (opcode, times …, CDR header, count: _TF_HEAD_SIZE).
        row = bytearray(struct.pack("<B30x4s4x", MESSAGE_OPCODE, b"\x00\x01\x00\x00"))
        stamp_cols, double_cols, lengths = [], [], []
        for piece in pieces:
            start = len(row)
            stamp_cols.append(np.arange(start, start + 8))
            row += bytes(8) + piece
            double_cols.append(np.arange(len(row), len(row) + 56))
            row += bytes(56)
            lengths.append(len(row) - start)
        self._tf_row = np.frombuffer(bytes(row), dtype=np.uint8)
        self._tf_head = _tf_head(len(row))
        self._table = np.tile(self._tf_row, (self.batch, 1))  # the batch's rows, refilled per batch
        # Each block's stamp (sec, nanosec) and seven doubles as fields of the row.
        self._tf_fields = np.dtype({
            "names": [f"{c}{k}" for c in "sd" for k in range(len(pieces))],
            "formats": [("<u4", (2,))] * len(pieces) + [("<f8", (7,))] * len(pieces),
            "offsets": [int(c[0]) for c in stamp_cols] + [int(c[0]) for c in double_cols], "itemsize": len(row)})
        self._tf_lengths = np.asarray(lengths)
        self._tf_widths = np.asarray([_TF_HEAD_SIZE, *lengths])  # the head's, then each block's
        self._joint_poses = JointPoses(model, self.moving)
        self._qpos = np.empty((2 * self.batch, model.nq))  # the captured ticks' qpos, row by row
        self._captured = 0
        self._pending: list[int] = []  # their stamps (ns), once known
        self._last: np.ndarray | None = None  # the previous tick's rounded poses, per moving body

    def poses(self, xpos: np.ndarray, xquat: np.ndarray) -> np.ndarray:
        """(nbody, 7) relative poses (translation, x y z w quaternion) from world poses."""
        return relative_poses(xpos, xquat, self.parent)

    def static_message(self, xpos: np.ndarray, xquat: np.ndarray, ns: int) -> bytes:
        """``/tf_static``: the bodies without a joint, against their parents."""
        rel = self.poses(xpos, xquat)
        sec, nsec = divmod(ns, 1_000_000_000)
        return self._tf.encode(sec, nsec, self.fixed, rel[self.fixed])

    def capture(self, qpos: np.ndarray) -> None:
        """Keep this tick's ``qpos`` (copied into a row: no array made per tick)."""
        if self._captured == len(self._qpos):
            self._qpos = np.concatenate([self._qpos, np.empty_like(self._qpos)])
        self._qpos[self._captured] = qpos
        self._captured += 1

    def records(self, stamps: list[int], channel: int, final: bool = False) -> Block | None:
        """The stamps (ns) of the ticks captured since the last call, in order -> the MCAP message
        records on ``channel``, one after the other, of what changed since the tick before, once
        ``batch`` ticks are pending (or ``final``); None: none yet.

        A pose counts as changed when its value rounded to ``RESOLUTION`` differs from the
        previous tick's: a slow drift still gets written each time it crosses a step, with its
        exact value, so nothing accumulates.
        """
        self._pending += stamps
        if len(self._pending) != self._captured:
            raise ValueError(f"{len(self._pending)} stamps for {self._captured} captured ticks")
        if not self._pending or (len(self._pending) < self.batch and not final):
            return None
        n, self._captured = self._captured, 0
        ns = np.array(self._pending, dtype=np.int64)
        self._pending = []
        stamps = np.empty((n, 2), dtype="<u4")
        stamps[:, 0], stamps[:, 1] = np.divmod(ns, 1_000_000_000)
        rel = self._joint_poses(self._qpos[:n])
        quant = np.round(rel * (1.0 / RESOLUTION)).astype(np.int64)
        if self._last is None:  # the first tick writes everything
            self._last = quant[0] + 1
        moved = np.any(quant != np.concatenate([self._last[None], quant[:-1]]), axis=2)
        self._last = quant[-1]
        written = moved.any(axis=1)  # the ticks with a message
        keep = moved & written[:, None]
        keep[:, 0] = written  # a message starts with the first block, moved or not
        # Each row: the record's header, the CDR header and the transform count, then every block.
        if len(self._table) < n:  # every field below is written again for each batch: only these rows are
            self._table = np.tile(self._tf_row, (n, 1))  # made anew (the strings and padding stay)
        table = self._table[:n]
        head = table.view(self._tf_head)[:, 0]
        lengths = np.where(keep, self._tf_lengths, 0).sum(axis=1)
        head["length"], head["channel"] = MESSAGE_FIELDS + 8 + lengths, channel
        head["log"] = head["publish"] = ns
        head["count"] = keep.sum(axis=1)
        fields = table.view(self._tf_fields)[:, 0]
        for k in range(len(self.moving)):  # a field per block: a strided copy, no index arrays
            fields[f"s{k}"] = stamps
            fields[f"d{k}"] = rel[:, k]
        keep_bytes = np.repeat(np.concatenate([written[:, None], keep], axis=1), self._tf_widths, axis=1)
        ends = np.cumsum(_TF_HEAD_SIZE + lengths[written])
        return Block(channel, ns[written], table[keep_bytes], ends)


class JointsFromTf:
    """A model's ``qpos`` from its bodies' relative poses (``/tf``): the inverse of ``PoseBatcher``.

    A hinge's angle is the rotation its body's pose adds to the body's rest orientation, about
    the joint axis; a slide's travel the translation along its axis; a free body's pose is its
    ``qpos``. A body with several joints or a ball joint cannot be inverted (RenderError text).
    """

    def __init__(self, model: mujoco.MjModel) -> None:
        self.model = model
        self.names = body_names(model)
        self.bodies: dict[str, tuple[int, int, int]] = {}
        """frame name -> (joint type, qpos address, joint id)."""
        for b in range(1, model.nbody):
            n = int(model.body_jntnum[b])
            if n == 0:
                continue
            j = int(model.body_jntadr[b])
            kind = int(model.jnt_type[j])
            if n > 1 or kind == int(mujoco.mjtJoint.mjJNT_BALL):
                raise ValueError(f"body {self.names[b]}: {n} joint(s) of type {kind}: its joints cannot be "
                                 "recovered from its pose")
            self.bodies[self.names[b]] = (kind, int(model.jnt_qposadr[j]), j)

    def apply(self, qpos: np.ndarray, child: str, pose: np.ndarray) -> None:
        """Set the joint of body ``child`` in ``qpos`` from its relative pose (x y z, qx qy qz qw)."""
        entry = self.bodies.get(child)
        if entry is None:
            return
        kind, adr, j = entry
        m = self.model
        b = int(m.jnt_bodyid[j])
        if kind == int(mujoco.mjtJoint.mjJNT_FREE):
            qpos[adr:adr + 7] = (pose[0], pose[1], pose[2], pose[6], pose[3], pose[4], pose[5])
            return
        axis = m.jnt_axis[j]
        rest = m.body_quat[b]
        if kind == int(mujoco.mjtJoint.mjJNT_HINGE):
            rel = np.array([pose[6], pose[3], pose[4], pose[5]])
            turn = np.empty(4)
            mujoco.mju_mulQuat(turn, np.array([rest[0], -rest[1], -rest[2], -rest[3]]), rel)
            qpos[adr] = 2.0 * np.arctan2(float(np.dot(turn[1:], axis)), float(turn[0]))
        else:  # slide: the body's origin moved along the axis, in the body's rest frame
            local = np.empty(3)
            mujoco.mju_rotVecQuat(local, np.asarray(pose[:3]) - m.body_pos[b],
                                  np.array([rest[0], -rest[1], -rest[2], -rest[3]]))
            qpos[adr] = float(np.dot(local, axis))


def model_xml(world: Any) -> str:
    """The world's MJCF as compiled (its ``MjSpec``), so a recording can be redrawn without the
    code or task files that built it."""
    return world.spec.to_xml()


# -- the scene description ------------------------------------------------------------------

def _pose(pos: np.ndarray, quat_wxyz: np.ndarray) -> dict[str, Any]:
    w, x, y, z = (float(v) for v in quat_wxyz)
    return {"position": {"x": float(pos[0]), "y": float(pos[1]), "z": float(pos[2])},
            "orientation": {"x": x, "y": y, "z": z, "w": w}}


def _vec(x: float, y: float, z: float) -> dict[str, float]:
    return {"x": float(x), "y": float(y), "z": float(z)}


def _rgba(model: mujoco.MjModel, g: int) -> dict[str, float]:
    r, gr, b, a = (float(v) for v in model.geom_rgba[g])
    return {"r": r, "g": gr, "b": b, "a": a}


def _geom_primitives(model: mujoco.MjModel, g: int) -> dict[str, list[dict[str, Any]]]:
    """The Foxglove primitives that draw geom ``g`` in its body's frame (empty for a mesh we skip)."""
    t, size = int(model.geom_type[g]), model.geom_size[g]
    pos, quat, color = model.geom_pos[g], model.geom_quat[g], _rgba(model, g)
    gt = mujoco.mjtGeom
    out: dict[str, list[dict[str, Any]]] = {"cubes": [], "spheres": [], "cylinders": []}
    if t == gt.mjGEOM_BOX:
        out["cubes"].append({"pose": _pose(pos, quat), "size": _vec(*(2 * size)), "color": color})
    elif t == gt.mjGEOM_PLANE:
        # An infinite plane: drawn as a 2 m square (or its own half sizes), 1 mm thick.
        sx, sy = (float(size[0]) or 1.0), (float(size[1]) or 1.0)
        out["cubes"].append({"pose": _pose(pos, quat), "size": _vec(2 * sx, 2 * sy, 0.001), "color": color})
    elif t == gt.mjGEOM_SPHERE:
        d = 2 * float(size[0])
        out["spheres"].append({"pose": _pose(pos, quat), "size": _vec(d, d, d), "color": color})
    elif t == gt.mjGEOM_ELLIPSOID:
        out["spheres"].append({"pose": _pose(pos, quat), "size": _vec(*(2 * size)), "color": color})
    elif t in (gt.mjGEOM_CYLINDER, gt.mjGEOM_CAPSULE):
        r, half = float(size[0]), float(size[1])
        out["cylinders"].append({"pose": _pose(pos, quat), "size": _vec(2 * r, 2 * r, 2 * half),
                                 "bottom_scale": 1.0, "top_scale": 1.0, "color": color})
        if t == gt.mjGEOM_CAPSULE:  # the two caps, along the geom's z
            rot = np.zeros(9)
            mujoco.mju_quat2Mat(rot, quat)
            axis = rot.reshape(3, 3)[:, 2]
            for sign in (-1.0, 1.0):
                out["spheres"].append({"pose": _pose(pos + sign * half * axis, quat),
                                       "size": _vec(2 * r, 2 * r, 2 * r), "color": color})
    return out


def scene_update(model: mujoco.MjModel, sec: int, nsec: int) -> dict[str, Any]:
    """A ``foxglove_msgs/SceneUpdate``: one entity per body with geoms, in the body's frame,
    following it (``frame_locked``), from the compiled model's geoms (meshes are not drawn)."""
    names = body_names(model)
    entities = []
    for b in range(model.nbody):
        prims: dict[str, list[dict[str, Any]]] = {"cubes": [], "spheres": [], "cylinders": []}
        for g in range(int(model.body_geomadr[b]), int(model.body_geomadr[b]) + int(model.body_geomnum[b])):
            if model.geom_rgba[g][3] <= 0:  # invisible helpers
                continue
            for kind, items in _geom_primitives(model, g).items():
                prims[kind] += items
        if not any(prims.values()):
            continue
        entities.append({
            "timestamp": {"sec": sec, "nanosec": nsec}, "frame_id": names[b], "id": names[b],
            "lifetime": {"sec": 0, "nanosec": 0}, "frame_locked": True, "metadata": [], "arrows": [],
            **prims, "lines": [], "triangles": [], "texts": [], "models": []})
    return {"deletions": [], "entities": entities}
