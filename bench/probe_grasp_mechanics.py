"""Where the simulated grasp's forces go: contacts, squeeze and support, per fingertip (issue 12).

    python bench/probe_grasp_mechanics.py [--quick] [--seeds 1 2 3] [--shake-s 6] [--figures docs/figures]

Runs the product's task (``app.runner.run_task``: the camera's pre-grasp, the tree's closing rule,
lift and shake) for each case below on a sim rig, with an observer that reads MuJoCo at every
10 ms control tick (nothing is changed: the run is the one ``graspapp run`` makes, cut
``--shake-s`` seconds into the shake):

- every contact on the object (``mujoco.mj_contactForce``), by source — each finger's skin, each
  finger's links, the palm, the table — split into its normal and friction parts, in the world
  frame, with how much of its friction cone it uses (|f_t| / μ f_n, 1 = sliding);
- each skin's contacts in the pad's own frame (``drivers.sim.skin.SkinReader``), sorted into
  on the WTS-FT's 4 × 8 cell area, on the face's margin, or on the pad's edge/side
  (``drivers.sim.wts.pad_geometry`` / ``WtsModel.face_points``: the edge the model is blind to);
- the activations the tree's contact detector saw (``GraspState.activation``): cells or
  electrodes at or over ζ, against ψ;
- the servos' and the lead-screw brakes' torques (fractions of stall and holding torque) and
  whether the grasp controller has latched each finger;
- the object's position in the hand (slip, as ``SimTracker`` measures it) and its acceleration
  (from its centre of mass), so the forces can be held against m·(a − g).

Prints one block per run (at the hold: squeeze per finger; in lift and shake: the vertical
support by source and the friction use; at a drop: what let go) and writes three figures into
``--figures`` (docs/figures; with ``--quick``, seed 1 only and a 3 s shake in about half a minute,
results/probe_grasp_mechanics). Findings:
docs/calibration.md, "Mechanisms, measured with contact forces (issue 12)".
"""

from __future__ import annotations

import argparse
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import mujoco
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from app.runner import RunOptions, RunResult, rig_spec, run_task  # noqa: E402
from app.task_loader import load_task  # noqa: E402
from drivers.base import FINGERS  # noqa: E402
from drivers.fingertips.biotac_sp import BIOTAC_SP  # noqa: E402
from drivers.fingertips.wts_ft import WTS_FT  # noqa: E402
from drivers.sim import wts  # noqa: E402
from drivers.sim.rig import SimWorld, open_world  # noqa: E402
from trees.stop import StopRequest  # noqa: E402

REPO = Path(__file__).resolve().parent.parent
G = 9.81
SOURCES = (*(f"{f}_skin" for f in FINGERS), *(f"{f}_links" for f in FINGERS), "palm", "table")
"""Where a force on the object comes from (the floor only ever catches a dropped object)."""
HELD = ("lift", "shake")


@dataclass(frozen=True)
class Case:
    label: str
    task: str
    fingertip: str
    mass_g: float | None = None  # None: the task's own (empty) mass


CASES = (
    Case("cube box, WTS-FT, 140 g", "cube_box", WTS_FT.name),
    Case("plastic cup, WTS-FT, 12 g", "plastic_cup", WTS_FT.name),
    Case("water bottle, WTS-FT, 360 g", "water_bottle", WTS_FT.name, 360),
    Case("can, WTS-FT, 400 g", "can_850g", WTS_FT.name, 400),
    Case("cube box, BioTac SP, 450 g", "cube_box", BIOTAC_SP.name, 450),
    Case("tea cup, BioTac SP, 1390 g", "tea_cup", BIOTAC_SP.name, 1390),
    Case("water bottle, BioTac SP, 18 g", "water_bottle", BIOTAC_SP.name),
    Case("water bottle, WTS-FT, 18 g", "water_bottle", WTS_FT.name),
)


