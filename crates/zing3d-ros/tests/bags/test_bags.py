"""ROS 2 bag input and MCAP marker output, end to end: bags written by make_bags.py from the sample data,
read by `zing3d inspect`, `zing3d.Dataset` and `zing3d build`, compared with the same frames read from the
dataset folders; bad bags refused with a message naming the problem; `zing3d export --to mcap` read back
with mcap_ros2.

The bags are written once per session into a temporary folder, or into $ZING3D_TEST_BAGS when it is set
(kept there). The CLI is $ZING3D_BIN, else `cargo run`; the sample data must be beside the checkout (the
tests fail, never skip, without it), as in crates/zing3d-python/tests.
"""

from __future__ import annotations

import json
import math
import os
import pathlib
import re
import shutil
import struct
import subprocess
import threading
import time
import urllib.error
import urllib.request
from typing import Any, Dict, Iterator, List, Optional, Tuple

import numpy as np
import pytest
from PIL import Image
from mcap.exceptions import McapError
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory

import make_bags
import ros2_msgs
from make_bags import (
    COLOR_COMPRESSED_TOPIC,
    COLOR_INFO_TOPIC,
    COLOR_TOPIC,
    DEPTH_COMPRESSED_TOPIC,
    DEPTH_INFO_TOPIC,
    DEPTH_TOPIC,
    DESCRIPTION_TOPIC,
    ODOM_TOPIC,
    TF_STATIC_TOPIC,
    TF_TOPIC,
)
from ros2_msgs import CAMERA_INFO, COMPRESSED_IMAGE, IMAGE, ODOMETRY, STRING, TF_MESSAGE

ROOT = pathlib.Path(__file__).resolve().parents[4]
DATA = ROOT.parent / "shared" / "data"
ICL = DATA / "icl_livingroom1"
ICL_ANSWERS = ICL / "reference_2dsg"
KITCHEN = DATA / "7scenes_redkitchen"

GOOD_BAGS = ("icl_raw", "icl_compressed", "kitchen_offset_dropped", "kitchen_odom")

# Per good bag, topic -> (type, message count, role zing3d gives it).
TOPICS: Dict[str, Dict[str, Tuple[str, int, Optional[str]]]] = {
    "icl_raw": {
        COLOR_TOPIC: (IMAGE, 43, "color"),
        DEPTH_TOPIC: (IMAGE, 43, "depth"),
        COLOR_INFO_TOPIC: (CAMERA_INFO, 43, "camera_info"),
        DEPTH_INFO_TOPIC: (CAMERA_INFO, 43, "camera_info"),
        TF_STATIC_TOPIC: (TF_MESSAGE, 1, "tf_static"),
        # odom -> base_link per frame, and map -> odom each second over 4.2 s (0..5 s).
        TF_TOPIC: (TF_MESSAGE, 43 + 6, "tf"),
    },
    "icl_compressed": {
        COLOR_COMPRESSED_TOPIC: (COMPRESSED_IMAGE, 43, "color"),
        DEPTH_COMPRESSED_TOPIC: (COMPRESSED_IMAGE, 43, "depth"),
        COLOR_INFO_TOPIC: (CAMERA_INFO, 43, "camera_info"),
        DEPTH_INFO_TOPIC: (CAMERA_INFO, 43, "camera_info"),
        TF_STATIC_TOPIC: (TF_MESSAGE, 1, "tf_static"),
        TF_TOPIC: (TF_MESSAGE, 43 + 6, "tf"),
    },
    "kitchen_offset_dropped": {
        # 30 frames recorded; the colour of frames 10 and 20 and the depth of frame 15 dropped. Camera
        # infos and transforms are not dropped (30 frames over 2.908 s: map -> odom at 0..3 s).
        COLOR_TOPIC: (IMAGE, 28, "color"),
        DEPTH_TOPIC: (IMAGE, 29, "depth"),
        COLOR_INFO_TOPIC: (CAMERA_INFO, 30, "camera_info"),
        DEPTH_INFO_TOPIC: (CAMERA_INFO, 30, "camera_info"),
        TF_STATIC_TOPIC: (TF_MESSAGE, 1, "tf_static"),
        TF_TOPIC: (TF_MESSAGE, 30 + 4, "tf"),
    },
    "kitchen_odom": {
        COLOR_TOPIC: (IMAGE, 20, "color"),
        DEPTH_TOPIC: (IMAGE, 20, "depth"),
        COLOR_INFO_TOPIC: (CAMERA_INFO, 20, "camera_info"),
        DEPTH_INFO_TOPIC: (CAMERA_INFO, 20, "camera_info"),
        TF_STATIC_TOPIC: (TF_MESSAGE, 1, "tf_static"),
        ODOM_TOPIC: (ODOMETRY, 20, "odometry"),
        DESCRIPTION_TOPIC: (STRING, 1, None),
    },
}

