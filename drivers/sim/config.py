"""The ``sim:`` section (tasks/library/sim.yaml): physics and sensor-model settings of the simulated world.

Validated once at load like every section (``drivers.model`` says how); the
simulation's modules read these typed objects, never the raw file.
"""

from __future__ import annotations

import math
from typing import Annotated, Literal

from pydantic import Field

from drivers.base import AR10_SLOPE_RANGE, SAWYER_REACH_M, WTS_COLS, WTS_ROWS
from drivers.model import Strict
from drivers.sim.surfaces import FLOOR_BELOW_TABLE_M

Force = Annotated[float, Field(gt=0, le=100, description="N; positive, at most 100 (beyond the AR10's grip)")]
SpreadMm = Annotated[float, Field(gt=0, le=50, description="mm; positive, at most 50 (larger than the fingertip)")]
CountsPer = Annotated[float, Field(ge=0, le=4095, description=(
    "counts per unit of the stimulus, 0..4095: more would saturate the 12-bit reading at one unit"))]
Counts = Annotated[float, Field(ge=0, le=4095, description="12-bit sensor counts, 0..4095")]
NoiseCounts = Annotated[float, Field(ge=0, le=4095, description="std of sensor noise, 12-bit counts: 0..4095")]
Grams = Annotated[float, Field(gt=0, le=500, description="g; positive, at most 500 (a finger part, not a weight)")]
SkinStiffness = Annotated[float, Field(gt=0, le=1000, description=(
    "N/mm; positive (a zero or negative spring has no rest position), at most 1000 (no longer a skin)"))]
SkinDamping = Annotated[float, Field(gt=0, le=1000, description=(
    "N·s/m; positive (without damping the skin rings forever), at most 1000"))]
Latency = Annotated[float, Field(ge=0, le=0.5, description="s from the sensor to the grasp node, 0..0.5")]
Celsius = Annotated[float, Field(ge=0, le=50, description=(
    "°C, 0..50: room and skin temperatures the thermal model is meant for"))]
HeatRate = Annotated[float, Field(ge=0, le=100, description=(
    "1/time constant (1/s), 0..100: faster than a 10 ms tick means no dynamics"))]
SolRef = tuple[
    Annotated[float, Field(gt=0, le=1, description=(
        "time constant (s); positive, at most 1 s, and at least 2 physics timesteps (MuJoCo would "
        "silently replace a shorter one)"))],
    Annotated[float, Field(gt=0, le=10, description="damping ratio; positive (1 = critical), at most 10")],
]
_IMPEDANCE = Annotated[float, Field(gt=0, lt=1, description="impedance, in (0, 1) as MuJoCo requires")]
SolImp = tuple[
    _IMPEDANCE,
    _IMPEDANCE,
    Annotated[float, Field(gt=0, le=0.1, description="width (m) over which the impedance changes; (0, 0.1]")],
    Annotated[float, Field(gt=0, lt=1, description="midpoint of the impedance curve, in (0, 1)")],
    Annotated[float, Field(ge=1, le=10, description="power of the impedance curve, 1..10 (MuJoCo needs >= 1)")],
]
_REACH = (f"within the Sawyer's {SAWYER_REACH_M} m reach of its base (Rethink Robotics' Sawyer datasheet: "
          "1260 mm)")



class SimPhysics(Strict):
    timestep_s: Annotated[float, Field(gt=0, le=0.01, description=(
        "s; positive, at most 10 ms (the stiff servos and skins go unstable beyond)"))]
    integrator: Literal["discrete", "euler", "implicit", "implicitfast", "rk4"]
    cone: Literal["elliptic", "pyramidal"]
    noslip_iterations: Annotated[int, Field(ge=0, le=50, description="0..50 (0 = no noslip pass)")]
    solver_iterations: Annotated[int, Field(ge=1, le=500, description="at least 1, at most 500")]
    contact_solref: SolRef
    contact_solimp: SolImp
    deformable_solref: SolRef
    deformable_solimp: SolImp


