"""The loss terms of one training step (definitions in `LossWeights` and docs/training.md)."""

import torch

from ngif_train.model.affine import unpose
from ngif_train.model.neural_gif import NeuralGIF
from ngif_train.training.config import StageConfig, TrainConfig
from ngif_train.training.dataset import Batch

_DISTANCE_EPS = 1e-6  # m: keeps the gradient of the un-posing distance finite where it is zero


def step_losses(
    model: NeuralGIF, batch: Batch, stage: StageConfig, train: TrainConfig
) -> dict[str, torch.Tensor]:
    """Each loss term with a positive weight in `stage`, unweighted, keyed by its name."""
    w = stage.losses
    terms: dict[str, torch.Tensor] = {}
    if w.queries_fields() or w.skinning_free or w.residual:
        _point_losses(model, batch, stage, train, terms)
    if w.skinning or w.canonical or w.unposing:
        joints, transforms = model.skeleton(batch.pose, batch.betas, batch.transl)
        weights = model.blend_weights(batch.body_points, joints, transforms, batch.betas)
        if w.skinning:
            terms["skinning"] = ((weights - batch.body_weights) ** 2).sum(-1).mean()
        if w.canonical or w.unposing:
            squared = unposing_squared(batch.body_points, weights, batch.body_weights, transforms)
            if w.canonical:
                terms["canonical"] = squared.mean()
            if w.unposing:
                terms["unposing"] = torch.sqrt(squared + _DISTANCE_EPS**2).mean()
    return terms


def unposing_squared(
    points: torch.Tensor, weights: torch.Tensor, true_weights: torch.Tensor, transforms: torch.Tensor
) -> torch.Tensor:
    """Squared distance (B, K) between posed points (B, K, 3) un-posed with blend `weights` and with
    their `true_weights` (B, K, 24), under joint transforms (B, 24, 4, 4)."""
    mapped, _ = unpose(points, weights, transforms)
    target, _ = unpose(points, true_weights, transforms)
    return ((mapped - target) ** 2).sum(-1)


def _point_losses(
    model: NeuralGIF, batch: Batch, stage: StageConfig, train: TrainConfig, terms: dict[str, torch.Tensor]
) -> None:
    w = stage.losses
    if not w.queries_fields():  # f_w alone (stage 1)
        joints, transforms = model.skeleton(batch.pose, batch.betas, batch.transl)
        weights, residual = model.skinning_weights(batch.points, joints, transforms, batch.betas)
        if w.skinning_free:
            terms["skinning_free"] = _diffused_error(weights, batch)
        if w.residual:
            terms["residual"] = _square_mean(residual)
        return
    q = model.query(
        batch.points,
        batch.pose,
        batch.betas,
        batch.transl,
        weights=batch.nearest_weights if model.skinning is None else batch.cached_weights,
        displacement=stage.displacement,
        normals=bool(w.normals),
        gate=False,
    )
    if w.sdf:
        terms["sdf"] = sdf_l1(q.sdf, batch.sdf, stage.sdf_falloff)
    if w.sdf_clamped:
        terms["sdf_clamped"] = clamped_l1(q.sdf, batch.sdf, stage.sdf_clamp)
    if w.skinning_free:
        terms["skinning_free"] = _diffused_error(q.weights, batch)
    if w.residual:
        terms["residual"] = _square_mean(q.residual)
    if w.displacement:
        delta = torch.zeros_like(q.canonical) if q.delta is None else q.delta
        terms["displacement"] = (delta**2).sum(-1).mean()
    if w.normals:
        assert q.normals is not None
        band = (batch.sdf.abs() < train.normal_band).to(q.sdf.dtype)
        cosine = (q.normals * batch.normals).sum(-1)
        terms["normals"] = ((1.0 - cosine) * band).sum() / band.sum().clamp_min(1.0)


def sdf_l1(predicted: torch.Tensor, true: torch.Tensor, falloff: float | None) -> torch.Tensor:
    """Mean |d − d*|, or with a `falloff` τ the mean weighed by min(1, τ/|d*|) (normalised by the
    weights' sum): samples within τ of the surface count fully, farther ones as τ/|d*|, so free space
    that f_CSDF cannot fit (folds of the un-posing) draws less of its capacity from the surface."""
    error = (predicted - true).abs()
    if falloff is None:
        return error.mean()
    weight = (falloff / true.abs().clamp_min(falloff)).detach()
    return (error * weight).sum() / weight.sum()


def clamped_l1(predicted: torch.Tensor, true: torch.Tensor, clamp: float) -> torch.Tensor:
    """Mean |clamp(d, ±c) − clamp(d*, ±c)|: zero wherever both lie beyond c on the same side."""
    return (predicted.clamp(-clamp, clamp) - true.clamp(-clamp, clamp)).abs().mean()


def _square_mean(residual: torch.Tensor | None) -> torch.Tensor:
    """Mean square of f_w's residual logits on the skinning prior."""
    if residual is None:
        raise ValueError("the residual loss needs f_w's residual (blend weights passed in, or no prior)")
    return (residual**2).mean()


def _diffused_error(weights: torch.Tensor, batch: Batch) -> torch.Tensor:
    """Squared weight error against the diffused body weights, summed over joints, mean over points."""
    if batch.diffused_weights is None:
        raise ValueError("diffused body weights were not loaded")
    return ((weights - batch.diffused_weights) ** 2).sum(-1).mean()
