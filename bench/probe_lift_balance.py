"""The box's force balance in the lift, contact by contact and tick by tick (issue 12, ninth step).

    python bench/probe_lift_balance.py [--task cube_box] [--fingertip wts_ft] [--mass-g 140]
                                       [--seeds 1 2 3] [--shake-s 2] [--every 0.1]

Runs the product's task through ``bench/probe_grasp_mechanics.py``'s observer (nothing in the run is
changed) and, at every control tick, reads each contact on the object with ``mujoco.mj_contactForce``
and puts it on the object's own shape (a box or a tapered box: the study's cube box):

- which face it is on (the four sides, top, bottom), its height below the top edge and its distance
  to the face's nearest vertical edge;
- its normal and friction force, how far the contact normal is off the face's normal (0: a face on
  the face; large: a pad corner or an edge of the box), how much of its friction cone it uses and
  how fast the two surfaces slide there (from the bodies' Jacobians at the contact point);
- the vertical parts: what the normals push (the taper's wedge: each side leans in, so a squeeze
  pushes the box down) and what friction carries.

Per tick it sums every force on the object against m·(a − g), the moment about its centre of mass,
the object's rotation since the hold, the finger joints' motion since the hold (positive: opened),
and the grasp frame's acceleration (the arm's). It prints the contacts at the hold and every
``--every`` seconds of the lift until the object has moved 10 mm in the hand, and what gave way
first. Findings: docs/calibration.md, "Issue 12, ninth step".
"""

from __future__ import annotations

import argparse
import math
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import mujoco
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from bench.probe_grasp_mechanics import (  # noqa: E402
    SOURCES,
    Case,
    G,
    Probe,
    RunRecord,
    drop_tick,
    hold_tick,
    run_probe,
    save_figure,
    verdict,
)
from drivers.base import FINGERS  # noqa: E402

FACES = ("+x", "-x", "+y", "-y", "top", "bottom")
SHORT = {**{f"{f}_skin": f"{f[:1]}-pad" for f in FINGERS}, **{f"{f}_links": f"{f[:1]}-link" for f in FINGERS},
         "palm": "palm", "table": "table"}


@dataclass(frozen=True)
class BoxShape:
    """The object's box: bottom footprint (m), height (m), each side's inward lean (rad)."""

    half_x: float
    half_y: float
    height: float
    taper: float

    def planes(self) -> tuple[np.ndarray, np.ndarray]:
        """Outward unit normals (6, 3) and offsets (6,) of the faces, object frame (origin: bottom centre)."""
        c, s = math.cos(self.taper), math.sin(self.taper)
        normals = np.array([[c, 0, s], [-c, 0, s], [0, c, s], [0, -c, s], [0, 0, 1], [0, 0, -1]])
        offsets = np.array([self.half_x * c, self.half_x * c, self.half_y * c, self.half_y * c, self.height, 0.0])
        return normals, offsets

    def half_width_at(self, z: float, axis: int) -> float:
        return (self.half_x if axis == 0 else self.half_y) - z * math.tan(self.taper)

    def locate(self, p: np.ndarray) -> tuple[int, float, float]:
        """A point on the box (object frame, m): the index of its face (FACES), its height below the
        top edge and its distance to the face's nearest edge (a side: the vertical edges), m."""
        normals, offsets = self.planes()
        k = int(np.argmax(normals @ p - offsets))
        if k < 4:
            axis = 1 if k < 2 else 0  # the face's vertical edges bound it along the other horizontal axis
            to_edge = self.half_width_at(p[2], axis) - abs(p[axis])
        else:
            to_edge = min(self.half_width_at(p[2], 0) - abs(p[0]), self.half_width_at(p[2], 1) - abs(p[1]))
        return k, self.height - p[2], float(to_edge)


@dataclass
class Contact:
    source: str
    pos_mm: np.ndarray  # object frame
    face: str
    below_top_mm: float
    to_edge_mm: float
    fn: float  # N
    ft: float  # |friction| N
    fn_z: float  # world-vertical part of the normal force on the object (N)
    ft_z: float  # world-vertical part of the friction force on the object (N)
    off_face_deg: float  # contact normal against the face's normal
    cone: float  # |f_t| / μ f_n
    slide_mm_s: float  # tangential speed between the two surfaces at the contact


