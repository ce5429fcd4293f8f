"""Writes the ROS 2 bags (rosbag2 MCAP) the zing3d-ros tests read, from the sample data beside the checkout.

    python make_bags.py --data ../shared/data --out DIR

Each bag is what a ROS 2 Humble robot with an RGB-D camera would record (profile ``ros2``, CDR messages,
``ros2msg`` schemas): colour and depth aligned to colour, their camera infos, and the camera's pose through
the TF tree ``map -> odom -> base_link -> camera_link -> camera_color_optical_frame`` (or odometry), built
so that ``map_from_optical`` at each depth stamp is the dataset's ``world_from_camera`` for that frame.
The sample data stays outside the repository: bags are written at test time, in a few seconds, and the
same inputs give the same bytes.

Raw colour holds the pixels zing3d's own reader decodes from the JPEG when the ``zing3d`` package is
importable (so a bag's frames equal the folder's exactly), else Pillow's decode; the poses likewise come
from zing3d's reader when it is importable, else from the pose files projected onto the nearest rotation.
"""

from __future__ import annotations

import argparse
import json
import math
import pathlib
import struct
import sys
import time
from dataclasses import dataclass, field
from typing import Any, Callable, Dict, FrozenSet, List, NamedTuple, Optional, Tuple

import numpy as np
from mcap.writer import CompressionType
from mcap_ros2.writer import Writer
from PIL import Image

import ros2_msgs
from ros2_msgs import CAMERA_INFO, COMPRESSED_IMAGE, IMAGE, ODOMETRY, STRING, TF_MESSAGE

# Time of the first frame, and between frames (nanoseconds).
T0_NS = 1_700_000_000 * 10**9
FRAME_PERIOD_NS = 100_000_000
# After a message's stamp, when the recorder logged it: transforms, camera infos, images.
TF_LATENCY_NS = 1_000_000
INFO_LATENCY_NS = 3_000_000
IMAGE_LATENCY_NS = 5_000_000
# The static transforms are stamped before the first frame.
STATIC_TF_LEAD_NS = 500_000_000
# map -> odom is published at this period.
MAP_ODOM_PERIOD_NS = 1_000_000_000

COLOR_TOPIC = "/camera/color/image_raw"
COLOR_COMPRESSED_TOPIC = "/camera/color/image_raw/compressed"
DEPTH_TOPIC = "/camera/aligned_depth_to_color/image_raw"
DEPTH_COMPRESSED_TOPIC = "/camera/aligned_depth_to_color/image_raw/compressedDepth"
COLOR_INFO_TOPIC = "/camera/color/camera_info"
DEPTH_INFO_TOPIC = "/camera/aligned_depth_to_color/camera_info"
TF_TOPIC = "/tf"
TF_STATIC_TOPIC = "/tf_static"
ODOM_TOPIC = "/odom"
DESCRIPTION_TOPIC = "/robot_description"

MAP, ODOM, BASE, LINK, OPTICAL = "map", "odom", "base_link", "camera_link", "camera_color_optical_frame"

# A made-up depth type for the unknown-schema bag.
WEIRD_DEPTH = "my_msgs/msg/WeirdDepth"
WEIRD_DEPTH_FIELDS = """\
std_msgs/Header header
uint32 rows
uint32 cols
float32 metres_per_unit
uint16[] units
"""
# compressed_depth_image_transport's ConfigHeader: `enum compressionFormat { UNDEFINED = -1, INV_DEPTH,
# PNG, RVL }` as int32, then `float depthParam[2]` (0 for 16UC1), little-endian; then the PNG.
COMPRESSED_DEPTH_PNG = 1
COMPRESSED_DEPTH_FORMAT = "16UC1; compressedDepth png"


