"""What the world and every backend share: the robot, the objects and their materials.

The validated, typed sections of a task file that the drivers need (the arm's
limits and poses, the hand's open pose and ramp, object geometry, friction).
Every model forbids unknown keys (a misspelt key is an error, not a silently
ignored setting), and every number must be finite (no NaN or infinity, in lists
too): a NaN compares false with every bound, so it would slip through them and
fail later, far from its line. A number is never true or false either (pydantic alone
reads ``kp1: true``, or YAML 1.1's ``kp1: yes``, as 1). Each bound's reason is in its field's
``description`` (shown in the JSON Schema and appended to the load error).
Each backend's own section is typed next to it (``drivers.sim.config``,
``drivers.hardware.config``); the tree's in ``trees.task_model``.
"""

from __future__ import annotations

import enum
import functools
import math
import types
from collections.abc import Iterator, Mapping, Sequence
from typing import Annotated, Any, Literal, Union, get_args, get_origin

from pydantic import (
    AfterValidator,
    BaseModel,
    ConfigDict,
    Field,
    TypeAdapter,
    ValidationError,
    ValidationInfo,
    field_validator,
    model_validator,
)
from pydantic_core import InitErrorDetails, PydanticCustomError

from drivers.base import (
    ARM_JOINTS,
    MAESTRO_MAX,
    MAESTRO_MIN,
    SAWYER_LIMITS_RAD,
    SAWYER_MAX_SPEED_RAD_S,
)

MaestroUnits = Annotated[int, Field(ge=MAESTRO_MIN, le=MAESTRO_MAX,
                                    description="an AR10 Maestro target (quarter-µs): the servos' range")]
HandVector = Annotated[list[MaestroUnits], Field(min_length=6, max_length=6)]
ArmVector = Annotated[list[float], Field(min_length=7, max_length=7)]
PositiveMm = Annotated[float, Field(gt=0, le=1000, description="mm; the AR10 spans well under 1 m")]

MAX_TIMEOUT_S = 600.0
"""The longest any single move may be given: a move still going after 10 minutes is a fault."""
Timeout = Annotated[float, Field(gt=0, le=MAX_TIMEOUT_S, description=(
    "seconds before the move is a fault; positive and at most 600 s so a stuck device ends the task"))]


def _wants_numbers(annotation: Any) -> bool:  # noqa: ANN401 - any type annotation
    """Whether a field of this type holds only numbers (int, float, optional, or lists, tuples and
    mappings of them)."""
    if annotation in (int, float):
        return True
    origin, args = get_origin(annotation), get_args(annotation)
    if origin is Annotated:
        return _wants_numbers(args[0])
    if origin in (Union, types.UnionType):
        kinds = [a for a in args if a is not type(None)]
        return bool(kinds) and all(map(_wants_numbers, kinds))
    if origin in (list, tuple, Sequence):
        kinds = [a for a in args if a is not Ellipsis]
        return bool(kinds) and all(map(_wants_numbers, kinds))
    if origin in (dict, Mapping):
        return len(args) == 2 and _wants_numbers(args[1])
    return False


def _booleans(value: Any, loc: tuple[str | int, ...]) -> Iterator[tuple[tuple[str | int, ...], bool]]:  # noqa: ANN401
    """Each true/false in a raw YAML value, with where it is."""
    if isinstance(value, bool):
        yield loc, value
    elif isinstance(value, list | tuple):
        for i, item in enumerate(value):
            yield from _booleans(item, (*loc, i))
    elif isinstance(value, dict):
        for key, item in value.items():
            yield from _booleans(item, (*loc, key))


_NOT_A_NUMBER = "a number is needed here, not {value} (YAML also reads yes, no, on and off as true and false)"


class Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)

    @model_validator(mode="before")
    @classmethod
    def _no_booleans_for_numbers(cls, data: Any) -> Any:  # noqa: ANN401 - the raw YAML mapping
        # pydantic's lax mode takes true as 1: a `kp1: true` (or `kp1: yes`) would run with a gain of 1.
        if not isinstance(data, dict):
            return data
        numeric = _numeric_fields(cls)
        errors = [InitErrorDetails(type=PydanticCustomError("number_not_boolean", _NOT_A_NUMBER,
                                                            {"value": str(flag).lower()}), loc=loc, input=flag)
                  for key, value in data.items() if key in numeric for loc, flag in _booleans(value, (key,))]
        if errors:
            raise ValidationError.from_exception_data(cls.__name__, errors)
        return data