@dataclass
class Balance:
    t: float
    phase: str
    contacts: list[Contact]
    force: np.ndarray  # sum of the contact forces on the object (world, N)
    moment: np.ndarray  # their moment about the object's centre of mass (world, N·m)
    rot: np.ndarray  # object's rotation matrix
    omega: np.ndarray  # object's angular velocity (world, rad/s)
    joint_q: np.ndarray  # (6,) hand joints
    joint_torque: np.ndarray  # (3, 6) N·m on each hand joint (+ closes): the object's contacts, servo, brake
    grasp_pos: np.ndarray  # grasp site (m)


@dataclass
class BalanceProbe(Probe):
    box: BoxShape | None = None
    rows: list[Balance] = field(default_factory=list)

    def on_start(self, loaded: Any, rig: Any, compiled: Any) -> None:
        super().on_start(loaded, rig, compiled)
        shape = loaded.document.object.shape
        if shape.kind not in ("box", "tapered_box"):
            raise SystemExit(f"probe_lift_balance: the object's shape is {shape.kind!r}; this probe reads boxes")
        x, y, z = (s / 1000.0 for s in shape.size_mm)
        self.box = BoxShape(x / 2, y / 2, z, math.radians(getattr(shape, "taper_deg", 0.0)))
        self._planes = self.box.planes()
        self._jacp, self._jacr = np.zeros((3, self.world.model.nv)), np.zeros((3, self.world.model.nv))
        self._vel = np.zeros(6)

    def on_tick(self, now_s: float, state: Any) -> None:
        super().on_tick(now_s, state)
        self.rows.append(self._balance(now_s, state.phase or ""))

    def _point_velocity(self, body: int, point: np.ndarray) -> np.ndarray:
        m, d = self.world.model, self.world.data
        mujoco.mj_jac(m, d, self._jacp, None, point, body)
        return self._jacp @ d.qvel

    def _balance(self, now_s: float, phase: str) -> Balance:
        w, m, d = self.world, self.world.model, self.world.data
        body = w.h.object_body
        origin, rot = d.xpos[body], d.xmat[body].reshape(3, 3)
        com = d.xipos[body]
        normals = self._planes[0]
        box = self.box
        assert box is not None
        contacts, force, moment = [], np.zeros(3), np.zeros(3)
        hand_torque = np.zeros(len(w.h.hand_dof))
        for i in range(d.ncon):
            c = d.contact[i]
            g1, g2 = int(c.geom[0]), int(c.geom[1])
            if c.efc_address < 0 or self._is_object[g1] == self._is_object[g2]:
                continue
            other = g2 if self._is_object[g1] else g1
            src = int(self._source[other])
            mujoco.mj_contactForce(m, d, i, self._wrench)
            frame = c.frame.reshape(3, 3)
            sign = 1.0 if self._is_object[g2] else -1.0  # the force acts on geom2 along +normal
            fn_vec = sign * self._wrench[0] * frame[0]
            ft_vec = sign * (self._wrench[1] * frame[1] + self._wrench[2] * frame[2])
            f = fn_vec + ft_vec
            force += f
            moment += np.cross(c.pos - com, f)
            p = rot.T @ (c.pos - origin)
            k, below_top, to_edge = box.locate(p)
            inward = rot @ -normals[k]  # a push onto face k points along its inward normal
            fn_dir = fn_vec / (np.linalg.norm(fn_vec) or 1.0)
            off = math.degrees(math.acos(float(np.clip(fn_dir @ inward, -1.0, 1.0))))
            v_other = self._point_velocity(int(m.geom_bodyid[other]), c.pos)  # (leaves its Jacobian in _jacp)
            if 0 <= src < 6:  # a finger's skin or link: the object pushes it back with -f at the contact
                hand_torque -= self._jacp[:, w.h.hand_dof].T @ f
            rel = v_other - self._point_velocity(body, c.pos)
            slide = rel - (rel @ frame[0]) * frame[0]
            fn = float(self._wrench[0])
            ft = float(np.hypot(self._wrench[1], self._wrench[2]))
            contacts.append(Contact(
                SOURCES[src] if src >= 0 else (mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_GEOM, other) or "?"),
                p * 1e3, FACES[k], below_top * 1e3, to_edge * 1e3, fn, ft, float(fn_vec[2]),
                float(ft_vec[2]), off, ft / (c.friction[0] * fn) if fn > 1e-6 else 0.0,
                float(np.linalg.norm(slide)) * 1e3))
        mujoco.mj_objectVelocity(m, d, mujoco.mjtObj.mjOBJ_BODY, body, self._vel, 0)
        # The object's contacts' torque on each hand joint (J^T f at each contact point; a joint at its
        # stop carries part of it in its limit, which this leaves out), the servos' and the brakes'.
        torque = np.array([hand_torque, d.actuator_force[w.h.hand_actuators], d.actuator_force[w.h.lock_actuators]])
        return Balance(now_s, phase, contacts, force, moment, rot.copy(), self._vel[:3].copy(),
                       d.qpos[w.h.hand_qpos].copy(), torque, d.site_xpos[w.h.grasp_site].copy())


