"""Compile a validated task's steps into its behaviour tree.

The steps (``trees.step_plan``: a task's own or its protocol's) become the children of
``task``, each a phase sequence; each span of steps inside ``hold_object`` becomes a
``manipulate`` parallel with the grasp guard beside it. Around them the compiler always
places the supervision and the safe stop. The study's protocol, ``study_shake``, gives:

    graspapp                              Selector (memory)
    ├── supervised task                   Parallel, succeeds with [while no fault]
    │   ├── stop request                  RUNNING; FAILURE once a stop is requested (signal, observer)
    │   ├── sense fingertips              RUNNING; FAILURE on a stale/faulty fingertip
    │   ├── device health                 RUNNING; FAILURE on a hand/arm/IMU fault
    │   └── while no fault                EternalGuard: the task is not ticked once a fault is known
    │       └── task                      Sequence (memory)
    │           ├── idle                  wait for the request
    │           ├── detect object         only with pre_grasp: auto
    │           ├── pick up               Parallel [move arm, pre-shape hand]
    │           ├── grasp                 close with Kp1 until all in contact or at limit
    │           ├── manipulate            Parallel, succeeds with [carry]
    │           │   ├── adaptive grasp guard  Kp2; FAILURE when the object is lost
    │           │   └── carry             Sequence: lift, shake, drop-off
    │           ├── release               open the hand
    │           └── home                  back off the object, then home
    └── safe stop                         stop the arm, hold the hand, report why

Guard placement: the adaptive grasp is a *Parallel* sibling of the carry
sequence, not an ``EternalGuard`` condition. The guard acts (it commands the
hand every tick) and a py_trees guard condition should not; and in a
Parallel the guard's FAILURE fails the parallel on that very tick, which
halts the carry branch (its leaves cancel the arm motion in ``terminate``),
whereas an EternalGuard only re-checks its condition on the next tick. The
guard is ticked before carry so the hand reacts before the arm moves on.
The same reasoning places the fingertip and device supervision as
Parallel siblings of the whole task: a stale stream stops every phase.
A py_trees Parallel ticks every child before it judges, so the task sits
under an EternalGuard whose condition only reads (no fault recorded yet):
supervision is ticked first, and on the tick it finds a fault the task is
halted instead of ticked, so it cannot start a new motion that the safe stop
would have to cancel.

Every leaf fails (rather than raising) when its device raises, whatever the
exception (``trees.leaves.base.Leaf``), so any fault reaches the safe stop.

The root selector has memory: once the supervised task has failed it stays
on the safe-stop instead of retrying the task on the next tick.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import py_trees
from py_trees.common import ParallelPolicy

from drivers.base import HAND_JOINTS, JointTrajectory, Rig
from drivers.model import ShapeClass
from trees.leaves.arm import FollowTrajectory, MoveArm
from trees.leaves.hand import AdaptiveGraspGuard, CloseGrasp, GraspLimits, MoveHand
from trees.leaves.sensing import DeviceHealth, SenseFingertips, StopRequested
from trees.leaves.task import DetectObject, EnterPhase, SafeStop, Wait, WaitForRequest
from trees.numerics.detector import ContactDetector
from trees.numerics.shake import OscillationPlan, shake_trajectory
from trees.state import GraspState
from trees.step_params import ShakeProfile
from trees.step_plan import HoldSpan, PlannedStep, TaskPlan, plan_task
from trees.steps_model import StepKind
from trees.stop import StopRequest
from trees.task_model import Document, FilterReference, PreGrasp


@dataclass
class CompiledTask:
    root: py_trees.behaviour.Behaviour
    state: GraspState
    detector: ContactDetector
    plan: TaskPlan
    """The steps the tree was compiled from: which phases hold the object (``plan.holding``)."""


def detector_for(document: Document) -> ContactDetector:
    """The contact detector a task's fingertip profile asks for."""
    profile = document.fingertip
    return ContactDetector(
        document.task.fingertip,
        zeta=profile.zeta,
        psi=profile.psi,
        channels=profile.channels,
        full_scale_counts=profile.full_scale_counts,
        filter_p=profile.filter.p if profile.filter else None,
        adapt_out_of_contact=profile.filter is None
        or profile.filter.reference is FilterReference.ADAPT_OUT_OF_CONTACT,
    )