@dataclass
class Tick:
    t: float
    phase: str
    normal: np.ndarray  # (len(SOURCES), 3) N on the object, world frame
    friction: np.ndarray  # (len(SOURCES), 3)
    cone_use: np.ndarray  # (len(SOURCES),) largest |f_t| / μ f_n of the source's contacts
    com: np.ndarray  # object's centre of mass (m)
    over_zeta: np.ndarray  # (3,) cells / electrodes at or over ζ per finger
    max_act: np.ndarray  # (3,) largest activation per finger
    skin_pts: list[np.ndarray]  # per finger (k, 5): x, y, z in the pad frame (m), normal force (N), normal z
    skin_class: np.ndarray  # (3, 3) per finger: N on cells, on the face's margin, on edge/side
    joint_q: np.ndarray  # (6,) hand joint angles (rad, HAND_JOINTS order; larger = more flexed)
    servo: np.ndarray  # (6,) servo torque / its stall torque (+ closes)
    brake: np.ndarray  # (6,) lead-screw brake torque / its holding torque (it only ever closes)
    contact: np.ndarray  # (3,) the detector's C after this tick
    latched: np.ndarray  # (3,) the controller holds the finger where contact began (else it closes on)
    in_hand: np.ndarray  # (3,) object position in the hand's grasp frame (m), as SimTracker measures slip


@dataclass
class Probe:
    """The run's observer: reads MuJoCo after every tick (``app.runner.RunObserver``)."""

    world: SimWorld
    stop: StopRequest
    shake_s: float
    ticks: list[Tick] = field(default_factory=list)

    def __post_init__(self) -> None:
        w = self.world
        m = w.model
        names = [mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_GEOM, g) or "" for g in range(m.ngeom)]
        index = {s: k for k, s in enumerate(SOURCES)}
        self._source = np.array([index.get(_source_of(n), -1) for n in names])
        self._is_object = np.zeros(m.ngeom, dtype=bool)
        self._is_object[w.h.object_geoms] = True
        self._wts = w.kind == WTS_FT.name
        self._wrench = np.zeros(6)
        hand = w.cfg.hand
        # Per joint (thumb, index, ring × proximal, distal): the servos' stall and the brakes' holding torque.
        self._stall = np.tile(hand.torque_limit_nm, 3)
        self._hold = np.tile(hand.holding_torque_nm, 3)
        if self._wts:
            # The cell area: centre x, 0, half extents (along, across).
            self._cells = wts.pad_geometry(w.cfg.fingertips.wts_ft)[2]

    def on_start(self, loaded: Any, rig: Any, compiled: Any) -> None:
        self._shake_t0: float | None = None
        self._zeta = loaded.document.fingertip.zeta

    def on_tick(self, now_s: float, state: Any) -> None:
        if state.phase == "shake":
            self._shake_t0 = now_s if self._shake_t0 is None else self._shake_t0
            if now_s - self._shake_t0 >= self.shake_s:
                self.stop.request(f"probe: {self.shake_s:g} s of the shake recorded")
        self.ticks.append(self._read(now_s, state))

    def on_finish(self, result: RunResult) -> None:
        pass

    def _read(self, now_s: float, state: Any) -> Tick:
        w, d, m = self.world, self.world.data, self.world.model
        n = len(SOURCES)
        normal, friction, use = np.zeros((n, 3)), np.zeros((n, 3)), np.zeros(n)
        for i in range(d.ncon):
            c = d.contact[i]
            g1, g2 = int(c.geom[0]), int(c.geom[1])
            if c.efc_address < 0 or self._is_object[g1] == self._is_object[g2]:
                continue
            src = self._source[g2 if self._is_object[g1] else g1]
            if src < 0:
                continue
            mujoco.mj_contactForce(m, d, i, self._wrench)
            frame = c.frame.reshape(3, 3)
            sign = 1.0 if self._is_object[g2] else -1.0  # the force acts on geom2 along +normal
            normal[src] += sign * self._wrench[0] * frame[0]
            friction[src] += sign * (self._wrench[1] * frame[1] + self._wrench[2] * frame[2])
            fn = self._wrench[0]
            if fn > 1e-6:
                use[src] = max(use[src], float(np.hypot(self._wrench[1], self._wrench[2]) / (c.friction[0] * fn)))
        skins = w._skins.read(d)
        pts, classes = [], np.zeros((3, 3))
        for k, s in enumerate(skins):
            pts.append(np.column_stack([s.pos, s.force_n, s.normal[:, 2]]))
            if s.force_n.size:
                classes[k] = self._classify(w, k, s)
        act = [np.asarray(state.activation.get(f, np.zeros(1))) for f in FINGERS]
        zeta = self._zeta
        # The BioTac's counted channels start with its 24 electrodes (fingertips.yaml's order).
        sensors = [a[:24] if not self._wts else a for a in act]
        over = np.array([int(np.count_nonzero(a >= zeta)) for a in sensors])
        return Tick(now_s, state.phase or "", normal, friction, use, d.xipos[w.h.object_body].copy(), over,
                    np.array([float(a.max()) if a.size else 0.0 for a in act]), pts, classes,
                    d.qpos[w.h.hand_qpos].copy(), d.actuator_force[w.h.hand_actuators] / self._stall,
                    d.actuator_force[w.h.lock_actuators] / self._hold, np.asarray(state.contact, bool).copy(),
                    _latched(state), self._in_hand())

    def _in_hand(self) -> np.ndarray:
        pos, rot = self.world.hand_pose()
        return rot.T @ (self.world.object_pos() - pos)

    def _classify(self, w: SimWorld, k: int, s: Any) -> np.ndarray:
        """N of this skin's contacts on the cells, on the face outside them, on the edge/side."""
        if not self._wts:
            return np.array([s.force_n.sum(), 0.0, 0.0])  # the BioTac's skin is all electrode field
        face = w._models[k].face_points(s.pos, s.normal)[0]
        cx, _, hx, hy = self._cells
        on_cells = face & (np.abs(s.pos[:, 0] - cx) <= hx) & (np.abs(s.pos[:, 1]) <= hy)
        f = s.force_n
        return np.array([f[on_cells].sum(), f[face & ~on_cells].sum(), f[~face].sum()])