class SimWorld(Strict):
    table_top_z_m: Annotated[float, Field(ge=-SAWYER_REACH_M, le=SAWYER_REACH_M, description=(
        f"table surface height in the arm base frame (m), {_REACH}"))]
    grasp_region_xy_m: Annotated[list[Annotated[float, Field(ge=-SAWYER_REACH_M, le=SAWYER_REACH_M)]], Field(
        min_length=2, max_length=2, description=f"where objects stand (m); the grasp point must be {_REACH}")]
    grasp_height_m: Annotated[float, Field(gt=0, le=0.5, description=(
        "height of the grasp centre above the table (m); above the table, at most 0.5 m"))]
    placement_offset_mm: Annotated[float, Field(ge=0, le=50, description="radius of the seeded offset, 0..50 mm")]
    placement_yaw_deg: Annotated[float, Field(ge=0, le=45, description="seeded rotation, 0..45°")]
    drop_below_table_m: Annotated[float, Field(ge=0, lt=FLOOR_BELOW_TABLE_M, description=(
        f"m below the table top that counts as dropped; below {FLOOR_BELOW_TABLE_M} m (the simulated "
        "floor), or a fallen object would never be seen as dropped"))]
    imu_noise_deg: Annotated[float, Field(ge=0, le=10, description="std of the IMU's angle noise, 0..10°")]


_SLOPE_LO, _SLOPE_HI = AR10_SLOPE_RANGE


class SimHand(Strict):
    proximal_range_rad: Annotated[float, Field(gt=0, le=math.pi, description=(
        "joint travel (rad) over the Maestro range; positive, at most π"))]
    distal_range_rad: Annotated[float, Field(gt=0, le=math.pi, description=(
        "joint travel (rad) over the Maestro range; positive, at most π"))]
    servo_stiffness_nm_per_rad: Annotated[float, Field(gt=0, le=10000, description=(
        "N·m/rad; positive (a zero or negative spring has no rest position), at most 10000"))]
    servo_damping_nms_per_rad: Annotated[float, Field(gt=0, le=1000, description=(
        "N·m·s/rad; positive (without damping the finger rings forever), at most 1000"))]
    servo_stall_force_n: Annotated[float, Field(gt=0, le=500, description=(
        "the linear servo's stall force (N); positive, at most 500 (micro linear servos give 18-80 N)"))]
    servo_lever_mm: Annotated[list[Annotated[float, Field(gt=0, le=50)]], Field(
        min_length=2, max_length=2, description=(
            "[proximal, distal] lever (mm) through which the servo's rod turns the joint, (0, 50]"))]
    servo_backdrive_fraction: Annotated[float, Field(gt=0, le=5, description=(
        "the force that back-drives the servo's lead screw, as a fraction of its stall force; (0, 5] "
        "(micro linear servos' data sheets: 0.46-0.62)"))]
    armature_kgm2: Annotated[float, Field(gt=0, le=1, description=(
        "reflected lead-screw inertia (kg·m²); positive, at most 1 (100 times the AR10's ~0.01)"))]
    feedback_slope: Annotated[float, Field(ge=_SLOPE_LO, le=_SLOPE_HI, description=(
        f"target = intercept + slope · raw; a real AR10's fit, {_SLOPE_LO}..{_SLOPE_HI} as "
        "`graspapp calibrate` accepts (0 would divide by zero reading the hand)"))]
    feedback_intercept: Annotated[float, Field(description=(
        "target at raw 0; the Maestro range must read inside the 10-bit potentiometer's 0..1023"))]
    feedback_noise_raw: Annotated[float, Field(ge=0, le=50, description="potentiometer noise std, 0..50 counts")]
    link_mass_g: Grams

    @property
    def torque_limit_nm(self) -> list[float]:
        """[proximal, distal] stall torque (N·m): the servo's stall force on each joint's lever."""
        return [self.servo_stall_force_n * lever / 1000.0 for lever in self.servo_lever_mm]

    @property
    def holding_torque_nm(self) -> list[float]:
        """[proximal, distal] torque the unpowered lead screw holds before it is back-driven (N·m)."""
        return [self.servo_backdrive_fraction * t for t in self.torque_limit_nm]


