"""The anchor prior: the posed body's own skinning weights, softly from its nearest anchors."""

import numpy as np
import pytest
import torch
import trimesh

from ngif_train.body.mannequin import load_mannequin
from ngif_train.body.skeleton import Skeleton
from ngif_train.body.smpl_tree import JOINT_NAMES
from ngif_train.model.affine import repose, unpose
from ngif_train.model.anchor_prior import ARM_JOINTS, LEG_JOINTS, AnchorPrior, farthest_points
from ngif_train.model.config import ConfigError, ModelConfig, NetConfig, PriorConfig
from ngif_train.model.neural_gif import NeuralGIF
from ngif_train.model.skinning_prior import SkinningPrior
from ngif_train.synth.motions import motion_frames, preset_pose


@pytest.fixture(scope="module")
def body():
    return load_mannequin()


@pytest.fixture(scope="module")
def prior(body):
    prior = AnchorPrior(PriorConfig(floor=0.005, spread=0.1, anchors=1024))
    prior.set_body(body.vertices, body.weights)
    return prior


def _normals(body) -> np.ndarray:
    return np.asarray(trimesh.Trimesh(body.vertices, body.faces, process=False).vertex_normals)


def _posed(body, index: np.ndarray, motion: str, frame: int):
    poses, trans = motion_frames(motion, body.skeleton)
    pose = torch.tensor(poses[frame : frame + 1], dtype=torch.float32)
    transl = torch.tensor(trans[frame : frame + 1], dtype=torch.float32)
    _, transforms = Skeleton(body.skeleton)(pose, torch.zeros(1, 10), transl)
    rest = torch.tensor(body.vertices[index], dtype=torch.float32)[None]
    weights = torch.tensor(body.weights[index], dtype=torch.float32)[None]
    return rest, weights, transforms, repose(rest, weights, transforms)


@pytest.mark.slow
def test_farthest_points_spread_over_the_body(body) -> None:
    index = farthest_points(body.vertices, 512)
    assert len(np.unique(index)) == 512
    chosen = body.vertices[index]
    gap = np.linalg.norm(body.vertices[:, None] - chosen[None], axis=-1).min(1)
    assert gap.max() < 0.08  # every vertex has an anchor within 8 cm


@pytest.mark.parametrize(("motion", "frame"), [("kick", 6), ("run", 3), ("test_wave", 5)])
def test_on_the_posed_body_it_is_the_bodys_weights(body, prior, motion, frame) -> None:
    """In poses never trained on, body points un-pose to their canonical place with the prior's
    weights, and points 6 mm off the skin (tight clothing) keep the weights of the skin below."""
    index = np.random.default_rng(0).choice(len(body.vertices), 3000, replace=False)
    rest, weights, transforms, posed = _posed(body, index, motion, frame)
    w = prior(posed, transforms)
    assert torch.allclose(w.sum(-1), torch.ones(1, 3000), atol=1e-5)
    canonical, _ = unpose(posed, w, transforms)
    error = (canonical - rest).norm(dim=-1)
    assert error.median() < 0.001 and torch.quantile(error, 0.8) < 0.005  # metres
    normals = torch.tensor(_normals(body)[index], dtype=torch.float32)[None]
    lifted = repose(rest + 0.006 * normals, weights, transforms)
    off = (prior(lifted, transforms) - weights).abs().sum(-1) / 2
    capsules = SkinningPrior(PriorConfig())
    capsules.set_body(body.vertices, body.weights)
    off_capsules = (capsules(lifted, transforms) - weights).abs().sum(-1) / 2
    assert off.median() < 0.1
    assert off.mean() < 0.9 * off_capsules.mean()  # closer to the body's blends than the capsules


def test_far_from_the_body_one_limb_leads(body, prior) -> None:
    """Free space far from the body follows the limb nearest to it (the kernel widens slowly)."""
    index = np.random.default_rng(1).choice(len(body.vertices), 500, replace=False)
    rest, weights, transforms, _ = _posed(body, index, "kick", 6)
    normals = torch.tensor(_normals(body)[index], dtype=torch.float32)[None]
    far = repose(rest + 0.2 * normals, weights, transforms)
    assert prior(far, transforms).amax(-1).median() > 0.5


def test_a_model_with_anchors_starts_from_them_and_keeps_the_capsules_for_the_gate(body) -> None:
    tiny = NetConfig(width=16, depth=2, octaves=1)
    anchors = PriorConfig(floor=0.005, spread=0.1, anchors=1024)
    config = ModelConfig(skinning=tiny, displacement=None, sdf=tiny, normals=None, skinning_prior=anchors)
    model = NeuralGIF(config, body.skeleton)
    assert model.anchor_prior is not None and model.prior is not None
    model.set_body(body.vertices, body.weights)
    index = np.arange(0, len(body.vertices), 7)
    _, _, transforms, posed = _posed(body, index, "kick", 6)
    joints, _ = model.skeleton(*_pose_args("kick", 6, body))
    weights, residual = model.skinning_weights(posed, joints, transforms, torch.zeros(1, 10))
    assert torch.count_nonzero(residual) == 0
    expected = torch.softmax(torch.log(model.anchor_prior(posed, transforms) + 1e-3), -1)
    assert torch.allclose(weights, expected, atol=1e-6)