def _latched(state: Any) -> np.ndarray:
    """Per finger: whether the grasp controller holds it at a latched position (both joints)."""
    cmd = state.command
    if cmd is None:
        return np.zeros(3, dtype=bool)
    return ~np.isnan(np.asarray(cmd.hold, float)).reshape(3, 2).any(axis=1)


def _source_of(geom: str) -> str:
    for f in FINGERS:
        if geom == f"{f}_skin" or geom.startswith(f"{f}_cover_"):  # the pad, or a cover element (715bad8's probe)
            return f"{f}_skin"
        if geom.startswith(f"{f}_") and geom.endswith("_link"):
            return f"{f}_links"
    return geom if geom in ("palm", "table") else ""


@dataclass
class RunRecord:
    case: Case
    seed: int
    mass_kg: float
    result: RunResult
    ticks: list[Tick]
    mu_skin: float

    def phase_index(self, name: str) -> list[int]:
        return [i for i, t in enumerate(self.ticks) if t.phase == name]


def run_case(case: Case, seed: int, shake_s: float) -> RunRecord:
    return run_probe(case, seed, shake_s, Probe)[0]


def run_probe(case: Case, seed: int, shake_s: float, probe_type: type[Probe]) -> tuple[RunRecord, Probe]:
    """The case's run with an observer of ``probe_type`` (a Probe, or one that reads more)."""
    overrides: dict[str, Any] = {"task.fingertip": case.fingertip, "task.seed": seed}
    if case.mass_g is not None:
        overrides["task.mass_g"] = case.mass_g
    loaded = load_task(REPO / "tasks" / f"{case.task}.yaml", overrides)
    rig, world = open_world(rig_spec(loaded))
    stop = StopRequest()
    probe = probe_type(world, stop, shake_s)
    result = run_task(loaded, rig=rig, observers=[probe], stop=stop, options=RunOptions(max_time_s=60.0))
    rig.close()
    mu = float(world.model.pair_friction[0, 0]) if world.model.npair else float("nan")
    return RunRecord(case, seed, loaded.document.task.mass_g / 1000.0, result, probe.ticks, mu), probe


