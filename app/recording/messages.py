"""The message types and topics of a graspapp recording.

Standard ROS 2 types where they fit (sensor_msgs JointState, Imu, Image), so
that Foxglove, Lichtblick, PlotJuggler, ``ros2 bag`` and Rerun show them
without plugins; ``graspapp_msgs`` types for what has no standard type. Each
schema is the concatenated ``.msg`` text ROS 2 tools write into MCAP: the
type itself, then ``MSG: pkg/Type`` sections for every nested type.

Units: hand joints in Maestro units (quarter-µs, 4200..7950, larger = more
open) — in ``JointState.position`` although that field means rad/m in ROS;
the file's ``graspapp`` metadata says so. Arm joints rad. Times: every stamp
and log time is ``time_origin_unix_ns`` (metadata) + the rig's clock since
the run started.
"""

from __future__ import annotations

from drivers.base import FINGERS
from drivers.replay.format import FINGERTIP_FRAME_MSG, FINGERTIP_FRAME_TYPE, fingertip_topic

_SEP = "=" * 80

TIME_MSG = """\
int32 sec
uint32 nanosec
"""

HEADER_MSG = """\
builtin_interfaces/Time stamp
string frame_id
"""


def _with(top: str, *nested: tuple[str, str]) -> str:
    """Concatenate a top-level definition with its nested ones, ROS 2 style."""
    parts = [top.rstrip("\n")]
    for name, text in nested:
        parts.append(f"{_SEP}\nMSG: {name}\n{text.rstrip(chr(10))}")
    return "\n".join(parts) + "\n"


_HEADER_DEPS = (("std_msgs/Header", HEADER_MSG), ("builtin_interfaces/Time", TIME_MSG))

JOINT_STATE = "sensor_msgs/msg/JointState"
IMU = "sensor_msgs/msg/Imu"
IMAGE = "sensor_msgs/msg/Image"
CONTACT = "graspapp_msgs/msg/ContactVector"
GRASP_COMMAND = "graspapp_msgs/msg/GraspCommand"
TREE_STATUS = "graspapp_msgs/msg/TreeStatus"
PHASE_CHANGE = "graspapp_msgs/msg/PhaseChange"
GROUND_TRUTH = "graspapp_msgs/msg/GroundTruth"
FINGERTIP_FRAME = FINGERTIP_FRAME_TYPE

SCHEMAS: dict[str, str] = {
    JOINT_STATE: _with("""\
std_msgs/Header header
string[] name
float64[] position
float64[] velocity
float64[] effort
""", *_HEADER_DEPS),
    IMU: _with("""\
std_msgs/Header header
geometry_msgs/Quaternion orientation
float64[9] orientation_covariance
geometry_msgs/Vector3 angular_velocity
float64[9] angular_velocity_covariance
geometry_msgs/Vector3 linear_acceleration
float64[9] linear_acceleration_covariance
""", *_HEADER_DEPS, ("geometry_msgs/Quaternion", "float64 x\nfloat64 y\nfloat64 z\nfloat64 w\n"),
        ("geometry_msgs/Vector3", "float64 x\nfloat64 y\nfloat64 z\n")),
    IMAGE: _with("""\
std_msgs/Header header
uint32 height
uint32 width
string encoding
uint8 is_bigendian
uint32 step
uint8[] data
""", *_HEADER_DEPS),
    FINGERTIP_FRAME: _with(FINGERTIP_FRAME_MSG, *_HEADER_DEPS),
    CONTACT: _with("""\
# Contact detection after one tick: the contact vector C and the activations it came from.
std_msgs/Header header
uint32 tick
bool thumb               # C[0]
bool index               # C[1]
bool ring                # C[2]
float32 zeta             # activation threshold, fraction of full scale
uint16 psi               # activated sensors needed for contact
graspapp_msgs/Activation[3] fingers   # thumb, index, ring
""", ("graspapp_msgs/Activation", """\
# One finger's contact detection.
string finger
string sensor_type       # biotac_sp or wts_ft
bool updated             # new frames arrived this tick (otherwise the values are the previous ones)
float32[] activation     # each counted sensor, fraction of full_scale_counts, detector order (metadata 'sensors')
uint16 active            # sensors with activation >= zeta
"""), *_HEADER_DEPS),
    GRASP_COMMAND: _with("""\
# What the adaptive grasp controller chose on one tick (Maestro units, quarter-us).
std_msgs/Header header
uint32 tick
string phase
string[] joint_names     # thumb_proximal, thumb_distal, index_proximal, index_distal, ring_proximal, ring_distal
float64[6] targets       # the six joint targets sent
float64[6] hold          # latched actual position while the finger is in contact, NaN otherwise
bool[3] min_detector     # per finger (thumb, index, ring): reached s_min without contact
bool complete            # every finger holds or is at its limit
""", *_HEADER_DEPS),
    TREE_STATUS: _with("""\
# The behaviour tree's status: at every phase change, at a low rate, and at the end.
std_msgs/Header header
uint32 tick
string phase
string fault             # why the task was stopped, empty while all is well
graspapp_msgs/NodeStatus[] nodes
""", *_HEADER_DEPS, ("graspapp_msgs/NodeStatus", """\
string name
string type              # Sequence, Selector, Parallel, or the leaf's class
int32 parent             # index into nodes of the parent, -1 for the root
string status            # INVALID, RUNNING, SUCCESS or FAILURE
string feedback
""")),
    PHASE_CHANGE: _with("""\
# A phase of the task began (idle, detect, pick_up, grasp, lift, shake, drop_off, release, home, safe_stop).
std_msgs/Header header
uint32 tick
string phase
string previous          # empty for the first phase
float64 task_time_s      # since the run started (s)
""", *_HEADER_DEPS),
    GROUND_TRUTH: _with("""\
# What only a simulation knows, read while the object should be in the hand.
std_msgs/Header header
uint32 tick
float64 slip_mm          # object displacement in the hand frame since the grasp closed (mm)
bool dropped
""", *_HEADER_DEPS),
}

# Topic -> message type. Fingertip topics are per finger.
TOPICS: dict[str, str] = {
    "/hand/joint_states": JOINT_STATE,
    "/hand/targets": JOINT_STATE,
    "/arm/joint_states": JOINT_STATE,
    "/imu/data": IMU,
    "/camera/color/image_raw": IMAGE,
    "/camera/depth/image_raw": IMAGE,
    "/graspapp/contact": CONTACT,
    "/graspapp/grasp_command": GRASP_COMMAND,
    "/graspapp/tree": TREE_STATUS,
    "/graspapp/phase": PHASE_CHANGE,
    "/graspapp/ground_truth": GROUND_TRUTH,
    **{fingertip_topic(f): FINGERTIP_FRAME for f in FINGERS},
}