@functools.cache
def _numeric_fields(model: type[BaseModel]) -> frozenset[str]:
    """The fields of ``model`` that hold only numbers."""
    return frozenset(name for name, field in model.model_fields.items() if _wants_numbers(field.annotation))

class ShapeClass(enum.StrEnum):
    SPHERE = "sphere"
    CYLINDER = "cylinder"
    CUBOID = "cuboid"
    PRISM = "prism"


class Cylinder(Strict):
    kind: Literal["cylinder"]
    diameter_mm: PositiveMm
    height_mm: PositiveMm


class Frustum(Strict):
    kind: Literal["frustum"]
    top_diameter_mm: PositiveMm
    bottom_diameter_mm: PositiveMm
    height_mm: PositiveMm


class EllipticCylinder(Strict):
    kind: Literal["elliptic_cylinder"]
    width_mm: PositiveMm
    depth_mm: PositiveMm
    height_mm: PositiveMm


class Box(Strict):
    kind: Literal["box"]
    size_mm: Annotated[list[PositiveMm], Field(min_length=3, max_length=3)]



def tapered_box_closes(size_mm: Sequence[float], taper_deg: float) -> bool:
    """Whether sides leaning in by ``taper_deg`` meet before the top of a box of ``size_mm`` (x, y, z)."""
    x, y, z = size_mm
    return 2 * z * math.tan(math.radians(taper_deg)) >= min(x, y)


class TaperedBox(Strict):
    """A box whose side faces each lean inwards by ``taper_deg`` (non-parallel sides)."""

    kind: Literal["tapered_box"]
    size_mm: Annotated[list[PositiveMm], Field(min_length=3, max_length=3)]
    taper_deg: Annotated[float, Field(ge=0, le=20, description=(
        "degrees each side leans in; at most 20 (a steeper side is a pyramid, not a box), and the "
        "sides must not meet below the top"))]

    @field_validator("taper_deg")
    @classmethod
    def _open_at_the_top(cls, taper_deg: float, info: ValidationInfo) -> float:
        size = info.data.get("size_mm")
        if size is not None and tapered_box_closes(size, taper_deg):
            raise ValueError(f"{taper_deg}° over {size[2]} mm closes the {min(size[:2])} mm box before its top")
        return taper_deg


class Sphere(Strict):
    kind: Literal["sphere"]
    diameter_mm: PositiveMm


class Prism(Strict):
    """An upright prism on an equilateral triangle of side ``side_mm``."""

    kind: Literal["prism"]
    side_mm: PositiveMm
    height_mm: PositiveMm


Shape = Annotated[
    Cylinder | Frustum | EllipticCylinder | Box | TaperedBox | Sphere | Prism,
    Field(discriminator="kind"),
]
_SHAPE = TypeAdapter(Shape)


def shape_from(data: object) -> Shape:
    """A shape entry (its ``kind`` and dimensions, as in objects.yaml), validated as in a task file."""
    return _SHAPE.validate_python(data)


class ObjectFilling(Strict):
    """What is added to the object to raise its mass, and how much of it fits inside."""

    substance: Annotated[str, Field(min_length=1, description="a name under `fillings`")]
    capacity_ml: Annotated[float, Field(gt=0, le=20000, description=(
        "inner volume (ml); positive, at most 20 l (more than the hand could ever lift), and no more "
        "than the object's outer volume"))]


class ObjectSpec(Strict):
    shape: Shape
    empty_mass_g: Annotated[float, Field(gt=0, le=5000, description=(
        "g; positive, at most 5 kg (beyond the Sawyer's 4 kg payload)"))]
    material: Annotated[str, Field(min_length=1, description=(
        "a material of materials.friction: every surface that touches the object needs its friction"))]
    deformable: bool
    shape_class: ShapeClass
    filling: ObjectFilling | None = None
    """Without it the object has no known full mass (the perturbation test then stops at --max-g)."""