# Per good bag: synchronised frames, colour without depth, depth without colour.
SYNC: Dict[str, Tuple[int, int, int]] = {
    "icl_raw": (43, 0, 0),
    "icl_compressed": (43, 0, 0),
    "kitchen_offset_dropped": (27, 1, 2),
    "kitchen_odom": (20, 0, 0),
}

# Per bad bag, what its error message must name (a regular expression, case-insensitive).
BAD_BAGS: Dict[str, str] = {
    "truncated": r"truncated",
    "no_tf": r"no pose|\btf\b|transform",
    "unknown_schema": r"WeirdDepth|unknown",
    "size_mismatch": r"camera[_ ]info",
}

# Keys that name the input (paths, the dataset, frame file names) or measure time: not compared
# between a graph built from a bag and one built from its folder.
UNCOMPARED_KEYS = frozenset({"dataset", "path", "root", "frame_name", "created", "created_at", "timestamp"})


def data_dir() -> pathlib.Path:
    """The sample data; the tests fail (never skip) when it is missing."""
    if not (DATA / "README.md").is_file():
        raise AssertionError(f"the sample data is missing: expected {DATA} beside the checkout")
    return DATA


def zing3d_cli() -> List[str]:
    """The command line of the `zing3d` binary: $ZING3D_BIN, else `cargo run` in the checkout."""
    binary = os.environ.get("ZING3D_BIN")
    if binary:
        return [binary]
    cargo = shutil.which("cargo")
    assert cargo, "set ZING3D_BIN to the zing3d binary, or put cargo on PATH"
    return [cargo, "run", "--quiet", "-p", "zing3d-cli", "--"]


def cli(*args: str) -> subprocess.CompletedProcess:
    """Runs `zing3d ARGS` (whatever its exit status); no run may panic."""
    out = subprocess.run([*zing3d_cli(), *args], cwd=ROOT, capture_output=True, text=True, timeout=900)
    assert "panicked" not in out.stderr, f"zing3d {' '.join(args)} panicked:\n{out.stderr}"
    return out


def ok(*args: str) -> subprocess.CompletedProcess:
    """Runs `zing3d ARGS`, which must succeed."""
    out = cli(*args)
    assert out.returncode == 0, f"zing3d {' '.join(args)} failed ({out.returncode}):\n{out.stderr}"
    return out


@pytest.fixture(scope="session")
def bags(tmp_path_factory: pytest.TempPathFactory) -> Dict[str, pathlib.Path]:
    """Every bag of make_bags.py, by name (without `.mcap`), written once per session."""
    data = data_dir()
    import zing3d  # noqa: F401  (make_bags then decodes the raw colour with zing3d's reader)

    out = pathlib.Path(os.environ["ZING3D_TEST_BAGS"]) if os.environ.get("ZING3D_TEST_BAGS") else tmp_path_factory.mktemp("bags")
    logged: List[str] = []
    paths = make_bags.generate(data, out, log=logged.append)
    assert any("read by zing3d" in line for line in logged), logged
    return paths


@pytest.fixture(scope="session")
def bag_build(bags: Dict[str, pathlib.Path], tmp_path_factory: pytest.TempPathFactory) -> pathlib.Path:
    """The output folder of `zing3d build icl_raw.mcap` with the reviewer answers."""
    out = tmp_path_factory.mktemp("bag-build")
    # A bag names its frames by position (000000, 000001, ...), not as the folder's files, so the
    # recorded answers are read by position (as for the folder build it is compared with).
    ok("build", str(bags["icl_raw"]), "--vlm", f"replay:{ICL_ANSWERS}", "--accept-foreign-answers", "--out", str(out))
    return out


def stamp_ns(msg: Any) -> int:
    """A message's header stamp, nanoseconds."""
    return msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec


