"""Linear blend skinning: blending the per-joint transforms Bᵢ with per-point weights."""

import torch


def blend_transforms(weights: torch.Tensor, transforms: torch.Tensor) -> torch.Tensor:
    """Per-point transforms Σᵢ wᵢ Bᵢ: weights (B, N, 24), transforms (B, 24, 4, 4) → (B, N, 4, 4)."""
    return torch.einsum("bnj,bjxy->bnxy", weights, transforms)


def apply_transforms(transforms: torch.Tensor, points: torch.Tensor) -> torch.Tensor:
    """Apply per-point affine transforms (B, N, 4, 4) to points (B, N, 3)."""
    return (transforms[..., :3, :3] @ points[..., None])[..., 0] + transforms[..., :3, 3]


def skin_points(points: torch.Tensor, weights: torch.Tensor, transforms: torch.Tensor) -> torch.Tensor:
    """Pose canonical points (B, N, 3) with weights (B, N, 24) and joint transforms (B, 24, 4, 4)."""
    return apply_transforms(blend_transforms(weights, transforms), points)
