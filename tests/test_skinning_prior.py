"""The skinning prior and f_w as a bounded residual on it (the mapping's defining properties)."""

import numpy as np
import pytest
import torch

from ngif_train.body.mannequin import load_mannequin
from ngif_train.body.skeleton import Skeleton
from ngif_train.body.smpl_tree import JOINT_NAMES
from ngif_train.model.affine import repose, unpose
from ngif_train.model.config import ModelConfig, NetConfig, PriorConfig
from ngif_train.model.neural_gif import NeuralGIF
from ngif_train.model.skinning_prior import SkinningPrior, part_capsules
from ngif_train.synth.motions import motion_frames, preset_pose


@pytest.fixture(scope="module")
def body():
    return load_mannequin()


@pytest.fixture(scope="module")
def kick(body):
    """A held-out pose with the leg raised: pose, translation, posed joints and transforms."""
    poses, trans = motion_frames("kick", body.skeleton)
    pose = torch.tensor(poses[6:7], dtype=torch.float32)
    transl = torch.tensor(trans[6:7], dtype=torch.float32)
    joints, transforms = Skeleton(body.skeleton)(pose, torch.zeros(1, 10), transl)
    return pose, transl, joints, transforms


def test_capsules_wrap_their_parts(body) -> None:
    ends, radius, present = part_capsules(body.vertices, body.weights)
    assert present.sum() >= 18  # every limb, the spine, the head (zero-length joints may have none)
    for j in np.nonzero(present)[0]:
        part = body.vertices[body.weights.argmax(1) == j]
        d = ends[j, 1] - ends[j, 0]
        t = np.clip((part - ends[j, 0]) @ d / (d @ d), 0, 1)
        gap = np.linalg.norm(part - ends[j, 0] - t[:, None] * d, axis=1) - radius[j]
        assert 0.005 < radius[j] < 0.2
        assert np.median(np.abs(gap)) < 0.02, f"joint {j}: capsule misses its part"


def test_prior_follows_the_body_in_a_new_pose(body, kick) -> None:
    """On the posed body the prior's weights un-pose body points to their canonical place."""
    prior = SkinningPrior(PriorConfig())
    prior.set_body(body.vertices, body.weights)
    _, _, _, transforms = kick
    index = np.random.default_rng(0).choice(len(body.vertices), 4000, replace=False)
    rest = torch.tensor(body.vertices[index], dtype=torch.float32)[None]
    true = torch.tensor(body.weights[index], dtype=torch.float32)[None]
    blended = (true @ transforms.reshape(1, 24, 16)).reshape(1, -1, 4, 4)
    posed = (blended[..., :3, :3] @ rest[..., None])[..., 0] + blended[..., :3, 3]
    weights = prior(posed, transforms)
    assert torch.allclose(weights.sum(-1), torch.ones(1, 4000), atol=1e-5)
    canonical, _ = unpose(posed, weights, transforms)
    error = (canonical - rest).norm(dim=-1)
    assert error.mean() < 0.012 and error.median() < 0.002  # metres


def test_zero_residual_is_the_prior_and_the_residual_is_bounded(body, kick) -> None:
    tiny = NetConfig(width=16, depth=2, octaves=1)
    capsules = PriorConfig()
    config = ModelConfig(skinning=tiny, displacement=None, sdf=tiny, normals=None, skinning_prior=capsules)
    model = NeuralGIF(config, body.skeleton)
    assert model.prior is not None and model.anchor_prior is None
    model.set_body(body.vertices, body.weights)
    _, _, joints, transforms = kick
    points = joints[:, None, 0] + torch.randn(1, 500, 3) * 0.4
    weights, residual = model.skinning_weights(points, joints, transforms, torch.zeros(1, 10))
    prior = model.prior(points, transforms)
    assert torch.count_nonzero(residual) == 0  # a new model starts from the prior itself
    assert torch.allclose(weights, torch.softmax(torch.log(prior + 1e-3), -1), atol=1e-6)
    with torch.no_grad():  # any f_w output moves each log-weight by at most ±bound
        for p in model.skinning.parameters():
            p.normal_(0, 30)
    weights, residual = model.skinning_weights(points, joints, transforms, torch.zeros(1, 10))
    bound = model.prior.config.residual_bound
    assert residual.abs().max() <= bound + 1e-5 and residual.abs().max() > 0.5 * bound
    ratio = torch.log(weights) - torch.log(prior + 1e-3)
    spread = ratio.amax(-1) - ratio.amin(-1)
    assert spread.max() <= 2 * bound + 1e-4


