"""A task's steps, checked as a whole and laid out for the tree: the phases, which of them hold
the object, and the gains, poses and shakes each one uses.

Nothing here needs a rig, so the loader checks a task with it (every problem at the step's
key path, which the loader turns into file:line), the builder compiles from it, and the
runner, the replay and the experiments judge a run by it (``holding``: the phases in which
the object is in the hand) instead of by fixed phase names.

The structural rules, checked in one walk over the steps:

- a step that needs the object in the hand (lift, shake; wait, move or idle while holding)
  appears only inside ``hold_object``, where the grasp guard keeps the grasp;
- ``release`` comes only after a grasp; ``hold_object`` too (there is nothing to hold before);
- ``detect`` appears only with ``pre_grasp: auto``; with ``auto`` and no ``detect`` the compiler
  places one before the first step that needs the pre-grasp (so one protocol serves both);
- a ``grasp`` inside ``hold_object`` comes only after a ``release`` (a re-grasp);
- steps that open or pre-shape the hand, or back it off the object (pick_up, detect, home),
  do not run while the object is held; and a task holds the object at least once.

Inside ``hold_object`` a ``release`` ends the guarded span: the steps after it run without the
guard (the hand is open) until a ``grasp`` closes it again, and the steps after that run in a
new guarded span with the same guard gain. So the guard runs exactly while the object is held.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass, field

from trees.step_params import GainSetting, ShakeProfile
from trees.steps_model import (
    GraspParams,
    HoldParams,
    LiftParams,
    MoveParams,
    ShakeParams,
    Step,
    StepKind,
    WaitParams,
)
from trees.task_model import Document, PreGrasp

Loc = tuple[str | int, ...]
"""A key path in the task document (``("task", "steps", 3)``)."""

NEEDS_PRE_GRASP = frozenset({StepKind.PICK_UP, StepKind.GRASP, StepKind.HOLD_OBJECT})
"""Steps that use the chosen pre-grasp (its pose, shape or limits): with ``auto``, after ``detect``."""
NEEDS_OBJECT = frozenset({StepKind.LIFT, StepKind.SHAKE})
NEEDS_OPEN_HAND = frozenset({StepKind.DETECT, StepKind.PICK_UP, StepKind.HOME})
MAY_HOLD = frozenset({StepKind.WAIT, StepKind.MOVE, StepKind.IDLE})
"""Steps that run with or without the object; with it, only inside hold_object."""


@dataclass(frozen=True)
class PlannedStep:
    """One step as it runs: its phase (unique in the task), whether the object is held, and the
    values it uses with the task's defaults filled in."""

    kind: StepKind
    phase: str
    loc: Loc
    holding: bool = False
    kp: GainSetting | None = None
    """grasp: the closing gain (Kp1)."""
    pose: str | None = None
    """lift (None: the pre-grasp's lift pose) and move: the arm pose."""
    wait_s: float | None = None
    profile: ShakeProfile | None = None
    profile_loc: Loc | None = None
    """shake: the profile and where it is declared (task.shake, shakes.NAME or inline)."""

    def arm_poses(self, grasp: PreGrasp) -> tuple[str, ...]:
        """The named poses the arm moves to in this step, in order, with ``grasp`` chosen."""
        if self.kind is StepKind.PICK_UP:
            return (grasp.approach_pose,)
        if self.kind is StepKind.LIFT:
            return (self.pose or grasp.lift_pose,)
        if self.kind is StepKind.MOVE:
            assert self.pose is not None
            return (self.pose,)
        if self.kind is StepKind.HOME:
            return ("retreat", "home")
        return ()


@dataclass(frozen=True)
class HoldSpan:
    """Steps run holding the object, with the adaptive grasp guard in parallel."""

    name: str
    """The parallel's node name (``manipulate``, then ``manipulate_2`` ...)."""
    carry: str
    """The name of the sequence of its steps (``carry`` ...)."""
    kp: GainSetting
    loc: Loc
    steps: tuple[PlannedStep, ...]


