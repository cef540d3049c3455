"""The slip-resistance test: slip distance of the water bottle against pull force.

The study pulled a grasped cylindrical bottle out of the grasp with a spring
balance and read the slip off a millimetre scale. Here, per fingertip and
repetition: the task runs through pick-up, grasp and lift, then holds the
object still (a ``wait`` step) while an external force on the object body
(``data.xfrc_applied``) rises through the ``forces_n`` staircase (ramped to
each level, held ``hold_s``), pulling along the world's −z (out of the grasp
along the bottle's axis, the direction a spring balance below it pulls).
The tree keeps running through the pull, so the grasp guard does what it does
in every held step: a finger whose contact is lost closes again at Kp2. A task
with no steps of its own runs the ``slip_pull`` protocol (library/protocols.yaml);
a task with its own steps must hold the object with a ``wait`` right after its
lift. The slip (the tracker's ground truth) is read at the end of each level;
the pull ends when the object is dropped.

Per fingertip a 2nd-degree least-squares polynomial slip(F) is fitted over
every level reached before a drop (``numpy.polyfit``). The study publishes
no numbers for this test, only a shape: the BioTac SP slips later and its
slip grows slowly; the WTS-FT slips at a lower force and grows faster.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from app.experiments import report
from app.experiments.executor import LOCAL, ExecutorSpec
from app.experiments.trials import Trial, TrialRecord, run_all, trial_seed
from app.task_loader import load_task
from drivers.fingertips.registry import study_fingertips
from trees.step_plan import plan_task
from trees.steps_model import StepKind

DEFAULT_FORCES_N: tuple[float, ...] = tuple(round(0.5 * i, 2) for i in range(21))
"""0 to 10 N in 0.5 N steps."""
ONSET_MM = 1.0
"""Slip beyond this (mm) counts as 'slipping' for the onset force."""
PULL_PROTOCOL = "slip_pull"
"""The protocol a task without steps of its own runs for the pull (library/protocols.yaml)."""


@dataclass(frozen=True)
class SlipConfig:
    task: Path = Path("tasks/water_bottle.yaml")
    fingertips: Sequence[str] = field(default_factory=study_fingertips)
    forces_n: Sequence[float] = DEFAULT_FORCES_N
    reps: int = 5
    base_seed: int = 0
    workers: int = 1
    executor: ExecutorSpec = LOCAL
    """Where the trials run: local processes (default) or a Ray cluster."""
    hold_s: float = 0.5
    ramp_s: float = 0.25
    overrides: dict[str, Any] = field(default_factory=dict)
    trial_fn: str = "app.experiments.slip_sim:run_trial"


@dataclass(frozen=True)
class SlipFit:
    """slip_mm ≈ c2·F² + c1·F + c0 (F in N), over ``n`` points."""

    coeffs: tuple[float, float, float] | None
    r2: float | None
    n: int

    def at(self, force_n: float | np.ndarray) -> float | np.ndarray:
        if self.coeffs is None:
            raise ValueError("no fit")
        return np.polyval(self.coeffs, force_n)


def fit_slip(forces_n: Sequence[float], slips_mm: Sequence[float]) -> SlipFit:
    """The 2nd-degree least-squares fit (numpy.polyfit); None when fewer than 3 distinct forces."""
    f, s = np.asarray(forces_n, float), np.asarray(slips_mm, float)
    keep = np.isfinite(f) & np.isfinite(s)
    f, s = f[keep], s[keep]
    if len(np.unique(f)) < 3:
        return SlipFit(None, None, len(f))
    coeffs = np.polyfit(f, s, 2)
    resid = s - np.polyval(coeffs, f)
    total = float(np.sum((s - s.mean()) ** 2))
    r2 = 1.0 - float(np.sum(resid**2)) / total if total > 0 else 1.0
    return SlipFit((float(coeffs[0]), float(coeffs[1]), float(coeffs[2])), r2, len(f))


@dataclass
class SlipResult:
    records: list[TrialRecord]
    partial: bool
    forces_n: tuple[float, ...]

    def points(self, fingertip: str) -> tuple[list[float], list[float]]:
        """(force, slip) of every level reached before a drop."""
        fs, ss = [], []
        for r in self.records:
            if r.fingertip != fingertip or r.outcome != "ok":
                continue
            for force, slip in zip(r.extra["forces_n"], r.extra["slip_mm"], strict=True):
                if slip is not None:
                    fs.append(force)
                    ss.append(slip)
        return fs, ss


def pull_overrides(config: SlipConfig) -> dict[str, Any]:
    """The task as the pull runs it: the ``slip_pull`` protocol when the task has no steps of its
    own, and with ``pre_grasp: auto`` the pre-grasp of the object's known shape class (this test is
    about slip, not vision, so it does not depend on the camera)."""
    overrides = dict(config.overrides)
    doc = load_task(config.task, overrides=overrides).document
    if doc.task.steps is None and "task.protocol" not in overrides:
        overrides["task.protocol"] = PULL_PROTOCOL
    if doc.task.pre_grasp == "auto" and "task.pre_grasp" not in overrides:
        overrides["task.pre_grasp"] = doc.pre_grasp_for(doc.object.shape_class)
    return overrides


def trial_list(config: SlipConfig) -> list[Trial]:
    params = (("forces_n", tuple(config.forces_n)), ("hold_s", config.hold_s), ("ramp_s", config.ramp_s))
    obj = load_task(config.task, overrides=config.overrides).document.task.object
    overrides = tuple(sorted(pull_overrides(config).items()))
    return [Trial("slip", str(config.task), obj, tip, max(config.forces_n), rep,
                  trial_seed(config.base_seed, obj, tip, 0.0, rep), overrides, params)
            for tip in config.fingertips for rep in range(config.reps)]


def run_slip(config: SlipConfig, *, progress: bool = True) -> SlipResult:
    if config.reps < 1:
        raise ValueError("--reps must be at least 1")
    forces = tuple(float(f) for f in config.forces_n)
    if not forces or any(f < 0 for f in forces) or list(forces) != sorted(forces):
        raise ValueError("the forces must be non-negative and rising")
    for tip in config.fingertips:
        load_task(config.task, overrides={**config.overrides, "task.fingertip": tip})
    pull = plan_task(load_task(config.task, overrides=pull_overrides(config)).document).pull_step()
    if pull is None:
        raise ValueError(f"{config.task}: the slip test pulls on an object lifted and then held, and this task "
                         "holds nothing after its lift (give it a wait step after the lift inside hold_object)")
    if pull.kind is not StepKind.WAIT:
        raise ValueError(f"{config.task}: the slip test pulls while the object is held still, and this task's step "
                         f"after its lift is {pull.kind.value!r} ({pull.phase}): make it a wait step, or give the task "
                         f"no steps of its own (the test then runs the {PULL_PROTOCOL} protocol)")
    trials = trial_list(config)
    records, partial = run_all(trials, config.trial_fn, workers=config.workers, executor=config.executor,
                               description="slip", progress=progress)
    return SlipResult(records, partial, forces)


def _onset(record: TrialRecord) -> float | None:
    """The first force at which this pull slipped beyond ONSET_MM (or dropped)."""
    for force, slip in zip(record.extra["forces_n"], record.extra["slip_mm"], strict=True):
        if slip is None or slip > ONSET_MM:
            return force
    return None


def summarise(result: SlipResult) -> dict[str, Any]:
    rows = []
    tips = list(dict.fromkeys(r.fingertip for r in result.records))
    for tip in tips:
        recs = [r for r in result.records if r.fingertip == tip]
        forces, slips = result.points(tip)
        fit = fit_slip(forces, slips)
        onsets = [o for o in (_onset(r) for r in recs if r.outcome == "ok") if o is not None]
        drops = [r.extra.get("dropped_at_n") for r in recs if r.extra.get("dropped_at_n") is not None]
        # graded: the object slips measurably yet stays in the grasp at several force levels
        graded = sum(1 for s in slips if s >= ONSET_MM)
        rows.append({
            "fingertip": tip, "pulls": len(recs), "points": len(forces),
            "fit_coeffs": None if fit.coeffs is None else list(fit.coeffs), "fit_r2": fit.r2,
            "onset_n_median": float(np.median(onsets)) if onsets else None,
            "drop_n_median": float(np.median(drops)) if drops else None,
            "max_slip_mm": max(slips) if slips else None,
            "graded_points": graded,
            "graded": graded >= 3,
            "published": None if (study := report.published(tip)) is None else study.slip_shape,
            "aborted": sum(r.outcome != "ok" for r in recs),
        })
    return {"results": rows, "forces_n": list(result.forces_n), "onset_mm": ONSET_MM}


def expand_rows(result: SlipResult) -> list[TrialRecord]:
    """One CSV row per (pull, force level): force, slip, dropped."""
    out = []
    for r in result.records:
        forces = r.extra.get("forces_n", [])
        slips = r.extra.get("slip_mm", [])
        for force, slip in zip(forces, slips, strict=True):
            dropped_at = r.extra.get("dropped_at_n")
            out.append(TrialRecord("slip", r.object, r.fingertip, force, r.rep, r.seed,
                                   "dropped" if slip is None else r.outcome, max_slip_mm=slip,
                                   reason=r.reason, extra={"dropped_at_n": dropped_at}))
        if not forces:
            out.append(r)
    return out


def write_outputs(out_dir: Path, result: SlipResult, settings: dict[str, Any]) -> dict[str, Any]:
    out_dir.mkdir(parents=True, exist_ok=True)
    data = summarise(result)
    report.write_trials_csv(out_dir / "trials.csv", expand_rows(result), "force_n")
    table = report.markdown_table(
        ["fingertip", "pulls", "slip onset (N, median)", "dropped at (N, median)", "max slip (mm)",
         "fit slip(F) = c2·F² + c1·F + c0", "R²", "graded?", "published"],
        [[r["fingertip"], r["pulls"], r["onset_n_median"], r["drop_n_median"], r["max_slip_mm"],
          _poly(r["fit_coeffs"]), r["fit_r2"], r["graded"], r["published"] or "-"] for r in data["results"]])
    notes = []
    for r in data["results"]:
        if not r["graded"]:
            notes.append(f"- {r['fingertip']}: slip is NOT graded ({r['graded_points']} points slipping more than "
                         f"{ONSET_MM:g} mm while still held): the object holds, then lets go within one force step; "
                         "the fit says little.")
    body = (f"Slip distance against pull force (onset: slip beyond {ONSET_MM:g} mm).\n\n{table}\n\n"
            + ("\n".join(notes) + "\n\n" if notes else "") + "![slip vs force](slip_vs_force.png)\n")
    report.write_summary(out_dir, experiment="slip", partial=result.partial, markdown_body=body, data=data,
                         settings=settings)
    plot(out_dir / "slip_vs_force.png", result, data)
    return data


def _poly(coeffs: list[float] | None) -> str:
    if coeffs is None:
        return "-"
    c2, c1, c0 = coeffs
    return f"{c2:.3g}·F² {c1:+.3g}·F {c0:+.3g}"


def plot(path: Path, result: SlipResult, data: dict[str, Any]) -> None:
    """Scatter of every (force, slip) point with each fingertip's fitted curve."""
    plt = report.pyplot()
    fig, ax = plt.subplots(figsize=(6.0, 4.0))
    for row in data["results"]:
        tip = row["fingertip"]
        colour = report.fingertip_colour(tip)
        forces, slips = result.points(tip)
        ax.scatter(forces, slips, s=14, color=colour, alpha=0.7, label=f"{tip} measured")
        if row["fit_coeffs"] is not None and forces:
            grid = np.linspace(min(forces), max(forces), 100)
            ax.plot(grid, np.polyval(row["fit_coeffs"], grid), color=colour, label=f"{tip} fit (2nd degree)")
    ax.set_xlabel("pull force (N)")
    report.finish_figure(fig, ax, path, title="Slip resistance: water bottle", ylabel="slip (mm)")