def _second_derivative(ts: np.ndarray, x: np.ndarray) -> np.ndarray:
    """d²x/dt² per tick, smoothed over 50 ms (five control ticks)."""
    a = np.gradient(np.gradient(x, ts, axis=0), ts, axis=0)
    kernel = np.ones(5) / 5
    return np.column_stack([np.convolve(a[:, j], kernel, mode="same") for j in range(x.shape[1])])


def _rotation_deg(a: np.ndarray, b: np.ndarray) -> float:
    cos = (np.trace(a.T @ b) - 1.0) / 2.0
    return math.degrees(math.acos(float(np.clip(cos, -1.0, 1.0))))


def _grouped(contacts: list[Contact]) -> dict[str, list[Contact]]:
    out: dict[str, list[Contact]] = {}
    for c in contacts:
        out.setdefault(c.source, []).append(c)
    return out


def contact_lines(row: Balance) -> list[str]:
    """One line per source: where on the box, how it pushes, how it slides."""
    out = []
    for src, cs in _grouped(row.contacts).items():
        fn = sum(c.fn for c in cs)
        big = max(cs, key=lambda c: c.fn)
        faces = "/".join(dict.fromkeys(c.face for c in cs))
        out.append(
            f"      {SHORT.get(src, src):7s} {len(cs)} on {faces:6s} {big.below_top_mm:5.1f} mm below top, "
            f"{big.to_edge_mm:5.1f} mm from edge, off face {big.off_face_deg:4.0f}°; N {fn:5.2f} "
            f"T {sum(c.ft for c in cs):5.2f}; vertical: normals {sum(c.fn_z for c in cs):+5.2f} "
            f"friction {sum(c.ft_z for c in cs):+5.2f} N; cone {max(c.cone for c in cs):.2f}, "
            f"slide {max(c.slide_mm_s for c in cs):6.1f} mm/s")
    return out


def _tilt_deg(pts: np.ndarray) -> float:
    """The largest tilt of a skin's contact normals off the pad's face normal (column 4: normal z)."""
    return float(np.degrees(np.arccos(np.clip(pts[:, 4], -1.0, 1.0))).max())


