"""Nearest-body skinning weights: each point takes the weights of the closest posed body vertex.

The official code's ground truth for f_w pre-training, and the blend weights of ablation (a)
(a canonical SDF without a learned canonical mapping).
"""

import numpy as np
from scipy.spatial import cKDTree

from ngif_train.body.body_model import BodyModel


class NearestBody:
    """The body posed at `pose` (72,) and `transl` (3,), ready for nearest-vertex look-ups."""

    def __init__(self, body: BodyModel, pose: np.ndarray, transl: np.ndarray) -> None:
        posed, _ = body.pose(pose, transl)
        self.weights_table = body.weights.astype(np.float32)
        self.tree = cKDTree(posed[0])

    def query(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Distance (N,) to, and index (N,) int32 of, the posed body vertex nearest to each point."""
        distance, index = self.tree.query(np.asarray(points, dtype=np.float64), workers=-1)
        return distance, index.astype(np.int32)

    def indices(self, points: np.ndarray) -> np.ndarray:
        """Index (N,) int32 of the posed body vertex nearest to each point (N, 3)."""
        return self.query(points)[1]

    def weights(self, points: np.ndarray) -> np.ndarray:
        """Skinning weights (N, 24) float32 of the nearest posed body vertex of each point."""
        return self.weights_table[self.indices(points)]
