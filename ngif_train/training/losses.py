"""The loss terms of one training step (definitions in `LossWeights` and docs/training.md)."""

import torch

from ngif_train.model.affine import unpose
from ngif_train.model.neural_gif import NeuralGIF
from ngif_train.training.config import StageConfig, TrainConfig
from ngif_train.training.dataset import Batch


def step_losses(
    model: NeuralGIF, batch: Batch, stage: StageConfig, train: TrainConfig
) -> dict[str, torch.Tensor]:
    """Each loss term with a positive weight in `stage`, unweighted, keyed by its name."""
    w = stage.losses
    terms: dict[str, torch.Tensor] = {}
    if w.sdf or w.normals or w.displacement or w.skinning_near:
        _point_losses(model, batch, stage, train, terms)
    if w.skinning or w.canonical:
        joints, transforms = model.skeleton(batch.pose, batch.betas, batch.transl)
        weights = model.blend_weights(batch.body_points, joints, transforms)
        if w.skinning:
            terms["skinning"] = ((weights - batch.body_weights) ** 2).sum(-1).mean()
        if w.canonical:
            predicted, _ = unpose(batch.body_points, weights, transforms)
            target, _ = unpose(batch.body_points, batch.body_weights, transforms)
            terms["canonical"] = ((predicted - target) ** 2).sum(-1).mean()
    return terms


def _point_losses(
    model: NeuralGIF, batch: Batch, stage: StageConfig, train: TrainConfig, terms: dict[str, torch.Tensor]
) -> None:
    w = stage.losses
    if not (w.sdf or w.normals or w.displacement):  # f_w alone (stage 1)
        joints, transforms = model.skeleton(batch.pose, batch.betas, batch.transl)
        weights = model.blend_weights(batch.points, joints, transforms)
        terms["skinning_near"] = _free_space_error(weights, batch, train.near_margin)
        return
    q = model.query(
        batch.points,
        batch.pose,
        batch.betas,
        batch.transl,
        weights=batch.near_weights if model.skinning is None else None,
        displacement=stage.displacement,
        normals=bool(w.normals),
    )
    if w.sdf:
        terms["sdf"] = (q.sdf - batch.sdf).abs().mean()
    if w.skinning_near:
        terms["skinning_near"] = _free_space_error(q.weights, batch, train.near_margin)
    if w.displacement:
        delta = torch.zeros_like(q.canonical) if q.delta is None else q.delta
        terms["displacement"] = (delta**2).sum(-1).mean()
    if w.normals:
        assert q.normals is not None
        band = (batch.sdf.abs() < train.normal_band).to(q.sdf.dtype)
        cosine = (q.normals * batch.normals).sum(-1)
        terms["normals"] = ((1.0 - cosine) * band).sum() / band.sum().clamp_min(1.0)


def _free_space_error(weights: torch.Tensor, batch: Batch, margin: float) -> torch.Tensor:
    """Squared weight error against nearest-body weights on samples more than `margin` outside."""
    if batch.near_weights is None:
        raise ValueError("nearest-body weights were not loaded")
    mask = (batch.sdf > margin).to(weights.dtype)
    error = ((weights - batch.near_weights) ** 2).sum(-1)
    return (error * mask).sum() / mask.sum().clamp_min(1.0)
