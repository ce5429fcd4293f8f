"""What the Python layer costs: ``Mapper.add_frame`` per 640x480 frame beyond the engine's own work,
and ``SceneGraph.points`` on a 100,000-point object. Prints the figures; run it after installing the
package (``pip install ./crates/zing3d-python``):

    python crates/zing3d-python/benches/overhead.py [--frames 300]

``add_frame`` is timed with no chunk mapped, so what is measured is the call itself: the arrays checked,
read where they lie and copied once into the frame the engine owns. "streaming" hands chunks of 10 to
the worker, which drops them at once (a replay folder without answers), so frame buffers are reused
as after mapped chunks; "first touch" keeps every frame in fresh memory (the first frames of a stream),
where page faults of the new memory cost most.
Then the same frames are mapped in chunks of 10 with the simulated VLM, for the engine's own time per
frame beside it (from the chunk records). ``points`` fills its numpy array straight from the graph's
cloud: one copy, into numpy's memory, no Rust-side intermediate.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import tempfile
import time
import warnings

import numpy as np

import zing3d


def percentile(xs, q):
    xs = sorted(xs)
    return xs[min(len(xs) - 1, int(q * len(xs)))]


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--frames", type=int, default=300)
    args = parser.parse_args()
    tmp = tempfile.mkdtemp(prefix="zing3d-bench-")
    scene = zing3d.synth(f"{tmp}/scene", seed=1, rooms=2, frames=40, progress=False)
    ds = zing3d.Dataset(scene.path)
    frames = [ds[i] for i in range(len(ds))]
    k = ds.intrinsics
    print(f"# zing3d {zing3d.__version__}: Python overhead ({k.width}x{k.height} frames)")

    # add_frame alone, float32 metres and uint16 millimetres, in two regimes:
    # - streaming: chunks of 10 handed to the worker and dropped at once (a replay folder without
    #   answers fails each chunk at once), so frame buffers are recycled as after mapped chunks;
    # - first touch: chunks too long to fill, every frame kept in fresh memory (the first frames of
    #   a stream, before any chunk is done).
    empty_replay = f"{tmp}/no-answers"
    os.makedirs(empty_replay)
    for regime, chunk in [("streaming", 10), ("first touch", 10**9)]:
        for label, depth_of in [
            ("float32 depth", lambda f: f["depth"]),
            ("uint16 depth", lambda f: (f["depth"] * 1000).astype(np.uint16)),
        ]:
            mapper = zing3d.Mapper(k, vlm=f"replay:{empty_replay}", chunk=chunk, world_up="z")
            inputs = [(f["color"], depth_of(f), f["world_from_camera"]) for f in frames]
            times = []
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                for i in range(args.frames):
                    color, depth, pose = inputs[i % len(inputs)]
                    t = time.perf_counter()
                    mapper.add_frame(color, depth, pose, depth_scale=1000.0 if depth.dtype == np.uint16 else None)
                    times.append((time.perf_counter() - t) * 1e3)
                mapper.finish()
            print(
                f"add_frame, {regime}, {label}: median {statistics.median(times):.3f} ms, "
                f"p90 {percentile(times, 0.9):.3f} ms per frame ({args.frames} calls)"
            )
            del mapper

    # The engine's own time per frame on the same frames (chunks of 10, simulated VLM).
    mapper = zing3d.Mapper(k, vlm="sim", sim_dataset=scene.path, chunk=10, world_up="z")
    t = time.perf_counter()
    for f in frames:
        mapper.add_frame(f["color"], f["depth"], f["world_from_camera"], name=f["name"])
    mapper.finish()
    wall = time.perf_counter() - t
    engine_ms = [
        sum(v for k, v in r["mapping"]["timings"].items() if k.endswith("_s")) * 1e3 / len(r["frames"])
        for r in mapper.chunks
        if r.get("mapping")
    ]
    print(
        f"mapping the same {len(frames)} frames: engine median {statistics.median(engine_ms):.1f} ms per frame, "
        f"stream wall {wall * 1e3 / len(frames):.1f} ms per frame"
    )

    # points() on a 100,000-point object.
    graph = mapper.graph()
    data = json.loads(graph.to_json(clouds=True))
    data["config"]["max_points_per_object"] = 200_000
    rng = np.random.default_rng(0)
    o = data["objects"][0]
    pts = rng.uniform(o["bbox"]["min"], o["bbox"]["max"], size=(100_000, 3)).astype(np.float32)
    o["cloud"] = {"num_points": 100_000, "points": pts.reshape(-1).tolist(), "colors": [128] * 300_000}
    big = zing3d.SceneGraph.from_json(json.dumps(data))
    n = len(big.points(o["id"]))
    times = []
    for _ in range(200):
        t = time.perf_counter()
        big.points(o["id"])
        times.append((time.perf_counter() - t) * 1e6)
    print(f"points() on a {n}-point object: median {statistics.median(times):.0f} us, p90 {percentile(times, 0.9):.0f} us ({n * 12 / 1e6:.1f} MB)")


if __name__ == "__main__":
    main()
