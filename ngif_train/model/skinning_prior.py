"""A smooth skinning-weight prior of posed points: diffused weights of a thinned body posed in the graph.

K body vertices (farthest-point samples of the canonical body) are posed by linear blend skinning
with the frame's joint transforms; a point p takes the kernel average of their weights,

    w_prior(p) = Σₖ aₖ wₖ / Σₖ aₖ,   aₖ = exp(−(dₖ − d₀) / h),   h = floor + spread · d₀,

dₖ = ‖p − vₖ‖, d₀ = minₖ dₖ. On the body this is close to the body's own weights; away from it
the kernel widens, so free space between two legs blends both legs and a point far from every
limb keeps the weights of the body part nearest to it in *this* pose. f_w then only learns a
bounded residual (`ngif_train.model.neural_gif`): in a pose it never saw, the mapping stays
the body's, and un-posed free space cannot land inside another canonical body part.
Everything is dense tensor code (two small matrix products per point), so it traces to ONNX.
"""

import numpy as np
import torch

from ngif_train.body.skeleton import NUM_JOINTS
from ngif_train.model.config import PriorConfig

_DIST_EPS = 1e-12


def farthest_points(points: np.ndarray, count: int) -> np.ndarray:
    """Indices of `count` farthest-point samples of points (V, 3), starting from the first point."""
    count = min(count, len(points))
    chosen = np.zeros(count, dtype=np.int64)
    gap = np.full(len(points), np.inf)
    for k in range(1, count):
        gap = np.minimum(gap, np.linalg.norm(points - points[chosen[k - 1]], axis=1))
        chosen[k] = int(np.argmax(gap))
    return chosen


class SkinningPrior(torch.nn.Module):
    """Prior blend weights (B, N, 24) of posed points from `config.vertices` posed body vertices."""

    def __init__(self, config: PriorConfig) -> None:
        super().__init__()
        self.config = config
        self.register_buffer("rest_vertices", torch.zeros(config.vertices, 3))
        self.register_buffer("vertex_weights", torch.full((config.vertices, NUM_JOINTS), 1.0 / NUM_JOINTS))

    @torch.no_grad()
    def set_body(self, vertices: np.ndarray, weights: np.ndarray) -> None:
        """Take the prior's vertices from a canonical body: vertices (V, 3), weights (V, 24)."""
        index = farthest_points(np.asarray(vertices, np.float64), self.config.vertices)
        if len(index) < self.config.vertices:
            raise ValueError(f"the body has {len(vertices)} vertices, the prior needs {self.config.vertices}")
        self.rest_vertices.copy_(torch.as_tensor(vertices[index], dtype=torch.float32))
        self.vertex_weights.copy_(torch.as_tensor(weights[index], dtype=torch.float32))

    def posed_vertices(self, transforms: torch.Tensor) -> torch.Tensor:
        """The prior's vertices (B, K, 3) posed by LBS with joint transforms (B, 24, 4, 4)."""
        blended = (self.vertex_weights @ transforms.reshape(-1, NUM_JOINTS, 16)).reshape(
            -1, len(self.rest_vertices), 4, 4
        )
        rot, trans = blended[..., :3, :3], blended[..., :3, 3]
        return (rot * self.rest_vertices[None, :, None, :]).sum(-1) + trans

    def forward(self, points: torch.Tensor, transforms: torch.Tensor) -> torch.Tensor:
        vertices = self.posed_vertices(transforms)
        origin = vertices[:, :1]
        p, v = points - origin, vertices - origin
        squared = (p * p).sum(-1, keepdim=True) - 2 * (p @ v.transpose(1, 2)) + (v * v).sum(-1)[:, None]
        distance = torch.sqrt(squared.clamp_min(0) + _DIST_EPS)  # (B, N, K)
        nearest = distance.min(-1, keepdim=True).values
        width = self.config.floor + self.config.spread * nearest
        kernel = torch.exp(-(distance - nearest) / width)
        return (kernel @ self.vertex_weights) / kernel.sum(-1, keepdim=True)
