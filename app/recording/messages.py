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

from typing import Any

import numpy as np

from drivers.base import FINGERS
from drivers.replay.format import FINGERTIP_FRAME_MSG, FINGERTIP_FRAME_TYPE, IMAGE_MSG, IMU_MSG, fingertip_topic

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
TF_MESSAGE = "tf2_msgs/msg/TFMessage"
STRING = "std_msgs/msg/String"
BT_LOG = "nav2_msgs/msg/BehaviorTreeLog"
SCENE_UPDATE = "foxglove_msgs/msg/SceneUpdate"

_VECTOR3 = ("geometry_msgs/Vector3", "float64 x\nfloat64 y\nfloat64 z\n")
_QUATERNION = ("geometry_msgs/Quaternion", "float64 x\nfloat64 y\nfloat64 z\nfloat64 w\n")
_POINT = ("geometry_msgs/Point", "float64 x\nfloat64 y\nfloat64 z\n")
_POSE = ("geometry_msgs/Pose", "geometry_msgs/Point position\ngeometry_msgs/Quaternion orientation\n")
_COLOR = ("foxglove_msgs/Color", "float64 r\nfloat64 g\nfloat64 b\nfloat64 a\n")
_DURATION = ("builtin_interfaces/Duration", "int32 sec\nuint32 nanosec\n")
# foxglove_msgs as released in ROS 2 distributions (Humble..Jazzy): the 3D panel reads these fields.
_SCENE_DEPS = (
    ("foxglove_msgs/SceneEntityDeletion", "builtin_interfaces/Time timestamp\nuint8 MATCHING_ID=0\nuint8 ALL=1\n"
                                          "uint8 type\nstring id\n"),
    ("foxglove_msgs/SceneEntity", """\
builtin_interfaces/Time timestamp
string frame_id
string id
builtin_interfaces/Duration lifetime
bool frame_locked                    # follow frame_id as it moves (our bodies on /tf)
foxglove_msgs/KeyValuePair[] metadata
foxglove_msgs/ArrowPrimitive[] arrows
foxglove_msgs/CubePrimitive[] cubes
foxglove_msgs/SpherePrimitive[] spheres
foxglove_msgs/CylinderPrimitive[] cylinders
foxglove_msgs/LinePrimitive[] lines
foxglove_msgs/TriangleListPrimitive[] triangles
foxglove_msgs/TextPrimitive[] texts
foxglove_msgs/ModelPrimitive[] models
"""),
    ("foxglove_msgs/KeyValuePair", "string key\nstring value\n"),
    ("foxglove_msgs/ArrowPrimitive", "geometry_msgs/Pose pose\nfloat64 shaft_length\nfloat64 shaft_diameter\n"
                                     "float64 head_length\nfloat64 head_diameter\nfoxglove_msgs/Color color\n"),
    ("foxglove_msgs/CubePrimitive", "geometry_msgs/Pose pose\ngeometry_msgs/Vector3 size\nfoxglove_msgs/Color color\n"),
    ("foxglove_msgs/SpherePrimitive", "geometry_msgs/Pose pose\ngeometry_msgs/Vector3 size\n"
                                      "foxglove_msgs/Color color\n"),
    ("foxglove_msgs/CylinderPrimitive", "geometry_msgs/Pose pose\ngeometry_msgs/Vector3 size\nfloat64 bottom_scale\n"
                                        "float64 top_scale\nfoxglove_msgs/Color color\n"),
    ("foxglove_msgs/LinePrimitive", "uint8 LINE_STRIP=0\nuint8 LINE_LOOP=1\nuint8 LINE_LIST=2\nuint8 type\n"
                                    "geometry_msgs/Pose pose\nfloat64 thickness\nbool scale_invariant\n"
                                    "geometry_msgs/Point[] points\nfoxglove_msgs/Color color\n"
                                    "foxglove_msgs/Color[] colors\nuint32[] indices\n"),
    ("foxglove_msgs/TriangleListPrimitive", "geometry_msgs/Pose pose\ngeometry_msgs/Point[] points\n"
                                            "foxglove_msgs/Color color\nfoxglove_msgs/Color[] colors\n"
                                            "uint32[] indices\n"),
    ("foxglove_msgs/TextPrimitive", "geometry_msgs/Pose pose\nbool billboard\nfloat64 font_size\n"
                                    "bool scale_invariant\nfoxglove_msgs/Color color\nstring text\n"),
    ("foxglove_msgs/ModelPrimitive", "geometry_msgs/Pose pose\ngeometry_msgs/Vector3 scale\n"
                                     "foxglove_msgs/Color color\nbool override_color\nstring url\n"
                                     "string media_type\nuint8[] data\n"),
    _POSE, _POINT, _QUATERNION, _VECTOR3, _COLOR, ("builtin_interfaces/Time", TIME_MSG), _DURATION,
)

