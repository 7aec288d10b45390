"""The un-posing loss: the plain distance between body points un-posed with f_w's weights and with
their own, which fits most points exactly where a square spends f_w on the worst ones."""

import numpy as np
import pytest
import torch

from ngif_train.body.mannequin import load_mannequin
from ngif_train.body.skeleton import Skeleton
from ngif_train.model.affine import repose, unpose
from ngif_train.model.config import ModelConfig, NetConfig, PriorConfig
from ngif_train.model.neural_gif import NeuralGIF
from ngif_train.synth.motions import motion_frames
from ngif_train.training.config import LossWeights, StageConfig, TrainConfig
from ngif_train.training.dataset import Batch
from ngif_train.training.losses import step_losses


@pytest.fixture(scope="module")
def setup():
    body = load_mannequin()
    tiny = NetConfig(width=32, depth=2, octaves=2)
    config = ModelConfig(
        skinning=tiny,
        displacement=None,
        normals=None,
        skinning_prior=PriorConfig(floor=0.005, spread=0.1, anchors=256),
    )
    torch.manual_seed(0)
    model = NeuralGIF(config, body.skeleton)
    model.set_body(body.vertices, body.weights)
    poses, trans = motion_frames("test_squat", body.skeleton)
    pose = torch.tensor(poses[[0, 4]], dtype=torch.float32)
    transl = torch.tensor(trans[[0, 4]], dtype=torch.float32)
    betas = torch.zeros(2, 10)
    _, transforms = Skeleton(body.skeleton)(pose, betas, transl)
    index = np.random.default_rng(0).choice(len(body.vertices), 1500, replace=False)
    weights = torch.tensor(body.weights[index], dtype=torch.float32).expand(2, -1, -1)
    rest = torch.tensor(body.vertices[index], dtype=torch.float32).expand(2, -1, -1)
    posed = repose(rest, weights, transforms)
    empty = torch.zeros(2, 0, 3)
    batch = Batch(pose, betas, transl, empty, torch.zeros(2, 0), empty, None, None, posed, weights)
    return model, batch


def _stage(**losses: float) -> StageConfig:
    return StageConfig("skinning", 1, ("skinning",), 1e-3, 1e-3, LossWeights(**losses))


def _errors(model: NeuralGIF, batch: Batch) -> torch.Tensor:
    """Distance (B, K) between the body points un-posed with f_w's weights and with their own."""
    joints, transforms = model.skeleton(batch.pose, batch.betas, batch.transl)
    weights = model.blend_weights(batch.body_points, joints, transforms, batch.betas)
    predicted, _ = unpose(batch.body_points, weights, transforms)
    target, _ = unpose(batch.body_points, batch.body_weights, transforms)
    return torch.linalg.norm(predicted - target, dim=-1)


def test_unposing_is_the_mean_distance_and_canonical_its_mean_square(setup) -> None:
    model, batch = setup
    with torch.no_grad():
        terms = step_losses(model, batch, _stage(unposing=1.0, canonical=1.0), TrainConfig())
        errors = _errors(model, batch)
    assert terms["unposing"].item() == pytest.approx(errors.mean().item(), rel=1e-4, abs=1e-6)
    assert terms["canonical"].item() == pytest.approx((errors**2).mean().item(), rel=1e-4)
    assert 1e-4 < errors.mean().item() < 0.02  # the prior alone is close but not exact


def test_unposing_brings_most_points_closer_than_the_square(setup) -> None:
    """The same descent on each term from the prior (median error 7 mm with 256 anchors): the plain
    distance brings most points to their exact place (0.15 mm), the square trades them for the
    worst ones (0.75 mm)."""
    model, batch = setup
    start = {k: v.clone() for k, v in model.state_dict().items()}
    medians = {}
    for name, scale in (("unposing", 30.0), ("canonical", 1e4)):
        model.load_state_dict(start)
        optimizer = torch.optim.Adam(model.skinning.parameters(), lr=2e-3)
        stage = _stage(**{name: scale})
        for _ in range(150):
            loss = scale * step_losses(model, batch, stage, TrainConfig())[name]
            optimizer.zero_grad()
            loss.backward()
            optimizer.step()
        with torch.no_grad():
            medians[name] = _errors(model, batch).median().item()
    model.load_state_dict(start)
    assert medians["unposing"] < 0.5 * medians["canonical"]