def messages(path: pathlib.Path) -> Iterator[Tuple[str, str, int, Any]]:
    """(topic, type, log time, decoded message) of every message of an MCAP file, in log-time order."""
    with path.open("rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        for schema, channel, message, decoded in reader.iter_decoded_messages(log_time_order=True):
            yield channel.topic, schema.name, message.log_time, decoded


def by_topic(path: pathlib.Path) -> Dict[str, List[Any]]:
    """The decoded messages of a bag, by topic, in log-time order."""
    out: Dict[str, List[Any]] = {}
    for topic, _, _, msg in messages(path):
        out.setdefault(topic, []).append(msg)
    return out


def matrix(translation: Any, rotation: Any) -> np.ndarray:
    """The 4x4 transform of a geometry_msgs translation (or position) and quaternion."""
    return make_bags.transform(make_bags.rotation_of([rotation.x, rotation.y, rotation.z, rotation.w]), [translation.x, translation.y, translation.z])


def map_from_optical_at_depth_stamps(path: pathlib.Path) -> List[np.ndarray]:
    """Composes the camera's pose at each depth image's stamp from the bag's /tf_static and /tf (or
    /odom), the way a TF listener would (every transform it needs is stamped exactly then, or constant)."""
    topics = by_topic(path)
    static = {(t.header.frame_id, t.child_frame_id): matrix(t.transform.translation, t.transform.rotation) for m in topics[TF_STATIC_TOPIC] for t in m.transforms}
    base_from_optical = static[("base_link", "camera_link")] @ static[("camera_link", "camera_color_optical_frame")]
    map_from_base: Dict[int, np.ndarray] = {}
    if ODOM_TOPIC in topics:
        for m in topics[ODOM_TOPIC]:
            assert (m.header.frame_id, m.child_frame_id) == ("map", "base_link")
            map_from_base[stamp_ns(m)] = matrix(m.pose.pose.position, m.pose.pose.orientation)
    else:
        transforms = [t for m in topics[TF_TOPIC] for t in m.transforms]
        map_from_odom = [matrix(t.transform.translation, t.transform.rotation) for t in transforms if (t.header.frame_id, t.child_frame_id) == ("map", "odom")]
        assert map_from_odom and all(np.array_equal(m, map_from_odom[0]) for m in map_from_odom)
        for t in transforms:
            if (t.header.frame_id, t.child_frame_id) == ("odom", "base_link"):
                map_from_base[stamp_ns(t)] = map_from_odom[0] @ matrix(t.transform.translation, t.transform.rotation)
    depth = topics.get(DEPTH_TOPIC) or topics[DEPTH_COMPRESSED_TOPIC]
    return [map_from_base[stamp_ns(m)] @ base_from_optical for m in depth]


def reference(name: str, bags: Dict[str, pathlib.Path]) -> Tuple[Any, List[int]]:
    """The folder dataset a good bag was made from, and which of its frames the bag's frames are."""
    import zing3d

    if name.startswith("icl"):
        ds = zing3d.Dataset(ICL, stride=5, end=211)
        assert [f["name"] for f in ds.info["frames"]] == [f"{5 * i:05d}" for i in range(43)]
        return ds, list(range(43))
    ds = zing3d.Dataset(KITCHEN, max_frames=30)
    if name == "kitchen_odom":
        return ds, list(range(20))
    kept = json.loads(bags[name].with_suffix(".expected.json").read_text())["kept"]
    return ds, kept


def first_difference(a: Any, b: Any, path: str = "$", rel: float = 1e-6) -> Optional[str]:
    """The first JSON path where `a` and `b` differ (numbers within `rel`, relative), or None. Keys in
    UNCOMPARED_KEYS and durations (`*_s`) are skipped."""
    if isinstance(a, dict) and isinstance(b, dict):
        keys = [k for k in sorted(set(a) | set(b)) if k not in UNCOMPARED_KEYS and not k.endswith("_s")]
        for k in keys:
            if k not in a or k not in b:
                return f"{path}.{k}: only in {'the first' if k in a else 'the second'}"
            d = first_difference(a[k], b[k], f"{path}.{k}", rel)
            if d:
                return d
        return None
    if isinstance(a, list) and isinstance(b, list):
        if len(a) != len(b):
            return f"{path}: {len(a)} items against {len(b)}"
        for i, (x, y) in enumerate(zip(a, b)):
            d = first_difference(x, y, f"{path}[{i}]", rel)
            if d:
                return d
        return None
    numbers = (int, float)
    if isinstance(a, numbers) and isinstance(b, numbers) and not isinstance(a, bool) and not isinstance(b, bool):
        return None if math.isclose(a, b, rel_tol=rel, abs_tol=1e-12) else f"{path}: {a!r} against {b!r}"
    return None if a == b and isinstance(a, bool) == isinstance(b, bool) else f"{path}: {a!r} against {b!r}"


# --- the bags themselves (need no ROS support in zing3d) ---


def test_the_definitions_are_rosbag2s_concatenated_humble_msgs():
    image = ros2_msgs.MSGDEFS[IMAGE]
    own, *deps = image.split("=" * 80 + "\n")
    assert own.splitlines() == ["std_msgs/Header header", "uint32 height", "uint32 width", "string encoding", "uint8 is_bigendian", "uint32 step", "uint8[] data"]
    assert [d.splitlines()[0] for d in deps] == ["MSG: std_msgs/Header", "MSG: builtin_interfaces/Time"]
    assert deps[1].splitlines()[1:] == ["int32 sec", "uint32 nanosec"]
    info = ros2_msgs.MSGDEFS[CAMERA_INFO]
    assert "float64[9] k\nfloat64[9] r\nfloat64[12] p\n" in info and "MSG: sensor_msgs/RegionOfInterest\n" in info
    tf = ros2_msgs.MSGDEFS[TF_MESSAGE]
    assert tf.startswith("geometry_msgs/TransformStamped[] transforms\n")
    for dep in ("geometry_msgs/TransformStamped", "geometry_msgs/Transform", "geometry_msgs/Vector3", "geometry_msgs/Quaternion"):
        assert tf.count(f"MSG: {dep}\n") == 1, dep
    odom = ros2_msgs.MSGDEFS[ODOMETRY]
    for dep in ("PoseWithCovariance", "TwistWithCovariance", "Pose", "Point", "Quaternion", "Twist", "Vector3"):
        assert odom.count(f"MSG: geometry_msgs/{dep}\n") == 1, dep


@pytest.mark.parametrize("name", GOOD_BAGS)
def test_every_message_decodes_with_the_expected_topics_and_stamps(bags, name):
    counts: Dict[str, List[Any]] = {}
    for topic, datatype, log_time, msg in messages(bags[name]):
        counts.setdefault(topic, [datatype, 0])[1] += 1
        stamped = msg.transforms[0] if datatype == TF_MESSAGE else msg
        if hasattr(stamped, "header"):
            assert 0 < log_time - stamp_ns(stamped) <= 10_000_000, (topic, log_time)
        if topic in (COLOR_TOPIC, DEPTH_TOPIC, COLOR_COMPRESSED_TOPIC, DEPTH_COMPRESSED_TOPIC, COLOR_INFO_TOPIC, DEPTH_INFO_TOPIC):
            assert msg.header.frame_id == "camera_color_optical_frame"
    assert {t: tuple(v) for t, v in counts.items()} == {t: (ty, n) for t, (ty, n, _) in TOPICS[name].items()}
    with bags[name].open("rb") as f:
        header = make_reader(f).get_header()
    assert header.profile == "ros2"


def test_frame_stamps_camera_info_and_depth_offset(bags):
    icl = by_topic(bags["icl_raw"])
    assert [stamp_ns(m) for m in icl[COLOR_TOPIC]] == [make_bags.T0_NS + i * 100_000_000 for i in range(43)]
    assert icl[COLOR_TOPIC][7].header.stamp.sec == 1_700_000_000 and icl[COLOR_TOPIC][7].header.stamp.nanosec == 700_000_000
    info = icl[COLOR_INFO_TOPIC][0]
    assert list(info.k) == [525.0, 0.0, 319.5, 0.0, 525.0, 239.5, 0.0, 0.0, 1.0]
    assert list(info.p) == [525.0, 0.0, 319.5, 0.0, 0.0, 525.0, 239.5, 0.0, 0.0, 0.0, 1.0, 0.0]
    assert list(info.r) == [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0] and list(info.d) == [0.0] * 5
    assert (info.width, info.height, info.distortion_model) == (640, 480, "plumb_bob")
    kitchen = by_topic(bags["kitchen_offset_dropped"])
    colour = {stamp_ns(m) for m in kitchen[COLOR_TOPIC]}
    depth = {stamp_ns(m) - 8_000_000 for m in kitchen[DEPTH_TOPIC]}
    frame = {make_bags.T0_NS + i * 100_000_000: i for i in range(30)}
    assert sorted(frame[s] for s in colour - depth) == [15]
    assert sorted(frame[s] for s in depth - colour) == [10, 20]
    assert len(colour & depth) == 27
    assert list(kitchen[COLOR_INFO_TOPIC][0].k) == [585.0, 0.0, 320.0, 0.0, 585.0, 240.0, 0.0, 0.0, 1.0]
    expected = json.loads(bags["kitchen_offset_dropped"].with_suffix(".expected.json").read_text())
    assert expected["kept"] == sorted(frame[s] for s in colour & depth)
    assert (expected["dropped_color"], expected["dropped_depth"]) == ([10, 20], [15])
    assert len(expected["kept_files"]) == 27 and expected["kept_files"][10] == "frame-000055.color.jpg"


def test_the_static_transforms_are_the_ros_optical_frame_on_a_mast(bags):
    (static,) = by_topic(bags["icl_raw"])[TF_STATIC_TOPIC]
    chain = {(t.header.frame_id, t.child_frame_id): t.transform for t in static.transforms}
    assert set(chain) == {("base_link", "camera_link"), ("camera_link", "camera_color_optical_frame")}
    q = chain[("camera_link", "camera_color_optical_frame")].rotation
    assert [q.x, q.y, q.z, q.w] == pytest.approx([-0.5, 0.5, -0.5, 0.5], abs=1e-15)
    t = chain[("base_link", "camera_link")].translation
    assert [t.x, t.y, t.z] == [0.1, 0.0, 1.2]
    tf = [t for m in by_topic(bags["icl_raw"])[TF_TOPIC] for t in m.transforms]
    map_odom = [stamp_ns(t) - make_bags.T0_NS for t in tf if t.child_frame_id == "odom"]
    assert map_odom == [i * 10**9 for i in range(6)]


@pytest.mark.parametrize("name", GOOD_BAGS)
def test_the_tf_tree_gives_the_datasets_poses_at_the_depth_stamps(bags, name):
    folder, frames = reference(name, bags)
    recorded = range(make_bags.VARIANTS[name].frames)
    with_depth = [i for i in recorded if i not in make_bags.VARIANTS[name].layout.drop_depth]
    poses = map_from_optical_at_depth_stamps(bags[name])
    assert len(poses) == len(with_depth)
    for i, pose in zip(with_depth, poses):
        assert np.abs(pose - folder.info["frames"][i]["world_from_camera"]).max() < 1e-12, i
    assert set(frames) <= set(with_depth)


@pytest.mark.parametrize("name", ["icl_raw", "kitchen_offset_dropped"])
def test_raw_images_hold_the_folders_pixels_and_millimetres(bags, name):
    folder, _ = reference(name, bags)
    topics = by_topic(bags[name])
    colour = {stamp_ns(m): m for m in topics[COLOR_TOPIC]}
    depth = {stamp_ns(m) - make_bags.VARIANTS[name].layout.depth_offset_ns: m for m in topics[DEPTH_TOPIC]}
    for i in (0, 9, 27):
        frame = folder[i]
        c = colour[make_bags.T0_NS + i * 100_000_000]
        assert (c.encoding, c.width, c.height, c.step, c.is_bigendian) == ("rgb8", 640, 480, 640 * 3, 0)
        assert np.array_equal(np.frombuffer(bytes(c.data), np.uint8).reshape(480, 640, 3), frame["color"]), i
        d = depth[make_bags.T0_NS + i * 100_000_000]
        assert (d.encoding, d.width, d.height, d.step, d.is_bigendian) == ("16UC1", 640, 480, 640 * 2, 0)
        mm = np.frombuffer(bytes(d.data), "<u2").reshape(480, 640)
        with Image.open(folder.info["frames"][i]["depth"]) as png:
            stored = np.array(png)
        stored[stored == 65535] = 0
        assert np.array_equal(mm, stored), i
        assert np.array_equal(mm == 0, frame["depth"] == 0), i


def test_compressed_images_hold_the_original_files(bags):
    topics = by_topic(bags["icl_compressed"])
    colour, depth = topics[COLOR_COMPRESSED_TOPIC][12], topics[DEPTH_COMPRESSED_TOPIC][12]
    assert colour.format == "jpeg" and bytes(colour.data) == (ICL / "image" / "00060.jpg").read_bytes()
    assert depth.format == "16UC1; compressedDepth png"
    assert struct.unpack("<iff", bytes(depth.data[:12])) == (1, 0.0, 0.0)
    assert bytes(depth.data[12:]) == (ICL / "depth" / "00060.png").read_bytes()
    with bags["icl_compressed"].open("rb") as f:
        assert {c.compression for c in make_reader(f).get_summary().chunk_indexes} == {"lz4"}


def test_the_bad_bags_are_bad_in_one_way_each(bags):
    whole, cut = bags["icl_raw"].read_bytes(), bags["truncated"].read_bytes()
    assert len(cut) == int(len(whole) * 0.6) and whole.startswith(cut)
    with pytest.raises((McapError, EOFError, struct.error)):
        for _ in messages(bags["truncated"]):
            pass
    no_tf = by_topic(bags["no_tf"])
    assert set(no_tf) == {COLOR_COMPRESSED_TOPIC, DEPTH_COMPRESSED_TOPIC, COLOR_INFO_TOPIC, DEPTH_INFO_TOPIC}
    types = {topic: datatype for topic, datatype, _, _ in messages(bags["unknown_schema"])}
    assert types[DEPTH_TOPIC] == "my_msgs/msg/WeirdDepth" and TF_TOPIC in types
    sizes = by_topic(bags["size_mismatch"])
    assert COLOR_INFO_TOPIC not in sizes and DEPTH_INFO_TOPIC not in sizes
    assert (sizes[COLOR_TOPIC][0].width, sizes[DEPTH_TOPIC][0].width, sizes[DEPTH_TOPIC][0].height) == (640, 320, 240)


def test_generation_is_deterministic(bags, tmp_path):
    seq = make_bags.icl_sequence(data_dir(), 5)
    variant = make_bags.VARIANTS["size_mismatch"]
    make_bags.write_bag(tmp_path / "again.mcap", make_bags.bag_messages(seq, variant), variant.compression)
    assert (tmp_path / "again.mcap").read_bytes() == bags["size_mismatch"].read_bytes()


def test_the_json_comparison_names_the_first_difference():
    a = {"objects": [{"id": 1, "centroid": [1.0, 2.0]}], "dataset": "/a", "load_s": 3.0}
    assert first_difference(a, {"objects": [{"id": 1, "centroid": [1.0, 2.0 + 1e-9]}], "dataset": "/b", "load_s": 9.0}) is None
    assert first_difference(a, {"objects": [{"id": 1, "centroid": [1.0, 2.1]}]}) == "$.objects[0].centroid[1]: 2.0 against 2.1"
    assert first_difference(a, {"objects": []}) == "$.objects: 1 items against 0"
    assert first_difference({"x": True}, {"x": 1}) == "$.x: True against 1"


# --- zing3d reading the bags ---


@pytest.mark.parametrize("name", GOOD_BAGS)
def test_inspect_reports_topics_roles_and_synchronised_frames(bags, name):
    report = json.loads(ok("inspect", str(bags[name]), "--json").stdout)
    assert report["format"] == "rosbag2-mcap"
    topics = {t["topic"]: t for t in report["topics"]}
    assert {t: (v["type"], v["count"], v["role"]) for t, v in topics.items()} == TOPICS[name]
    for topic, (_, _, role) in TOPICS[name].items():
        rate = topics[topic]["rate_hz"]
        if role in ("color", "depth"):
            assert 9.0 <= rate <= 10.5, (topic, rate)
        else:
            assert rate is None or (math.isfinite(rate) and rate >= 0), (topic, rate)
    assert (report["frames"], report["unmatched_color"], report["unmatched_depth"], report["no_pose"]) == (*SYNC[name], 0)


@pytest.mark.parametrize("name", GOOD_BAGS)
def test_a_bags_frames_are_its_folders_frames(bags, name):
    import zing3d

    folder, frames = reference(name, bags)
    bag = zing3d.Dataset(bags[name])
    assert len(bag) == len(frames)
    assert bag.info["intrinsics"] == folder.info["intrinsics"] and bag.intrinsics == folder.intrinsics
    stamps = []
    for i, j in enumerate(frames):
        ours, theirs = bag[i], folder[j]
        assert ours["color"].dtype == np.uint8 and np.array_equal(ours["color"], theirs["color"]), (i, j)
        assert ours["depth"].dtype == np.float32 and np.array_equal(ours["depth"], theirs["depth"]), (i, j)
        assert np.abs(np.asarray(ours["world_from_camera"]) - theirs["world_from_camera"]).max() < 1e-8, (i, j)
        assert np.abs(bag.info["frames"][i]["world_from_camera"] - theirs["world_from_camera"]).max() < 1e-8, (i, j)
        stamps.append(ours["timestamp"])
    # Stamps 0.1 s apart per recorded frame (a frame's time is its colour or its depth stamp: 8 ms apart).
    for i, j in enumerate(frames):
        assert abs((stamps[i] - stamps[0]) - 0.1 * (j - frames[0])) < 0.009, (i, stamps[i])


def test_a_graph_built_from_a_bag_is_the_graph_built_from_its_folder(bag_build, tmp_path):
    ok("build", str(ICL), "--stride", "5", "--vlm", f"replay:{ICL_ANSWERS}", "--accept-foreign-answers", "--out", str(tmp_path / "folder"))
    ours = json.loads((bag_build / "graph.json").read_text())
    theirs = json.loads((tmp_path / "folder" / "graph.json").read_text())
    assert len(theirs["objects"]) == 5
    assert first_difference(ours, theirs) is None, first_difference(ours, theirs)


@pytest.mark.parametrize("name", sorted(BAD_BAGS))
def test_a_bad_bag_is_refused_with_a_message_naming_the_problem(bags, name, tmp_path):
    import zing3d

    pattern = re.compile(BAD_BAGS[name], re.IGNORECASE)

    def names_it(message: str) -> bool:
        # The bag's own name (truncated.mcap, unknown_schema.mcap) does not count.
        return bool(pattern.search(message.replace(bags[name].name, "BAG")))

    build = cli("build", str(bags[name]), "--vlm", f"replay:{ICL_ANSWERS}", "--out", str(tmp_path / "out"))
    inspect = cli("inspect", str(bags[name]))
    assert names_it(build.stderr), build.stderr
    assert names_it(inspect.stderr + inspect.stdout), inspect.stderr
    if name == "truncated":
        # What the intact chunks hold may be read, with a warning; a build may go on with a warning.
        try:
            warnings = zing3d.Dataset(bags[name]).info["warnings"]
            assert any(names_it(w) for w in warnings), warnings
        except zing3d.DatasetError as e:
            assert names_it(str(e)), e
    else:
        assert build.returncode != 0 and inspect.returncode != 0
        with pytest.raises(zing3d.DatasetError) as refused:
            zing3d.Dataset(bags[name])
        assert names_it(str(refused.value)), refused.value


def test_an_absent_depth_topic_is_refused_with_the_candidates(bags, tmp_path):
    out = cli("build", str(bags["icl_raw"]), "--depth-topic", "/nope", "--vlm", f"replay:{ICL_ANSWERS}", "--out", str(tmp_path / "out"))
    assert out.returncode != 0
    assert "/nope" in out.stderr and DEPTH_TOPIC in out.stderr, out.stderr


# --- MCAP marker output ---


def markers(path: pathlib.Path) -> Tuple[List[Any], Dict[str, Any]]:
    """The markers of the last MarkerArray of an exported MCAP and the graph its String holds; every
    message must decode."""
    arrays, graphs = [], []
    for topic, datatype, _, msg in messages(path):
        if topic == "/zing3d/markers":
            assert datatype == "visualization_msgs/msg/MarkerArray"
            arrays.append(msg)
        elif topic == "/zing3d/graph":
            assert datatype == "std_msgs/msg/String"
            graphs.append(json.loads(msg.data))
    assert arrays and graphs, path
    return list(arrays[-1].markers), graphs[-1]


def in_ns(found: List[Any], ns: str) -> List[Any]:
    """The markers of one namespace."""
    return [m for m in found if m.ns == ns]


def test_the_graph_exports_as_ros_markers(bag_build, tmp_path):
    graph = json.loads((bag_build / "graph.json").read_text())
    objects, rooms = graph["objects"], graph["rooms"]
    ok("export", str(bag_build / "graph.json"), "--to", "mcap", "--out", str(tmp_path / "g.mcap"))
    found, holds = markers(tmp_path / "g.mcap")
    assert len(holds["objects"]) == len(objects)
    assert len({(m.ns, m.id) for m in found}) == len(found)
    assert {m.header.frame_id for m in found} == {"map"}
    cubes = in_ns(found, "objects")
    assert len(cubes) == len(objects) and {m.type for m in cubes} == {1}
    for m in cubes:
        scale = [m.scale.x, m.scale.y, m.scale.z]
        assert all(math.isfinite(s) and s > 0 for s in scale), scale
        assert all(math.isfinite(v) for v in (m.pose.position.x, m.pose.position.y, m.pose.position.z))
    labels = in_ns(found, "labels")
    assert len(labels) == len(objects) and {m.type for m in labels} == {9}
    texts = [m.text for m in labels]
    assert all(any(o["label"] in t for t in texts) for o in objects), texts
    drawn = [e for e in graph["edges"] if any(p.get("status") != "contradicted" for p in e.get("predicate_details", [{}]))]
    assert drawn
    (lines,) = in_ns(found, "relations")
    assert lines.type == 5 and len(lines.points) == 2 * len(drawn)
    outlines = in_ns(found, "rooms")
    assert len(outlines) == len(rooms) and {m.type for m in outlines} == {4}
    assert all(len(m.points) >= 2 for m in outlines)
    assert not in_ns(found, "path")


def test_the_marker_export_takes_a_frame_id_and_draws_a_query_path(bag_build, tmp_path):
    import zing3d

    start = zing3d.Dataset(ICL, max_frames=1).info["frames"][0]["world_from_camera"][:3, 3]
    query = ok("query", str(bag_build / "graph.json"), "go near the lounge chair", "--pose", ",".join(f"{v:.6f}" for v in start), "--json")
    (tmp_path / "q.json").write_text(query.stdout)
    path = json.loads(query.stdout)["path"]
    assert len(path) >= 2
    ok("export", str(bag_build / "graph.json"), "--to", "mcap", "--out", str(tmp_path / "g.mcap"), "--query-result", str(tmp_path / "q.json"), "--frame-id", "world")
    found, _ = markers(tmp_path / "g.mcap")
    assert {m.header.frame_id for m in found} == {"world"}
    (line,) = in_ns(found, "path")
    assert line.type == 4
    drawn = np.array([[p.x, p.y, p.z] for p in line.points])
    assert drawn.shape == (len(path), 3) and np.abs(drawn - np.array(path)).max() < 1e-6


# --- A served session of a bag ---


@pytest.fixture()
def server(bags: Dict[str, pathlib.Path], tmp_path: pathlib.Path) -> Iterator[str]:
    """`zing3d serve` over the bags' folder with the reviewer answers; yields its base URL."""
    proc = subprocess.Popen(
        [*zing3d_cli(), "serve", "--port", "0", "--store", str(tmp_path / "store"), "--datasets", str(bags["icl_raw"].parent),
         "--vlm", f"replay:{ICL_ANSWERS}", "--accept-foreign-answers"],
        stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
        env={**os.environ, "ZING3D_CACHE_DIR": str(tmp_path / "cache")},
    )
    try:
        assert proc.stderr is not None
        for line in proc.stderr:
            if "listening on http://" in line:
                address = line.split("listening on http://", 1)[1].split("/", 1)[0].strip()
                break
        else:
            raise AssertionError("zing3d serve printed no address")
        # Keep reading its log so that it never blocks on a full pipe.
        threading.Thread(target=lambda: [None for _ in proc.stderr], daemon=True).start()  # type: ignore[union-attr]
        yield f"http://{address}"
    finally:
        proc.kill()
        proc.wait(timeout=30)


def http(method: str, url: str, body: Optional[Dict[str, Any]] = None) -> Tuple[int, Any]:
    """A JSON request: the status and the decoded body."""
    data = json.dumps(body).encode() if body is not None else None
    request = urllib.request.Request(url, data=data, method=method, headers={"Content-Type": "application/json"})
    try:
        with urllib.request.urlopen(request, timeout=60) as response:
            return response.status, json.loads(response.read() or b"null")
    except urllib.error.HTTPError as e:
        return e.code, json.loads(e.read() or b"null")


def test_a_served_session_of_a_bag_maps_its_frames_as_a_build_does(server, bag_build, tmp_path):
    status, refused = http("POST", f"{server}/api/v1/sessions", {"dataset": "icl_raw.mcap", "bag": {"depth_topic": "/nope"}})
    assert status == 422 and "/nope" in json.dumps(refused) and DEPTH_TOPIC in json.dumps(refused), refused
    status, session = http("POST", f"{server}/api/v1/sessions", {"dataset": "icl_raw.mcap", "bag": {"sync_tolerance_ms": 20}})
    assert status == 201, session
    url = f"{server}/api/v1/sessions/{session['id']}"
    deadline = time.monotonic() + 300
    summary: Dict[str, Any] = {}
    while time.monotonic() < deadline:
        _, summary = http("GET", url)
        if summary["state"] in ("done", "failed"):
            break
        time.sleep(0.5)
    assert summary["state"] == "done" and summary["frames_kept"] == 43, summary
    _, served = http("GET", f"{url}/graph")
    built = json.loads((bag_build / "graph.json").read_text())
    labels = lambda g: sorted((o["id"], o["label"]) for o in g["objects"])  # noqa: E731
    assert labels(served["graph"]) == labels(built)
    # The version's markers, in the bag's world frame unless another is asked for.
    for query, frame in (("", "map"), ("?frame_id=odom", "odom")):
        with urllib.request.urlopen(f"{url}/export/mcap{query}", timeout=60) as response:
            (tmp_path / "served.mcap").write_bytes(response.read())
        found, holds = markers(tmp_path / "served.mcap")
        assert {m.header.frame_id for m in found} == {frame}
        assert len(in_ns(found, "objects")) == len(built["objects"]) == len(holds["objects"])


def test_python_takes_a_bags_options_as_the_cli_does(bags):
    import zing3d

    with pytest.raises(zing3d.DatasetError) as refused:
        zing3d.Dataset(bags["icl_raw"], bag={"depth_topic": "/nope"})
    assert "/nope" in str(refused.value) and DEPTH_TOPIC in str(refused.value)
    # Depth 8 ms after colour: a 5 ms tolerance pairs nothing, and says which flag to raise.
    with pytest.raises(zing3d.DatasetError) as apart:
        zing3d.Dataset(bags["kitchen_offset_dropped"], bag={"sync_tolerance_ms": 5})
    assert "sync-tolerance" in str(apart.value)
    assert len(zing3d.Dataset(bags["kitchen_offset_dropped"], bag={"sync_tolerance_ms": 10})) == 27
    with pytest.raises(zing3d.ArgumentError):
        zing3d.Dataset(bags["icl_raw"], bag={"sync_tolerance_ms": "soon"})
    with pytest.raises(zing3d.ArgumentError) as typo:
        zing3d.Dataset(bags["icl_raw"], bag={"depht_topic": "/camera/depth"})
    assert "depht_topic" in str(typo.value)


def test_ros1_bags_and_sqlite_rosbag2_folders_are_refused_with_the_conversion(tmp_path):
    (tmp_path / "old.bag").write_bytes(b"#ROSBAG V2.0\n" + bytes(64))
    sqlite = tmp_path / "rosbag2_sqlite"
    sqlite.mkdir()
    (sqlite / "metadata.yaml").write_text("rosbag2_bagfile_information:\n  storage_identifier: sqlite3\n")
    (sqlite / "rosbag2_sqlite_0.db3").write_bytes(b"SQLite format 3\x00" + bytes(64))
    for path in (tmp_path / "old.bag", sqlite):
        out = cli("inspect", str(path))
        assert out.returncode != 0 and "convert" in out.stderr, out.stderr
    assert "SQLite" in cli("build", str(sqlite), "--vlm", f"replay:{ICL_ANSWERS}", "--out", str(tmp_path / "o")).stderr
