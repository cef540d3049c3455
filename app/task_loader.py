"""Load a task file: resolve includes, merge, validate, report every error at once.

Merge rule: a file's ``include:`` list is merged first, in order, then the
file's own keys on top, recursively for mappings (lists and scalars are
replaced). So a task overrides any library value by restating its key path.
Includes are relative to the including file.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from types import UnionType
from typing import Annotated, Any, Union, get_args, get_origin

import pydantic
from pydantic import BaseModel

from app import bound_checks as bounds
from app.bound_checks import section
from app.field_reasons import reason_at, type_at
from app.yaml_marks import Budget, KeyPath, Mark, MarkedData, Problem, TaskFileError, dotted, parse_marked
from app.yaml_source import SourceError, read_source
from drivers.base import ARM_JOINTS
from drivers.fingertips.registry import find_fingertip, fingertip_type
from drivers.model import ShapeClass
from trees.step_plan import plan_task
from trees.steps_model import STEP_ERRORS
from trees.task_model import Document


@dataclass(frozen=True)
class LoadedTask:
    """A validated task, where it came from, and the merged data it was built from."""

    path: Path
    document: Document
    resolved: dict[str, Any]
    marks: dict[KeyPath, Mark]
    files: tuple[Path, ...]


MAX_FILES = 64
"""Files read for one task (the task and every include, counting repeats). A shipped task
reads 8; the limit stops an include list that names one big file hundreds of times."""

SHIPPED_ROOT = Path(__file__).resolve().parents[1]
"""The folder holding graspapp's own ``tasks/`` (the repository's root)."""

SHIPPED_PROTOCOLS = SHIPPED_ROOT / "tasks" / "library" / "protocols.yaml"
"""The protocols a task runs when it includes none and names no steps (the study's is the default),
so task files written before steps existed run as they did."""



def shipped_file(relative: str | Path) -> Path:
    """A default file such as ``tasks/tea_cup.yaml``: in the current folder if it is there (a lab's
    own copy, or graspapp's when run from its root), else graspapp's own, so that the commands'
    defaults work from any folder."""
    path = Path(relative)
    return path if path.exists() else SHIPPED_ROOT / path


COMMAND_LINE = Path("<command line>")
"""The "file" a value given on the command line is reported in."""


def load_task(path: str | Path, overrides: dict[str, Any] | None = None) -> LoadedTask:
    """Load and validate ``path``; ``overrides`` (key path → value, e.g.
    ``{"task.mass_g": 300}``, ``{"task.shake.oscillations.0.count": 1}``) are applied
    last, as a command line would. Raises TaskFileError listing every problem found."""
    path = Path(path)
    problems: list[Problem] = []
    files: list[Path] = []
    budget = Budget()
    merged = _resolve(path, (), problems, files, budget)
    if merged is not None and not budget.spent():
        merged = _with_shipped_protocols(merged, problems, files, budget)
    if merged is None or budget.spent():  # past a limit the data is partial: checking it says nothing
        raise TaskFileError(problems)
    for key, value in (overrides or {}).items():
        problem = _override(merged, key, value)
        if problem is not None:
            problems.append(problem)
    include_failed = bool(problems)
    problems.extend(_name_checks(merged))
    try:
        document = Document.model_validate(merged.data)
    except pydantic.ValidationError as exc:
        found = pydantic_problems(exc, merged)
        if include_failed:
            # A section missing because its include failed is already reported.
            found = [p for p in found if not (p.message.startswith("required") and "." not in p.key_path)]
        problems.extend(found)
        raise TaskFileError(problems) from None
    if problems:
        raise TaskFileError(problems)
    problems.extend(_value_checks(document, merged))
    if problems:
        raise TaskFileError(problems)
    return LoadedTask(path, document, merged.data, merged.marks, tuple(files))


def _with_shipped_protocols(merged: MarkedData, problems: list[Problem], files: list[Path],
                            budget: Budget) -> MarkedData:
    """``merged`` over the shipped protocols when it defines none and names no steps (``SHIPPED_PROTOCOLS``)."""
    if "protocols" in merged.data or "steps" in section(merged.data, "task"):
        return merged
    read_before = len(files)
    base = _resolve(SHIPPED_PROTOCOLS, (), problems, files, budget)
    files[:] = files[read_before:] + files[:read_before]  # listed as read first: it lies under the rest
    if base is None:
        return merged
    _merge(base, merged)
    base.marks[()] = merged.marks[()]  # the task file is the document, not the library under it
    return base


def parse_override(text: str) -> tuple[str, Any]:
    """A command-line ``KEY=VALUE`` as (key path, value): the value is read as YAML by the
    task files' own bounded loader, so ``--set sim.seed=[1`` is a TaskFileError at
    ``<command line>:1:1`` like any file error, never an exception."""
    key, sep, value = text.partition("=")
    key = key.strip()
    if not sep or not key:
        raise TaskFileError([Problem(Mark(COMMAND_LINE, 1, 1), "", f"expected KEY=VALUE, found {text!r}")])
    return key, parse_value(value, key)


def parse_value(text: str, key: str) -> Any:
    """One command-line value for ``key``, read as YAML (an empty text is null)."""
    try:
        return parse_marked(text, COMMAND_LINE, empty=lambda: None).data
    except TaskFileError as exc:
        at = Mark(COMMAND_LINE, 1, 1)
        raise TaskFileError([Problem(at, _joined(key, p.key_path), p.message) for p in exc.problems]) from None


def _joined(key: str, inner: str) -> str:
    """``key`` and a dotted path inside its value: ``a.b`` + ``[0].c`` = ``a.b[0].c``."""
    if not inner:
        return key
    return f"{key}{inner}" if inner.startswith("[") else f"{key}.{inner}"


def _override(merged: MarkedData, key: str, value: Any) -> Problem | None:
    """Set ``key`` (dotted; a number indexes a list) to ``value``, marked as given on the command line."""
    at = Mark(COMMAND_LINE, 1, 1)
    parts = key.split(".")
    if not all(parts):
        return Problem(at, key, "not a key path (names separated by single dots, e.g. task.mass_g)")
    container: Any = merged.data
    path: list[str | int] = []
    for i, part in enumerate(parts):
        last = i == len(parts) - 1
        if isinstance(container, dict):
            step: str | int = part
            if not last and not isinstance(container.get(part), dict | list):
                if part in container:
                    return Problem(at, key, f"{dotted((*path, part))} is a single value; "
                                   f"{dotted((*path, part, parts[i + 1]))} cannot be set in it")
                container[part] = {}
                merged.marks[(*path, part)] = at  # a section the command line creates is its own
        elif isinstance(container, list):
            if not (part.isdigit() and int(part) < len(container)):
                indices = f"0..{len(container) - 1}" if container else "it is empty"
                return Problem(at, key, f"{dotted(tuple(path))} is a list; {part!r} is not an index of it "
                               f"({indices})")
            step = int(part)
        else:  # only mappings and lists are stepped into (checked above)
            raise AssertionError(f"stepped into a {type(container).__name__}")
        path.append(step)
        if last:
            container[step] = value
        else:
            container = container[step]
    key_path = tuple(path)
    _drop_marks_under(merged.marks, {key_path})
    merged.marks[key_path] = at
    return None


def _resolve(
    path: Path, stack: tuple[Path, ...], problems: list[Problem], files: list[Path], budget: Budget,
    included_at: tuple[Mark, str] | None = None,
) -> MarkedData | None:
    """``path`` with its includes merged in; None (and ``problems`` extended) if it cannot be
    loaded. ``included_at`` is the include entry naming ``path``: a file that cannot be
    opened is reported there, a problem inside the file at its own line."""
    try:
        text = read_source(path)
    except SourceError as exc:
        if included_at is not None and exc.line is None:
            mark, key = included_at
            message = f"included file not found: {path}" if exc.missing else f"included file {path}: {exc.message}"
            problems.append(Problem(mark, key, message))
        else:
            problems.append(Problem(Mark(path, exc.line or 1, exc.col or 1), "", exc.message))
        return None
    try:
        loaded = parse_marked(text, path, budget)
    except TaskFileError as exc:
        problems.extend(exc.problems)
        return None
    files.append(path)
    if not isinstance(loaded.data, dict):
        problems.append(Problem(loaded.marks[()], "", "a task or library file must be a mapping of keys"))
        return None
    includes = loaded.data.get("include", [])
    if not isinstance(includes, list):
        problems.append(
            Problem(loaded.marks[("include",)], "include", "must be a list of file paths")
        )
        includes = []
    merged = MarkedData({}, {})
    here = (*stack, path.resolve())
    for i, name in enumerate(includes):
        mark = loaded.marks[("include", i)]
        if not isinstance(name, str):
            problems.append(Problem(mark, f"include[{i}]", f"must be a file path, found {name!r}"))
            continue
        try:
            target = (path.parent / name).resolve()
        except (OSError, RuntimeError, ValueError) as exc:  # a name too long, a symlink loop, a NUL
            problems.append(Problem(mark, f"include[{i}]", f"not a usable file path: {exc}"))
            continue
        if target in here:
            chain = " -> ".join(p.name for p in (*here, target))
            problems.append(Problem(mark, f"include[{i}]", f"include cycle: {chain}"))
            continue
        if budget.spent():  # already reported; every further file would only repeat it
            break
        if len(files) >= MAX_FILES:
            problems.append(Problem(mark, f"include[{i}]", f"more than {MAX_FILES} files included "
                                    "(counting repeats); not read"))
            break
        sub = _resolve(target, here, problems, files, budget, (mark, f"include[{i}]"))
        if sub is not None:
            _merge(merged, sub)
    own = MarkedData({k: v for k, v in loaded.data.items() if k != "include"}, loaded.marks)
    _merge(merged, own)
    merged.marks.setdefault((), loaded.marks[()])
    return merged


def _merge(into: MarkedData, new: MarkedData) -> None:
    """Deep-merge ``new`` over ``into``; marks of replaced values are replaced too.
    Linear in the number of marks: a replaced key drops its old marks in one pass."""
    replaced: set[KeyPath] = set()

    def walk(dst: dict[str, Any], src: dict[str, Any], prefix: KeyPath) -> None:
        for key, value in src.items():
            path = (*prefix, key)
            if isinstance(value, dict) and isinstance(dst.get(key), dict):
                walk(dst[key], value, path)
                if path in new.marks:
                    into.marks[path] = new.marks[path]
                continue
            dst[key] = value
            replaced.add(path)

    walk(into.data, new.data, ())
    if replaced:
        _drop_marks_under(into.marks, replaced)
        into.marks.update({p: m for p, m in new.marks.items() if _is_under(p, replaced)})


def _is_under(path: KeyPath, roots: set[KeyPath]) -> bool:
    return any(path[:n] in roots for n in range(1, len(path) + 1))


def _drop_marks_under(marks: dict[KeyPath, Mark], roots: set[KeyPath]) -> None:
    for stale in [p for p in marks if _is_under(p, roots)]:
        del marks[stale]


def mark_for(loc: KeyPath, marked: MarkedData) -> Mark:
    for end in range(len(loc), -1, -1):
        mark = marked.marks.get(loc[:end])
        if mark is not None:
            return mark
    return next(iter(marked.marks.values()))


def _model_at(loc: KeyPath, root: type[BaseModel] = Document) -> type[BaseModel] | None:
    """The pydantic model whose fields the mapping at ``loc`` holds, if any: through lists, mappings
    of names (``protocols.NAME``), optional values and unions (a step's type is the key it is under)."""
    models = _models_in(type_at(root, loc))
    return models[0] if len(models) == 1 else None


def _models_in(annotation: Any) -> list[type[BaseModel]]:
    """The pydantic models a value of ``annotation`` may be."""
    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        return [annotation]
    origin = get_origin(annotation)
    if origin is Annotated:
        return _models_in(get_args(annotation)[0])
    if origin in (Union, UnionType):
        return [m for member in get_args(annotation) for m in _models_in(member)]
    return []


def pydantic_problems(exc: pydantic.ValidationError, marked: MarkedData,
                      root: type[BaseModel] = Document) -> list[Problem]:
    """``exc``'s errors as Problems at the marks of ``marked`` (whose data ``root`` validated): one per key,
    with the field's reason for its bounds. Other YAML files validated by a model use it too."""
    by_loc: dict[KeyPath, list[str]] = {}
    reasons: dict[KeyPath, str | None] = {}  # why a value's bounds are there, once per key
    for err in exc.errors():
        key_loc = _data_loc(tuple(err["loc"]), marked.data)
        if err["type"] == "extra_forbidden":
            model = _model_at(key_loc[:-1], root)
            allowed = f"; allowed: {', '.join(model.model_fields)}" if model else ""
            message = f"unknown key {key_loc[-1]!r}{allowed}"
        elif err["type"] == "missing":
            message = "required key is missing"
        elif err["type"] in STEP_ERRORS:
            message = err["msg"]  # names what was found and what is allowed itself: no bound to explain
        else:
            found = err.get("input")
            shown = repr(found) if not isinstance(found, dict | list) else type(found).__name__
            message = f"{err['msg']} (found {shown})"
            reasons.setdefault(key_loc, reason_at(root, key_loc))
        messages = by_loc.setdefault(key_loc, [])
        if message not in messages:
            messages.append(message)
    # A value that fits no member of a union gets one line naming every option.
    return [
        Problem(mark_for(loc, marked), dotted(loc),
                "; or ".join(messages) + (f" -- {reasons[loc]}" if reasons.get(loc) else ""))
        for loc, messages in by_loc.items()
    ]


def _data_loc(loc: tuple[Any, ...], data: Any) -> KeyPath:
    """Drop the parts of a pydantic error location that are not keys of the data
    (union members and tagged-union tags), keeping the last unknown one only
    when it names a missing or extra key."""
    out: list[Any] = []
    for i, part in enumerate(loc):
        in_dict = isinstance(data, dict) and part in data
        in_list = isinstance(data, list) and isinstance(part, int) and 0 <= part < len(data)
        if in_dict or in_list:
            data = data[part]
        elif i == len(loc) - 1 and isinstance(data, dict):
            out.append(part)  # a missing key
            break
        else:
            continue
        out.append(part)
    return tuple(out)




def _name_checks(marked: MarkedData) -> list[Problem]:
    """Names that must refer to something: checked on the raw data, so that they
    are reported together with any type errors."""
    out: list[Problem] = []
    data = marked.data

    def problem(loc: KeyPath, message: str) -> None:
        out.append(Problem(mark_for(loc, marked), dotted(loc), message))

    def given(*path: str) -> bool:
        """Whether the section is in the data: a missing one is reported as missing, not as
        every name in it being unknown; an empty one is there, and holds no names."""
        return isinstance(section(data, *path[:-1]).get(path[-1]), dict)

    task = section(data, "task")
    objects, grasps = section(data, "objects"), section(data, "pre_grasps")
    poses = section(data, "robot", "poses")
    name = task.get("object")
    if isinstance(name, str) and given("objects") and name not in objects:
        problem(("task", "object"), f"unknown object {name!r}; known: {', '.join(objects) or 'none'}")
    fillings = section(data, "fillings")
    for object_name, obj in objects.items():
        filling = obj.get("filling") if isinstance(obj, dict) else None
        substance = filling.get("substance") if isinstance(filling, dict) else None
        if isinstance(substance, str) and substance not in fillings:
            problem(("objects", object_name, "filling", "substance"),
                    f"unknown filling {substance!r}; fillings: {', '.join(fillings) or 'none defined'}")
    name = task.get("pre_grasp")
    if isinstance(name, str) and name != "auto" and given("pre_grasps") and name not in grasps:
        problem(("task", "pre_grasp"), f"unknown pre-grasp {name!r}; known: {', '.join(['auto', *grasps])}")
    name = task.get("fingertip")
    tips = section(data, "fingertips")
    if isinstance(name, str) and find_fingertip(name) is not None and given("fingertips") \
            and name not in tips:
        problem(("task", "fingertip"), f"no profile for fingertip {name!r} under fingertips")
    for grasp_name, grasp in grasps.items():
        for field in ("approach_pose", "lift_pose"):
            pose = grasp.get(field) if isinstance(grasp, dict) else None
            if isinstance(pose, str) and given("robot", "poses") and pose not in poses:
                problem(("pre_grasps", grasp_name, field),
                        f"unknown arm pose {pose!r}; poses: {', '.join(poses) or 'none'}")
    for at, profile in _raw_shake_profiles(data):
        oscillations = profile.get("oscillations")
        for i, osc in enumerate(oscillations if isinstance(oscillations, list) else []):
            joint = osc.get("joint") if isinstance(osc, dict) else None
            if isinstance(joint, str) and joint not in ARM_JOINTS:
                problem((*at, "oscillations", i, "joint"),
                        f"unknown arm joint {joint!r}; joints: {', '.join(ARM_JOINTS)}")
    bounds.friction_checks(data, problem)
    for required in ("home", "drop_off", "retreat"):
        if given("robot", "poses") and required not in poses:
            problem(("robot", "poses"), f"the arm pose {required!r} is required")
    return out


def _value_checks(doc: Document, marked: MarkedData) -> list[Problem]:
    """Checks between values of a validated document: ranges that must agree."""
    out: list[Problem] = []

    def problem(loc: KeyPath, message: str) -> None:
        out.append(Problem(mark_for(loc, marked), dotted(loc), message))

    task = doc.task
    if task.mass_g < doc.object.empty_mass_g:
        problem(("task", "mass_g"),
                f"{task.mass_g} g is less than the empty {task.object} ({doc.object.empty_mass_g} g)")
    if task.pre_grasp == "auto":
        served = {c for g in doc.pre_grasps.values() for c in g.shape_classes}
        missing = [c.value for c in ShapeClass if c not in served]
        if missing:
            problem(("task", "pre_grasp"),
                    f"'auto' needs a pre-grasp for every shape class; none serves {missing}")

    for kind, profile in doc.fingertips.items():
        tip = fingertip_type(kind)
        for i, channel in enumerate(profile.channels):
            if channel not in tip.channels:
                problem(("fingertips", kind, "channels", i),
                        f"{channel!r} is not a {kind} channel; allowed: {', '.join(sorted(tip.channels))}")
        if tip.filtered and profile.filter is None:
            problem(("fingertips", kind, "filter"), f"the {tip.label} needs its low-pass filter (p)")

    for name, grasp in doc.pre_grasps.items():
        for j, (lo, hi, pre) in enumerate(zip(grasp.s_min, grasp.s_max, grasp.pre_shape, strict=True)):
            if lo > hi:
                problem(("pre_grasps", name, "s_min", j), f"s_min {lo} is above s_max {hi}")
            elif not lo <= pre <= hi:
                problem(("pre_grasps", name, "pre_shape", j),
                        f"{pre} is outside [s_min, s_max] = [{lo}, {hi}]")

    arm = doc.robot.arm
    for pose_name, pose in doc.robot.poses.items():
        for j, (joint, q) in enumerate(zip(ARM_JOINTS, pose, strict=True)):
            lo, hi = arm.limits_rad.of(joint)
            if not lo <= q <= hi:
                problem(("robot", "poses", pose_name, j),
                        f"{q} rad is outside the {joint} limits [{lo}, {hi}] (values are radians)")

    plan = plan_task(doc)
    for loc, message in plan.problems:
        problem(loc, message)
    bounds.document_checks(doc, plan, problem, lambda loc: mark_for(loc, marked))
    return out


def _raw_shake_profiles(data: dict[str, Any]) -> Iterator[tuple[KeyPath, dict[str, Any]]]:
    """Every shake profile written in raw task data, with its key path: task.shake, each of shakes,
    and those written into shake steps (of task.steps and of every protocol)."""
    if isinstance(section(data, "task").get("shake"), dict):
        yield ("task", "shake"), section(data, "task", "shake")
    for name, profile in section(data, "shakes").items():
        if isinstance(profile, dict):
            yield ("shakes", name), profile
    lists: list[tuple[KeyPath, Any]] = [(("task", "steps"), section(data, "task").get("steps"))]
    lists += [(("protocols", name), steps) for name, steps in section(data, "protocols").items()]
    while lists:
        at, steps = lists.pop()
        for i, step in enumerate(steps if isinstance(steps, list) else []):
            if not (isinstance(step, dict) and len(step) == 1):
                continue
            kind, params = next(iter(step.items()))
            if kind == "shake" and isinstance(params, dict) and isinstance(params.get("profile"), dict):
                yield (*at, i, "shake", "profile"), params["profile"]
            elif kind == "hold_object" and isinstance(params, dict):
                lists.append(((*at, i, "hold_object", "steps"), params.get("steps")))