def rotation_z(degrees: float) -> np.ndarray:
    """A rotation about z (a yaw), 3x3."""
    c, s = math.cos(math.radians(degrees)), math.sin(math.radians(degrees))
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def transform(rotation: np.ndarray, translation: Any) -> np.ndarray:
    """The 4x4 rigid transform of a 3x3 rotation and a translation."""
    m = np.eye(4)
    m[:3, :3] = rotation
    m[:3, 3] = translation
    return m


def inverse(m: np.ndarray) -> np.ndarray:
    """The inverse of a 4x4 rigid transform."""
    r = m[:3, :3].T
    return transform(r, -r @ m[:3, 3])


def nearest_rotation(m: np.ndarray) -> np.ndarray:
    """A 4x4 pose with its rotation block replaced by the nearest proper rotation (SVD)."""
    u, _, vt = np.linalg.svd(m[:3, :3])
    d = np.diag([1.0, 1.0, np.sign(np.linalg.det(u @ vt))])
    return transform(u @ d @ vt, m[:3, 3])


def quaternion_xyzw(r: np.ndarray) -> List[float]:
    """The unit quaternion [x, y, z, w] (w >= 0) of a rotation matrix: Shepperd's method, which divides by
    the largest of the four candidate components, then normalised."""
    m00, m11, m22 = r[0, 0], r[1, 1], r[2, 2]
    trace = m00 + m11 + m22
    candidates = [trace, m00, m11, m22]
    k = int(np.argmax(candidates))
    if k == 0:
        s = 2.0 * math.sqrt(1.0 + trace)
        q = [(r[2, 1] - r[1, 2]) / s, (r[0, 2] - r[2, 0]) / s, (r[1, 0] - r[0, 1]) / s, 0.25 * s]
    elif k == 1:
        s = 2.0 * math.sqrt(1.0 + m00 - m11 - m22)
        q = [0.25 * s, (r[0, 1] + r[1, 0]) / s, (r[0, 2] + r[2, 0]) / s, (r[2, 1] - r[1, 2]) / s]
    elif k == 2:
        s = 2.0 * math.sqrt(1.0 + m11 - m00 - m22)
        q = [(r[0, 1] + r[1, 0]) / s, 0.25 * s, (r[1, 2] + r[2, 1]) / s, (r[0, 2] - r[2, 0]) / s]
    else:
        s = 2.0 * math.sqrt(1.0 + m22 - m00 - m11)
        q = [(r[0, 2] + r[2, 0]) / s, (r[1, 2] + r[2, 1]) / s, 0.25 * s, (r[1, 0] - r[0, 1]) / s]
    v = np.array(q)
    v /= np.linalg.norm(v)
    if v[3] < 0:
        v = -v
    return [float(x) for x in v]


def rotation_of(q_xyzw: List[float]) -> np.ndarray:
    """The rotation matrix of a unit quaternion [x, y, z, w]."""
    x, y, z, w = q_xyzw
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


# The fixed transforms of the TF tree (parent_from_child).
MAP_FROM_ODOM = transform(rotation_z(10.0), [0.5, -0.3, 0.0])
BASE_FROM_LINK = transform(rotation_z(3.0), [0.1, 0.0, 1.2])
# The ROS optical frame: optical z = link x, optical x = -link y, optical y = -link z (the columns are
# the optical axes in link coordinates); its quaternion is (-0.5, 0.5, -0.5, 0.5).
LINK_FROM_OPTICAL = transform(np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]]), [0.0, 0.0, 0.0])
BASE_FROM_OPTICAL = BASE_FROM_LINK @ LINK_FROM_OPTICAL


@dataclass(frozen=True)
class Intrinsics:
    """A pinhole camera: image size in pixels, focal lengths and principal point."""

    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float


