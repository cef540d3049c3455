"""Offline re-run of contact detection and the grasp controller on a recording.

Contact detection is replayed exactly: the recorded frames go, in the
batches of the run's ticks, through a ``ContactDetector`` built from the
recorded task with any thresholds overridden. With the recorded thresholds
it reproduces the recorded contact vector on every tick.

The controller is replayed *open loop*: on each tick where the run stepped
it, ``control_step`` gets the replayed contact vector and the hand
positions the controller read in the run (each step its own read), with the closing gain (Kp1) during a
recorded grasp phase and the guard's (Kp2) in the phases that hold the object, each as the task's steps
give them (the tick a grasp completed steps both, as the tree does).
The arm and the phase schedule stay as recorded, so after the first
difference the replayed targets say which way the decision goes, not what
the robot would then have done.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from app.recording.reader import RecordingError, damage_note, no_messages, open_run, read_recording
from app.task_loader import load_task
from drivers.base import FINGER_OF_JOINT, FINGERS
from drivers.fingertips.registry import fingertip_type
from drivers.replay import open_replay
from trees.builder import detector_for, per_joint
from trees.numerics.controller import GraspCommand, control_step, initial_command
from trees.step_plan import HoldSpan, plan_task
from trees.steps_model import StepKind


@dataclass(frozen=True)
class Span:
    """A stretch of ticks where one finger's replayed value differs from the recorded one."""

    finger: str
    start_s: float
    end_s: float
    ticks: int
    recorded: str
    replayed: str


@dataclass
class ReplayReport:
    settings: dict[str, Any]
    recorded_settings: dict[str, Any]
    detection_ticks: int
    command_ticks: int
    contact_spans: list[Span] = field(default_factory=list)
    target_spans: list[Span] = field(default_factory=list)
    recorded_grasp_complete_s: float | None = None
    replayed_grasp_complete_s: float | None = None
    replayed_object_lost_s: float | None = None
    replayed_contact: dict[int, np.ndarray] = field(default_factory=dict)
    problem: str | None = None
    damage: str | None = None
    """What of the recording was damaged and skipped (``damage_note``), or None."""

    @property
    def identical(self) -> bool:
        return not self.contact_spans and not self.target_spans

    def to_json(self) -> dict[str, Any]:
        def spans(items: list[Span]) -> list[dict[str, Any]]:
            return [vars(s) for s in items]

        return {"settings": self.settings, "recorded_settings": self.recorded_settings,
                "detection_ticks": self.detection_ticks, "command_ticks": self.command_ticks,
                "identical": self.identical, "contact_differences": spans(self.contact_spans),
                "target_differences": spans(self.target_spans),
                "recorded_grasp_complete_s": self.recorded_grasp_complete_s,
                "replayed_grasp_complete_s": self.replayed_grasp_complete_s,
                "replayed_object_lost_s": self.replayed_object_lost_s, "problem": self.problem,
                "damage": self.damage}


def replay_run(run: str | Path, *, zeta: float | None = None, psi: int | None = None,
               filter_p: float | None = None) -> ReplayReport:
    """Replay ``run`` (a run folder) with the given thresholds (None: as recorded)."""
    folder = open_run(run)
    if not folder.task_yaml.is_file():
        raise RecordingError(f"{folder.path}: no task.yaml to replay with")
    recorded = load_task(folder.task_yaml)
    kind = recorded.document.task.fingertip
    overrides: dict[str, Any] = {}
    if zeta is not None:
        overrides[f"fingertips.{kind}.zeta"] = zeta
    if psi is not None:
        overrides[f"fingertips.{kind}.psi"] = psi
    if filter_p is not None:
        if not fingertip_type(kind).filtered:
            raise RecordingError(f"--filter-p applies to a fingertip with a low-pass filter; this run used "
                                 f"{kind}, which has none")
        overrides[f"fingertips.{kind}.filter.p"] = filter_p
    doc = load_task(folder.task_yaml, overrides=overrides).document if overrides else recorded.document
    detector = detector_for(doc)

    rec = read_recording(folder.mcap, topics=["/graspapp/contact", "/graspapp/grasp_command", "/hand/joint_states",
                                              "/hand/targets"])
    if not rec.messages:
        raise RecordingError(no_messages(rec))
    session = open_replay(folder.mcap)
    if session.kind != kind:
        raise RecordingError(f"{folder.path}: frames are {session.kind} but the task says {kind}")

    def settings(d: Any) -> dict[str, Any]:
        p = d.fingertip
        return {"zeta": p.zeta, "psi": p.psi, "filter_p": p.filter.p if p.filter else None}

    report = ReplayReport(settings(doc), settings(recorded.document), 0, 0,
                          problem=rec.problem or session.problem, damage=damage_note(rec) or None)
    # -- contact detection, tick by tick --------------------------------------------------------
    contacts = rec.topic("/graspapp/contact")
    times: dict[int, float] = {}
    recorded_c: dict[int, np.ndarray] = {}
    for ns, msg in contacts:
        recorded_c[msg.tick] = np.array([msg.thumb, msg.index, msg.ring], dtype=bool)
        times[msg.tick] = rec.t(ns)
    replayed_c: dict[int, np.ndarray] = {}
    for tick in sorted(recorded_c):
        session.seek(tick)
        frames = {f: tip.poll() for f, tip in session.fingertips.items()}
        replayed_c[tick] = detector.update(frames)
    report.detection_ticks = len(recorded_c)
    report.replayed_contact = replayed_c
    report.contact_spans = _spans(sorted(recorded_c), times, recorded_c, replayed_c, _contact_text)
    # -- controller, open loop ------------------------------------------------------------------
    _replay_controller(report, rec, doc, folder.result(), replayed_c, times)
    return report


