"""Blend weights of every training sample under a frozen f_w, computed once instead of every step.

Where a stage leaves f_w frozen (stages 2–4 of the default recipe), a sample's blend weights are a
fixed function of the sample and its frame's pose, yet each step would recompute them: f_w and the
skinning prior (the anchor prior's (N × 1024) kernel most of all) took two thirds of a stage-2 step of
the dress recipe. The cache evaluates them once per sample for every point set a step draws from
(the SDF samples, the surface points, the box points), keyed by a fingerprint of f_w and the prior;
a stage that trains f_w drops it, and a changed f_w recomputes it. Filling it costs one f_w
evaluation per sample, a step without it one per drawn point, so it is filled only where the
frozen steps ahead draw more points than the sets hold (the dress recipe: 154 M draws from 53 M
samples; a 3000-step fine-tune: 18 M, which the cache would slow). Memory: 24 float32 per sample
(the dress library: 5.1 GB); `train.cache_weights: false` switches it off.
"""

import hashlib

import torch
from tqdm import tqdm

from ngif_train.model.neural_gif import NeuralGIF
from ngif_train.training.config import StageConfig, TrainConfig
from ngif_train.training.dataset import QUERY_SETS, TrainingData

_CHUNK = 1024  # points per f_w call while filling the cache: the anchor prior's (N × 1024) kernel
# stays in the CPU's caches (2.5-3x faster per frame than 16 384-point calls, which are memory-bound)


def uses_cache(model: NeuralGIF, stage: StageConfig, train: TrainConfig) -> bool:
    """Whether `stage` reads its samples' blend weights from the cache: f_w exists, stays frozen,
    and no loss of the stage needs more of it than its weights (the residual loss needs f_w's
    residual)."""
    return (
        train.cache_weights
        and model.skinning is not None
        and "skinning" not in stage.train
        and not stage.losses.residual
    )


def pays_off(steps_ahead: int, train: TrainConfig, data: TrainingData) -> bool:
    """Whether `steps_ahead` steps with f_w frozen draw more points than filling the cache evaluates."""
    return steps_ahead * train.frames_per_step * train.query_points_per_frame > data.query_points


def cache_for_stage(
    model: NeuralGIF, data: TrainingData, steps_ahead: int, train: TrainConfig, progress: bool = True
) -> None:
    """Before a stage that `uses_cache`, with `steps_ahead` frozen steps to go: keep a cache that
    holds the current f_w's weights, fill one where it pays off, drop it otherwise."""
    key = mapping_fingerprint(model)
    if data.weights_key == key:
        return
    if pays_off(steps_ahead, train, data):
        _fill(model, data, key, progress)
    else:
        data.drop_weights()


def mapping_fingerprint(model: NeuralGIF) -> str:
    """A digest of everything the blend weights depend on: f_w's parameters and the priors' buffers."""
    digest = hashlib.sha1()
    for module in (model.skinning, model.prior, model.anchor_prior):
        if module is None:
            continue
        for name, tensor in (*module.named_parameters(), *module.named_buffers()):
            digest.update(name.encode())
            digest.update(tensor.detach().contiguous().cpu().numpy().tobytes())
    return digest.hexdigest()


def fill_weight_cache(model: NeuralGIF, data: TrainingData, progress: bool = True) -> bool:
    """Make `data`'s cached blend weights those of `model`'s current f_w; False when they already
    were (nothing computed)."""
    key = mapping_fingerprint(model)
    if data.weights_key == key:
        return False
    _fill(model, data, key, progress)
    return True


@torch.no_grad()
def _fill(model: NeuralGIF, data: TrainingData, key: str, progress: bool) -> None:
    """Compute the weights of every query point set under `model`'s f_w, whose fingerprint is `key`."""
    data.drop_weights()
    sets = [data.sets[name] for name in QUERY_SETS if name in data.sets]
    frames = len(data.frame_ids)
    joints, transforms = model.skeleton(data.pose, data.betas, data.transl)
    with tqdm(total=frames * len(sets), disable=not progress, desc="caching f_w", mininterval=1.0) as bar:
        for point_set in sets:
            points = point_set.arrays["points"]
            out = torch.empty(*points.shape[:2], joints.shape[1], dtype=points.dtype)
            for f in range(frames):
                for start in range(0, points.shape[1], _CHUNK):
                    chunk = slice(start, start + _CHUNK)
                    out[f, chunk] = model.blend_weights(
                        points[f : f + 1, chunk],
                        joints[f : f + 1],
                        transforms[f : f + 1],
                        data.betas[f : f + 1],
                    )[0]
                bar.update(1)
            point_set.arrays["weights"] = out
    data.weights_key = key
