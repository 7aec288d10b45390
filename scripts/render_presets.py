"""Render a served model on the viewer's presets beside the ground truth, and score each.

    python scripts/render_presets.py MODEL.onnx GARMENT OUT.png [--resolution 256]

Meshes each preset (T-pose, A-pose, Walk, Wave, Sit) through the server's own pipeline, builds the
synthetic subject's scan of the same pose (GARMENT: dress, tight or none) and prints the metrics
of docs/metrics.md per preset; OUT.png shows truth and model side by side, front and side views.
"""

import argparse
import math
from pathlib import Path

import numpy as np
import trimesh

from ngif_serve.engine.model_file import read_model
from ngif_serve.engine.pipeline import Meshing
from ngif_serve.engine.runtime import Body, ModelRuntime
from ngif_serve.engine.timing import Deadline, StageTimer
from ngif_train.body.mannequin import load_mannequin
from ngif_train.evaluation.metrics import evaluate_meshes
from ngif_train.synth.motions import PRESET_NAMES, preset_pose
from ngif_train.synth.scan import body_parts
from ngif_train.synth.subject import GARMENTS, scan_frame
from ngif_train.viz.render import render_views


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("model", type=Path)
    p.add_argument("garment", choices=GARMENTS)
    p.add_argument("out", type=Path)
    p.add_argument("--resolution", type=int, default=256)
    args = p.parse_args()
    model, info = read_model(args.model)
    runtime = ModelRuntime(model, info, threads=2, chunk_points=16384)
    body = load_mannequin()
    parts = body_parts(body.faces)
    meshes, titles = [], []
    for name in PRESET_NAMES:
        pose = preset_pose(name)
        served = Body.of(pose.tolist(), [0.0] * 10, [0.0] * 3)
        surface, _ = Meshing(args.resolution).surface(
            runtime, served, "mesh", Deadline(math.inf), StageTimer()
        )
        served_mesh = surface.mesh
        mesh = trimesh.Trimesh(served_mesh.vertices, served_mesh.faces, process=False)
        truth = scan_frame(body, parts, pose, np.zeros(3), args.garment, seed=0)
        m = evaluate_meshes(mesh, truth)
        print(
            f"{name:7s} P2S {m.p2s_mm:5.2f} mm  IoU {m.iou:.3f}  F@1cm {m.fscore:5.1f} %  "
            f"ghost {m.ghost_pct:4.2f} % / {m.ghost_components} parts"
        )
        meshes += [truth, mesh]
        titles += [f"{name}: truth", f"{name}: model"]
    render_views(meshes, args.out, views=("front", "side"), titles=titles)
    print(f"render_presets: wrote {args.out}")


if __name__ == "__main__":
    main()