def _contact_text(c: bool) -> str:
    return "contact" if c else "none"


def _spans(ticks: list[int], times: dict[int, float], recorded: dict[int, np.ndarray],
           replayed: dict[int, np.ndarray], text: Any) -> list[Span]:
    """Per finger, contiguous runs of ticks where recorded and replayed differ."""
    out: list[Span] = []
    for k, finger in enumerate(FINGERS):
        start = None
        count = 0
        last = None
        for tick in [*ticks, None]:
            differs = tick is not None and _differs(recorded[tick], replayed[tick], k)
            if differs and start is None:
                start, count = tick, 0
            if differs:
                count += 1
                last = tick
            elif start is not None:
                out.append(Span(finger, times[start], times[last], count,
                                text(_value(recorded[start], k)), text(_value(replayed[start], k))))
                start = None
    return sorted(out, key=lambda s: (s.start_s, FINGERS.index(s.finger)))


def _differs(a: np.ndarray, b: np.ndarray, k: int) -> bool:
    if a.dtype == bool:
        return bool(a[k] != b[k])
    joints = np.asarray(FINGER_OF_JOINT) == k
    return not np.allclose(a[joints], b[joints], rtol=0, atol=1e-6, equal_nan=True)


def _value(a: np.ndarray, k: int) -> Any:
    if a.dtype == bool:
        return bool(a[k])
    return a[np.asarray(FINGER_OF_JOINT) == k]


def _targets_text(v: np.ndarray) -> str:
    return "/".join(f"{x:.0f}" for x in v)


