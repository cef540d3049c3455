"""The calibration's two input files: the parameters to fit and the targets to fit them to.

A parameters file declares each physical parameter as a key path into the task
document (the ones ``--set`` overrides, e.g. ``sim.hand.servo_stiffness_nm_per_rad``)
with its physical range and the reason for it. A targets file is a table of
measured results (touch sensitivity, mass limits, held fractions) the simulated
world should reproduce. Both are read with the task files' own bounded loader and validated
with pydantic; every problem is reported at once at its ``file:line:col``
(``TaskFileError``), before any simulation runs.

Per-object factors are refused: a parameter may not live under ``objects.``
(a fitted "can friction fudge" would reproduce the table without explaining it),
nor under ``task.`` (what each target sets: fingertip, mass, seed).
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path
from typing import Annotated, Any, Literal

import pydantic
from pydantic import Field, model_validator

from app.experiments.perturbation import task_file_for
from app.experiments.trials import trial_seed
from app.task_loader import LoadedTask, load_task, mark_for, pydantic_problems, shipped_file
from app.yaml_marks import KeyPath, MarkedData, Problem, TaskFileError, dotted, load_marked
from drivers.fingertips.registry import FingertipName
from drivers.model import Strict

REFUSED_ROOTS = {
    "objects": "never fits per-object factors: a parameter must be physics shared by every object "
               "(sim.*, materials.*)",
    "task": "task.* is what each target sets (fingertip, mass, seed), not a physical parameter",
}
MASS_OFFSETS = (-1.5, -0.5, 0.5, 1.5)
"""Default masses of a mass-limit target: its value plus these multiples of its tolerance (cells one
tolerance wide around the target, so a limit anywhere within two tolerances moves the estimate)."""


class Parameter(Strict):
    low: float
    high: float
    log: bool = False
    """Sample on a log scale (a stiffness or a gain spanning a decade)."""
    why: str = Field(min_length=1, description="where the range comes from (a data sheet, a handbook)")

    @model_validator(mode="after")
    def _range(self) -> Parameter:
        if not self.low < self.high:
            raise ValueError(f"low ({self.low:g}) must be below high ({self.high:g})")
        if self.log and self.low <= 0:
            raise ValueError(f"log: true needs a positive low (found {self.low:g})")
        return self


class ParameterFile(Strict):
    parameters: dict[str, Parameter] = Field(min_length=1)


class TouchTarget(Strict):
    """Sponge deformation (mm) at which ``fingertip`` first detects contact (``graspapp experiment touch``)."""

    kind: Literal["touch"]
    name: str | None = None
    object: Literal["sponge"] = "sponge"
    fingertip: FingertipName
    value: float = Field(gt=0, description="sponge deformation at detection, mm")
    tolerance: float = Field(gt=0, description="mm; the residual is (measured - value) / tolerance")
    speed_mm_s: float = Field(20.0, gt=0, le=200)
    reps: int = Field(3, ge=1, le=50, description="pushes per parameter set, each with its own fixed seed")
    task: str | None = None
    """Task file whose fingertip profiles are used, relative to this file (default tasks/tea_cup.yaml)."""


class MassLimitTarget(Strict):
    """The mass (g) at which half the grasp-lift-shake trials of ``object`` hold (the perturbation test)."""

    kind: Literal["mass_limit"]
    name: str | None = None
    object: str = Field(min_length=1)
    fingertip: FingertipName
    value: float = Field(gt=0, description="mass limit, g")
    tolerance: float = Field(gt=0, description="g; the residual is (measured - value) / tolerance")
    masses: list[Annotated[float, Field(gt=0)]] | None = Field(None, min_length=2, max_length=20)
    """Masses tried, ascending (default: value + tolerance × -1.5, -0.5, 0.5, 1.5)."""
    seeds: int = Field(2, ge=1, le=50, description="fixed seeds per mass and parameter set")
    task: str | None = None
    """Task file, relative to this file (default tasks/<object>.yaml, the can's tasks/can_850g.yaml)."""

    @model_validator(mode="after")
    def _ascending(self) -> MassLimitTarget:
        if self.masses is not None and any(b <= a for a, b in zip(self.masses, self.masses[1:], strict=False)):
            raise ValueError("masses must be strictly ascending")
        return self

    def mass_list(self) -> list[float]:
        if self.masses is not None:
            return list(self.masses)
        return [self.value + k * self.tolerance for k in MASS_OFFSETS]


class HeldFractionTarget(Strict):
    """The fraction of grasp-lift-shake trials of ``object`` at one mass that hold: a constraint row, such
    as "the study grasped, lifted and shook every object empty with both fingertips"."""

    kind: Literal["held_fraction"]
    name: str | None = None
    object: str = Field(min_length=1)
    fingertip: FingertipName
    mass_g: float | None = Field(None, gt=0, description="g; default: the object's empty mass")
    value: float = Field(1.0, ge=0, le=1, description="held fraction, 0-1")
    tolerance: float = Field(0.1, gt=0, description="the residual is (measured - value) / tolerance")
    seeds: int = Field(3, ge=1, le=50, description="fixed seeds per parameter set")
    task: str | None = None
    """Task file, relative to this file (default tasks/<object>.yaml, the can's tasks/can_850g.yaml)."""

    def mass_list(self) -> list[float]:
        if self.mass_g is None:
            raise ValueError("the empty mass is filled in when the target's task is loaded")
        return [self.mass_g]


GraspTarget = MassLimitTarget | HeldFractionTarget
Target = Annotated[TouchTarget | GraspTarget, Field(discriminator="kind")]


class TargetFile(Strict):
    targets: list[Target] = Field(min_length=1)


@dataclass(frozen=True)
class ParameterSpec:
    key: str
    low: float
    high: float
    log: bool
    why: str
    current: float
    """The value in the task documents today (the library's)."""


@dataclass(frozen=True)
class TargetSpec:
    index: int
    name: str
    spec: TouchTarget | GraspTarget
    task_path: Path
    seeds: tuple[int, ...]
    """Fixed trial seeds: per push (touch) or per seed index (mass; the same for every mass, common random
    numbers, so that neighbouring masses differ by the mass and not by the placement)."""

    @property
    def kind(self) -> str:
        return self.spec.kind


@dataclass(frozen=True)
class CalibrationSpec:
    parameters_file: Path
    targets_file: Path
    parameters: tuple[ParameterSpec, ...]
    targets: tuple[TargetSpec, ...]

    def identity(self) -> dict[str, Any]:
        """What makes two runs the same study (stored with it; ``--resume`` checks it): the space, the
        targets and their trial seeds (``--seed``), so every parameter set of a study is measured alike."""
        return {"parameters": {p.key: [p.low, p.high, p.log] for p in self.parameters},
                "targets": [t.spec.model_dump(mode="json") | {"task": str(t.task_path), "seeds": list(t.seeds)}
                            for t in self.targets]}


def load_calibration(parameters_file: Path, targets_file: Path, base_seed: int = 0) -> CalibrationSpec:
    """Both files validated against each other: each parameter must name a number in every target's
    task, and its range must load. Raises TaskFileError with every problem found."""
    params_marked, params = _validated(parameters_file, ParameterFile)
    targets_marked, targets = _validated(targets_file, TargetFile)
    problems: list[Problem] = []
    target_specs: list[TargetSpec] = []
    loaded: dict[Path, LoadedTask] = {}
    for i, target in enumerate(targets.targets):
        spec = _target_spec(i, target, targets_file, base_seed)
        try:
            task = load_task(spec.task_path, {"task.fingertip": target.fingertip})
        except TaskFileError as exc:
            problems.append(_at(targets_marked, ("targets", i, "task" if target.task else "kind"),
                                f"task {spec.task_path} does not load: {exc.problems[0]}"))
            continue
        if isinstance(target, HeldFractionTarget) and target.mass_g is None:
            spec = replace(spec, spec=target.model_copy(update={"mass_g": task.document.object.empty_mass_g}))
        if not isinstance(target, TouchTarget):
            problems += _check_mass_target(targets_marked, i, spec.spec, task, spec.task_path)
        loaded.setdefault(spec.task_path, task)
        target_specs.append(spec)
    param_specs = [] if problems else _parameter_specs(params_marked, params, loaded)
    problems += [] if problems else _range_problems(params_marked, params, target_specs)
    seen: set[str] = set()
    for t in target_specs:
        if t.name in seen:
            problems.append(_at(targets_marked, ("targets", t.index, "name"),
                                f"target name {t.name!r} is used twice; give each target its own name:"))
        seen.add(t.name)
    if problems:
        raise TaskFileError(problems)
    return CalibrationSpec(parameters_file, targets_file, tuple(param_specs), tuple(target_specs))


def _validated(path: Path, model: type[Strict]) -> tuple[MarkedData, Any]:
    marked = load_marked(path)
    try:
        return marked, model.model_validate(marked.data)
    except pydantic.ValidationError as exc:
        raise TaskFileError(pydantic_problems(exc, marked, model)) from None


def _at(marked: MarkedData, loc: KeyPath, message: str) -> Problem:
    return Problem(mark_for(loc, marked), dotted(loc), message)


def _target_spec(i: int, target: TouchTarget | GraspTarget, targets_file: Path, base_seed: int) -> TargetSpec:
    tip = target.fingertip
    if target.task is not None:
        task_path = targets_file.parent / target.task
    elif isinstance(target, TouchTarget):
        task_path = shipped_file("tasks/tea_cup.yaml")
    else:
        task_path = task_file_for(target.object)
    if isinstance(target, TouchTarget):
        # The same seeds as `graspapp experiment touch --seed base_seed` gives its pushes.
        seeds = tuple(trial_seed(base_seed, "sponge", tip, target.speed_mm_s, rep) for rep in range(target.reps))
        name = target.name or f"touch_{tip}"
    else:
        seeds = tuple(trial_seed(base_seed, target.object, tip, 0.0, k) for k in range(target.seeds))
        suffix = "_held" if isinstance(target, HeldFractionTarget) else ""
        name = target.name or f"{target.object}_{tip}{suffix}"
    return TargetSpec(i, name, target, task_path, seeds)


def _check_mass_target(marked: MarkedData, i: int, target: GraspTarget, task: LoadedTask,
                       task_path: Path) -> list[Problem]:
    doc = task.document
    if doc.task.object != target.object:
        return [_at(marked, ("targets", i, "object"),
                    f"object {target.object!r}, but {task_path} grasps {doc.task.object!r}")]
    empty = doc.object.empty_mass_g
    light = [m for m in target.mass_list() if m < empty]
    if light:
        if isinstance(target, HeldFractionTarget):
            where = "mass_g"
        else:
            where = "masses" if target.masses is not None else "tolerance"
        return [_at(marked, ("targets", i, where),
                    f"masses {', '.join(f'{m:g}' for m in light)} g are below the empty {target.object} "
                    f"({empty:g} g)")]
    return []


def _parameter_specs(marked: MarkedData, params: ParameterFile,
                     loaded: dict[Path, LoadedTask]) -> list[ParameterSpec]:
    problems: list[Problem] = []
    out: list[ParameterSpec] = []
    for key, p in params.parameters.items():
        loc: KeyPath = ("parameters", key)
        root = key.split(".", 1)[0]
        if root in REFUSED_ROOTS:
            problems.append(_at(marked, loc, f"refused: {REFUSED_ROOTS[root]}"))
            continue
        values = {path: _value_at(task.resolved, key) for path, task in loaded.items()}
        missing = [str(path) for path, v in values.items() if not isinstance(v, int | float) or isinstance(v, bool)]
        if missing:
            problems.append(_at(marked, loc, f"not a number in the task document of {', '.join(missing)} "
                                "(a key path such as sim.hand.servo_stiffness_nm_per_rad; a list item by "
                                "its index, sim.hand.servo_lever_mm.0)"))
            continue
        current = float(next(iter(values.values())))
        out.append(ParameterSpec(key, p.low, p.high, p.log, p.why, current))
    if problems:
        raise TaskFileError(problems)
    return out


def _value_at(data: Any, key: str) -> Any:
    for part in key.split("."):
        if isinstance(data, dict) and part in data:
            data = data[part]
        elif isinstance(data, list) and part.isdigit() and int(part) < len(data):
            data = data[int(part)]
        else:
            return None
    return data


def _range_problems(marked: MarkedData, params: ParameterFile, targets: list[TargetSpec]) -> list[Problem]:
    """Each task must load with every parameter at its low and at its high end (a range the task model
    refuses would otherwise fail inside a worker, mid-study). All ends at once first; one by one only
    to name the parameter when that fails."""
    problems: list[Problem] = []
    refused: set[tuple[str, str]] = set()  # (key, end) once, even when several tasks refuse it
    for end in ("low", "high"):
        for path in {t.task_path: t for t in targets}:
            values = {key: getattr(p, end) for key, p in params.parameters.items()}
            try:
                load_task(path, values)
                continue
            except TaskFileError:
                pass
            for key, value in values.items():
                if (key, end) in refused:
                    continue
                try:
                    load_task(path, {key: value})
                except TaskFileError as exc:
                    refused.add((key, end))
                    problems.append(_at(marked, ("parameters", key, end),
                                        f"{end} {value:g} is refused by {path}: {exc.problems[0].message}"))
    return problems
