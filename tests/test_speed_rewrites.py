"""Each formula rewritten for onnxruntime's speed equals the plain formula it replaces."""

from pathlib import Path

import numpy as np
import onnxruntime
import pytest
import torch

from ngif_train.model.affine import apply_3x3
from ngif_train.model.config import PriorConfig
from ngif_train.model.encoding import PositionalEncoding
from ngif_train.model.features import joint_distances, weighted_pose
from ngif_train.model.first_argmin import first_argmin
from ngif_train.model.skinning_prior import SkinningPrior

GEN = torch.Generator().manual_seed(0)
FAR = torch.tensor([30.0, -5.0, 100.0], dtype=torch.float64)  # a translation far from the origin


def _randn(*shape: int) -> torch.Tensor:
    return torch.randn(*shape, generator=GEN, dtype=torch.float64)


def _rotations(*batch: int) -> torch.Tensor:
    q, _ = torch.linalg.qr(_randn(*batch, 3, 3))
    return q


def test_joint_distances_by_expanded_squares_are_the_distances() -> None:
    """‖p‖² − 2p·J + ‖J‖² about the first joint, against ‖p − J‖, whatever the translation."""
    joints = 0.5 * _randn(2, 24, 3) + FAR
    points = 0.8 * _randn(2, 500, 3) + FAR
    plain = (points[:, :, None] - joints[:, None]).norm(dim=-1)
    assert torch.allclose(joint_distances(points, joints), plain, rtol=0, atol=1e-9)
    points, joints = points.float(), joints.float()
    plain = (points[:, :, None] - joints[:, None]).double().norm(dim=-1)  # of the same float32 inputs
    error = (joint_distances(points, joints).double() - plain).abs().max()
    assert error < 2e-5  # float32 100 m from the origin: micrometres (about the origin: centimetres)


def test_joint_distance_at_a_joint_is_zero_with_finite_gradient() -> None:
    joints = (_randn(1, 24, 3) + FAR).float()
    points = joints[:, 3:4].clone().requires_grad_(True)
    distance = joint_distances(points, joints)[0, 0, 3]
    distance.backward()
    assert distance < 1e-3 and torch.isfinite(points.grad).all()


def test_capsule_distance_by_expanded_squares_is_the_segment_distance() -> None:
    prior = SkinningPrior(PriorConfig())
    prior.starts.copy_(0.2 * _randn(24, 3))
    prior.ends.copy_(prior.starts + 0.2 * _randn(24, 3))
    prior.radius.copy_(0.05 * _randn(24).abs())
    prior = prior.double()
    transforms = torch.eye(4, dtype=torch.float64).repeat(2, 24, 1, 1)
    transforms[..., :3, :3] = _rotations(2, 24)
    transforms[..., :3, 3] = 0.5 * _randn(2, 24, 3) + FAR
    points = _randn(2, 300, 3) + FAR
    rot, trans = transforms[..., :3, :3], transforms[..., :3, 3]
    a = (rot @ prior.starts[..., None])[..., 0] + trans  # posed segment ends (2, 24, 3)
    b = (rot @ prior.ends[..., None])[..., 0] + trans
    pa, ab = points[:, :, None] - a[:, None], (b - a)[:, None]
    t = ((pa * ab).sum(-1) / (ab * ab).sum(-1)).clamp(0, 1)
    plain = (pa - t[..., None] * ab).norm(dim=-1) - prior.radius
    assert torch.allclose(prior.surface_distance(points, transforms), plain, rtol=0, atol=1e-9)


@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
def test_positional_encoding_by_block_matrix_is_the_per_octave_sinusoids(dtype: torch.dtype) -> None:
    encoding = PositionalEncoding(6, torch.pi).to(dtype)
    x = _randn(4, 100, 3).to(dtype)
    omega = encoding.frequencies
    angles = (omega[:, None] * x[..., None, :]).flatten(-2)  # ω₀x, ω₀y, ω₀z, ω₁x, …
    assert torch.equal(encoding(x), torch.cat([x, angles.sin(), angles.cos()], -1))


def test_weighted_pose_by_block_diagonal_is_the_scaled_joint_rotations() -> None:
    pose = _randn(2, 72).float()
    weights = torch.softmax(_randn(2, 50, 24), -1).float()
    plain = (weights[..., 1:, None] * pose.reshape(2, 1, 24, 3)[:, :, 1:]).flatten(-2)
    assert torch.equal(weighted_pose(weights, pose), plain)


@pytest.mark.parametrize(("dtype", "tolerance"), [(torch.float32, 1e-6), (torch.float64, 1e-14)])
def test_multiply_and_sum_is_the_3x3_matrix_product(dtype: torch.dtype, tolerance: float) -> None:
    matrices, vectors = _randn(2, 1000, 3, 3).to(dtype), _randn(2, 1000, 3).to(dtype)
    plain = (matrices @ vectors[..., None])[..., 0]
    assert torch.allclose(apply_3x3(matrices, vectors), plain, rtol=tolerance, atol=tolerance)


class _FirstArgmin(torch.nn.Module):
    def forward(self, values: torch.Tensor) -> torch.Tensor:
        return first_argmin(values)


@pytest.mark.parametrize("size", [2048, 2000, 7])
@pytest.mark.parametrize("tied", [False, True])
def test_first_argmin_is_argmin_with_ties_to_the_first(size: int, tied: bool, tmp_path: Path) -> None:
    """In torch and in onnxruntime (traced at one number of rows, run at another); tied values are
    whole numbers in [0, 4), so most rows hold their least value more than once."""
    values = torch.randint(0, 4, (2, 300, size), generator=GEN).double() if tied else _randn(2, 300, size)
    repeated = (values == values.amin(-1, keepdim=True)).sum(-1).gt(1).double().mean()
    assert repeated > 0.5 if tied else repeated == 0
    assert torch.equal(first_argmin(values), values.argmin(-1))
    path = tmp_path / "first_argmin.onnx"
    torch.onnx.export(
        _FirstArgmin(), (values[:, :16],), str(path), dynamo=False, opset_version=17,
        input_names=["values"], output_names=["index"],
        dynamic_axes={"values": {1: "n"}, "index": {1: "n"}},
    )  # fmt: skip
    served = onnxruntime.InferenceSession(str(path), providers=["CPUExecutionProvider"])
    (index,) = served.run(None, {"values": values.numpy()})
    assert np.array_equal(index, values.argmin(-1).numpy())