# --- what the numbers say ----------------------------------------------------------------
def hold_tick(r: RunRecord) -> int:
    """The first tick of the lift (the grasp's last contact registers one tick before: the frames
    reach the host 40–80 ms late), else the grasp's last: the latched squeeze the lift starts from."""
    lift, grasp = r.phase_index("lift"), r.phase_index("grasp")
    return lift[0] if lift else grasp[-1] if grasp else len(r.ticks) - 1


def hand_support_z(t: Tick) -> float:
    """Vertical force (N) of the hand — skins, links, palm — on the object."""
    return float(t.normal[:7, 2].sum() + t.friction[:7, 2].sum())


SLIP_M = 0.010
"""The tasks' success criterion (max_slip_mm: 10): the object has let go once it moved this far in the hand."""


def drop_tick(r: RunRecord) -> int | None:
    """The first lift/shake tick at which the object has moved SLIP_M in the hand since the hold."""
    ref = r.ticks[hold_tick(r)].in_hand
    for i, t in enumerate(r.ticks):
        if t.phase in HELD and np.linalg.norm(t.in_hand - ref) > SLIP_M:
            return i
    return None


def verdict(r: RunRecord) -> str:
    """Held / let go, as the probe saw it (the runs are cut short, so the runner says "aborted")."""
    if not r.phase_index("lift"):
        return "never lifted (" + (r.result.reason or "") .split(":")[-1].strip() + ")"
    drop = drop_tick(r)
    if drop is None:
        return f"held through {r.ticks[-1].t - r.ticks[r.phase_index('lift')[0]].t:.1f} s of lift and shake"
    return f"slipped > {SLIP_M * 1e3:.0f} mm at {r.ticks[drop].t:.2f} s ({r.ticks[drop].phase})"


def _joints(t: Tick) -> str:
    """Servo and brake torque per finger (proximal/distal) as fractions of their limits."""
    return ", ".join(f"{f} servo {t.servo[2 * k]:+.2f}/{t.servo[2 * k + 1]:+.2f} brake {t.brake[2 * k]:.2f}/"
                     f"{t.brake[2 * k + 1]:.2f}" for k, f in enumerate(FINGERS))


def _src(t: Tick, name: str) -> np.ndarray:
    k = SOURCES.index(name)
    return t.normal[k] + t.friction[k]


def accel(r: RunRecord) -> np.ndarray:
    """Object acceleration (m/s²) per tick from its centre of mass, smoothed over 50 ms."""
    ts = np.array([t.t for t in r.ticks])
    x = np.array([t.com for t in r.ticks])
    if len(ts) < 3:
        return np.zeros_like(x)
    a = np.gradient(np.gradient(x, ts, axis=0), ts, axis=0)
    kernel = np.ones(5) / 5
    return np.column_stack([np.convolve(a[:, j], kernel, mode="same") for j in range(3)])