@dataclass(frozen=True)
class Sequence:
    """Frames of a sample dataset: files, poses (world_from_camera, OpenCV axes, metres) and colour decoding."""

    name: str
    color_paths: List[pathlib.Path]
    depth_paths: List[pathlib.Path]
    poses: List[np.ndarray]
    intrinsics: Intrinsics
    # Decodes frame i's colour to H x W x 3 uint8.
    decode_color: Callable[[int], np.ndarray]
    # Which reader gave the colour and the poses: "zing3d" or "pillow".
    reader: str
    # The raw depth value that means "no depth" in this dataset's PNGs (written as 0 in a bag).
    depth_invalid: int

    def depth_mm(self, i: int) -> np.ndarray:
        """Frame i's depth PNG as its raw uint16 values (millimetres)."""
        with Image.open(self.depth_paths[i]) as img:
            depth = np.array(img)
        if depth.dtype != np.uint16:
            raise ValueError(f"{self.depth_paths[i]}: expected a 16-bit depth PNG, got {depth.dtype}")
        return depth


def _zing3d_dataset(root: pathlib.Path, color_paths: List[pathlib.Path], **options: int) -> Optional[Any]:
    """zing3d's reader over `root` when the package is importable, checked to list exactly `color_paths`."""
    try:
        import zing3d
    except ImportError:
        return None
    ds = zing3d.Dataset(root, **options)
    listed = [pathlib.Path(f["color"]).name for f in ds.info["frames"]]
    if listed != [p.name for p in color_paths]:
        raise RuntimeError(f"zing3d's reader lists other frames of {root}: {listed[:3]}... not {[p.name for p in color_paths[:3]]}...")
    return ds


def _sequence(
    name: str,
    root: pathlib.Path,
    color_paths: List[pathlib.Path],
    depth_paths: List[pathlib.Path],
    file_poses: List[np.ndarray],
    intrinsics: Intrinsics,
    depth_invalid: int,
    **options: int,
) -> Sequence:
    """A sequence read with zing3d's reader when it is importable, else with Pillow and the pose files."""
    ds = _zing3d_dataset(root, color_paths, **options)
    if ds is not None:
        poses = [np.asarray(f["world_from_camera"], dtype=np.float64) for f in ds.info["frames"]]
        return Sequence(name, color_paths, depth_paths, poses, intrinsics, lambda i: np.asarray(ds[i]["color"]), "zing3d", depth_invalid)

    def pillow(i: int) -> np.ndarray:
        with Image.open(color_paths[i]) as img:
            return np.asarray(img.convert("RGB"))

    poses = [nearest_rotation(p) for p in file_poses]
    return Sequence(name, color_paths, depth_paths, poses, intrinsics, pillow, "pillow", depth_invalid)


