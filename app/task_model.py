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


class ObjectFilling(Strict):
    """What is added to the object to raise its mass, and how much of it fits inside."""

    substance: Annotated[str, Field(min_length=1, description="a name under `fillings`")]
    capacity_ml: Annotated[float, Field(gt=0, le=20000)]


class ObjectSpec(Strict):
    shape: Shape
    empty_mass_g: Annotated[float, Field(gt=0, le=5000)]
    material: Annotated[str, Field(min_length=1)]
    deformable: bool
    shape_class: ShapeClass
    filling: ObjectFilling | None = None
    """Without it the object has no known full mass (the perturbation test then stops at --max-g)."""


class FillingSubstance(Strict):
    density_g_per_ml: Annotated[float, Field(gt=0, le=25, description="bulk density as poured")]
    source: Annotated[str, Field(min_length=1)]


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


# --- simulated world (backend `sim`): library/materials.yaml and library/sim.yaml ---

Positive = Annotated[float, Field(gt=0)]
Counts = Annotated[float, Field(ge=0, le=4095)]


class Friction(Strict):
    mu: Annotated[float, Field(gt=0, le=3, description="Coulomb friction coefficient")]
    source: Annotated[str, Field(min_length=1, description="a public source, or 'calibrated; ...'")]


class MaterialsSpec(Strict):
    """Friction of each surface (skin, hand, table) against each object material."""

    friction: dict[str, dict[str, Friction]]


class SimPhysics(Strict):
    timestep_s: Annotated[float, Field(gt=0, le=0.01)]
    integrator: Literal["discrete", "euler", "implicit", "implicitfast", "rk4"]
    cone: Literal["elliptic", "pyramidal"]
    noslip_iterations: Annotated[int, Field(ge=0, le=50)]
    solver_iterations: Annotated[int, Field(ge=1, le=500)]
    contact_solref: Annotated[list[float], Field(min_length=2, max_length=2)]
    contact_solimp: Annotated[list[float], Field(min_length=5, max_length=5)]
    deformable_solref: Annotated[list[float], Field(min_length=2, max_length=2)]
    deformable_solimp: Annotated[list[float], Field(min_length=5, max_length=5)]


class SimWorld(Strict):
    table_top_z_m: float
    grasp_region_xy_m: Annotated[list[float], Field(min_length=2, max_length=2)]
    grasp_height_m: Positive
    placement_offset_mm: Annotated[float, Field(ge=0, le=50)]
    placement_yaw_deg: Annotated[float, Field(ge=0, le=45)]
    drop_below_table_m: Annotated[float, Field(ge=0)]
    imu_noise_deg: Annotated[float, Field(ge=0, le=10)]


class SimHand(Strict):
    proximal_range_rad: Positive
    distal_range_rad: Positive
    servo_stiffness_nm_per_rad: Positive
    servo_damping_nms_per_rad: Positive
    torque_limit_nm: Annotated[list[Positive], Field(min_length=2, max_length=2)]
    holding_torque_nm: Annotated[list[Positive], Field(min_length=2, max_length=2)]
    armature_kgm2: Positive
    feedback_slope: float
    feedback_intercept: float
    feedback_noise_raw: Annotated[float, Field(ge=0)]
    link_mass_g: Positive


class SimBiotac(Strict):
    skin: str
    host_latency_s: Annotated[float, Field(ge=0, le=0.5)]
    mass_g: Positive
    skin_stiffness_n_per_mm: Positive
    skin_travel_mm: Positive
    skin_damping_ns_per_m: Positive
    patch_radius_mm: Positive
    electrode_rest_counts: Annotated[list[Counts], Field(min_length=2, max_length=2)]
    electrode_floor_counts: Counts
    electrode_saturation_n: Positive
    electrode_spread_mm: Positive
    electrode_noise_counts: Annotated[float, Field(ge=0)]
    pdc_rest_counts: Counts
    pdc_counts_per_n: Positive
    pdc_knee_n: Positive
    pdc_counts_per_n_above_knee: Annotated[float, Field(ge=0)]
    pdc_noise_counts: Annotated[float, Field(ge=0)]
    pac_rest_counts: Counts
    pac_counts_per_n_s: Annotated[float, Field(ge=0)]
    pac_slip_counts_per_m_s: Annotated[float, Field(ge=0)]
    pac_noise_counts: Annotated[float, Field(ge=0)]
    tdc_rest_counts: Counts
    tac_rest_counts: Counts
    tdc_counts_per_k: Annotated[float, Field(ge=0)]
    tac_counts_per_k_s: Annotated[float, Field(ge=0)]
    thermal_noise_counts: Annotated[float, Field(ge=0)]
    skin_start_temp_c: float
    ambient_temp_c: float
    contact_heat_rate_per_s: Annotated[float, Field(ge=0)]
    core_heat_rate_per_s: Annotated[float, Field(ge=0)]


class SimWts(Strict):
    skin: str
    host_latency_s: Annotated[float, Field(ge=0, le=0.5)]
    mass_g: Positive
    size_mm: Annotated[list[Positive], Field(min_length=3, max_length=3)]
    skin_stiffness_n_per_mm: Positive
    skin_travel_mm: Positive
    skin_damping_ns_per_m: Positive
    patch_radius_mm: Positive
    cell_pitch_mm: Positive
    cell_threshold_kpa: Annotated[float, Field(ge=0)]
    cell_counts_per_kpa: Positive
    cell_spread_mm: Positive
    face_angle_deg: Annotated[float, Field(gt=0, lt=90)]
    cell_noise_counts: Annotated[float, Field(ge=0)]


class SimFingertips(Strict):
    biotac_sp: SimBiotac
    wts_ft: SimWts


class SimSpec(Strict):
    """Physics and sensor-model settings of the simulated world."""

    physics: SimPhysics
    world: SimWorld
    hand: SimHand
    fingertips: SimFingertips


class Document(Strict):
    """A whole task file with its includes merged in."""

    include: list[str] = []
    """Library files merged in first (resolved by the loader; kept here so the schema knows the key)."""
    objects: dict[str, ObjectSpec]
    fillings: dict[str, FillingSubstance] = {}
    pre_grasps: dict[str, PreGrasp]
    fingertips: dict[FingertipKind, FingertipProfile]
    robot: RobotSpec
    task: TaskSpec
    hardware: HardwareSpec | None = None
    """Where the devices are (only the hardware backend reads it)."""
    materials: MaterialsSpec | None = None
    sim: SimSpec | None = None

    @property
    def object(self) -> ObjectSpec:
        return self.objects[self.task.object]

    def full_mass_g(self, object_name: str) -> float | None:
        """The object filled to capacity with its filling (None when it declares none)."""
        obj = self.objects[object_name]
        if obj.filling is None:
            return None
        density = self.fillings[obj.filling.substance].density_g_per_ml
        return obj.empty_mass_g + obj.filling.capacity_ml * density

    def beyond_full(self) -> str | None:
        """Why the task's mass is more than its object can hold of its filling, or None."""
        full_g = self.full_mass_g(self.task.object)
        if full_g is None or self.task.mass_g <= full_g:
            return None
        filling = self.object.filling
        assert filling is not None
        return (f"{self.task.mass_g:g} g is more than the {self.task.object} weighs filled with "
                f"{filling.substance} ({full_g:.0f} g)")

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