class SimBiotac(Strict):
    skin: Annotated[str, Field(description="the skin's surface in materials.friction")]
    host_latency_s: Latency
    mass_g: Grams
    skin_stiffness_n_per_mm: SkinStiffness
    skin_travel_mm: Annotated[float, Field(gt=0, le=10, description="mm of skin before the core; (0, 10]")]
    skin_damping_ns_per_m: SkinDamping
    patch_radius_mm: Annotated[float, Field(gt=0, le=20, description="torsional friction radius (mm), (0, 20]")]
    electrode_rest_counts: Annotated[list[Counts], Field(min_length=2, max_length=2, description=(
        "[low, high] electrode reading at rest; low <= high, both above the floor"))]
    electrode_floor_counts: Counts
    electrode_saturation_n: Force
    electrode_spread_mm: SpreadMm
    electrode_noise_counts: NoiseCounts
    pdc_rest_counts: Counts
    pdc_counts_per_n: Annotated[float, Field(gt=0, le=4095, description=(
        "counts per N; positive (pressure must show), at most 4095 (one newton would saturate)"))]
    pdc_knee_n: Force
    pdc_counts_per_n_above_knee: CountsPer
    pdc_noise_counts: NoiseCounts
    pac_rest_counts: Counts
    pac_counts_per_n_s: CountsPer
    pac_slip_counts_per_m_s: Annotated[float, Field(ge=0, le=1e6, description=(
        "vibration counts per m/s of slip, 0..1e6 (1e6 already saturates at 4 mm/s)"))]
    pac_noise_counts: NoiseCounts
    tdc_rest_counts: Counts
    tac_rest_counts: Counts
    tdc_counts_per_k: CountsPer
    tac_counts_per_k_s: CountsPer
    thermal_noise_counts: NoiseCounts
    skin_start_temp_c: Celsius
    ambient_temp_c: Celsius
    contact_heat_rate_per_s: HeatRate
    core_heat_rate_per_s: HeatRate

    def range_problems(self) -> list[tuple[str, str]]:
        """(field, message) for values that must agree with each other."""
        out = []
        low, high = self.electrode_rest_counts
        if low > high:
            out.append(("electrode_rest_counts", f"low {low} is above high {high}"))
        if self.electrode_floor_counts >= low:
            out.append(("electrode_floor_counts", f"{self.electrode_floor_counts} is not below the rest reading "
                        f"{low}: pressing would not lower the electrodes"))
        return out


class SimWts(Strict):
    skin: Annotated[str, Field(description="the skin's surface in materials.friction")]
    host_latency_s: Latency
    mass_g: Grams
    size_mm: Annotated[list[Annotated[float, Field(gt=0, le=100)]], Field(min_length=3, max_length=3, description=(
        "[length, width, thickness] (mm), each (0, 100]; the cell grid must fit on the pad"))]
    skin_stiffness_n_per_mm: SkinStiffness
    skin_travel_mm: Annotated[float, Field(gt=0, le=10, description="mm of cover before the pad; (0, 10]")]
    skin_damping_ns_per_m: SkinDamping
    patch_radius_mm: Annotated[float, Field(gt=0, le=20, description="torsional friction radius (mm), (0, 20]")]
    cell_pitch_mm: Annotated[float, Field(gt=0, description=(
        "mm between cells; positive, and the 8 x 4 cells must fit on the pad (size_mm)"))]
    cell_threshold_kpa: Annotated[float, Field(ge=0, le=1000, description=(
        "kPa below which a cell reads 0; 0..1000 (above, the pad would never read)"))]
    cell_counts_per_kpa: Annotated[float, Field(gt=0, le=4095, description=(
        "counts per kPa; positive (pressure must show), at most 4095 (one kPa would saturate)"))]
    cell_spread_mm: SpreadMm
    face_angle_deg: Annotated[float, Field(gt=0, lt=90, description="degrees off the face normal, in (0, 90)")]
    cell_noise_counts: NoiseCounts

    def range_problems(self) -> list[tuple[str, str]]:
        """(field, message) for values that must agree with each other."""
        length, width, _ = self.size_mm
        pitch = self.cell_pitch_mm
        if WTS_ROWS * pitch > length or WTS_COLS * pitch > width:
            return [("cell_pitch_mm", f"{WTS_ROWS} x {WTS_COLS} cells at {pitch} mm need {WTS_ROWS * pitch:g} x "
                     f"{WTS_COLS * pitch:g} mm, more than the {length:g} x {width:g} mm pad")]
        return []


class SimFingertips(Strict):
    biotac_sp: SimBiotac
    wts_ft: SimWts


class SimSpec(Strict):
    """Physics and sensor-model settings of the simulated world."""

    physics: SimPhysics
    world: SimWorld
    hand: SimHand
    fingertips: SimFingertips
