"""Build, query and plot a 3D scene graph from Python, offline (paste it into a notebook cell).

    pip install "./crates/zing3d-python[all]"
    python examples/python/quickstart.py [--out DIR]

It renders a small synthetic two-room scene, builds its graph with the simulated VLM (no network, no
key), scores it against the scene's exact truth, asks "go near the sofa" from a robot pose, and draws
the rooms, objects, relations and the path top-down into DIR/quickstart.png. Swap `vlm="sim"` for
`vlm="gemini"` (with GEMINI_API_KEY set) and the scene for your own dataset folder to map real data.
"""

import argparse
import os

import matplotlib

matplotlib.use("Agg")  # in a notebook, leave this out and the figure shows inline
import matplotlib.pyplot as plt

import zing3d

parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
parser.add_argument("--out", default="zing3d-quickstart", help="output folder (default: ./zing3d-quickstart)")
args = parser.parse_args()

scene = zing3d.synth(os.path.join(args.out, "scene"), seed=1, rooms=2, frames=60)
graph = zing3d.build(scene.path, vlm="sim", out=os.path.join(args.out, "build"))
print(graph)
for room in graph.rooms:
    labels = [graph.object(i).label for i in room.objects]
    print(f"  {room.name}: {', '.join(labels)}")

score = zing3d.evaluate(graph, truth=scene.truth)
print(f"node precision {score['node_precision']:.3f}, recall {score['recall']:.3f}, duplicates {score['duplicates']}")

answer = graph.query("go near the sofa", pose=[1.0, 1.0, 1.2])
print(answer)

sofa = graph.object(answer.goal_id)
print(f"{sofa.label}: centroid {sofa.centroid.round(2)}, {len(graph.points(sofa.id))} points")

fig, ax = plt.subplots(figsize=(10, 6))
graph.plot(ax=ax, query=answer)
figure = os.path.join(args.out, "quickstart.png")
fig.savefig(figure, dpi=120, bbox_inches="tight")
print(f"figure: {figure}\nviewer: {os.path.join(graph.out_dir, 'index.html')}")