@dataclass(frozen=True)
class TaskPlan:
    items: tuple[PlannedStep | HoldSpan, ...]
    problems: tuple[tuple[Loc, str], ...] = ()
    """What is wrong with the steps, each at its key path (empty for a task that can run)."""

    def steps(self) -> Iterator[PlannedStep]:
        """Every step in the order it runs, those of hold spans included."""
        for item in self.items:
            if isinstance(item, HoldSpan):
                yield from item.steps
            else:
                yield item

    @property
    def holding(self) -> frozenset[str]:
        """The phases during which the object is in the hand: slip and drops are judged over these."""
        return frozenset(s.phase for s in self.steps() if s.holding)

    @property
    def phases(self) -> tuple[str, ...]:
        return tuple(s.phase for s in self.steps())

    def planned_s(self) -> float:
        """The time the steps ask for by themselves: their waits, and their shakes at their longest."""
        return sum(s.wait_s or 0.0 for s in self.steps()) + sum(
            s.profile.longest_s() for s in self.steps() if s.profile is not None)

    def perturbed_until(self) -> str | None:
        """The phase after which the perturbation test has what it needs: the last shake, or, in a
        task without one, the last holding step (None when nothing is held)."""
        shakes = [s.phase for s in self.steps() if s.kind is StepKind.SHAKE]
        held = [s.phase for s in self.steps() if s.holding]
        return shakes[-1] if shakes else (held[-1] if held else None)

    def pull_step(self) -> PlannedStep | None:
        """The step in which the slip test pulls: the first step held after the object is lifted
        (None when the task never lifts it and then holds it on)."""
        held = [s for s in self.steps() if s.holding]
        lifts = [i for i, s in enumerate(held) if s.kind is StepKind.LIFT]
        return held[lifts[0] + 1] if lifts and lifts[0] + 1 < len(held) else None

    def arm_path(self, grasp: PreGrasp) -> list[str]:
        """The named poses the arm visits, from home (where every task starts), with ``grasp`` chosen."""
        return ["home", *(p for s in self.steps() for p in s.arm_poses(grasp))]

    def shake_starts(self, grasp: PreGrasp) -> Iterator[tuple[PlannedStep, str | None]]:
        """Each shake with the named pose the arm is at when it starts (None: not known by name)."""
        at: str | None = "home"
        for step in self.steps():
            if step.kind is StepKind.SHAKE:
                yield step, at
            poses = step.arm_poses(grasp)
            if poses:
                at = poses[-1]


def plan_task(doc: Document) -> TaskPlan:
    """``doc``'s steps (its own or its protocol's) as a plan; ``problems`` says what keeps it from running."""
    loc, steps = doc.steps_at()
    if doc.task.steps is not None and doc.task.protocol is not None:
        return TaskPlan((), ((("task", "protocol"), "give either protocol or steps, not both"),))
    if steps is None:
        known = ", ".join(doc.protocols) or "none (include library/protocols.yaml)"
        where = ("task", "protocol") if doc.task.protocol is not None else ("task",)
        return TaskPlan((), ((where, f"unknown protocol {loc[-1]!r}; protocols: {known}"),))
    walk = _Walk(doc)
    for i, step in enumerate(steps):
        walk.step(step, (*loc, i))
    walk.flush()
    if not walk.problems and not any(isinstance(item, HoldSpan) for item in walk.items):
        walk.problem(loc, "the steps never hold the object: a task needs a grasp followed by hold_object")
    return TaskPlan(tuple(walk.items), tuple(walk.problems))


