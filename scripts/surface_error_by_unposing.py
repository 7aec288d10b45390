"""Where a model's surface error lies: its |SDF| at the scan's surface, binned by how far its
mapping un-poses each point from where the nearest body vertex's weights put it, by the point's
distance to the body, and by how ambiguous its nearest body vertex is.

    python scripts/surface_error_by_unposing.py MODEL.pt --data data/tight [--against A.pt] [--every 8]

On the stored scan-surface points of every `--every`-th held-out frame (8000 per frame, where the
true SDF is 0), the model's |SDF| (the error Point2Surface measures, before meshing) and the
distance between each point un-posed with the model's blend weights and with its nearest posed
body vertex's weights (the mapping of ablation a). `--against` scores an ablation-(a) model on the
same points, bin by bin; "gap × share" is how much of the difference in mean |SDF| each bin holds (mm).
The same figures by distance from the point to the posed body, and by the ambiguity ratio: the
distance to the nearest vertex of another main bone (among the 64 nearest) ÷ that to the nearest
vertex (near 1: two bones equally near, as in the armpits or between the legs; inf: one bone
only). Then the joints of the points un-posed more than 5 mm off (the nearest vertex's largest weight).
"""

import argparse
import itertools
import sys
from pathlib import Path

import numpy as np
import torch

from ngif_train.body.smpl_tree import JOINT_NAMES
from ngif_train.cli_errors import run_cli
from ngif_train.data.layout import SubjectDir
from ngif_train.data.samples import FrameSamples
from ngif_train.errors import NgifError
from ngif_train.model.checkpoint import load_checkpoint
from ngif_train.model.neural_gif import NeuralGIF
from ngif_train.training.losses import unposing_squared
from ngif_train.training.nearest_weights import NearestBody

_BINS_MM = (0.0, 0.05, 0.2, 0.5, 1.0, 2.0, 5.0, 10.0, np.inf)
_BODY_BINS_MM = (0.0, 5.0, 10.0, 20.0, 30.0, 50.0, 80.0, np.inf)
_AMBIGUITY_BINS = (1.0, 1.25, 1.5, 2.0, 3.0, np.inf)
_NEIGHBOURS = 64


def _ambiguity(nearest: NearestBody, bone: np.ndarray, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """[N] each: distance to the nearest posed vertex, and the distance to the nearest one of
    another main bone (``bone`` [V]; inf if none of the nearest 64 is) ÷ that distance."""
    distance, index = nearest.tree.query(np.asarray(points, dtype=np.float64), k=_NEIGHBOURS, workers=-1)
    main = bone[index]
    other = np.where(main != main[:, :1], distance, np.inf).min(axis=1)
    return distance[:, 0], other / np.maximum(distance[:, 0], 1e-9)


def _surface_errors(model: NeuralGIF, against: NeuralGIF | None, subject: SubjectDir, every: int):
    """Per point of the held-out frames: un-posing error (mm), |SDF| of `model` and of `against`
    (mm, NaN without it), the nearest body vertex's main joint, the distance to the body (mm) and
    the ambiguity ratio (`_ambiguity`)."""
    body = subject.read_body()
    bone = body.weights.argmax(1)
    columns: list[list[np.ndarray]] = [[], [], [], [], [], []]
    for frame_id in subject.frames("test")[::every]:
        s = FrameSamples.load(subject.sample_path(frame_id))
        nearest = NearestBody(body, s.pose, s.transl)
        exact = nearest.weights(s.surface_points)
        pose, betas, transl, points, weights = (
            torch.tensor(a, dtype=torch.float32)[None]
            for a in (s.pose, s.betas, s.transl, s.surface_points, exact)
        )
        with torch.no_grad():
            q = model.query(points, pose, betas, transl)
            _, transforms = model.skeleton(pose, betas, transl)
            unposing = torch.sqrt(unposing_squared(points, q.weights, weights, transforms))[0]
            error = q.sdf[0].abs()
            other = torch.full_like(error, float("nan"))
            if against is not None:
                other = against.query(points, pose, betas, transl, weights=weights).sdf[0].abs()
        columns[0].append(1000 * unposing.numpy())
        columns[1].append(1000 * error.numpy())
        columns[2].append(1000 * other.numpy())
        columns[3].append(exact.argmax(1))
        gap, ambiguity = _ambiguity(nearest, bone, s.surface_points)
        columns[4].append(1000 * gap)
        columns[5].append(ambiguity)
    return tuple(np.concatenate(c) for c in columns)


def _table(name: str, key: np.ndarray, bins: tuple[float, ...], error: np.ndarray, other: np.ndarray) -> None:
    """Print mean |SDF| of the model (``error``) and of (a) (``other``) per bin of ``key``; the last
    bin holds its upper end too (inf)."""
    print(f"| {name} | share (%) | model SDF error (mm) | (a) SDF error (mm) | gap × share |")
    print("|---|---:|---:|---:|---:|")
    for low, high in itertools.pairwise(bins):
        closed = high == bins[-1]
        m = (key >= low) & ((key < high) | (closed & (key == high)))
        if m.any():
            mine, theirs, share = error[m].mean(), other[m].mean(), m.mean()
            gap = (mine - theirs) * share
            print(f"| {low:g}–{high:g} | {100 * share:.1f} | {mine:.3f} | {theirs:.3f} | {gap:.3f} |")


def _main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("model", type=Path, help="checkpoint (model.pt) with f_w")
    parser.add_argument("--data", type=Path, required=True, help="subject directory (its held-out frames)")
    parser.add_argument("--against", type=Path, help="an ablation-(a) checkpoint scored on the same points")
    parser.add_argument("--every", type=int, default=8, help="every k-th held-out frame (default 8)")
    args = parser.parse_args()
    model = load_checkpoint(args.model).model
    if model.skinning is None:
        raise NgifError(f"{args.model} has no f_w (ablation a un-poses with the nearest vertex itself)")
    against = None if args.against is None else load_checkpoint(args.against).model
    if against is not None and against.skinning is not None:
        raise NgifError(f"{args.against} has f_w; --against takes an ablation-(a) model")
    unposing, error, other, joint, body, ambiguity = _surface_errors(
        model, against, SubjectDir(args.data), args.every
    )
    print(f"{len(error)} scan-surface points; mean |SDF| {error.mean():.3f} mm, (a) {other.mean():.3f}")
    _table("un-posing error (mm)", unposing, _BINS_MM, error, other)
    _table("distance to the body (mm)", body, _BODY_BINS_MM, error, other)
    _table("other bone ÷ nearest vertex distance", ambiguity, _AMBIGUITY_BINS, error, other)
    names, counts = np.unique(joint[unposing > 5.0], return_counts=True)
    order = np.argsort(-counts)[:8]
    print("un-posed > 5 mm off, by joint:", ", ".join(f"{JOINT_NAMES[names[i]]} {counts[i]}" for i in order))


if __name__ == "__main__":
    sys.exit(run_cli("surface_error_by_unposing", _main))
