"""Render a served model on the viewer's presets beside the ground truth, and score each.

    python scripts/render_presets.py MODEL.onnx GARMENT OUT.png [--resolution 256] [--coat MM]
    python scripts/render_presets.py MODEL.onnx none OUT.png --presets Walk --betas 0 -2 2 0,2 0,0,3

Meshes each preset (default: T-pose, A-pose, Walk, Wave, Sit) through the server's own pipeline
for each body shape (``--betas``: comma-separated leading components, the rest 0; default the mean
shape), builds the synthetic subject's scan of the same pose and shape (GARMENT: dress, tight or
none; its parts coated ``--coat`` mm, as the model's training scans were) and prints the metrics
of docs/metrics.md for each; OUT.png shows truth and model side by side, front and side views.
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
from ngif_train.body.parts import body_parts
from ngif_train.evaluation.metrics import evaluate_meshes
from ngif_train.synth.motions import PRESET_NAMES, preset_pose
from ngif_train.synth.scan import COAT
from ngif_train.synth.subject import GARMENTS, scan_frame
from ngif_train.viz.render import render_views


def _betas(text: str) -> np.ndarray:
    """``"2"`` or ``"0,-2,1"``: the leading shape components, the rest 0."""
    values = [float(v) for v in text.split(",")]
    if not 1 <= len(values) <= 10 or not np.isfinite(values).all():
        raise argparse.ArgumentTypeError(f"1 to 10 finite numbers separated by commas, got {text!r}")
    return np.pad(np.asarray(values), (0, 10 - len(values)))


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("model", type=Path)
    p.add_argument("garment", choices=GARMENTS)
    p.add_argument("out", type=Path)
    p.add_argument("--resolution", type=int, default=256)
    p.add_argument("--presets", nargs="+", choices=PRESET_NAMES, default=list(PRESET_NAMES))
    p.add_argument("--betas", nargs="+", type=_betas, default=[np.zeros(10)], metavar="B1[,B2,…]")
    p.add_argument("--coat", type=float, default=1000 * COAT, metavar="MM", help="the scans' coat, mm")
    args = p.parse_args()
    model, info = read_model(args.model)
    runtime = ModelRuntime(model, info, threads=2, chunk_points=16384)
    meshes, titles = [], []
    for betas in args.betas:
        body = load_mannequin(betas)
        parts = body_parts(body.faces)
        shape = "β " + ",".join(f"{b:g}" for b in np.trim_zeros(betas, "b")) if betas.any() else "mean shape"
        for name in args.presets:
            pose = preset_pose(name)
            served = Body.of(pose.tolist(), betas.tolist(), [0.0] * 3)
            surface, _ = Meshing(args.resolution).surface(
                runtime, served, "mesh", Deadline(math.inf), StageTimer()
            )
            mesh = trimesh.Trimesh(surface.mesh.vertices, surface.mesh.faces, process=False)
            truth = scan_frame(body, parts, pose, np.zeros(3), args.garment, seed=0, coat=args.coat / 1000)
            m = evaluate_meshes(mesh, truth)
            print(
                f"{name:7s} {shape:14s} P2S {m.p2s_mm:5.2f} mm  IoU {m.iou:.3f}  F@1cm {m.fscore:5.1f} %  "
                f"ghost {m.ghost_pct:4.2f} % / {m.ghost_components} parts"
            )
            label = name if len(args.betas) == 1 else f"{name}, {shape}"
            meshes += [truth, mesh]
            titles += [f"{label}: truth", f"{label}: model"]
    render_views(meshes, args.out, views=("front", "side"), titles=titles)
    print(f"render_presets: wrote {args.out}")


if __name__ == "__main__":
    main()