def describe(r: RunRecord) -> list[str]:
    slip = "n/a" if r.result.max_slip_mm is None else f"{r.result.max_slip_mm:.1f} mm"
    out = [f"{r.case.label}, seed {r.seed}: {verdict(r)}; runner: {r.result.outcome.value} "
           f"({r.result.reason or 'no fault'}), pre-grasp {r.result.pre_grasp}, max slip {slip}, "
           f"μ skin×object {r.mu_skin:.2f}"]
    h = r.ticks[hold_tick(r)]
    grasp = [*r.phase_index("grasp"), hold_tick(r)]
    for k, f in enumerate(FINGERS):
        skin, links = np.linalg.norm(h.normal[k]), np.linalg.norm(h.normal[3 + k])
        peak = max(float(r.ticks[i].skin_class[k].sum()) for i in grasp)
        most_zeta = max(int(r.ticks[i].over_zeta[k]) for i in grasp)
        most_act = max(float(r.ticks[i].max_act[k]) for i in grasp)
        cls = np.sum([r.ticks[i].skin_class[k] for i in grasp], axis=0)
        share = cls / cls.sum() if cls.sum() > 0 else np.zeros(3)
        pts = h.skin_pts[k]
        # The contact normal's tilt off the pad's face normal (z): how far the surfaces are from flush.
        where = ("no skin contact" if not len(pts) else
                 "at x,y = " + ", ".join(f"({p[0] * 1e3:.1f},{p[1] * 1e3:.1f}) mm {p[3]:.1f} N tilt "
                                         f"{np.degrees(np.arccos(np.clip(p[4], -1, 1))):.0f}°" for p in pts[:4]))
        out.append(f"  {f:5s} hold: skin N {skin:5.1f} N, links {links:5.1f} N, {where}; grasp: skin peak "
                   f"{peak:5.1f} N (cells {share[0]:.0%} / margin {share[1]:.0%} / edge {share[2]:.0%}), "
                   f"≥ζ at most {most_zeta}, max activation {most_act:.2f}")
    palm, table = (np.linalg.norm(_src(h, s)) for s in ("palm", "table"))
    skins_n = sum(np.linalg.norm(h.normal[k]) for k in range(3))
    out.append(f"  palm at hold {palm:.1f} N, table {table:.1f} N, weight {r.mass_kg * G:.2f} N; "
               f"μ·ΣN(skins) {r.mu_skin * skins_n:.1f} N")
    out.append(f"  joints at hold (fraction of stall / holding torque): {_joints(h)}; latched "
               + "/".join("yes" if x else "no" for x in h.latched))
    held = [i for i, t in enumerate(r.ticks) if t.phase in HELD]
    drop = drop_tick(r)
    if held:
        a = accel(r)
        upto = [i for i in held if drop is None or i < drop]
        if upto:
            sup = np.array([[(r.ticks[i].normal[k, 2], r.ticks[i].friction[k, 2]) for k in range(len(SOURCES))]
                            for i in upto])  # (n, sources, normal/friction) vertical N
            mean = sup.mean(axis=0)
            parts = [f"{s} n {mean[k, 0]:+.2f} f {mean[k, 1]:+.2f}" for k, s in enumerate(SOURCES)
                     if abs(mean[k]).sum() > 0.05]
            need = r.mass_kg * (G + a[upto, 2])
            horiz = r.mass_kg * np.hypot(a[upto, 0], a[upto, 1])
            uses = np.array([r.ticks[i].cone_use[:6] for i in upto])
            palm_use = np.array([r.ticks[i].cone_use[6] for i in upto])
            out.append(f"  lift+shake ({len(upto)} ticks held): mean vertical N on object: " + "; ".join(parts))
            out.append(f"    m(g+a_z) {need.mean():.2f} N (max {need.max():.2f}), m|a_h| max {horiz.max():.2f} N, "
                       f"friction cone use (fingers) median {np.median(uses.max(axis=1)):.2f}, "
                       f"max {uses.max():.2f}; palm median {np.median(palm_use):.2f}")
        if drop is not None:
            b = r.ticks[max(drop - 10, 0)]
            gone = [f"{s} {np.linalg.norm(b.normal[k] + b.friction[k]):.1f} N (cone {b.cone_use[k]:.2f})"
                    for k, s in enumerate(SOURCES) if np.linalg.norm(b.normal[k] + b.friction[k]) > 0.05]
            out.append(f"  let go at {r.ticks[drop].t:.2f} s ({r.ticks[drop].phase}); 0.1 s before: " + ", ".join(gone))
            late = [f"{f} at {r.ticks[i].t:.2f} s" for k, f in enumerate(FINGERS)
                    for i in upto if r.ticks[i].latched[k] and not h.latched[k]][:3]
            if late:
                out.append("    latched after the hold (its servo's squeeze then ends at the position held): "
                           + ", ".join(dict.fromkeys(late)))
            out.append(f"    joints 0.1 s before: {_joints(b)}; opened since the hold by "
                       + " ".join(f"{x:+.3f}" for x in h.joint_q - b.joint_q) + " rad")
        elif upto:
            e = r.ticks[upto[-1]]
            out.append(f"  joints at the end: {_joints(e)}; opened since the hold by "
                       + " ".join(f"{x:+.3f}" for x in h.joint_q - e.joint_q) + " rad")
    return out


