"""The shape map: a multi-shape model's canonical space is the mean shape's rest pose.

Un-posing with a body's own joint transforms lands a point in *that* body's rest pose, where a
taller or broader body lies centimetres from the mean one (mannequin β1 = ±2: 74 mm on average).
Without this map f_def-β has to learn that offset from a handful of training bodies, and between
them it interpolates poorly. The body model already knows the offset: every joint i gets an affine
map of the rest pose, Sᵢ(β) = I + Σₖ Mᵢₖ (βₖ − β̄ₖ), fitted by least squares so that
Σᵢ wᵢ Sᵢ(β) v̄ gives the training bodies' vertices v(β) from the mean body's v̄ (mannequin:
0.1–0.5 mm mean residual). A point p̄ in a β body's rest space maps back with the blend weights of
its un-posing, p̄₀ = (Σ wᵢ Sᵢ(β))⁻¹ p̄, the same closed-form inverse. What the map misses (clothing,
the residual) is left to f_def-β and to β as an input.
"""

import numpy as np
import torch

from ngif_train.body.smpl_tree import NUM_BETAS, NUM_JOINTS
from ngif_train.model.affine import unpose
from ngif_train.model.shape_fit import fit_linear_in_betas

_RIDGE = 1e-6  # × the mean diagonal of the normal equations: joints few vertices move stay near I


class ShapeMap(torch.nn.Module):
    """Per-joint affine rest-pose maps Sᵢ(β) from the mean training shape β̄ to shape β."""

    def __init__(self) -> None:
        super().__init__()
        self.register_buffer("shape_dirs", torch.zeros(NUM_JOINTS, 3, 4, NUM_BETAS))  # Mᵢₖ
        self.register_buffer("mean_betas", torch.zeros(NUM_BETAS))  # β̄

    def set_shapes(self, betas: np.ndarray, vertices: np.ndarray, weights: np.ndarray) -> None:
        """Fit the maps over bodies of one topology: betas (S, 10), vertices (S, V, 3), skinning
        weights (S, V, 24). One shape (or shapes that vary no component) gives Sᵢ = I."""
        base, dirs = fit_linear_in_betas(betas, np.asarray(vertices, np.float64))  # (V, 3), (V, 3, 10)
        mean = np.asarray(betas, np.float64).mean(0)
        rest = base + dirs @ mean
        w = np.asarray(weights, np.float64).mean(0)
        design = (w[:, :, None] * np.c_[rest, np.ones(len(rest))][:, None, :]).reshape(len(rest), -1)
        normal = design.T @ design
        normal += _RIDGE * np.trace(normal) / len(normal) * np.eye(len(normal))
        target = dirs.reshape(len(rest), 3 * NUM_BETAS)
        solved = np.linalg.solve(normal, design.T @ target)  # (24·4, 3·10)
        m = solved.reshape(NUM_JOINTS, 4, 3, NUM_BETAS).transpose(0, 2, 1, 3)
        self.shape_dirs.copy_(torch.as_tensor(m, dtype=self.shape_dirs.dtype))
        self.mean_betas.copy_(torch.as_tensor(mean, dtype=self.mean_betas.dtype))

    def transforms(self, betas: torch.Tensor) -> torch.Tensor:
        """Sᵢ(β) as 4×4 matrices (B, 24, 4, 4) for betas (B, 10)."""
        top = torch.einsum("jcxk,bk->bjcx", self.shape_dirs, betas - self.mean_betas)
        eye = torch.eye(4, dtype=betas.dtype, device=betas.device)
        pad = torch.zeros_like(top[..., :1, :])
        return eye + torch.cat([top, pad], -2)

    def forward(
        self, points: torch.Tensor, weights: torch.Tensor, betas: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """Mean-shape rest points p̄₀ (B, N, 3) of rest points (B, N, 3) of shapes betas (B, 10) with
        blend weights (B, N, 24), and the per-point 3×3 inverse (B, N, 3, 3)."""
        return unpose(points, weights, self.transforms(betas))