def closing_lines(r: RunRecord) -> list[str]:
    """The grasp phase: each finger's first touch (time, pad tilt, cells ≥ ζ then and at most in the
    next 0.2 s), how far the box moved on the table after the thumb's touch, how far each proximal
    joint was pushed back from its most flexed, and each pad's tilt at the grasp's end."""
    grasp = [*r.phase_index("grasp"), hold_tick(r)]
    if not grasp:
        return []
    end = r.ticks[grasp[-1]]
    parts, first_t = [], []
    for k, f in enumerate(FINGERS):
        touch = next((i for i in grasp if len(r.ticks[i].skin_pts[k])), None)
        if touch is None:
            parts.append(f"{f} never touched")
            continue
        t = r.ticks[touch]
        soon = [r.ticks[i].over_zeta[k] for i in grasp if t.t <= r.ticks[i].t <= t.t + 0.2]
        first_t.append(t.t)
        parts.append(f"{f} {t.t:.2f} s tilt {_tilt_deg(t.skin_pts[k]):.0f}° {t.over_zeta[k]} cells ≥ζ "
                     f"(≤ {max(soon)} in 0.2 s)")
    out = ["  closing: first touch " + "; ".join(parts)]
    if first_t:
        t0 = min(first_t)
        start = next(i for i in grasp if r.ticks[i].t >= t0)
        path = np.array([r.ticks[i].com[:2] for i in grasp if r.ticks[i].t >= t0])
        reach = np.linalg.norm(path - path[0], axis=1).max() * 1e3
        q = np.array([r.ticks[i].joint_q for i in grasp if r.ticks[i].t >= t0])
        back = q.max(axis=0) - end.joint_q
        tilts = [f"{_tilt_deg(end.skin_pts[k]):.0f}°" if len(end.skin_pts[k]) else "–" for k in range(3)]
        out.append(f"    the box moved up to {reach:.0f} mm on the table from the first touch "
                   f"({np.linalg.norm(end.com[:2] - r.ticks[start].com[:2]) * 1e3:.0f} mm net at the grasp's end); "
                   "proximal joints pushed back from their most flexed by "
                   + "/".join(f"{back[2 * k]:.2f}" for k in range(3)) + " rad (thumb/index/ring); pad tilt at the "
                   "end " + "/".join(tilts) + "; latched " + "/".join("y" if x else "n" for x in end.latched))
    return out


def describe_balance(r: RunRecord, rows: list[Balance], every_s: float) -> list[str]:
    mass = r.mass_kg
    out = [f"{r.case.label}, seed {r.seed}: {verdict(r)}", *closing_lines(r)]
    if not r.phase_index("lift"):
        return out
    h = hold_tick(r)
    drop = drop_tick(r)
    end = drop if drop is not None else len(rows) - 1
    ts = np.array([b.t for b in rows])
    a_obj = _second_derivative(ts, np.array([t.com for t in r.ticks]))
    a_hand = _second_derivative(ts, np.array([b.grasp_pos for b in rows]))
    picks, next_t = [], rows[h].t
    for i in range(h, end + 1):
        if rows[i].t >= next_t - 1e-9 or i in (h, end):
            picks.append(i)
            next_t = rows[i].t + every_s
    picks = list(dict.fromkeys(picks))
    for i in picks:
        b = rows[i]
        need = mass * (a_obj[i] + np.array([0.0, 0.0, G]))
        wedge = sum(c.fn_z for c in b.contacts if c.source.endswith("_skin"))
        out.append(
            f"  t {b.t:5.2f} s ({b.phase}, {b.t - rows[h].t:+.2f} s): ΣF {_v(b.force)} N against m(a+g) {_v(need)} N; "
            f"moment {_v(b.moment * 1e3)} N·mm; box turned {_rotation_deg(rows[h].rot, b.rot):4.1f}° since the hold, "
            f"|ω| {np.linalg.norm(b.omega):.2f} rad/s; pads' wedge (normals' vertical) {wedge:+.2f} N; "
            f"hand a_z {a_hand[i, 2]:+.2f} m/s²; joints opened {_joints_opened(rows[h].joint_q, b.joint_q)} rad")
        out.append("      " + _controller(r.ticks[i]))
        out.append("      " + _torques(b))
        out.extend(contact_lines(b))
    out.append("  gave way first: " + first_to_give(r, rows, h, end))
    return out


def _controller(t: Any) -> str:
    """Per finger: the detector's contact, the controller's latch, servo and brake torque (fractions of
    stall and holding torque, proximal/distal)."""
    return "; ".join(f"{f[:1]} C {'y' if t.contact[k] else 'n'} latched {'y' if t.latched[k] else 'n'} servo "
                     f"{t.servo[2 * k]:+.2f}/{t.servo[2 * k + 1]:+.2f} brake {t.brake[2 * k]:.2f}/"
                     f"{t.brake[2 * k + 1]:.2f}" for k, f in enumerate(FINGERS))


def _torques(b: Balance) -> str:
    """Per finger, proximal/distal: the contacts', the servo's and the brake's torque (N·m, + closes)."""
    c, s, k = b.joint_torque * 1e3
    return "torque mN·m contacts/servo/brake: " + "; ".join(
        f"{f[:1]} {c[2 * j]:+4.0f}/{s[2 * j]:+4.0f}/{k[2 * j]:+4.0f} | {c[2 * j + 1]:+4.0f}/{s[2 * j + 1]:+4.0f}/"
        f"{k[2 * j + 1]:+4.0f}" for j, f in enumerate(FINGERS))