# --- figures ---------------------------------------------------------------------------------
def save_figure(fig: Any, path: Path) -> None:
    """Lay out, write (90 dpi, making the folder) and close a probe's matplotlib figure."""
    import matplotlib.pyplot as plt

    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=90)
    plt.close(fig)


def figures(records: list[RunRecord], where: Path) -> list[Path]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Rectangle

    where.mkdir(parents=True, exist_ok=True)
    made = []
    colours = dict(zip(FINGERS, ("tab:red", "tab:blue", "tab:green"), strict=True))
    # 1. Where the WTS-FT's skins meet the object during the grasp (pad frame).
    wts_cases = [c for c in CASES if c.fingertip == WTS_FT.name]
    fig, axes = plt.subplots(1, len(wts_cases), figsize=(3.2 * len(wts_cases), 3.4), sharey=True)
    cfg = load_task(REPO / "tasks" / "cube_box.yaml").document.sim.fingertips.wts_ft
    cells, _, area = wts.pad_geometry(cfg)
    length, width, _ = cfg.size_mm
    for ax, case in zip(np.atleast_1d(axes), wts_cases, strict=True):
        ax.add_patch(Rectangle((-wts.INSET_X_M * 1e3, -width / 2), length, width, fill=False, lw=1.2))
        ax.add_patch(Rectangle(((area[0] - area[2]) * 1e3, -area[3] * 1e3), 2e3 * area[2], 2e3 * area[3],
                               fill=True, alpha=0.15, color="k"))
        ax.plot(cells[:, 0] * 1e3, cells[:, 1] * 1e3, "k.", ms=2)
        for r in (r for r in records if r.case == case):
            for i in r.phase_index("grasp")[::5]:
                for k, f in enumerate(FINGERS):
                    p = r.ticks[i].skin_pts[k]
                    if len(p):
                        ax.scatter(p[:, 0] * 1e3, p[:, 1] * 1e3, s=4 + 2 * p[:, 3], color=colours[f], alpha=0.3,
                                   label=f)
        ax.set_title(case.label, fontsize=8)
        ax.set_xlabel("along the finger x (mm)")
        ax.set_aspect("equal")
    np.atleast_1d(axes)[0].set_ylabel("across y (mm)")
    handles = {h.get_label(): h for ax in np.atleast_1d(axes) for h in ax.collections}
    fig.legend(handles.values(), handles.keys(), loc="lower center", ncol=3, fontsize=8)
    fig.suptitle("WTS-FT skin contacts in the grasp (pad frame; shaded: 4×8 cell area; size ∝ force)", fontsize=9)
    fig.tight_layout(rect=(0, 0.08, 1, 1))
    made.append(where / "issue12_wts_contacts.png")
    fig.savefig(made[-1], dpi=90)
    plt.close(fig)
    # 2. The squeeze each finger's latch leaves, and the palm.
    labels = [c.label for c in CASES]
    fig, ax = plt.subplots(figsize=(8, 3.6))
    width_bar = 0.2
    for j, name in enumerate((*FINGERS, "palm")):
        vals = []
        for c in CASES:
            rs = [r for r in records if r.case == c]
            k = SOURCES.index(f"{name}_skin" if name in FINGERS else "palm")
            vals.append([np.linalg.norm(r.ticks[hold_tick(r)].normal[k]) for r in rs])
        x = np.arange(len(CASES)) + (j - 1.5) * width_bar
        ax.bar(x, [np.mean(v) for v in vals], width_bar, label=name if name == "palm" else f"{name} skin",
               yerr=[np.ptp(v) / 2 for v in vals], capsize=2)
    ax.set_xticks(np.arange(len(CASES)), [s.replace(", ", "\n") for s in labels], fontsize=6)
    ax.set_ylabel("normal force at the hold (N)")
    ax.set_title("Skin and palm normal force at the hold (first lift tick; never lifted: the grasp's end);\n"
                 "mean over the seeds, whiskers ± half the range", fontsize=9)
    ax.legend(fontsize=7)
    fig.tight_layout()
    made.append(where / "issue12_hold_squeeze.png")
    fig.savefig(made[-1], dpi=90)
    plt.close(fig)
    # 3. What holds the object up: vertical force by source through lift and shake.
    picks = [r for r in records if r.case.mass_g is not None and r.seed == records[0].seed
             and r.case.label.startswith(("water bottle, WTS-FT, 360", "can", "cube box, BioTac", "tea cup"))]
    fig, axes = plt.subplots(len(picks), 1, figsize=(7, 2.3 * len(picks)), sharex=False, squeeze=False)
    for ax, r in zip(axes[:, 0], picks, strict=True):
        idx = [i for i, t in enumerate(r.ticks) if t.phase in ("grasp", *HELD)]
        t = np.array([r.ticks[i].t for i in idx])
        groups = {"finger skins (normal)": [(k, "n") for k in range(3)],
                  "finger skins (friction)": [(k, "f") for k in range(3)],
                  "finger links": [(k, b) for k in range(3, 6) for b in "nf"],
                  "palm": [(6, "n"), (6, "f")], "table": [(7, "n"), (7, "f")]}
        for name, parts in groups.items():
            z = [sum(r.ticks[i].normal[k, 2] if b == "n" else r.ticks[i].friction[k, 2] for k, b in parts)
                 for i in idx]
            ax.plot(t, z, lw=1, label=name)
        ax.plot(t, r.mass_kg * (G + accel(r)[idx, 2]), "k--", lw=1, label="m(g + a_z)")
        # Scaled to the weight: a dropped object's landing spike would otherwise flatten the hold.
        ax.set_ylim(-1.5 * r.mass_kg * G, 3.0 * r.mass_kg * G)
        lift = r.phase_index("lift")
        if lift:
            ax.axvline(r.ticks[lift[0]].t, color="grey", lw=0.6)
        ax.set_title(f"{r.case.label}, seed {r.seed}: {verdict(r)}", fontsize=8)
        ax.set_ylabel("vertical force on object (N)", fontsize=7)
    axes[-1, 0].set_xlabel("task time (s); grey line: lift starts")
    axes[0, 0].legend(fontsize=6, ncol=3)
    fig.tight_layout()
    made.append(where / "issue12_vertical_support.png")
    fig.savefig(made[-1], dpi=90)
    plt.close(fig)
    return made


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="seed 1 only, 3 s of the shake")
    ap.add_argument("--seeds", type=int, nargs="+", default=[1, 2, 3])
    ap.add_argument("--shake-s", type=float, default=6.0, help="seconds of the shake to record")
    ap.add_argument("--figures", type=Path, default=None,
                    help="where the PNGs go (default docs/figures; with --quick results/probe_grasp_mechanics, "
                         "so a quick check does not replace the documented figures)")
    ap.add_argument("--case", nargs=4, metavar=("LABEL", "TASK", "FINGERTIP", "MASS_G"),
                    help="probe this one case instead of the documented ones (prints only, no figures), "
                         "e.g. --case bottle water_bottle wts_ft 18")
    args = ap.parse_args(argv)
    if args.case:
        label, task, tip, mass = args.case
        for seed in args.seeds:
            print("\n".join(describe(run_case(Case(label, task, tip, float(mass)), seed, args.shake_s))), flush=True)
        return 0
    seeds, shake_s = ([1], 3.0) if args.quick else (args.seeds, args.shake_s)
    where = args.figures or (REPO / "results" / "probe_grasp_mechanics" if args.quick else REPO / "docs" / "figures")
    wall = time.perf_counter()
    records = []
    for case in CASES:
        for seed in seeds:
            records.append(run_case(case, seed, shake_s))
            print("\n".join(describe(records[-1])), flush=True)
    for path in figures(records, where):
        print(f"wrote {path}")
    print(f"{len(records)} runs in {time.perf_counter() - wall:.0f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
