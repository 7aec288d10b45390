"""Diffused skinning weights: body weights spread smoothly into the space around the body.

The target of f_w away from the body. A point takes a kernel average of the weights of the posed
body vertices near it,

    w̃(p) = Σⱼ aⱼ wⱼ / Σⱼ aⱼ,   aⱼ = exp(−(dⱼ − d₀) / h),   h = floor + spread · d₀,

over its `neighbours` nearest vertices of a randomly thinned body (dⱼ their distances, d₀ the
smallest), and w(p) = α w_v + (1 − α) w̃(p), α = exp(−δ / floor), blends in the weights w_v of
the nearest vertex v of the whole body (δ its distance). On the body this is the body's own
weight; the farther a point, the wider the kernel, so the space between two legs blends both
legs instead of jumping from one to the other as nearest-vertex weights do. Loose clothing (a
skirt) then un-poses to one consistent canonical shape instead of tearing along the seam between
the legs.
"""

import numpy as np
from scipy.spatial import cKDTree

from ngif_train.body.body_model import BodyModel
from ngif_train.training.nearest_weights import NearestBody

_CHUNK = 8192


class DiffusedBody:
    """The body posed at `pose` (72,) and `transl` (3,), ready for diffused-weight look-ups."""

    def __init__(
        self,
        body: BodyModel,
        pose: np.ndarray,
        transl: np.ndarray,
        *,
        vertices: int = 2048,
        neighbours: int = 64,
        floor: float = 0.01,
        spread: float = 0.5,
    ) -> None:
        self.nearest = NearestBody(body, pose, transl)
        keep = np.random.default_rng(0).permutation(len(body.weights))[:vertices]
        self.weights_table = self.nearest.weights_table[keep]
        self.tree = cKDTree(self.nearest.tree.data[keep])
        self.neighbours = min(neighbours, len(keep))
        self.floor = floor
        self.spread = spread

    def weights(self, points: np.ndarray) -> np.ndarray:
        """Diffused skinning weights (N, 24) float32 of points (N, 3); rows sum to one."""
        points = np.asarray(points, dtype=np.float64)
        out = np.empty((len(points), self.weights_table.shape[1]), np.float32)
        for start in range(0, len(points), _CHUNK):
            chunk = points[start : start + _CHUNK]
            dist, index = self.tree.query(chunk, k=self.neighbours, workers=-1)
            dist = dist.reshape(len(chunk), -1)
            index = index.reshape(len(chunk), -1)
            width = self.floor + self.spread * dist[:, :1]
            kernel = np.exp(-(dist - dist[:, :1]) / width).astype(np.float32)
            diffused = np.einsum("nk,nkj->nj", kernel, self.weights_table[index])
            diffused /= kernel.sum(1, keepdims=True)
            gap, vertex = self.nearest.query(chunk)
            alpha = np.exp(-gap / self.floor).astype(np.float32)[:, None]
            exact = self.nearest.weights_table[vertex]
            out[start : start + len(chunk)] = alpha * exact + (1 - alpha) * diffused
        return out