def _replay_controller(report: ReplayReport, rec: Any, doc: Any, result: dict[str, Any] | None,
                       replayed_c: dict[int, np.ndarray], times: dict[int, float]) -> None:
    commands = rec.topic("/graspapp/grasp_command")
    if not commands:
        return
    pre_grasp = (result or {}).get("pre_grasp") or doc.task.pre_grasp
    if pre_grasp not in doc.pre_grasps:
        report.problem = report.problem or f"unknown pre-grasp {pre_grasp!r}: the controller was not replayed"
        return
    grasp = doc.pre_grasps[pre_grasp]
    s_min, s_max = np.asarray(grasp.s_min, float), np.asarray(grasp.s_max, float)
    plan = plan_task(doc)
    closing = {s.phase: per_joint(s.kp) for s in plan.steps() if s.kind is StepKind.GRASP and s.kp is not None}
    holding = {s.phase: per_joint(item.kp) for item in plan.items if isinstance(item, HoldSpan) for s in item.steps}
    if not closing or not holding:
        report.problem = report.problem or "the task's steps hold nothing: the controller was not replayed"
        return
    close_kp, hold_kp = next(iter(closing.values())), next(iter(holding.values()))
    positions: dict[int, list[np.ndarray]] = {}  # the controller's reads, per tick time, in order
    for ns, msg in rec.topic("/hand/joint_states"):
        positions.setdefault(ns, []).append(np.asarray(msg.position, dtype=float))
    target_msgs = rec.topic("/hand/targets")
    detection_ticks = sorted(replayed_c)

    def contact_at(tick: int) -> np.ndarray:
        i = np.searchsorted(detection_ticks, tick, side="right") - 1
        return replayed_c[detection_ticks[i]] if i >= 0 else np.zeros(3, dtype=bool)

    def start_targets(ns: int) -> np.ndarray:
        # The targets last commanded before this tick (by any leaf: /hand/targets has them all,
        # the controller's own at this tick too), as the closing leaf starts from.
        before = [msg for t, msg in target_msgs if t < ns]
        return np.asarray(before[-1].position, float) if before else np.asarray(grasp.pre_shape, float)

    recorded_t: dict[int, np.ndarray] = {}
    replayed_t: dict[int, np.ndarray] = {}
    ctimes: dict[int, float] = {}
    previous: GraspCommand | None = None
    last_phase: str | None = None
    for ns, msg in commands:
        tick, phase = msg.tick, msg.phase
        reads = positions.get(ns)
        if not reads:
            continue
        contact = contact_at(tick)
        after_grasp = last_phase is None or last_phase in closing
        if phase in closing:
            close_kp = closing[phase]
            if not after_grasp:  # a new closing step starts from the targets, as the closing leaf does
                previous = None
            steps = [(close_kp, True)]
        elif phase in holding:
            hold_kp = holding[phase]
            # The tick the grasp completed also runs the guard's first step.
            steps = [(close_kp, True), (hold_kp, False)] if after_grasp else [(hold_kp, False)]
        else:  # the step that ended in a safe-stop: closing (Kp1) or the guard's (Kp2)
            steps = [(close_kp, True)] if after_grasp else [(hold_kp, False)]
        if previous is None:
            previous = initial_command(start_targets(ns))
        for i, (kp, closes) in enumerate(steps):
            actual = reads[min(i, len(reads) - 1)]
            previous = control_step(previous, actual, contact, kp, s_min, s_max)
            # As CloseGrasp and the guard decide: every finger at its limit without contact fails
            # (no object, or it is gone); otherwise closing is done once complete.
            lost = bool(previous.min_detector.all())
            if lost and report.replayed_object_lost_s is None:
                report.replayed_object_lost_s = rec.t(ns)
            if closes and not lost and previous.complete and report.replayed_grasp_complete_s is None:
                report.replayed_grasp_complete_s = rec.t(ns)
        if phase in holding and after_grasp and report.recorded_grasp_complete_s is None:
            report.recorded_grasp_complete_s = rec.t(ns)
        last_phase = phase
        recorded_t[tick] = np.asarray(msg.targets, dtype=float)
        replayed_t[tick] = previous.targets
        ctimes[tick] = rec.t(ns)
    report.command_ticks = len(recorded_t)
    report.target_spans = _spans(sorted(recorded_t), ctimes, recorded_t, replayed_t, _targets_text)


def format_report(r: ReplayReport, limit: int = 20) -> str:
    """The report as text; at most ``limit`` spans per section (``--json`` has them all)."""
    s, rs = r.settings, r.recorded_settings
    changed = ", ".join(f"{k} {rs[k]} -> {s[k]}" for k in s if s[k] != rs[k]) or "as recorded"
    lines = [f"replay    {changed}",
             f"ticks     {r.detection_ticks} with contact detection, {r.command_ticks} with a controller step"]
    if r.problem:
        lines.append(f"note      recording cut short: {r.problem}")
    if r.damage:
        lines.append(f"note      {r.damage}")
    if r.identical:
        lines.append("result    contacts and controller targets are identical to the recording")
    for title, spans in (("contacts", r.contact_spans), ("targets", r.target_spans)):
        per_finger = ", ".join(f"{f} {sum(s.ticks for s in spans if s.finger == f)} ticks" for f in FINGERS)
        lines.append(f"{title:<9} {len(spans)} difference(s)" + (f" ({per_finger})" if spans else ""))
        for sp in spans[:limit]:
            lines.append(f"  {sp.start_s:7.2f} s .. {sp.end_s:7.2f} s  {sp.finger:<6} recorded {sp.recorded:<8} "
                         f"replayed {sp.replayed}  ({sp.ticks} ticks)")
        if len(spans) > limit:
            lines.append(f"  ... {len(spans) - limit} more (--json lists them all)")

    def when(t: float | None) -> str:
        return "never" if t is None else f"{t:.2f} s"

    lines.append(f"grasp     complete: recorded {when(r.recorded_grasp_complete_s)}, "
                 f"replayed {when(r.replayed_grasp_complete_s)}")
    if r.replayed_object_lost_s is not None:
        lines.append(f"lost      the replayed controller would find every finger at its limit without contact "
                     f"(no object / object lost) at {r.replayed_object_lost_s:.2f} s")
    return "\n".join(lines)


__all__ = ["ReplayReport", "Span", "format_report", "replay_run"]
