#!/usr/bin/env python3
"""Streams a recorded RGB-D folder to `zing3d serve`, frame by frame, as a robot would (see README.md).

  python3 examples/stream_dataset.py --server http://127.0.0.1:8080 DATASET_DIR --stride 5 --world-up=0,-1,0

Reads the Open3D / ICL-NUIM layout: image/NNNNN.jpg (or .png), depth/NNNNN.png (16-bit, millimetres) and an
Open3D trajectory.log (world_from_camera, OpenCV camera axes, metres) in the folder or a sub-folder of it.
For a robot, replace read_frames(); the rest stays. Needs `pip install requests`.
"""
import argparse, itertools, json, os, struct, sys, time
from pathlib import Path

import requests


def read_frames(root):
    """Yields (name, colour file bytes, 16-bit depth PNG bytes, world_from_camera 4x4 row-major)."""
    root = Path(root)
    log = next(p for p in [root / "trajectory.log", *sorted(root.glob("*/trajectory.log"))] if p.is_file())
    rows = [[float(v) for v in line.split()] for line in log.read_text().splitlines() if line.strip()]
    poses = {int(rows[i][0]): rows[i + 1:i + 5] for i in range(0, len(rows), 5)}  # "i j n" + 4 rows
    colors = sorted(p for p in (root / "image").iterdir() if p.suffix.lower() in (".jpg", ".jpeg", ".png"))
    for i, (color, depth) in enumerate(zip(colors, sorted((root / "depth").glob("*.png")))):
        yield depth.stem, color.read_bytes(), depth.read_bytes(), poses[i]


def call(http, method, url, **kw):
    """One request, retried on connection errors, 5xx and 429 (after its Retry-After); JSON back."""
    for attempt in range(10):
        try:
            r = http.request(method, url, timeout=60, **kw)
            if r.status_code < 500 and r.status_code != 429:
                if not r.ok:
                    sys.exit(f"{method} {url}: {r.status_code} {r.text}")
                return r.json()
            wait, why = float(r.headers.get("Retry-After", 2 ** min(attempt, 4))), f"{r.status_code}"
        except (requests.ConnectionError, requests.Timeout) as e:
            wait, why = 2 ** min(attempt, 4), type(e).__name__
        print(f"\n{method} {url}: {why}, retrying in {wait:.1f} s", file=sys.stderr)
        time.sleep(wait)
    sys.exit(f"{method} {url}: gave up after 10 tries")


def main():
    a = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    a.add_argument("dataset", help="the recorded folder (replace read_frames for another source)")
    a.add_argument("--server", default="http://127.0.0.1:8080", help="where `zing3d serve` listens")
    a.add_argument("--token", default=os.environ.get("ZING3D_TOKEN"), help="default: $ZING3D_TOKEN")
    a.add_argument("--stride", type=int, default=1, help="the server keeps every n-th frame")
    a.add_argument("--chunk", type=int, default=10, help="kept frames per VLM call")
    a.add_argument("--name", help="the session's name (default: the folder's)")
    a.add_argument("--fx", type=float, default=525.0, help="focal length x, pixels (PrimeSense default)")
    a.add_argument("--fy", type=float, default=525.0, help="focal length y, pixels")
    a.add_argument("--cx", type=float, default=319.5, help="principal point x, pixels")
    a.add_argument("--cy", type=float, default=239.5, help="principal point y, pixels")
    a.add_argument("--world-up", default="0,0,1", help="x,y,z, e.g. --world-up=0,-1,0 (see zing3d inspect)")
    args = a.parse_args()
    api, http = args.server.rstrip("/") + "/api/v1", requests.Session()
    if args.token:
        http.headers["Authorization"] = f"Bearer {args.token}"

    frames = read_frames(args.dataset)
    first = next(frames)
    width, height = struct.unpack(">II", first[2][16:24])  # the size, from the first depth PNG's header
    camera = dict(width=width, height=height, fx=args.fx, fy=args.fy, cx=args.cx, cy=args.cy)
    session = call(http, "POST", f"{api}/sessions", json=dict(
        name=args.name or Path(args.dataset).resolve().name, intrinsics=camera, chunk_size=args.chunk,
        stride=args.stride, world_up=[float(v) for v in args.world_up.split(",")]))
    sid = session["id"]
    print(f"session {sid}")
    # seq is the frame's place in the stream: a retried frame the server already has is acknowledged again.
    for seq, (name, color, depth, pose) in enumerate(itertools.chain([first], frames)):
        r = call(http, "POST", f"{api}/sessions/{sid}/frames", files=dict(
            color=("color", color), depth=("depth.png", depth, "image/png"),
            pose=(None, json.dumps(pose)), name=(None, name), seq=(None, str(seq))))
        print(f"\rframe {seq} {name}: kept={r.get('kept')} chunk={r.get('chunk')}", end="", flush=True)

    call(http, "POST", f"{api}/sessions/{sid}/finish")
    while (s := call(http, "GET", f"{api}/sessions/{sid}"))["state"] not in ("done", "failed"):
        print(f"\r{s['state']}: chunks {s['chunks_applied']} applied, {s['chunks_failed']} failed of "
              f"{s['chunks_total']}, {s['objects']} objects   ", end="", flush=True)
        time.sleep(0.5)
    print(f"\n{s['state']}: {s['objects']} objects, {s['rooms']} rooms, {s['relations']} relations "
          f"({s['chunks_failed']} chunks failed)")
    print(f"graph: {api}/sessions/{sid}/graph  (exports: .../export/json|graphml|ply)")
    print(f"viewer: {args.server.rstrip('/')}/?session={sid}" + ("#token=YOUR_TOKEN" if args.token else ""))
    sys.exit(0 if s["state"] == "done" else 1)


if __name__ == "__main__":
    main()
