"""Closed-form inverse of per-point blended affine transforms (no torch.inverse: exportable).

For A x + t, the inverse is A⁻¹(x − t) with A⁻¹ = adj(A) / det(A) from the 3×3 cofactors. Only
multiplies, adds and one division: standard ONNX ops, < 0.5 % of the MLP time.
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


def invert_affine(transforms: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Inverse (A⁻¹, −A⁻¹t) of affine (..., 4, 4) transforms, as a (..., 3, 3) and a (..., 3)."""
    inv = inverse_3x3(transforms[..., :3, :3])
    return inv, -(inv @ transforms[..., :3, 3:])[..., 0]


def unpose(
    points: torch.Tensor, weights: torch.Tensor, transforms: torch.Tensor
) -> tuple[torch.Tensor, torch.Tensor]:
    """Canonical points p̄ = (Σ wᵢBᵢ)⁻¹ p (B, N, 3) of posed points (B, N, 3) with blend weights
    (B, N, 24) and joint transforms (B, 24, 4, 4), and the per-point inverse 3×3 (B, N, 3, 3)."""
    inv_rot, inv_trans = invert_affine(blend_transforms(weights, transforms))
    return (inv_rot @ points[..., None])[..., 0] + inv_trans, inv_rot
