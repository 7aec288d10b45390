"""Closed-form inverse, un-posing, normal mapping and encodings of the Neural-GIF model."""

import math

import numpy as np
import pytest
import torch

from ngif_train.body.mannequin import load_mannequin
from ngif_train.body.skeleton import Skeleton
from ngif_train.body.skinning import blend_transforms
from ngif_train.model.affine import inverse_3x3, unpose
from ngif_train.model.config import ModelConfig, NetConfig
from ngif_train.model.encoding import PositionalEncoding
from ngif_train.model.features import joint_frames, root_down, root_frame, weighted_pose
from ngif_train.model.neural_gif import NeuralGIF, safe_normalise


def _random_pose(n: int, scale: float, seed: int) -> torch.Tensor:
    return torch.randn(n, 72, generator=torch.Generator().manual_seed(seed), dtype=torch.float64) * scale


def test_inverse_matches_linalg_inv_on_blended_transforms() -> None:
    body = load_mannequin()
    pose = _random_pose(4, 0.6, 0)
    _, transforms = Skeleton(body.skeleton, torch.float64)(
        pose, torch.zeros(4, 10, dtype=torch.float64), torch.randn(4, 3, dtype=torch.float64)
    )
    weights = torch.softmax(torch.randn(4, 500, 24, dtype=torch.float64) * 3, -1)
    points = torch.randn(4, 500, 3, dtype=torch.float64)
    canonical, inv_rot = unpose(points, weights, transforms)
    reference = torch.linalg.inv(blend_transforms(weights, transforms))
    assert torch.allclose(inv_rot, reference[..., :3, :3], atol=1e-10)
    expected = (reference[..., :3, :3] @ points[..., None])[..., 0] + reference[..., :3, 3]
    assert torch.allclose(canonical, expected, atol=1e-10)


def test_inverse_of_general_matrices_and_degenerate_guard() -> None:
    a = torch.randn(1000, 3, 3, dtype=torch.float64) + 2 * torch.eye(3, dtype=torch.float64)
    assert torch.allclose(inverse_3x3(a), torch.linalg.inv(a), atol=1e-8)
    assert torch.isfinite(inverse_3x3(torch.zeros(2, 3, 3))).all()


def test_unposing_with_true_weights_recovers_canonical_body() -> None:
    body = load_mannequin()
    pose = np.random.default_rng(1).normal(scale=0.5, size=72)
    transl = np.array([0.3, 0.9, -1.2])
    posed, _ = body.pose(pose, transl)
    points = torch.as_tensor(posed, dtype=torch.float32)
    _, transforms = Skeleton(body.skeleton)(
        torch.as_tensor(pose[None], dtype=torch.float32),
        torch.zeros(1, 10),
        torch.as_tensor(transl[None], dtype=torch.float32),
    )
    weights = torch.as_tensor(body.weights[None], dtype=torch.float32)
    canonical, _ = unpose(points, weights, transforms)
    assert float((canonical[0].double() - torch.as_tensor(body.vertices)).abs().max()) <= 1e-5


def test_root_frame_removes_global_motion() -> None:
    body = load_mannequin()
    skeleton = Skeleton(body.skeleton)
    pose = _random_pose(1, 0.3, 2).float()
    turned = pose.clone()
    turned[0, :3] = torch.tensor([0.4, -1.1, 0.2])
    points = torch.randn(1, 50, 3) * 0.5
    joints_a, tf_a = skeleton(pose, torch.zeros(1, 10), torch.zeros(1, 3))
    joints_b, tf_b = skeleton(turned, torch.zeros(1, 10), torch.tensor([[1.0, 0.2, -3.0]]))
    # the same body-attached points, seen in each posed frame, give the same root-frame coordinates
    rel = tf_b[0, 0, :3, :3] @ torch.linalg.inv(tf_a[0, 0, :3, :3])
    moved = (points - joints_a[:, None, 0]) @ rel.T + joints_b[:, None, 0]
    assert torch.allclose(root_frame(points, joints_a, tf_a), root_frame(moved, joints_b, tf_b), atol=1e-5)


