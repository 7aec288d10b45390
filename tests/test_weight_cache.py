"""The weight cache: a frozen f_w's blend weights of every training sample, computed once, are the
weights f_w gives the sample; a changed f_w refills it, it is filled only where the steps ahead
draw more points than it holds, a stage that trains f_w never reads it, and a run with it trains
the model a run without it trains."""

from dataclasses import replace
from pathlib import Path

import pytest
import torch
from smoke_run import smoke_config

from ngif_train.model.checkpoint import load_checkpoint
from ngif_train.model.neural_gif import NeuralGIF
from ngif_train.training.config import LossWeights, StageConfig
from ngif_train.training.dataset import TrainingData
from ngif_train.training.trainer import open_run
from ngif_train.training.weight_cache import cache_for_stage, fill_weight_cache, pays_off, uses_cache


def _model_and_data(subject: Path) -> tuple[NeuralGIF, TrainingData]:
    config = smoke_config()
    data = TrainingData.load(subject, config)
    torch.manual_seed(0)
    model = NeuralGIF(config.model, data.bodies[0].skeleton)
    model.set_bodies(data.bodies)
    torch.nn.init.normal_(model.skinning.mlp.out.weight, std=0.5)  # f_w off its zero start
    return model, data


def _batch_weights(model: NeuralGIF, data: TrainingData) -> tuple[torch.Tensor, torch.Tensor]:
    """A batch's cached weights and the weights f_w computes for it."""
    batch = data.sample(smoke_config(), torch.Generator().manual_seed(3))
    joints, transforms = model.skeleton(batch.pose, batch.betas, batch.transl)
    with torch.no_grad():
        computed = model.blend_weights(batch.points, joints, transforms, batch.betas)
    assert batch.cached_weights is not None
    return batch.cached_weights, computed


def test_cached_weights_are_the_weights_f_w_computes(tiny_subject: Path) -> None:
    model, data = _model_and_data(tiny_subject)
    assert data.sample(smoke_config(), torch.Generator()).cached_weights is None
    assert fill_weight_cache(model, data, progress=False)
    cached, computed = _batch_weights(model, data)
    torch.testing.assert_close(cached, computed, atol=1e-6, rtol=0)
    assert not fill_weight_cache(model, data, progress=False)  # unchanged f_w: nothing recomputed
    with torch.no_grad():
        model.skinning.mlp.out.bias.add_(0.5)
    assert fill_weight_cache(model, data, progress=False)  # a changed f_w refills it
    refreshed, recomputed = _batch_weights(model, data)
    torch.testing.assert_close(refreshed, recomputed, atol=1e-6, rtol=0)
    assert (refreshed - cached).abs().max() > 1e-3
    data.drop_weights()
    assert data.weights_key is None and data.sample(smoke_config(), torch.Generator()).cached_weights is None


def test_only_stages_that_leave_f_w_frozen_use_the_cache(tiny_subject: Path) -> None:
    model, _ = _model_and_data(tiny_subject)
    train = smoke_config().train
    sdf = train.stages[1]
    assert [uses_cache(model, s, train) for s in train.stages] == [False, True, True, True]
    assert not uses_cache(model, replace(sdf, train=("skinning", "sdf")), train)
    assert not uses_cache(model, replace(sdf, losses=LossWeights(sdf=1.0, residual=0.1)), train)
    assert not uses_cache(model, sdf, replace(train, cache_weights=False))


def test_the_cache_is_filled_only_where_the_steps_ahead_draw_more_points(tiny_subject: Path) -> None:
    model, data = _model_and_data(tiny_subject)
    train = smoke_config().train
    points = train.points_per_frame + train.surface_points_per_frame + train.box_points_per_frame
    per_step = train.frames_per_step * points
    enough = data.query_points // per_step + 1
    assert pays_off(enough, train, data) and not pays_off(enough - 1, train, data)
    cache_for_stage(model, data, enough - 1, train, progress=False)
    assert data.weights_key is None
    cache_for_stage(model, data, enough, train, progress=False)
    assert data.weights_key is not None
    cache_for_stage(model, data, 0, train, progress=False)  # already filled for this f_w: kept
    assert data.weights_key is not None
    with torch.no_grad():
        model.skinning.mlp.out.bias.add_(0.5)
    cache_for_stage(model, data, 0, train, progress=False)  # stale and not worth a refill: dropped
    assert data.weights_key is None


@pytest.mark.slow  # trains four models
def test_runs_with_and_without_the_cache_train_the_same_model(tiny_subject: Path, tmp_path: Path) -> None:
    base = smoke_config(steps=(5, 40, 10, 5))
    data = TrainingData.load(tiny_subject, base)
    assert pays_off(40, base.train, data)  # stage 2's 40 frozen steps do use the cache
    # f_w trains again after a cached stage: a stale cache would leave it without a gradient there
    again = StageConfig("both", 10, ("skinning", "sdf"), 2e-3, 2e-4, LossWeights(sdf=1.0))
    runs = {}
    for name, stages in (("short", base.train.stages[:2]), ("long", (*base.train.stages[:2], again))):
        for cache in (True, False):
            config = replace(base, train=replace(base.train, stages=stages, cache_weights=cache))
            out = tmp_path / f"{name}_{cache}"
            runs[name, cache] = load_checkpoint(open_run(config, tiny_subject, out, False).run(False)).model
    for name in ("short", "long"):
        with_cache, without = (runs[name, c].state_dict() for c in (True, False))
        for key in with_cache:
            torch.testing.assert_close(with_cache[key], without[key], atol=1e-5, rtol=1e-4, msg=key)
    short, long = (dict(runs[name, True].skinning.named_parameters()) for name in ("short", "long"))
    assert any((short[k] - long[k]).abs().max() > 1e-5 for k in short)
