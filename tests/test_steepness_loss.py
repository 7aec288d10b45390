"""The steepness loss: mean of max(0, ‖∇d‖ − 1)² of the SDF in posed space over the SDF samples."""

import pytest
import torch

from ngif_train.body.mannequin import load_mannequin
from ngif_train.model.config import ModelConfig, NetConfig, PriorConfig
from ngif_train.model.neural_gif import NeuralGIF
from ngif_train.training.config import LossWeights, StageConfig, TrainConfig
from ngif_train.training.dataset import Batch
from ngif_train.training.losses import step_losses


@pytest.fixture(scope="module")
def setup() -> tuple[NeuralGIF, Batch]:
    body = load_mannequin()
    tiny = NetConfig(width=32, depth=2, octaves=4)
    config = ModelConfig(
        skinning=tiny, displacement=tiny, normals=None, skinning_prior=PriorConfig(anchors=256)
    )
    torch.manual_seed(0)
    model = NeuralGIF(config, body.skeleton)
    model.set_body(body.vertices, body.weights)
    with torch.no_grad():  # f_CSDF's output layer starts at 0: some points steeper than 1, some not
        model.sdf_net.mlp.out.weight.normal_(0.0, 0.012, generator=torch.Generator().manual_seed(1))
    generator = torch.Generator().manual_seed(0)
    points = torch.rand(1, 300, 3, generator=generator) * torch.tensor([0.8, 1.6, 0.5]) - torch.tensor(
        [0.4, 1.0, 0.25]
    )
    pose = 0.3 * torch.randn(1, 72, generator=generator)
    zeros = torch.zeros(1, 0, 3)
    batch = Batch(
        pose,
        torch.zeros(1, 10),
        torch.zeros(1, 3),
        points,
        torch.zeros(1, 300),
        torch.zeros_like(points),
        None,
        None,
        zeros,
        torch.zeros(1, 0, 24),
    )
    return model, batch


def _stage(**losses: float) -> StageConfig:
    return StageConfig(
        "sdf", 1, ("sdf", "displacement"), 1e-3, 1e-3, LossWeights(**losses), displacement=True
    )


def _gradient_norms(model: NeuralGIF, batch: Batch, step: float = 1e-4) -> torch.Tensor:
    """‖∇d‖ at the batch's points by central differences (no autograd)."""
    with torch.no_grad():
        columns = []
        for axis in range(3):
            offset = torch.zeros(3)
            offset[axis] = step
            ahead, behind = (
                model.query(batch.points + s * offset, batch.pose, batch.betas, batch.transl, gate=False).sdf
                for s in (1.0, -1.0)
            )
            columns.append((ahead - behind) / (2 * step))
    return torch.linalg.norm(torch.stack(columns, -1), dim=-1)


def test_steepness_is_the_hinge_on_the_gradient_norm(setup) -> None:
    model, batch = setup
    norms = _gradient_norms(model, batch)
    assert (norms > 1).any() and (norms < 1).any()
    term = step_losses(model, batch, _stage(steepness=1.0), TrainConfig())["steepness"]
    assert term.item() == pytest.approx((norms - 1).clamp_min(0).square().mean().item(), rel=2e-2)


def test_descent_on_steepness_flattens_the_field(setup) -> None:
    model, batch = setup
    start = {k: v.clone() for k, v in model.state_dict().items()}
    before = _gradient_norms(model, batch)
    optimizer = torch.optim.Adam(model.sdf_net.parameters(), lr=1e-3)
    for _ in range(30):
        loss = step_losses(model, batch, _stage(steepness=1.0), TrainConfig())["steepness"]
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()
    after = _gradient_norms(model, batch)
    model.load_state_dict(start)
    assert (after - 1).clamp_min(0).square().mean() < 0.5 * (before - 1).clamp_min(0).square().mean()