def icl_sequence(data: pathlib.Path, frames: int) -> Sequence:
    """ICL-NUIM living room 1's every 5th frame from 00000 (the frames the reference answers cover)."""
    root = data / "icl_livingroom1"
    numbers = [5 * i for i in range(frames)]
    log = (root / "test_scene" / "trajectory.log").read_text().split("\n")
    # Open3D's log: per frame a line "i i+1 n", then the 4 rows of its 4x4.
    all_poses = [np.array([[float(v) for v in log[5 * k + r].split()] for r in range(1, 5)]) for k in range(len(log) // 5)]
    return _sequence(
        "icl_livingroom1",
        root,
        [root / "image" / f"{n:05d}.jpg" for n in numbers],
        [root / "depth" / f"{n:05d}.png" for n in numbers],
        [all_poses[n] for n in numbers],
        # Open3D's PrimeSense default, which the ICL sample uses (data/README.md).
        Intrinsics(640, 480, 525.0, 525.0, 319.5, 239.5),
        0,
        stride=5,
        max_frames=frames,
    )


def kitchen_sequence(data: pathlib.Path, frames: int) -> Sequence:
    """The first `frames` frames of 7-Scenes redkitchen's `frames/`, in order."""
    root = data / "7scenes_redkitchen"
    color_paths = sorted((root / "frames").glob("frame-*.color.jpg"))[:frames]
    stems = [p.name[: -len(".color.jpg")] for p in color_paths]
    k = np.loadtxt(root / "camera-intrinsics.txt")
    return _sequence(
        "7scenes_redkitchen",
        root,
        color_paths,
        [root / "frames" / f"{s}.depth.png" for s in stems],
        [np.loadtxt(root / "frames" / f"{s}.pose.txt") for s in stems],
        Intrinsics(640, 480, float(k[0, 0]), float(k[1, 1]), float(k[0, 2]), float(k[1, 2])),
        65535,
        max_frames=frames,
    )


class Message(NamedTuple):
    """One message of a bag: when the recorder logged it, its topic and type, and its fields."""

    log_time_ns: int
    topic: str
    datatype: str
    fields: Dict[str, Any]


def header(stamp_ns: int, frame_id: str) -> Dict[str, Any]:
    """A std_msgs/Header."""
    return {"stamp": {"sec": stamp_ns // 10**9, "nanosec": stamp_ns % 10**9}, "frame_id": frame_id}


def transform_stamped(stamp_ns: int, parent: str, child: str, parent_from_child: np.ndarray) -> Dict[str, Any]:
    """A geometry_msgs/TransformStamped of parent_from_child."""
    x, y, z = (float(v) for v in parent_from_child[:3, 3])
    qx, qy, qz, qw = quaternion_xyzw(parent_from_child[:3, :3])
    return {
        "header": header(stamp_ns, parent),
        "child_frame_id": child,
        "transform": {"translation": {"x": x, "y": y, "z": z}, "rotation": {"x": qx, "y": qy, "z": qz, "w": qw}},
    }


def camera_info(stamp_ns: int, k: Intrinsics) -> Dict[str, Any]:
    """A sensor_msgs/CameraInfo of an undistorted pinhole camera."""
    fx, fy, cx, cy = k.fx, k.fy, k.cx, k.cy
    return {
        "header": header(stamp_ns, OPTICAL),
        "height": k.height,
        "width": k.width,
        "distortion_model": "plumb_bob",
        "d": [0.0] * 5,
        "k": [fx, 0.0, cx, 0.0, fy, cy, 0.0, 0.0, 1.0],
        "r": [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0],
        "p": [fx, 0.0, cx, 0.0, 0.0, fy, cy, 0.0, 0.0, 0.0, 1.0, 0.0],
        "binning_x": 0,
        "binning_y": 0,
        "roi": {"x_offset": 0, "y_offset": 0, "height": 0, "width": 0, "do_rectify": False},
    }


def raw_image(stamp_ns: int, pixels: np.ndarray, encoding: str) -> Dict[str, Any]:
    """A sensor_msgs/Image of H x W x 3 uint8 (`rgb8`) or H x W uint16 (`16UC1`, little-endian) pixels."""
    data = np.ascontiguousarray(pixels.astype(pixels.dtype.newbyteorder("<"), copy=False))
    return {
        "header": header(stamp_ns, OPTICAL),
        "height": pixels.shape[0],
        "width": pixels.shape[1],
        "encoding": encoding,
        "is_bigendian": 0,
        "step": pixels.shape[1] * data.itemsize * (pixels.shape[2] if pixels.ndim == 3 else 1),
        "data": data.tobytes(),
    }


@dataclass(frozen=True)
class Layout:
    """What a bag records of a sequence, and how."""

    # Colour: "raw" (sensor_msgs/Image rgb8) or "jpeg" (CompressedImage with the JPEG file).
    color: str = "raw"
    # Depth: "raw" (Image 16UC1), "png" (compressedDepth), "half" (Image 16UC1 at half the resolution)
    # or "weird" (a made-up type on the depth topic).
    depth: str = "raw"
    # Depth stamps after the colour stamps of the same frame.
    depth_offset_ns: int = 0
    # Frames (positions in the sequence) whose colour, or depth, image message is left out.
    drop_color: FrozenSet[int] = frozenset()
    drop_depth: FrozenSet[int] = frozenset()
    camera_info: bool = True
    # The pose: "tf" (/tf_static and /tf), "odometry" (/tf_static and nav_msgs/Odometry) or "none".
    poses: str = "tf"
    # A std_msgs/String /robot_description, a topic without a role.
    robot_description: bool = False


def camera_messages(seq: Sequence, frames: int, layout: Layout) -> List[Message]:
    """The colour, depth and camera-info messages of the first `frames` frames."""
    out: List[Message] = []
    for i in range(frames):
        color_ns = T0_NS + i * FRAME_PERIOD_NS
        depth_ns = color_ns + layout.depth_offset_ns
        if i not in layout.drop_color:
            if layout.color == "raw":
                out.append(Message(color_ns + IMAGE_LATENCY_NS, COLOR_TOPIC, IMAGE, raw_image(color_ns, seq.decode_color(i), "rgb8")))
            else:
                jpeg = {"header": header(color_ns, OPTICAL), "format": "jpeg", "data": seq.color_paths[i].read_bytes()}
                out.append(Message(color_ns + IMAGE_LATENCY_NS, COLOR_COMPRESSED_TOPIC, COMPRESSED_IMAGE, jpeg))
        depth = seq.depth_mm(i)
        depth[depth == seq.depth_invalid] = 0
        if layout.depth == "half":
            depth = depth[::2, ::2]
        if i not in layout.drop_depth:
            out.append(Message(depth_ns + IMAGE_LATENCY_NS, *depth_message(seq, i, depth_ns, depth, layout.depth)))
        if layout.camera_info:
            # Depth aligned to colour has the colour camera's intrinsics.
            out.append(Message(color_ns + INFO_LATENCY_NS, COLOR_INFO_TOPIC, CAMERA_INFO, camera_info(color_ns, seq.intrinsics)))
            out.append(Message(depth_ns + INFO_LATENCY_NS, DEPTH_INFO_TOPIC, CAMERA_INFO, camera_info(depth_ns, seq.intrinsics)))
    return out


def depth_message(seq: Sequence, i: int, stamp_ns: int, depth: np.ndarray, kind: str) -> Tuple[str, str, Dict[str, Any]]:
    """(topic, type, fields) of frame i's depth, holding `depth` (uint16 mm, 0 invalid) or its PNG."""
    if kind in ("raw", "half"):
        return DEPTH_TOPIC, IMAGE, raw_image(stamp_ns, depth, "16UC1")
    if kind == "png":
        if seq.depth_invalid != 0:
            raise ValueError("compressedDepth holds the PNG file as it is: only for datasets whose invalid depth is 0")
        config = struct.pack("<iff", COMPRESSED_DEPTH_PNG, 0.0, 0.0)
        data = config + seq.depth_paths[i].read_bytes()
        return DEPTH_COMPRESSED_TOPIC, COMPRESSED_IMAGE, {"header": header(stamp_ns, OPTICAL), "format": COMPRESSED_DEPTH_FORMAT, "data": data}
    if kind == "weird":
        small = depth[::8, ::8]
        weird = {"header": header(stamp_ns, OPTICAL), "rows": small.shape[0], "cols": small.shape[1], "metres_per_unit": 0.001, "units": small.ravel().tolist()}
        return DEPTH_TOPIC, WEIRD_DEPTH, weird
    raise ValueError(f"unknown depth kind {kind!r}")


def pose_messages(seq: Sequence, frames: int, layout: Layout) -> List[Message]:
    """The static transforms, then per depth stamp the pose (odom -> base_link on /tf, or odometry), and
    map -> odom once per period from the first frame to past the last."""
    if layout.poses == "none":
        return []
    static_ns = T0_NS - STATIC_TF_LEAD_NS
    static = {"transforms": [transform_stamped(static_ns, BASE, LINK, BASE_FROM_LINK), transform_stamped(static_ns, LINK, OPTICAL, LINK_FROM_OPTICAL)]}
    out = [Message(static_ns + TF_LATENCY_NS, TF_STATIC_TOPIC, TF_MESSAGE, static)]
    last_ns = T0_NS
    for i in range(frames):
        stamp_ns = T0_NS + i * FRAME_PERIOD_NS + layout.depth_offset_ns
        last_ns = stamp_ns
        map_from_base = seq.poses[i] @ inverse(BASE_FROM_OPTICAL)
        if layout.poses == "odometry":
            out.append(Message(stamp_ns + TF_LATENCY_NS, ODOM_TOPIC, ODOMETRY, odometry(stamp_ns, map_from_base)))
        else:
            odom_from_base = inverse(MAP_FROM_ODOM) @ map_from_base
            out.append(Message(stamp_ns + TF_LATENCY_NS, TF_TOPIC, TF_MESSAGE, {"transforms": [transform_stamped(stamp_ns, ODOM, BASE, odom_from_base)]}))
    if layout.poses == "tf":
        stamp_ns = T0_NS
        while True:
            out.append(Message(stamp_ns + TF_LATENCY_NS, TF_TOPIC, TF_MESSAGE, {"transforms": [transform_stamped(stamp_ns, MAP, ODOM, MAP_FROM_ODOM)]}))
            if stamp_ns >= last_ns:
                break
            stamp_ns += MAP_ODOM_PERIOD_NS
    return out


def odometry(stamp_ns: int, map_from_base: np.ndarray) -> Dict[str, Any]:
    """A nav_msgs/Odometry of base_link in map, standing still."""
    x, y, z = (float(v) for v in map_from_base[:3, 3])
    qx, qy, qz, qw = quaternion_xyzw(map_from_base[:3, :3])
    return {
        "header": header(stamp_ns, MAP),
        "child_frame_id": BASE,
        "pose": {"pose": {"position": {"x": x, "y": y, "z": z}, "orientation": {"x": qx, "y": qy, "z": qz, "w": qw}}, "covariance": [0.0] * 36},
        "twist": {"twist": {"linear": {}, "angular": {}}, "covariance": [0.0] * 36},
    }


def write_bag(path: pathlib.Path, messages: List[Message], compression: CompressionType) -> None:
    """Writes `messages` in log-time order (as a recorder would) to a rosbag2 MCAP file."""
    schema_texts = dict(ros2_msgs.MSGDEFS)
    schema_texts[WEIRD_DEPTH] = ros2_msgs.msgdef(WEIRD_DEPTH, {**ros2_msgs.FIELDS, WEIRD_DEPTH: WEIRD_DEPTH_FIELDS})
    with path.open("wb") as f:
        writer = Writer(f, compression=compression)
        schemas: Dict[str, Any] = {}
        for m in sorted(messages, key=lambda m: m.log_time_ns):
            if m.datatype not in schemas:
                schemas[m.datatype] = writer.register_msgdef(m.datatype, schema_texts[m.datatype])
            writer.write_message(m.topic, schemas[m.datatype], m.fields, log_time=m.log_time_ns, publish_time=m.log_time_ns)
        writer.finish()


@dataclass(frozen=True)
class Variant:
    """One bag: the sequence it records, how many frames, the layout and the chunk compression."""

    sequence: str
    frames: int
    layout: Layout = field(default_factory=Layout)
    compression: CompressionType = CompressionType.ZSTD


KITCHEN_DROPPED = Layout(depth_offset_ns=8_000_000, drop_color=frozenset({10, 20}), drop_depth=frozenset({15}))

VARIANTS: Dict[str, Variant] = {
    "icl_raw": Variant("icl", 43),
    "icl_compressed": Variant("icl", 43, Layout(color="jpeg", depth="png"), CompressionType.LZ4),
    "kitchen_offset_dropped": Variant("kitchen", 30, KITCHEN_DROPPED),
    "kitchen_odom": Variant("kitchen", 20, Layout(poses="odometry", robot_description=True)),
    "no_tf": Variant("icl", 5, Layout(color="jpeg", depth="png", poses="none")),
    "unknown_schema": Variant("icl", 5, Layout(color="jpeg", depth="weird")),
    "size_mismatch": Variant("icl", 5, Layout(depth="half", camera_info=False)),
}
# truncated.mcap: the first TRUNCATED_FRACTION of icl_raw.mcap's bytes.
TRUNCATED_FRACTION = 0.6


def bag_messages(seq: Sequence, variant: Variant) -> List[Message]:
    """Every message of a variant."""
    messages = camera_messages(seq, variant.frames, variant.layout) + pose_messages(seq, variant.frames, variant.layout)
    if variant.layout.robot_description:
        urdf = '<?xml version="1.0"?>\n<robot name="zing3d_test_camera"><link name="base_link"/></robot>\n'
        messages.append(Message(T0_NS - STATIC_TF_LEAD_NS + TF_LATENCY_NS, DESCRIPTION_TOPIC, STRING, {"data": urdf}))
    return messages


def expected_drops(variant: Variant, files: List[pathlib.Path]) -> Dict[str, Any]:
    """The sidecar of a bag with dropped messages: which frames (positions from 0) survive as frames."""
    lay = variant.layout
    dropped = lay.drop_color | lay.drop_depth
    kept = [i for i in range(variant.frames) if i not in dropped]
    return {
        "frames_recorded": variant.frames,
        "kept": kept,
        "kept_files": [files[i].name for i in kept],
        "dropped_color": sorted(lay.drop_color),
        "dropped_depth": sorted(lay.drop_depth),
        "unmatched_color": sorted(lay.drop_depth - lay.drop_color),
        "unmatched_depth": sorted(lay.drop_color - lay.drop_depth),
        "depth_offset_ns": lay.depth_offset_ns,
    }


def generate(data: pathlib.Path, out: pathlib.Path, log: Callable[[str], None] = print) -> Dict[str, pathlib.Path]:
    """Writes every bag (and the sidecar of kitchen_offset_dropped) into `out`; returns name -> path."""
    out.mkdir(parents=True, exist_ok=True)
    sequences = {"icl": icl_sequence(data, 43), "kitchen": kitchen_sequence(data, 30)}
    for seq in sequences.values():
        log(f"{seq.name}: colour and poses read by {seq.reader}")
    paths: Dict[str, pathlib.Path] = {}
    for name, variant in VARIANTS.items():
        started = time.perf_counter()
        seq = sequences[variant.sequence]
        path = out / f"{name}.mcap"
        write_bag(path, bag_messages(seq, variant), variant.compression)
        if variant.layout.drop_color or variant.layout.drop_depth:
            sidecar = out / f"{name}.expected.json"
            items = expected_drops(variant, seq.color_paths).items()
            sidecar.write_text("{\n" + ",\n".join(f" {json.dumps(k)}: {json.dumps(v)}" for k, v in items) + "\n}\n")
        paths[name] = path
        log(f"{path.name}: {path.stat().st_size / 1e6:.1f} MB in {time.perf_counter() - started:.1f} s")
    whole = paths["icl_raw"].read_bytes()
    truncated = out / "truncated.mcap"
    truncated.write_bytes(whole[: int(len(whole) * TRUNCATED_FRACTION)])
    paths["truncated"] = truncated
    log(f"{truncated.name}: {truncated.stat().st_size / 1e6:.1f} MB (the first {TRUNCATED_FRACTION:.0%} of icl_raw.mcap)")
    return paths


def main(argv: Optional[List[str]] = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--data", type=pathlib.Path, required=True, help="the sample data folder (../shared/data)")
    parser.add_argument("--out", type=pathlib.Path, required=True, help="where to write the bags")
    args = parser.parse_args(argv)
    if not (args.data / "README.md").is_file():
        print(f"error: {args.data} is not the sample data folder (no README.md)", file=sys.stderr)
        return 1
    generate(args.data, args.out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