def _v(x: np.ndarray) -> str:
    return "(" + ", ".join(f"{v:+.2f}" for v in x) + ")"


def _joints_opened(hold: np.ndarray, now: np.ndarray) -> str:
    """Per finger proximal/distal, how far the joint has opened since the hold (+: open)."""
    d = hold - now
    return " ".join(f"{f[:1]} {d[2 * k]:+.3f}/{d[2 * k + 1]:+.3f}" for k, f in enumerate(FINGERS))


SLIDE_MM_S = 5.0
"""A pad sliding faster than this on the box has let go at that contact (the lift is 50–100 mm/s)."""
OPEN_RAD = 0.01
"""A joint that has opened this far since the hold has been back-driven."""


def first_to_give(r: RunRecord, rows: list[Balance], h: int, end: int) -> str:
    """Which happens first after the hold: a finger's contact sliding, a joint opening, a finger losing contact."""
    events: list[tuple[float, str]] = []
    fingers_at_hold = {c.source for c in rows[h].contacts if c.source.endswith(("_skin", "_links"))}
    for src in sorted(fingers_at_hold):
        for b in rows[h + 1:end + 1]:
            cs = [c for c in b.contacts if c.source == src]
            if not cs:
                events.append((b.t, f"{src} lost contact"))
                break
            fast = max(cs, key=lambda c: c.slide_mm_s)
            if fast.slide_mm_s > SLIDE_MM_S:
                events.append((b.t, f"{src} slides {fast.slide_mm_s:.0f} mm/s on {fast.face} "
                                    f"(cone {fast.cone:.2f}, off face {fast.off_face_deg:.0f}°)"))
                break
    q0 = rows[h].joint_q
    for j in range(6):
        for b in rows[h + 1:end + 1]:
            if q0[j] - b.joint_q[j] > OPEN_RAD:
                events.append((b.t, f"{FINGERS[j // 2]} {'proximal' if j % 2 == 0 else 'distal'} opened "
                                    f"{OPEN_RAD} rad"))
                break
    for b in rows[h + 1:end + 1]:
        if _rotation_deg(rows[h].rot, b.rot) > 2.0:
            events.append((b.t, "the box turned 2° in the hand"))
            break
    events.sort()
    t0 = rows[h].t
    return "; ".join(f"{t - t0:+.2f} s {what}" for t, what in events[:5]) or "nothing within the record"


