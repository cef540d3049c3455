"""The validated shape of a task file (after its library includes are merged).

Every model forbids unknown keys: a misspelt key is an error, not a silently
ignored setting. Cross-references (object, pre-grasp and pose names) are
checked in ``app.task_loader`` so their errors can point at the line.
"""

from __future__ import annotations

import enum
from typing import Annotated, Literal

from pydantic import BaseModel, ConfigDict, Field, field_validator

from app.hardware_model import HardwareSpec
from drivers.base import ARM_JOINTS, MAESTRO_MAX, MAESTRO_MIN, FingertipKind

MaestroUnits = Annotated[int, Field(ge=MAESTRO_MIN, le=MAESTRO_MAX)]
HandVector = Annotated[list[MaestroUnits], Field(min_length=6, max_length=6)]
ArmVector = Annotated[list[float], Field(min_length=7, max_length=7)]
PositiveMm = Annotated[float, Field(gt=0, le=1000)]


class Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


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


class TaperedBox(Strict):
    """A box whose side faces each lean inwards by ``taper_deg`` (non-parallel sides)."""

    kind: Literal["tapered_box"]
    size_mm: Annotated[list[PositiveMm], Field(min_length=3, max_length=3)]
    taper_deg: Annotated[float, Field(ge=0, le=20)]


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


class ObjectSpec(Strict):
    shape: Shape
    empty_mass_g: Annotated[float, Field(gt=0, le=5000)]
    material: Annotated[str, Field(min_length=1)]
    deformable: bool
    shape_class: ShapeClass


class PreGrasp(Strict):
    shape_classes: list[ShapeClass]
    pre_shape: HandVector
    s_min: HandVector
    s_max: HandVector
    approach_pose: str
    lift_pose: str


class FilterReference(enum.StrEnum):
    ADAPT_OUT_OF_CONTACT = "adapt_out_of_contact"
    LITERAL = "literal"


class BiotacFilter(Strict):
    p: Annotated[float, Field(ge=0, le=1)]
    reference: FilterReference = FilterReference.ADAPT_OUT_OF_CONTACT


class FingertipChannel(enum.StrEnum):
    ELECTRODES = "electrodes"
    PDC = "pdc"
    PAC = "pac"
    TAC = "tac"
    TDC = "tdc"
    CELLS = "cells"


class FingertipProfile(Strict):
    zeta: Annotated[float, Field(gt=0, le=1, description="activation threshold, fraction of full scale")]
    psi: Annotated[int, Field(ge=1, le=32, description="activated sensors needed for contact")]
    channels: Annotated[list[FingertipChannel], Field(min_length=1)]
    full_scale_counts: Annotated[float, Field(gt=0, le=4095)]
    filter: BiotacFilter | None
    stale_after_s: Annotated[float, Field(gt=0, le=5)]


class ArmSpec(Strict):
    joints: Annotated[list[str], Field(min_length=7, max_length=7)]
    limits_rad: dict[str, Annotated[list[float], Field(min_length=2, max_length=2)]]
    max_speed_rad_s: Annotated[list[Annotated[float, Field(gt=0)]], Field(min_length=7, max_length=7)]
    speed_fraction: Annotated[float, Field(gt=0, le=1)]
    move_timeout_s: Annotated[float, Field(gt=0)]

    @field_validator("joints")
    @classmethod
    def _sawyer_names(cls, joints: list[str]) -> list[str]:
        if tuple(joints) != ARM_JOINTS:
            raise ValueError(f"must be the Sawyer joints {list(ARM_JOINTS)}, in order")
        return joints


class HandSpec(Strict):
    open: HandVector
    speed: Annotated[int, Field(ge=0, le=16383)]
    acceleration: Annotated[int, Field(ge=0, le=255)]
    move_timeout_s: Annotated[float, Field(gt=0)]


class ControlSpec(Strict):
    tick_hz: Annotated[float, Field(ge=1, le=1000)]


class RobotSpec(Strict):
    arm: ArmSpec
    poses: dict[str, ArmVector]
    hand: HandSpec
    control: ControlSpec


Gain = Annotated[float, Field(gt=0, le=2000, description="Maestro units per control tick")]


class Gains(Strict):
    """Closing gains: Kp1 while closing onto the object, Kp2 for the rest."""

    kp1: Gain | Annotated[list[Gain], Field(min_length=6, max_length=6)]
    kp2: Gain | Annotated[list[Gain], Field(min_length=6, max_length=6)]


class ShakeAxis(enum.StrEnum):
    HORIZONTAL = "horizontal"
    VERTICAL = "vertical"


class Oscillation(Strict):
    axis: ShakeAxis
    joint: str
    count: Annotated[int, Field(ge=1, le=20)]


class ShakeProfile(Strict):
    speed_start_rad_s: Annotated[float, Field(gt=0, le=2)]
    speed_peak_rad_s: Annotated[float, Field(gt=0, le=2)]
    amplitude_deg: Annotated[float, Field(gt=0, le=45)]
    oscillations: Annotated[list[Oscillation], Field(min_length=1)]


class Success(Strict):
    max_slip_mm: Annotated[float, Field(gt=0, le=500)]


class Backend(enum.StrEnum):
    SIM = "sim"
    HARDWARE = "hardware"


class TaskSpec(Strict):
    name: Annotated[str, Field(pattern=r"^[A-Za-z0-9_.-]+$")]
    object: str
    mass_g: Annotated[float, Field(gt=0, le=10000, description="total mass of object and filling")]
    fingertip: FingertipKind
    pre_grasp: str = Field(description="a pre-grasp name, or 'auto' to let the camera choose")
    gains: Gains
    shake: ShakeProfile
    success: Success
    backend: Backend = Backend.SIM
    seed: Annotated[int, Field(ge=0, le=2**31 - 1)] = 0


class Document(Strict):
    """A whole task file with its includes merged in."""

    include: list[str] = []
    objects: dict[str, ObjectSpec]
    pre_grasps: dict[str, PreGrasp]
    fingertips: dict[FingertipKind, FingertipProfile]
    robot: RobotSpec
    task: TaskSpec
    hardware: HardwareSpec | None = None
    """Where the devices are (only the hardware backend reads it)."""

    @property
    def object(self) -> ObjectSpec:
        return self.objects[self.task.object]

    @property
    def fingertip(self) -> FingertipProfile:
        return self.fingertips[self.task.fingertip]

    def pre_grasp_for(self, shape_class: ShapeClass | None = None) -> str:
        """The pre-grasp name: the task's, or the first serving ``shape_class`` when 'auto'."""
        if self.task.pre_grasp != "auto":
            return self.task.pre_grasp
        if shape_class is None:
            raise ValueError("pre_grasp is 'auto' and no shape class was detected")
        for name, grasp in self.pre_grasps.items():
            if shape_class in grasp.shape_classes:
                return name
        raise ValueError(f"no pre-grasp serves shape class {shape_class.value!r}")