SCHEMAS: dict[str, str] = {
    JOINT_STATE: _with("""\
std_msgs/Header header
string[] name
float64[] position
float64[] velocity
float64[] effort
""", *_HEADER_DEPS),
    IMU: _with(IMU_MSG, *_HEADER_DEPS, ("geometry_msgs/Quaternion", "float64 x\nfloat64 y\nfloat64 z\nfloat64 w\n"),
        ("geometry_msgs/Vector3", "float64 x\nfloat64 y\nfloat64 z\n")),
    IMAGE: _with(IMAGE_MSG, *_HEADER_DEPS),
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
    TF_MESSAGE: _with("geometry_msgs/TransformStamped[] transforms\n", ("geometry_msgs/TransformStamped", """\
std_msgs/Header header
string child_frame_id
geometry_msgs/Transform transform
"""), *_HEADER_DEPS, ("geometry_msgs/Transform", "geometry_msgs/Vector3 translation\n"
                                                  "geometry_msgs/Quaternion rotation\n"), _VECTOR3, _QUATERNION),
    STRING: "string data\n",
    BT_LOG: _with("""\
builtin_interfaces/Time timestamp
nav2_msgs/BehaviorTreeStatusChange[] event_log
""", ("nav2_msgs/BehaviorTreeStatusChange", """\
builtin_interfaces/Time timestamp
string node_name
uint16 uid               # the node's _uid in the tree's XML (/graspapp/tree_xml)
string previous_status   # IDLE, RUNNING, SUCCESS or FAILURE
string current_status
"""), ("builtin_interfaces/Time", TIME_MSG)),
    SCENE_UPDATE: _with("""\
foxglove_msgs/SceneEntityDeletion[] deletions
foxglove_msgs/SceneEntity[] entities
""", *_SCENE_DEPS),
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
    "/tf": TF_MESSAGE,
    "/tf_static": TF_MESSAGE,
    "/graspapp/scene": SCENE_UPDATE,
    "/graspapp/tree_xml": STRING,
    "/behavior_tree_log": BT_LOG,
}

_NOT_MEASURED = np.array([-1.0] + [0.0] * 8)
"""ROS's "not measured" covariance: the IMU's rates and accelerations are not recorded or served."""
_ZERO3 = {"x": 0.0, "y": 0.0, "z": 0.0}
_ZERO9 = np.zeros(9)


def imu_message(header: dict[str, Any], orientation: dict[str, float]) -> dict[str, Any]:
    """A ``sensor_msgs/Imu`` with only its orientation (x y z w): recorded on ``/imu/data``, served on ``/imu``."""
    return {"header": header, "orientation": orientation, "orientation_covariance": _ZERO9,
            "angular_velocity": _ZERO3, "angular_velocity_covariance": _NOT_MEASURED,
            "linear_acceleration": _ZERO3, "linear_acceleration_covariance": _NOT_MEASURED}


LATCHED = frozenset({"/tf_static", "/graspapp/scene", "/graspapp/tree_xml"})
"""Topics written once at the start that a late subscriber must still get (transient local)."""

def offered_qos_profiles(topic: str) -> str:
    """The ``offered_qos_profiles`` channel metadata ``ros2 bag`` writes: how ``ros2 bag play``
    republishes the topic (reliable; transient local for latched topics, else volatile)."""
    infinite = "{sec: 2147483647, nsec: 4294967295}"
    return (f"- history: 1\n  depth: {1 if topic in LATCHED else 100}\n  reliability: 1\n"
            f"  durability: {1 if topic in LATCHED else 2}\n  deadline: {infinite}\n  lifespan: {infinite}\n"
            f"  liveliness: 1\n  liveliness_lease_duration: {infinite}\n"
            "  avoid_ros_namespace_conventions: false\n")


def definitions() -> dict[str, str]:
    """Each type's own ``.msg`` text (``pkg/Type`` -> text), split out of the concatenated schemas:
    what ``interfaces/<pkg>/msg/<Type>.msg`` holds for graspapp's own types."""
    out: dict[str, str] = {}
    for name, text in SCHEMAS.items():
        top, *nested = text.split(_SEP + "\n")
        parts = name.split("/")
        out.setdefault(f"{parts[0]}/{parts[-1]}", top)
        for section in nested:
            head, body = section.split("\n", 1)
            out.setdefault(head.removeprefix("MSG:").strip(), body)
    return out