class FillingSubstance(Strict):
    density_g_per_ml: Annotated[float, Field(gt=0, le=25, description=(
        "bulk density as poured (g/ml); positive, at most 25 (denser than any element)"))]
    source: Annotated[str, Field(min_length=1)]



def _ordered(pair: tuple[float, float]) -> tuple[float, float]:
    if not pair[0] < pair[1]:
        raise ValueError(f"the lower limit {pair[0]} must be below the upper limit {pair[1]}")
    return pair


_URDF = "Rethink's Sawyer URDF, sawyer_description/urdf/sawyer_base.urdf.xacro"


def _joint_range(i: int) -> object:
    """[lower, upper] of joint ``i``: ordered, and inside the Sawyer's own limits."""
    lo, hi = SAWYER_LIMITS_RAD[i]
    return Annotated[
        tuple[Annotated[float, Field(ge=lo, le=hi)], Annotated[float, Field(ge=lo, le=hi)]],
        AfterValidator(_ordered),
        Field(description=f"[lower, upper] rad, lower < upper, inside {ARM_JOINTS[i]}'s published "
                          f"[{lo}, {hi}] ({_URDF}): the robot cannot go further"),
    ]


class ArmLimits(Strict):
    """Joint limits (rad) of every Sawyer joint: poses are checked against them."""

    right_j0: _joint_range(0)  # type: ignore[valid-type]
    right_j1: _joint_range(1)  # type: ignore[valid-type]
    right_j2: _joint_range(2)  # type: ignore[valid-type]
    right_j3: _joint_range(3)  # type: ignore[valid-type]
    right_j4: _joint_range(4)  # type: ignore[valid-type]
    right_j5: _joint_range(5)  # type: ignore[valid-type]
    right_j6: _joint_range(6)  # type: ignore[valid-type]

    def of(self, joint: str) -> tuple[float, float]:
        return getattr(self, joint)


# One bound per joint, so a speed above its joint's published limit is named at its index.
MaxSpeeds = tuple[tuple(  # type: ignore[misc]
    Annotated[float, Field(gt=0, le=v, description=(
        f"{joint}: positive, at most the Sawyer's published {v} rad/s ({_URDF})"))]
    for joint, v in zip(ARM_JOINTS, SAWYER_MAX_SPEED_RAD_S, strict=True)
)]


class ArmSpec(Strict):
    joints: Annotated[list[str], Field(min_length=7, max_length=7)]
    limits_rad: ArmLimits
    max_speed_rad_s: MaxSpeeds
    speed_fraction: Annotated[float, Field(gt=0, le=1, description=(
        "fraction of each joint's max speed for moves between poses, in (0, 1]"))]
    move_timeout_s: Timeout

    @field_validator("joints")
    @classmethod
    def _sawyer_names(cls, joints: list[str]) -> list[str]:
        if tuple(joints) != ARM_JOINTS:
            raise ValueError(f"must be the Sawyer joints {list(ARM_JOINTS)}, in order")
        return joints


class HandSpec(Strict):
    open: Annotated[HandVector, Field(description=(
        "the release pose; inside [s_min, s_max] of every pre-grasp the task may use"))]
    speed: Annotated[int, Field(ge=0, le=16383, description="Maestro speed (0.25 µs / 10 ms), 0 = unlimited")]
    acceleration: Annotated[int, Field(ge=0, le=255, description="Maestro acceleration, 0 = unlimited")]
    move_timeout_s: Timeout


class ControlSpec(Strict):
    tick_hz: Annotated[float, Field(ge=1, le=1000, description=(
        "control ticks per second, 1..1000: at least one a second to react at all, at most one a "
        "millisecond (faster than any of the devices reports)"))]


class RobotSpec(Strict):
    arm: ArmSpec
    poses: dict[str, ArmVector]
    hand: HandSpec
    control: ControlSpec


class Friction(Strict):
    mu: Annotated[float, Field(gt=0, le=3, description="Coulomb friction coefficient, (0, 3]")]
    source: Annotated[str, Field(min_length=1, description="a public source, or 'calibrated; ...'")]


class MaterialsSpec(Strict):
    """Friction of each surface (skin, hand, table) against each object material."""

    friction: dict[str, dict[str, Friction]]
