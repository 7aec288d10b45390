"""Closed-form inverse of per-point blended affine transforms (no torch.inverse: exportable).

For A x + t, the inverse is A⁻¹(x − t) with A⁻¹ = adj(A) / det(A) from the 3×3 cofactors. Only
multiplies, adds and one division: standard ONNX ops, a few % of the MLP time.
"""

import torch

from ngif_train.body.skinning import blend_transforms

DET_EPS = 1e-8  # |det A| below this (a degenerate blend) is replaced by this value


def inverse_3x3(a: torch.Tensor) -> torch.Tensor:
    """Inverse of (..., 3, 3) matrices via the adjugate; near-singular ones get |det| = DET_EPS."""
    a00, a01, a02 = a[..., 0, 0], a[..., 0, 1], a[..., 0, 2]
    a10, a11, a12 = a[..., 1, 0], a[..., 1, 1], a[..., 1, 2]
    a20, a21, a22 = a[..., 2, 0], a[..., 2, 1], a[..., 2, 2]
    c00 = a11 * a22 - a12 * a21
    c01 = a12 * a20 - a10 * a22
    c02 = a10 * a21 - a11 * a20
    det = a00 * c00 + a01 * c01 + a02 * c02
    det = torch.where(det.abs() < DET_EPS, torch.full_like(det, DET_EPS), det)
    adj = torch.stack(
        [
            c00,
            a02 * a21 - a01 * a22,
            a01 * a12 - a02 * a11,
            c01,
            a00 * a22 - a02 * a20,
            a02 * a10 - a00 * a12,
            c02,
            a01 * a20 - a00 * a21,
            a00 * a11 - a01 * a10,
        ],
        -1,
    )
    return (adj / det[..., None]).reshape(a.shape)


def apply_3x3(matrices: torch.Tensor, vectors: torch.Tensor) -> torch.Tensor:
    """Per-point products (..., 3, 3) × (..., 3) as multiply-and-sum: onnxruntime runs batched
    3×3 MatMuls several times slower."""
    return (matrices * vectors[..., None, :]).sum(-1)


def repose(points: torch.Tensor, weights: torch.Tensor, transforms: torch.Tensor) -> torch.Tensor:
    """Posed points (Σ wᵢBᵢ) p̄ (B, N, 3) of canonical points (B, N, 3): linear blend skinning."""
    blended = blend_transforms(weights, transforms)
    return apply_3x3(blended[..., :3, :3], points) + blended[..., :3, 3]


def unpose(
    points: torch.Tensor, weights: torch.Tensor, transforms: torch.Tensor
) -> tuple[torch.Tensor, torch.Tensor]:
    """Canonical points p̄ = (Σ wᵢBᵢ)⁻¹ p = A⁻¹(p − t) (B, N, 3) of posed points (B, N, 3) with
    blend weights (B, N, 24) and joint transforms (B, 24, 4, 4), and the per-point A⁻¹ (B, N, 3, 3)."""
    blended = blend_transforms(weights, transforms)
    inv_rot = inverse_3x3(blended[..., :3, :3])
    return apply_3x3(inv_rot, points - blended[..., :3, 3]), inv_rot