def per_joint(gain: float | list[float]) -> np.ndarray:
    """A gain of the task's steps (one for every joint, or one per joint) as six values."""
    return np.full(len(HAND_JOINTS), float(gain)) if isinstance(gain, int | float) else np.asarray(gain, float)


def build_tree(
    document: Document,
    rig: Rig,
    *,
    requested: Callable[[], bool] = lambda: True,
    tick_s: float | None = None,
    stop: StopRequest | None = None,
) -> CompiledTask:
    """Build the tree for ``document`` on ``rig``. Nothing moves until it is ticked.

    ``stop``, once requested, ends the task in the safe stop on the next tick.
    """
    task, robot = document.task, document.robot
    plan = plan_task(document)
    if plan.problems:
        raise ValueError("the task's steps cannot run: " + "; ".join(
            f"{'.'.join(map(str, loc))}: {message}" for loc, message in plan.problems))
    clock, state = rig.clock, GraspState()
    tick_s = tick_s if tick_s is not None else 1.0 / robot.control.tick_hz
    detector = detector_for(document)
    if task.pre_grasp != "auto":
        state.pre_grasp = task.pre_grasp

    def grasp() -> PreGrasp:
        assert state.pre_grasp is not None, "the pre-grasp is chosen before the pick-up"
        return document.pre_grasps[state.pre_grasp]

    def limits() -> GraspLimits:
        g = grasp()
        return GraspLimits(np.asarray(g.pre_shape, float), np.asarray(g.s_min, float), np.asarray(g.s_max, float))

    def pose(name: str | Callable[[], str]) -> Callable[[], np.ndarray]:
        return lambda: np.asarray(robot.poses[name() if callable(name) else name], float)

    def shake_plan(profile: ShakeProfile) -> Callable[[np.ndarray], JointTrajectory]:
        def plan(start: np.ndarray) -> JointTrajectory:
            plans = [OscillationPlan(o.joint, o.count) for o in profile.oscillations]
            return shake_trajectory(start, plans, np.radians(profile.amplitude_deg), profile.speed_start_rad_s,
                                    profile.speed_peak_rad_s, tick_s)
        return plan

    shared = {"clock": clock, "state": state}
    arm_kw = {"arm": rig.arm, "speed_fraction": robot.arm.speed_fraction, "timeout_s": robot.arm.move_timeout_s}

    def phase(name: str, *children: py_trees.behaviour.Behaviour) -> py_trees.composites.Sequence:
        return py_trees.composites.Sequence(
            name=name, memory=True, children=[EnterPhase(f"enter {name}", phase=name, **shared), *children]
        )

    def leaves(step: PlannedStep) -> list[py_trees.behaviour.Behaviour]:
        """What one step does (its phase marker aside)."""
        kind = step.kind
        if kind is StepKind.IDLE:
            return [WaitForRequest("wait for request", requested=requested, state=state)]
        if kind is StepKind.DETECT:
            return [DetectObject("detect object", camera=rig.camera,
                                 choose=lambda cls: document.pre_grasp_for(ShapeClass(cls)), **shared)]
        if kind is StepKind.PICK_UP:
            return [py_trees.composites.Parallel(
                name="reach with pre-grasp", policy=ParallelPolicy.SuccessOnAll(synchronise=True), children=[
                    MoveArm("move to pick-up", pose=pose(lambda: grasp().approach_pose), **arm_kw, **shared),
                    MoveHand("pre-shape hand", hand=rig.hand, targets=lambda: limits().pre_shape,
                             timeout_s=robot.hand.move_timeout_s, **shared),
                ])]
        if kind is StepKind.GRASP:
            assert step.kp is not None
            return [CloseGrasp("close with Kp1", hand=rig.hand, limits=limits, kp=per_joint(step.kp),
                               timeout_s=robot.hand.move_timeout_s, on_closed=_mark_closed(rig), **shared)]
        if kind is StepKind.LIFT:
            lift_pose = step.pose
            return [MoveArm("lift", pose=pose(lift_pose if lift_pose is not None else lambda: grasp().lift_pose),
                            **arm_kw, **shared)]
        if kind is StepKind.SHAKE:
            assert step.profile is not None
            return [FollowTrajectory("shake", arm=rig.arm, plan=shake_plan(step.profile), **shared)]
        if kind is StepKind.MOVE:
            assert step.pose is not None
            verb = "carry to" if step.holding else "move to"
            return [MoveArm(f"{verb} {step.pose.replace('_', '-')}", pose=pose(step.pose), **arm_kw, **shared)]
        if kind is StepKind.WAIT:
            assert step.wait_s is not None
            return [Wait(f"wait {step.wait_s:g} s", duration_s=step.wait_s, **shared)]
        if kind is StepKind.RELEASE:
            return [MoveHand("open hand", hand=rig.hand, targets=lambda: np.asarray(robot.hand.open, float),
                             timeout_s=robot.hand.move_timeout_s, **shared)]
        assert kind is StepKind.HOME, f"no leaves for step {kind}"
        return [MoveArm("back off the object", pose=pose("retreat"), **arm_kw, **shared),
                MoveArm("move home", pose=pose("home"), **arm_kw, **shared)]

    def hold(span: HoldSpan) -> py_trees.behaviour.Behaviour:
        # The guard is a Parallel sibling ticked before the carry (module docstring).
        carry = py_trees.composites.Sequence(
            name=span.carry, memory=True, children=[phase(s.phase, *leaves(s)) for s in span.steps])
        guard = AdaptiveGraspGuard("adaptive grasp guard", hand=rig.hand, limits=limits, kp=per_joint(span.kp),
                                   timeout_s=None, **shared)
        return py_trees.composites.Parallel(
            name=span.name, policy=ParallelPolicy.SuccessOnSelected([carry], synchronise=False),
            children=[guard, carry])

    steps = [hold(item) if isinstance(item, HoldSpan) else phase(item.phase, *leaves(item)) for item in plan.items]
    task_seq = py_trees.composites.Sequence(name="task", memory=True, children=steps)
    # Supervision is ticked first; once it (or anything) has found a fault the task is not
    # ticked again, so it starts no new motion on the tick that ends it (see the module docstring).
    guarded = py_trees.decorators.EternalGuard(
        name="while no fault", child=task_seq, condition=lambda: state.fault is None)
    supervised = py_trees.composites.Parallel(
        name="supervised task",
        policy=ParallelPolicy.SuccessOnSelected([guarded], synchronise=False),
        children=[
            StopRequested("stop request", stop=stop if stop is not None else StopRequest(), state=state),
            SenseFingertips("sense fingertips", fingertips=rig.fingertips, detector=detector,
                            stale_after_s=document.fingertip.stale_after_s, **shared),
            DeviceHealth("device health", hand=rig.hand, arm=rig.arm, imu=rig.imu, state=state),
            guarded,
        ],
    )
    root = py_trees.composites.Selector(name="graspapp", memory=True, children=[
        supervised, SafeStop("safe stop", arm=rig.arm, hand=rig.hand, **shared),
    ])
    return CompiledTask(root=root, state=state, detector=detector, plan=plan)


def _mark_closed(rig: Rig) -> Callable[[], None] | None:
    tracker = rig.tracker
    return tracker.mark_grasp_closed if tracker is not None else None
