"""How far a model's mapping un-poses the body from where its own skinning weights put it.

    python scripts/unposing_error.py MODEL.pt [MODEL.pt ...] --data data/dress [--every 4]

On 4000 area-uniform points of the posed body per frame (every `--every`-th frame of the held-out
and out-of-distribution sequences), the distance between each point un-posed with the model's
blend weights (its prior and f_w) and with the body's own weights, and the same with the prior
alone (f_w's residual left out): mean, median, 90th and 99th percentile in mm. The geometric
error of the canonical mapping that the `unposing` loss trains (docs/training.md).
"""

import argparse
import sys
from pathlib import Path

import numpy as np
import torch

from ngif_train.cli_errors import run_cli
from ngif_train.data.layout import SubjectDir
from ngif_train.data.prepare import body_samples
from ngif_train.errors import NgifError
from ngif_train.model.checkpoint import load_checkpoint
from ngif_train.model.neural_gif import NeuralGIF
from ngif_train.training.losses import unposing_squared


def _posed_body_points(subject: SubjectDir, every: int, rng: np.random.Generator):
    """Per held-out frame: pose, betas, transl, body points (1, K, 3) and their weights (1, K, 24)."""
    params, body = subject.read_params(), subject.read_body()
    for frame_id in subject.frames("test")[::every] + subject.frames("ood")[::every]:
        i = params.index(frame_id)
        posed, _ = body.pose(params.poses[i], params.trans[i])
        points, weights = body_samples(body, posed[0], 4000, rng)
        arrays = (params.poses[i], params.betas[i], params.trans[i], points, weights)
        yield tuple(torch.tensor(a, dtype=torch.float32)[None] for a in arrays)


def _errors(model: NeuralGIF, frames: list, prior_only: bool) -> np.ndarray:
    out = []
    with torch.no_grad():
        for pose, betas, transl, points, weights in frames:
            joints, transforms = model.skeleton(pose, betas, transl)
            if prior_only:
                blend = model.prior_weights(points, transforms, betas)
            else:
                blend = model.blend_weights(points, joints, transforms, betas)
            out.append(1000 * torch.sqrt(unposing_squared(points, blend, weights, transforms))[0].numpy())
    return np.concatenate(out)


def _row(name: str, e: np.ndarray) -> str:
    p50, p90, p99 = np.percentile(e, [50, 90, 99])
    return f"| {name} | {e.mean():.2f} | {p50:.2f} | {p90:.2f} | {p99:.2f} |"


def _main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("models", type=Path, nargs="+", help="checkpoints (model.pt) with f_w")
    parser.add_argument("--data", type=Path, required=True, help="subject directory (its held-out frames)")
    parser.add_argument("--every", type=int, default=4, help="every k-th held-out frame (default 4)")
    args = parser.parse_args()
    torch.set_num_threads(1)
    models = [(path, load_checkpoint(path).model) for path in args.models]
    for path, model in models:
        if model.skinning is None:
            raise NgifError(f"{path} has no f_w (ablation a un-poses exactly)")
    frames = list(_posed_body_points(SubjectDir(args.data), args.every, np.random.default_rng(0)))
    print(f"{len(frames)} frames × 4000 body points; distance to the exact un-posing, mm")
    print("| mapping | mean | median | p90 | p99 |\n|---|---:|---:|---:|---:|")
    first_path, first = models[0]
    if first.anchor_prior is not None or first.prior is not None:
        print(_row(f"{first_path}: its prior alone", _errors(first, frames, prior_only=True)))
    for path, model in models:
        print(_row(f"{path}", _errors(model, frames, prior_only=False)))


if __name__ == "__main__":
    sys.exit(run_cli("unposing_error", _main))