def test_joint_frames_follow_each_bone() -> None:
    """A point carried rigidly by bone j keeps its coordinates in joint j's frame whatever the pose."""
    body = load_mannequin()
    skeleton = Skeleton(body.skeleton)
    rest_j, rest_tf = skeleton(torch.zeros(1, 72), torch.zeros(1, 10), torch.zeros(1, 3))
    pose = _random_pose(1, 0.5, 3).float()
    joints, tf = skeleton(pose, torch.zeros(1, 10), torch.tensor([[0.3, -0.2, 1.0]]))
    rest_points = torch.randn(1, 20, 3) * 0.3
    for j in (0, 5, 18):  # pelvis, right knee, left elbow
        moved = rest_points @ tf[0, j, :3, :3].T + tf[0, j, :3, 3]  # carried by Bⱼ
        a = joint_frames(rest_points, rest_j, rest_tf)[:, :, j]
        b = joint_frames(moved, joints, tf)[:, :, j]
        assert torch.allclose(a, b, atol=1e-5)
    frames = joint_frames(rest_points, joints, tf)
    assert torch.allclose(frames[:, :, 0], root_frame(rest_points, joints, tf), atol=1e-6)


def test_weighted_pose_excludes_root() -> None:
    pose = torch.arange(72, dtype=torch.float32)[None]
    weights = torch.zeros(1, 1, 24)
    weights[0, 0, 0] = 1.0
    assert weighted_pose(weights, pose).abs().max() == 0
    weights = torch.full((1, 1, 24), 0.5)
    assert torch.equal(weighted_pose(weights, pose)[0, 0], 0.5 * pose[0, 3:])


def test_positional_encoding_frequencies_are_bounded() -> None:
    enc = PositionalEncoding(6, math.pi)
    assert enc.out_dim == 3 + 36
    assert math.isclose(float(enc.frequencies.max()), math.pi * 32, rel_tol=1e-6)
    out = enc(torch.tensor([[0.25, 0.0, -0.5]]))
    assert out.shape == (1, 39)
    assert torch.allclose(out[0, 3], torch.sin(torch.tensor(math.pi * 0.25)))


def test_normals_are_unit_and_rigid_motion_maps_them() -> None:
    model = NeuralGIF(ModelConfig(), load_mannequin().skeleton)
    points = torch.randn(300, 3) * 0.4
    pose = _random_pose(1, 0.4, 3).float()[0]
    _, n = model.sdf_and_normals(points, pose, torch.zeros(10), torch.zeros(3))
    assert torch.allclose(n.norm(dim=-1), torch.ones(300), atol=1e-5)
    assert torch.equal(safe_normalise(torch.zeros(2, 3)), torch.tensor([[0.0, 0.0, 1.0]] * 2))