def figure(runs: list[tuple[RunRecord, list[Balance]]], path: Path) -> None:
    """Per run (a column): the closing's tug of war and the lift, from the thumb's first touch on.
    Top: the proximal joints' angles and the box's travel on the table; middle: the contacts'
    torque on each proximal joint against what its servo and lead screw can hold (stall + back-drive);
    bottom: cells at or over ζ per finger against ψ, and where each finger is latched."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    colours = dict(zip(FINGERS, ("tab:red", "tab:blue", "tab:green"), strict=True))
    fig, axes = plt.subplots(3, len(runs), figsize=(5.2 * len(runs), 7.4), sharex="col", squeeze=False)
    for col, (r, rows) in enumerate(runs):
        idx = [i for i, t in enumerate(r.ticks) if t.phase in ("grasp", "lift", "shake")]
        touch = next((i for i in idx if any(len(p) for p in r.ticks[i].skin_pts)), idx[0])
        drop = drop_tick(r)
        stop = min(drop + 30, len(r.ticks) - 1) if drop is not None else idx[-1]
        idx = [i for i in idx if touch - 10 <= i <= stop]
        t = np.array([r.ticks[i].t for i in idx])
        com0 = r.ticks[idx[0]].com
        ax = axes[0, col]
        for k, f in enumerate(FINGERS):
            ax.plot(t, [r.ticks[i].joint_q[2 * k] for i in idx], color=colours[f], lw=1, label=f"{f} proximal (rad)")
        ax2 = ax.twinx()
        # Until the lift: afterwards the arm carries the box sideways as well.
        ax2.plot(t, [np.linalg.norm(r.ticks[i].com[:2] - com0[:2]) * 1e3 if r.ticks[i].phase == "grasp"
                     else np.nan for i in idx], "k--", lw=1)
        ax2.set_ylabel("box moved on the table in the grasp (mm, dashed)", fontsize=7)
        ax.set_ylabel("joint angle (rad, + flexed)", fontsize=7)
        ax.set_title(f"{r.case.label}, seed {r.seed}: {verdict(r)}", fontsize=8)
        ax.legend(fontsize=6, loc="lower left")
        ax = axes[1, col]
        for k, f in enumerate(FINGERS):
            opening = np.array([-rows[i].joint_torque[0, 2 * k] * 1e3 for i in idx])
            # Over 50 ms (five ticks): the contacts chatter tick to tick while a finger is still moving.
            ax.plot(t, np.convolve(opening, np.ones(5) / 5, mode="same"), color=colours[f], lw=1,
                    label=f"{f}: contacts' opening torque (50 ms mean)")
        # Every finger's proximal joint has the same stall and holding torque (sim.yaml's hand).
        stall_mnm = 1e3 * float(np.max(np.abs([b.joint_torque[1, 0] for b in rows])))
        brake_mnm = 1e3 * float(np.max([b.joint_torque[2, 0] for b in rows]))
        ax.axhline(stall_mnm + brake_mnm, color="k", lw=0.8, ls=":", label="stall + back-drive (what a joint holds)")
        ax.axhline(stall_mnm, color="grey", lw=0.8, ls=":", label="stall (what a closing finger pushes)")
        ax.set_ylabel("proximal joint torque (mN·m)", fontsize=7)
        ax.set_ylim(0, 1.6 * (stall_mnm + brake_mnm))
        ax.legend(fontsize=6, loc="upper left")
        ax = axes[2, col]
        for k, f in enumerate(FINGERS):
            ax.step(t, [r.ticks[i].over_zeta[k] for i in idx], where="post", color=colours[f], lw=1,
                    label=f"{f} cells ≥ ζ")
            lat = np.array([r.ticks[i].latched[k] for i in idx])
            ax.fill_between(t, 28 + 1.3 * k, 28.9 + 1.3 * k, where=lat, color=colours[f], step="post", alpha=0.7)
        ax.axhline(3, color="k", lw=0.8, ls=":", label="ψ = 3")
        ax.set_ylim(0, 33)
        ax.set_ylabel("cells ≥ ζ (bars at top: latched)", fontsize=7)
        ax.set_xlabel("task time (s)")
        lift = r.phase_index("lift")
        for a in axes[:, col]:
            if lift:
                a.axvline(r.ticks[lift[0]].t, color="grey", lw=0.6)
        ax.legend(fontsize=6, loc="center left")
    fig.suptitle("The WTS-FT's empty cube box: the closing's tug of war and the lift (grey line: the lift starts)",
                 fontsize=9)
    save_figure(fig, path)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--task", default="cube_box")
    ap.add_argument("--fingertip", default="wts_ft")
    ap.add_argument("--mass-g", type=float, default=None, help="default: the task's own mass")
    ap.add_argument("--seeds", type=int, nargs="+", default=[1, 2, 3])
    ap.add_argument("--shake-s", type=float, default=2.0, help="seconds of the shake to record")
    ap.add_argument("--every", type=float, default=0.1, help="seconds between the printed ticks in the lift")
    ap.add_argument("--figure", type=Path, default=None,
                    help="write the tug-of-war figure (one column per seed) to this PNG")
    ap.add_argument("--label", default=None, help="the runs' label in the printout and figure")
    args = ap.parse_args(argv)
    case = Case(args.label or f"{args.task}, {args.fingertip}", args.task, args.fingertip, args.mass_g)
    runs = []
    for seed in args.seeds:
        record, probe = run_probe(case, seed, args.shake_s, BalanceProbe)
        assert isinstance(probe, BalanceProbe)
        runs.append((record, probe.rows))
        print("\n".join(describe_balance(record, probe.rows, args.every)), flush=True)
    if args.figure is not None:
        figure(runs, args.figure)
        print(f"wrote {args.figure}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
