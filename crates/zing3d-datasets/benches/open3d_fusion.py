"""The Open3D baseline of the fusion benchmark (`cargo bench -p zing3d-datasets --bench fusion`).

The same work as the Rust bench's fused path, in Open3D: every 7-Scenes frame turned into a
coloured cloud with `PointCloud.create_from_rgbd_image` (depth in millimetres, truncated at the
bench's maximum depth, transformed to the world by the frame's pose) and downsampled on its own with
`voxel_down_sample`. Images are decoded before timing starts, as in the Rust bench.

    python3 open3d_fusion.py <7scenes folder> <voxel m> <max depth m> [max frames]

Prints one JSON line: {"open3d": version, "frames": n, "wall_s": median seconds, "fps": frames/s,
"points": points before downsampling, "voxels": points after}. Exits 3 when open3d cannot be
imported: `pip install open3d` (0.20 was measured), which on Debian also needs `libusb-1.0-0`.
"""

import json
import statistics
import sys
import time
from pathlib import Path

REPETITIONS = 7


def main() -> int:
    try:
        import numpy as np
        import open3d as o3d
    except ImportError as e:
        print(f"open3d baseline skipped: {e}", file=sys.stderr)
        return 3
    root = Path(sys.argv[1])
    voxel_m = float(sys.argv[2])
    max_depth_m = float(sys.argv[3])
    max_frames = int(sys.argv[4]) if len(sys.argv) > 4 else None
    frames_dir = root / "frames" if (root / "frames").is_dir() else root
    stems = sorted(p.name[: -len(".depth.png")] for p in frames_dir.glob("frame-*.depth.png"))
    if max_frames is not None:
        stems = stems[:max_frames]
    if not stems:
        print(f"no frames in {frames_dir}", file=sys.stderr)
        return 1
    k = np.loadtxt(root / "camera-intrinsics.txt") if (root / "camera-intrinsics.txt").is_file() else None
    fx, fy, cx, cy = (585.0, 585.0, 320.0, 240.0) if k is None else (k[0, 0], k[1, 1], k[0, 2], k[1, 2])
    frames = []
    for stem in stems:
        depth = o3d.io.read_image(str(frames_dir / f"{stem}.depth.png"))
        color = o3d.io.read_image(str(frames_dir / f"{stem}.color.jpg"))
        world_from_camera = np.loadtxt(frames_dir / f"{stem}.pose.txt")
        frames.append((color, depth, np.linalg.inv(world_from_camera)))
    w, h = np.asarray(frames[0][1]).shape[1], np.asarray(frames[0][1]).shape[0]
    intrinsic = o3d.camera.PinholeCameraIntrinsic(w, h, fx, fy, cx, cy)

    def run():
        points = voxels = 0
        for color, depth, camera_from_world in frames:
            rgbd = o3d.geometry.RGBDImage.create_from_color_and_depth(
                color, depth, depth_scale=1000.0, depth_trunc=max_depth_m, convert_rgb_to_intensity=False
            )
            cloud = o3d.geometry.PointCloud.create_from_rgbd_image(rgbd, intrinsic, camera_from_world)
            down = cloud.voxel_down_sample(voxel_m)
            points += len(cloud.points)
            voxels += len(down.points)
        return points, voxels

    times = []
    counts = (0, 0)
    for _ in range(REPETITIONS):
        t = time.perf_counter()
        counts = run()
        times.append(time.perf_counter() - t)
    wall_s = statistics.median(times)
    print(
        json.dumps(
            {
                "open3d": o3d.__version__,
                "frames": len(frames),
                "wall_s": wall_s,
                "fps": len(frames) / wall_s,
                "points": counts[0],
                "voxels": counts[1],
            }
        )
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