@pytest.fixture(scope="module")
def walk_fold(body):
    """The Walk preset with body points, and points behind the rear leg's heel that the blend folds
    into the canonical body: pose, posed body points, points behind the heel (all batched)."""
    skeleton = Skeleton(body.skeleton)
    pose = torch.tensor(preset_pose("Walk")[None], dtype=torch.float32)
    joints, transforms = skeleton(pose, torch.zeros(1, 10), torch.zeros(1, 3))
    index = np.random.default_rng(1).choice(len(body.vertices), 2000, replace=False)
    rest = torch.tensor(body.vertices[index], dtype=torch.float32)[None]
    weights = torch.tensor(body.weights[index], dtype=torch.float32)[None]
    heel = joints[0, JOINT_NAMES.index("right_ankle")]
    behind = heel + torch.stack(
        [torch.zeros(50), torch.linspace(0.0, 0.2, 50), -torch.linspace(0.2, 0.4, 50)], -1
    )
    return pose, repose(rest, weights, transforms), behind[None]


def _tiny_model(body, **config) -> NeuralGIF:
    tiny = NetConfig(width=16, depth=2, octaves=1)
    model = NeuralGIF(
        ModelConfig(skinning=tiny, displacement=None, sdf=tiny, normals=None, **config), body.skeleton
    )
    model.set_body(body.vertices, body.weights)
    return model


def _folded(model: NeuralGIF, pose: torch.Tensor, points: torch.Tensor) -> torch.Tensor:
    """Which posed points (1, N, 3) the capsule blend folds onto another canonical place (cycle
    distance over the gate)."""
    _, transforms = model.skeleton(pose, torch.zeros(1, 10), torch.zeros(1, 3))
    assert model.prior is not None and model.config.cycle_gate is not None
    canonical, _ = unpose(points, model.prior(points, transforms), transforms)
    return model.cycle_distance(points, canonical, transforms, torch.zeros(1, 10)) > model.config.cycle_gate


def test_cycle_gate_removes_folded_free_space_but_keeps_the_body(body, walk_fold) -> None:
    """With an SDF that says "inside" everywhere, the cycle gate leaves the body inside and puts
    free space that the blend folds into the canonical body outside (a ghost removed)."""
    pose, on_body, behind = walk_fold
    model = _tiny_model(body, cycle_gate=0.1)
    with torch.no_grad():
        model.sdf_net.mlp.zero_output().out.bias.fill_(-1.0)
    zeros = torch.zeros(1, 3)
    assert (model.query(on_body, pose, torch.zeros(1, 10), zeros).sdf < 0).float().mean() > 0.99
    folded = _folded(model, pose, behind)[0]
    assert folded.any()  # the walk's rear leg folds some of that space
    sdf = model.query(behind, pose, torch.zeros(1, 10), zeros).sdf[0]
    assert (sdf[folded] > 0).all()


def test_cycle_feature_shows_f_csdf_which_points_are_folded(body, walk_fold, monkeypatch) -> None:
    """f_CSDF's last input is the cycle distance (in units of 0.1 m): a few mm on the body, over
    the gate on free space folded into the canonical body, so the network can tell the two apart."""
    pose, on_body, behind = walk_fold
    model = _tiny_model(body, cycle_feature=True, cycle_gate=0.1)
    seen: list[torch.Tensor] = []
    forward = model.sdf_net.forward
    monkeypatch.setattr(model.sdf_net, "forward", lambda x, cond: seen.append(cond) or forward(x, cond))
    zeros = torch.zeros(1, 3)
    model.query(on_body, pose, torch.zeros(1, 10), zeros, gate=False)
    model.query(behind, pose, torch.zeros(1, 10), zeros, gate=False)
    body_cycle, behind_cycle = (cond[0, :, -1] * 0.1 for cond in seen)
    assert body_cycle.median() < 0.01 and torch.quantile(body_cycle, 0.95) < 0.03
    folded = _folded(model, pose, behind)[0]
    assert folded.any() and (behind_cycle[folded] > model.config.cycle_gate).all()
    without = _tiny_model(body, cycle_feature=False)
    assert without.sdf_net.mlp.inp.in_features == model.sdf_net.mlp.inp.in_features - 1
