"""ROS 2 Humble message definitions, as rosbag2 stores them in an MCAP schema (encoding ``ros2msg``).

A stored definition is the type's own ``.msg`` text, then for each type it depends on (depth first, each
once) a line of 80 ``=``, a line ``MSG: pkg/Type`` and that type's text: the form
``mcap_ros2.writer.Writer.register_msgdef`` takes. The field names, types and order are those of the
Humble ``.msg`` files (ros2/common_interfaces, ros2/geometry2, ros2/rcl_interfaces); comments are dropped.
"""

from __future__ import annotations

from typing import Dict, List

# Each type's own fields, keyed by its full name. Field types are written as in the .msg file: a
# type of the same package by its bare name, another package's as `pkg/Type`.
FIELDS: Dict[str, str] = {
    "builtin_interfaces/msg/Time": """\
int32 sec
uint32 nanosec
""",
    "std_msgs/msg/Header": """\
builtin_interfaces/Time stamp
string frame_id
""",
    "std_msgs/msg/String": """\
string data
""",
    "sensor_msgs/msg/Image": """\
std_msgs/Header header
uint32 height
uint32 width
string encoding
uint8 is_bigendian
uint32 step
uint8[] data
""",
    "sensor_msgs/msg/CompressedImage": """\
std_msgs/Header header
string format
uint8[] data
""",
    "sensor_msgs/msg/RegionOfInterest": """\
uint32 x_offset
uint32 y_offset
uint32 height
uint32 width
bool do_rectify
""",
    "sensor_msgs/msg/CameraInfo": """\
std_msgs/Header header
uint32 height
uint32 width
string distortion_model
float64[] d
float64[9] k
float64[9] r
float64[12] p
uint32 binning_x
uint32 binning_y
RegionOfInterest roi
""",
    "geometry_msgs/msg/Vector3": """\
float64 x
float64 y
float64 z
""",
    "geometry_msgs/msg/Point": """\
float64 x
float64 y
float64 z
""",
    "geometry_msgs/msg/Quaternion": """\
float64 x 0
float64 y 0
float64 z 0
float64 w 1
""",
    "geometry_msgs/msg/Transform": """\
Vector3 translation
Quaternion rotation
""",
    "geometry_msgs/msg/TransformStamped": """\
std_msgs/Header header
string child_frame_id
Transform transform
""",
    "geometry_msgs/msg/Pose": """\
Point position
Quaternion orientation
""",
    "geometry_msgs/msg/PoseStamped": """\
std_msgs/Header header
Pose pose
""",
    "geometry_msgs/msg/PoseWithCovariance": """\
Pose pose
float64[36] covariance
""",
    "geometry_msgs/msg/Twist": """\
Vector3 linear
Vector3 angular
""",
    "geometry_msgs/msg/TwistWithCovariance": """\
Twist twist
float64[36] covariance
""",
    "tf2_msgs/msg/TFMessage": """\
geometry_msgs/TransformStamped[] transforms
""",
    "nav_msgs/msg/Odometry": """\
std_msgs/Header header
string child_frame_id
geometry_msgs/PoseWithCovariance pose
geometry_msgs/TwistWithCovariance twist
""",
}

PRIMITIVES = frozenset(
    "bool byte char float32 float64 int8 uint8 int16 uint16 int32 uint32 int64 uint64 string wstring".split()
)

SEPARATOR = "=" * 80


def _dependencies(datatype: str, fields: Dict[str, str]) -> List[str]:
    """The full names of the non-primitive field types of `datatype`, in field order."""
    package = datatype.split("/")[0]
    deps = []
    for line in fields[datatype].splitlines():
        field_type = line.split()[0].split("[")[0].split("<=")[0]
        if field_type in PRIMITIVES:
            continue
        pkg, _, name = field_type.rpartition("/")
        deps.append(f"{pkg or package}/msg/{name}")
    return deps


def msgdef(datatype: str, fields: Dict[str, str] = FIELDS) -> str:
    """The concatenated definition rosbag2 stores for `datatype` (e.g. ``sensor_msgs/msg/Image``), from
    the own fields of it and its dependencies in `fields`."""
    order: List[str] = []

    def visit(t: str) -> None:
        for dep in _dependencies(t, fields):
            if dep not in order:
                order.append(dep)
                visit(dep)

    visit(datatype)
    text = fields[datatype]
    for dep in order:
        pkg, _, name = dep.split("/")
        text += f"{SEPARATOR}\nMSG: {pkg}/{name}\n" + fields[dep]
    return text


IMAGE = "sensor_msgs/msg/Image"
COMPRESSED_IMAGE = "sensor_msgs/msg/CompressedImage"
CAMERA_INFO = "sensor_msgs/msg/CameraInfo"
TF_MESSAGE = "tf2_msgs/msg/TFMessage"
ODOMETRY = "nav_msgs/msg/Odometry"
POSE_STAMPED = "geometry_msgs/msg/PoseStamped"
STRING = "std_msgs/msg/String"

# The top-level types the bags carry, each with its concatenated definition.
MSGDEFS: Dict[str, str] = {t: msgdef(t) for t in (IMAGE, COMPRESSED_IMAGE, CAMERA_INFO, TF_MESSAGE, ODOMETRY, POSE_STAMPED, STRING)}