def _pose_args(motion: str, frame: int, body):
    poses, trans = motion_frames(motion, body.skeleton)
    return (
        torch.tensor(poses[frame : frame + 1], dtype=torch.float32),
        torch.zeros(1, 10),
        torch.tensor(trans[frame : frame + 1], dtype=torch.float32),
    )


def test_the_kernel_is_the_uncapped_one_without_subnormal_shares(body, prior) -> None:
    """Capping each distance at d_min + 80 h changes no share by more than float rounding, and every
    share stays a normal float32 (onnxruntime computes exp many times slower into subnormals)."""
    index = np.random.default_rng(1).choice(len(body.vertices), 2000, replace=False)
    _, _, transforms, posed = _posed(body, index, "test_wave", 5)
    points = torch.cat([posed + 0.01 * torch.randn_like(posed), posed + 0.3 * torch.randn_like(posed)], 1)
    with torch.no_grad():
        shares = prior.kernel(points, transforms)
        root = transforms[:, None, 0, :3, 3]
        a = prior.posed_anchors(transforms).double()
        d = torch.cdist((points - root).double(), a)
        width = prior.config.floor + prior.config.spread * d.min(-1, keepdim=True).values
        exact = torch.softmax(-d / width, -1)
    assert (shares - exact).abs().max() < 1e-6
    assert shares.min() >= torch.finfo(torch.float32).tiny  # no subnormal (nor zero) share
    assert (exact < torch.finfo(torch.float32).tiny).any()  # uncapped, many shares would be


def _posed_body(body, preset: str) -> tuple[torch.Tensor, torch.Tensor]:
    """The body's vertices (1, V, 3) posed in a viewer preset, and the preset's transforms."""
    pose = torch.tensor(preset_pose(preset), dtype=torch.float32)[None]
    _, transforms = Skeleton(body.skeleton)(pose, torch.zeros(1, 10), torch.zeros(1, 3))
    rest = torch.tensor(body.vertices, dtype=torch.float32)[None]
    return repose(rest, torch.tensor(body.weights, dtype=torch.float32)[None], transforms), transforms


def _around_the_hands(
    body, posed: torch.Tensor, nearer: tuple[int, ...], hands=ARM_JOINTS[-4:]
) -> torch.Tensor:
    """Points (1, M, 3) around the `hands` (joints) 5–9 cm from the arms' skin and nearer (within
    15 cm) the skin of the joints `nearer` than any other."""
    torch.manual_seed(0)
    part = body.weights.argmax(1)
    hands = np.flatnonzero(np.isin(part, hands))[::4]
    around = posed[0, hands].repeat(20, 1) + 0.1 * torch.randn(20 * len(hands), 3)
    arms, near = np.isin(part, ARM_JOINTS), np.isin(part, nearer)
    to_arm = torch.cdist(around, posed[0, arms]).min(-1).values
    to_near = torch.cdist(around, posed[0, near]).min(-1).values
    to_rest = torch.cdist(around, posed[0, ~arms & ~near]).min(-1).values
    keep = (to_arm > 0.05) & (to_arm < 0.09) & (to_near > to_arm) & (to_near < 0.15) & (to_near < to_rest)
    assert keep.sum() > 50
    return around[keep][None]


def test_with_an_arm_reach_a_hand_yields_the_dress_beside_it_to_the_legs(body, prior) -> None:
    """Sitting, hands beside the lap: points 5–9 cm from an arm and nearer the legs (where the
    dress lies; the bundled dress model carved it away there) take the arm's weights from the
    plain prior, and the legs' with a 4 cm arm reach. Waving, the air 5–9 cm from the raised hand
    and nearer the head keeps the arm's weights (given to the head, it meshed as debris); on the
    body every point keeps the plain prior's weights."""
    reach = AnchorPrior(PriorConfig(floor=0.005, spread=0.1, anchors=1024, arm_reach=0.04))
    reach.set_body(body.vertices, body.weights)

    def arm_share(p: AnchorPrior, points: torch.Tensor, transforms: torch.Tensor) -> torch.Tensor:
        return p(points, transforms)[0][:, list(ARM_JOINTS)].sum(-1)

    posed, transforms = _posed_body(body, "Sit")
    lap = _around_the_hands(body, posed, LEG_JOINTS)
    assert arm_share(prior, lap, transforms).median() > 0.5  # carried off with the hand
    assert arm_share(reach, lap, transforms).median() < 0.01
    posed, transforms = _posed_body(body, "Wave")
    raised = tuple(JOINT_NAMES.index(n) for n in ("right_wrist", "right_hand"))
    head = _around_the_hands(body, posed, (JOINT_NAMES.index("head"),), hands=raised)
    assert (arm_share(reach, head, transforms) - arm_share(prior, head, transforms)).abs().max() < 1e-3
    for preset in ("Sit", "Wave", "Walk"):  # on the skin, the reach changes nothing
        posed, transforms = _posed_body(body, preset)
        assert (arm_share(reach, posed, transforms) - arm_share(prior, posed, transforms)).abs().max() < 0.1


def test_an_arm_reach_needs_anchors() -> None:
    with pytest.raises(ConfigError, match="arm_reach"):
        PriorConfig(arm_reach=0.03)
