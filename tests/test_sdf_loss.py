"""The SDF losses: the falloff (samples within τ of the surface count fully, farther ones as τ/|d*|)
and the clamped L1 (free space only asked to lie c beyond the surface, on the right side)."""

from dataclasses import replace

import pytest
import torch

from ngif_train.model.config import ConfigError
from ngif_train.training.config import RunConfig, TrainConfig, check_config
from ngif_train.training.losses import clamped_l1, sdf_l1


def test_without_falloff_it_is_the_mean_absolute_error() -> None:
    predicted, true = torch.tensor([0.01, -0.2, 0.5]), torch.tensor([0.0, -0.1, 0.3])
    assert sdf_l1(predicted, true, None).item() == pytest.approx((0.01 + 0.1 + 0.2) / 3)


def test_falloff_weighs_far_samples_by_tau_over_distance() -> None:
    true = torch.tensor([0.0, 0.005, -0.02, 0.1, -0.4])  # m
    error = torch.tensor([1.0, 2.0, 3.0, 4.0, 5.0]) * 1e-3
    weight = torch.tensor([1.0, 1.0, 1.0, 0.2, 0.05])  # τ = 2 cm
    expected = (error * weight).sum() / weight.sum()
    assert sdf_l1(true + error, true, 0.02).item() == pytest.approx(expected.item(), rel=1e-5)
    # an error far away moves the loss a fifth of what the same error at the surface does
    near = sdf_l1(torch.tensor([0.001, 0.1]), torch.tensor([0.0, 0.1]), 0.02)
    far = sdf_l1(torch.tensor([0.0, 0.101]), torch.tensor([0.0, 0.1]), 0.02)
    assert far.item() == pytest.approx(0.2 * near.item(), rel=1e-5)


def test_the_weights_carry_no_gradient() -> None:
    predicted = torch.tensor([0.05, 0.3], requires_grad=True)
    sdf_l1(predicted, torch.tensor([0.0, 0.2]), 0.02).backward()
    # d/dpred of Σ w|e| / Σ w with w = (1, 0.1): sign(e) · w / 1.1
    assert predicted.grad.tolist() == pytest.approx([1 / 1.1, 0.1 / 1.1], rel=1e-5)


def test_a_falloff_must_be_positive() -> None:
    with pytest.raises(ConfigError, match="sdf_falloff"):
        check_config(_with_stage_3(sdf_falloff=0.0))


def test_the_clamped_loss_ignores_far_samples_on_the_right_side_only() -> None:
    true = torch.tensor([0.3, 0.3, -0.2, 0.005])  # m, c = 2 cm
    predicted = torch.tensor([0.05, -0.01, -0.5, 0.0])
    # far and right side: 0; far outside predicted inside: |-0.01 - 0.02|; far inside: 0; near: 0.005
    assert clamped_l1(predicted, true, 0.02).item() == pytest.approx((0.03 + 0.005) / 4, rel=1e-5)


def test_the_clamped_loss_pulls_a_ghost_out_at_full_weight() -> None:
    predicted = torch.tensor([0.0, 0.03], requires_grad=True)  # a ghost surface 30 cm out; a sample past c
    clamped_l1(predicted, torch.tensor([0.3, 0.3]), 0.02).backward()
    assert predicted.grad.tolist() == pytest.approx([-0.5, 0.0])


def test_a_clamp_must_be_positive() -> None:
    with pytest.raises(ConfigError, match="sdf_clamp"):
        check_config(_with_stage_3(sdf_clamp=0.0))


def _with_stage_3(**fields: float) -> RunConfig:
    stages = TrainConfig().stages
    return RunConfig(train=TrainConfig(stages=(*stages[:2], replace(stages[2], **fields), *stages[3:])))