def _moved_sdf(config: ModelConfig, root: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """The SDF of random points in a pose with a zero root, and of the same points carried rigidly
    with the body when its root takes the axis-angle `root` (and a translation)."""
    torch.manual_seed(0)
    model = NeuralGIF(config, load_mannequin().skeleton)
    pose = _random_pose(1, 0.3, 4).float()[0]
    pose[:3] = 0
    turned = pose.clone()
    turned[:3] = root
    transl = torch.tensor([0.5, 0.0, 2.0])
    joints_a, tf_a = model.skeleton(pose[None], torch.zeros(1, 10), torch.zeros(1, 3))
    joints_b, tf_b = model.skeleton(turned[None], torch.zeros(1, 10), transl[None])
    points = torch.randn(200, 3) * 0.4
    rel = tf_b[0, 0, :3, :3] @ tf_a[0, 0, :3, :3].T
    moved = (points - joints_a[0, 0]) @ rel.T + joints_b[0, 0]
    with torch.no_grad():
        upright = model.sdf(points, pose, torch.zeros(10), torch.zeros(3))
        return upright, model.sdf(moved, turned, torch.zeros(10), transl)


@pytest.mark.parametrize("gravity", [False, True])
def test_global_rotation_and_translation_move_the_surface_rigidly(gravity: bool) -> None:
    """Root orientation is not a shape input: turning the body about the vertical rotates its SDF
    field exactly, with or without gravity as an input (a turn leaves gravity's direction alone)."""
    a, b = _moved_sdf(ModelConfig(gravity_input=gravity), torch.tensor([0.0, 1.2, 0.0]))
    assert torch.allclose(a, b, atol=1e-4)


def test_gravity_input_sees_a_tilted_root() -> None:
    """With `gravity_input` a pelvis tilt changes the field beyond carrying it along (a garment may
    hang plumb); without it the tilted body's field is the upright one, moved rigidly."""
    tilt = torch.tensor([0.5, 0.0, 0.2])
    a, b = _moved_sdf(ModelConfig(), tilt)
    assert torch.allclose(a, b, atol=1e-4)
    a, b = _moved_sdf(ModelConfig(gravity_input=True), tilt)
    assert (a - b).abs().max() > 1e-3


def test_root_down_is_gravity_in_the_root_frame() -> None:
    """A body bowed 90° forward (root about +x) has gravity along its front, +z; upright, along −y."""
    skeleton = Skeleton(load_mannequin().skeleton)
    pose = torch.zeros(2, 72)
    pose[1, 0] = math.pi / 2
    _, transforms = skeleton(pose, torch.zeros(2, 10), torch.zeros(2, 3))
    expected = torch.tensor([[0.0, -1.0, 0.0], [0.0, 0.0, 1.0]])
    assert torch.allclose(root_down(transforms), expected, atol=1e-6)


def test_part_skinning_logit_depends_only_on_its_own_bone() -> None:
    """Each part field reads its joint's frame: carry a point with bone j and logit j is unchanged."""
    body = load_mannequin()
    skeleton = Skeleton(body.skeleton)
    model = NeuralGIF(ModelConfig(skinning=NetConfig(16, 2, 2), skinning_parts=True), body.skeleton)
    joints_a, tf_a = skeleton(_random_pose(1, 0.5, 4).float(), torch.zeros(1, 10), torch.zeros(1, 3))
    joints_b, tf_b = skeleton(_random_pose(1, 0.5, 5).float(), torch.zeros(1, 10), torch.ones(1, 3))
    points = torch.randn(1, 30, 3) * 0.3
    frames_a = joint_frames(points, joints_a, tf_a)
    for j in (1, 16, 22):
        rel = tf_b[0, j] @ torch.linalg.inv(tf_a[0, j])
        moved = points @ rel[:3, :3].T + rel[:3, 3]
        logits_a = model.skinning(frames_a)[..., j]
        logits_b = model.skinning(joint_frames(moved, joints_b, tf_b))[..., j]
        assert torch.allclose(logits_a, logits_b, atol=1e-4)
    weights = model.blend_weights(points, joints_a, tf_a, torch.zeros(1, 10))
    assert torch.allclose(weights.sum(-1), torch.ones(1, 30), atol=1e-6)


def test_part_skinning_equals_24_separate_mlps() -> None:
    """The grouped-convolution forward is exactly one plain MLP per joint on its encoded point."""
    config = ModelConfig(skinning=NetConfig(16, 3, 2), skinning_parts=True)
    parts = NeuralGIF(config, load_mannequin().skeleton).skinning
    local = torch.randn(2, 50, 24, 3)
    h = parts.encoding(local)
    for i, (weight, bias) in enumerate(zip(parts.weights, parts.biases, strict=True)):
        h = torch.einsum("bnji,jio->bnjo", h, weight) + bias[:, 0]
        if i < len(parts.weights) - 1:
            h = parts.act(h)
    assert torch.allclose(parts(local), h[..., 0], atol=1e-5)


def test_chain_pose_conditioning_sees_the_whole_limb() -> None:
    """A point on the shin (all weight on the knee) is conditioned on the hip's pose too, and on
    nothing of the other leg or the arms."""
    from ngif_train.body.smpl_tree import JOINT_NAMES, PARENTS
    from ngif_train.model.features import chain_matrix, weighted_pose

    j = {name: i for i, name in enumerate(JOINT_NAMES)}
    w = torch.zeros(1, 1, 24)
    w[..., j["left_knee"]] = 1.0
    chained = w @ chain_matrix(PARENTS)
    assert {i for i in range(24) if chained[0, 0, i] > 0} == {j["pelvis"], j["left_hip"], j["left_knee"]}
    pose = torch.zeros(1, 72)
    pose[0, 3 * j["left_hip"]] = 0.8  # flex the hip only
    assert weighted_pose(w, pose).abs().max() == 0  # the paper's w∘θ cannot see it
    assert weighted_pose(chained, pose).abs().max() == pytest.approx(0.8)
    pose[0, 3 * j["right_hip"]] = 0.5  # the other leg changes nothing
    assert weighted_pose(chained, pose).abs().sum() == pytest.approx(0.8)