@dataclass
class _Walk:
    """One pass over the steps: the hand's state as it goes, the plan and the problems."""

    doc: Document
    items: list[PlannedStep | HoldSpan] = field(default_factory=list)
    problems: list[tuple[Loc, str]] = field(default_factory=list)
    closed: bool = False
    """A grasp has closed the hand on the object and no release has opened it since."""
    hold: tuple[GainSetting, Loc] | None = None
    """Inside hold_object: its guard gain and key path."""
    span: list[PlannedStep] = field(default_factory=list)
    """The current guarded span's steps (inside hold_object, while the object is held)."""
    pre_grasp_known: bool = False
    explicit_detect: bool = False
    names: set[str] = field(default_factory=set)

    def __post_init__(self) -> None:
        self.pre_grasp_known = self.doc.task.pre_grasp != "auto"
        _, steps = self.doc.steps_at()
        self.explicit_detect = any(s.kind is StepKind.DETECT for s in steps or [])

    def problem(self, loc: Loc, message: str) -> None:
        self.problems.append((loc, message))

    def unique(self, base: str) -> str:
        name, n = base, 1
        while name in self.names:
            n += 1
            name = f"{base}_{n}"
        self.names.add(name)
        return name

    def emit(self, planned: PlannedStep) -> None:
        if planned.holding:
            self.span.append(planned)
        else:
            self.flush()
            self.items.append(planned)

    def flush(self) -> None:
        """End the current guarded span (a release, or the end of hold_object)."""
        if self.span:
            assert self.hold is not None
            kp, loc = self.hold
            self.items.append(HoldSpan(self.unique("manipulate"), self.unique("carry"), kp, loc, tuple(self.span)))
            self.span = []

    def gain(self, given: GainSetting | None, default: str, loc: Loc) -> GainSetting | None:
        if given is not None:
            return given
        gains = self.doc.task.gains
        if gains is None:
            self.problem(loc, f"no kp given and no task.gains.{default} to default to")
            return None
        return getattr(gains, default)

    def step(self, step: Step, loc: Loc) -> None:
        kind, inside = step.kind, self.hold is not None
        held = self.closed and inside
        if kind in NEEDS_PRE_GRASP and not self.pre_grasp_known:
            if self.explicit_detect:
                self.problem(loc, f"with pre_grasp: auto, detect must come before {kind} (it chooses the pre-grasp)")
            else:  # the camera chooses the pre-grasp just before it is needed
                self.emit(PlannedStep(StepKind.DETECT, self.unique("detect"), loc))
            self.pre_grasp_known = True
        if kind in NEEDS_OBJECT and not held:
            self.problem(loc, f"{kind} needs the object in the hand: it belongs inside hold_object" if not inside
                         else f"{kind} needs the object in the hand, but it was released: grasp it again first")
            return
        if kind in MAY_HOLD and self.closed and not inside:
            self.problem(loc, f"{kind} while the object is in the hand belongs inside hold_object "
                         "(the grasp guard runs only there)")
            return
        if kind in NEEDS_OPEN_HAND and self.closed:
            self.problem(loc, f"{kind} would move the hand with the object in it: release it first")
            return
        if kind is StepKind.DETECT:
            self._detect(loc)
        elif kind is StepKind.GRASP:
            self._grasp(step.params, loc, inside)  # type: ignore[arg-type]
        elif kind is StepKind.RELEASE:
            if not self.closed:
                self.problem(loc, "release comes only after a grasp")
                return
            self.closed = False
            self.emit(PlannedStep(kind, self.unique("release"), loc))
        elif kind is StepKind.HOLD_OBJECT:
            self._hold_object(step.params, loc)  # type: ignore[arg-type]
        else:
            self._motion(step, loc, held)

    def _detect(self, loc: Loc) -> None:
        if self.doc.task.pre_grasp != "auto":
            self.problem(loc, f"detect appears only with pre_grasp: auto (the camera chooses the pre-grasp); "
                         f"this task's pre_grasp is {self.doc.task.pre_grasp!r}")
            return
        self.pre_grasp_known = True
        self.emit(PlannedStep(StepKind.DETECT, self.unique("detect"), loc))

    def _grasp(self, params: GraspParams, loc: Loc, inside: bool) -> None:
        if self.closed:
            self.problem(loc, "a grasp inside hold_object comes only after a release (the object is held)"
                         if inside else "grasp while the object is already held: release it first")
            return
        kp = self.gain(params.kp, "kp1", (*loc, "grasp"))
        self.closed = True
        self.emit(PlannedStep(StepKind.GRASP, self.unique("grasp"), loc, kp=kp))

    def _hold_object(self, params: HoldParams, loc: Loc) -> None:
        if self.hold is not None:
            self.problem(loc, "hold_object cannot be inside hold_object")
            return
        if not self.closed:
            self.problem(loc, "hold_object comes only after a grasp (there is nothing to hold)")
            return
        kp = self.gain(params.kp, "kp2", (*loc, "hold_object"))
        self.hold = (kp if kp is not None else 1.0, loc)
        for j, inner in enumerate(params.steps):
            self.step(inner, (*loc, "hold_object", "steps", j))
        self.flush()
        self.hold = None

    def _motion(self, step: Step, loc: Loc, held: bool) -> None:
        kind, params = step.kind, step.params
        if isinstance(params, LiftParams | MoveParams):
            self._pose(params.pose, (*loc, kind.value, "pose"))
        if isinstance(params, MoveParams):
            self.emit(PlannedStep(kind, self.unique(params.pose), loc, held, pose=params.pose))
        elif isinstance(params, LiftParams):
            self.emit(PlannedStep(kind, self.unique("lift"), loc, held, pose=params.pose))
        elif isinstance(params, WaitParams):
            self.emit(PlannedStep(kind, self.unique("wait"), loc, held, wait_s=params.s))
        elif isinstance(params, ShakeParams):
            profile, where = self._profile(params, (*loc, "shake", "profile"))
            self.emit(PlannedStep(kind, self.unique("shake"), loc, held, profile=profile, profile_loc=where))
        else:  # idle, pick_up, home: no parameters
            self.emit(PlannedStep(kind, self.unique(kind.value), loc, held))

    def _pose(self, name: str | None, loc: Loc) -> None:
        if name is not None and name not in self.doc.robot.poses:
            self.problem(loc, f"unknown arm pose {name!r}; poses: {', '.join(self.doc.robot.poses)}")

    def _profile(self, params: ShakeParams, loc: Loc) -> tuple[ShakeProfile | None, Loc | None]:
        profile = params.profile
        if isinstance(profile, ShakeProfile):
            return profile, loc
        if isinstance(profile, str):
            if profile not in self.doc.shakes:
                known = ", ".join(self.doc.shakes) or "none (include library/shakes.yaml)"
                self.problem(loc, f"unknown shake {profile!r}; shakes: {known}")
                return None, None
            return self.doc.shakes[profile], ("shakes", profile)
        if self.doc.task.shake is None:
            self.problem(loc[:-1], "no profile given and no task.shake to default to")
            return None, None
        return self.doc.task.shake, ("task", "shake")
