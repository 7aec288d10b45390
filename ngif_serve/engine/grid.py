"""The sampling grid: a tight box around the posed joints with cubic voxels."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

# cells along the longest axis at the coarsest level, whose wider band (extraction.TOP_BAND_FACTOR)
# keeps what a level of twice as many cells finds
COARSE_CELLS = 16


@dataclass(frozen=True)
class GridPlan:
    """Regular grid of ``cells + 1`` nodes per axis from ``origin`` with spacing ``voxel`` (metres).

    ``cells`` are multiples of ``coarse_stride`` (a power of two), so every level of the
    coarse-to-fine pyramid lies on the same nodes.
    """

    origin: np.ndarray  # [3] float64, world position of node (0, 0, 0)
    voxel: float
    cells: tuple[int, int, int]
    coarse_stride: int

    @property
    def node_shape(self) -> tuple[int, int, int]:
        nx, ny, nz = self.cells
        return nx + 1, ny + 1, nz + 1

    @property
    def node_count(self) -> int:
        return int(np.prod(self.node_shape))

    def points(self, index: np.ndarray) -> np.ndarray:
        """World positions (float32 [M,3]) of integer node indices [M,3]."""
        return (self.origin + index * self.voxel).astype(np.float32)

    def dense(self, sdf: Callable[[np.ndarray], np.ndarray]) -> np.ndarray:
        """``sdf`` (float32 [M,3] world points → [M]) at every node, node-shaped: the dense grid."""
        index = np.stack(np.meshgrid(*(np.arange(n) for n in self.node_shape), indexing="ij"), axis=-1)
        return sdf(self.points(index.reshape(-1, 3))).reshape(self.node_shape)


def coarse_stride_for(resolution: int, coarse_cells: int = COARSE_CELLS) -> int:
    """Largest power of two that leaves at least ``coarse_cells`` coarse cells."""
    stride = 1
    while resolution // (stride * 2) >= coarse_cells:
        stride *= 2
    return stride


def plan_grid(
    joints: np.ndarray, margin: float, resolution: int, coarse_cells: int = COARSE_CELLS
) -> GridPlan:
    """Box = bounding box of ``joints`` padded by ``margin``; ``resolution`` cells on its longest side.

    Each axis is rounded up to whole coarse cells by growing the box symmetrically.
    """
    lo = joints.min(axis=0).astype(np.float64) - margin
    hi = joints.max(axis=0).astype(np.float64) + margin
    extent = hi - lo
    stride = coarse_stride_for(resolution, coarse_cells)
    voxel = float(extent.max()) / resolution
    cells = np.maximum(np.ceil(extent / voxel / stride - 1e-9).astype(int), 1) * stride
    origin = (lo + hi) / 2 - cells * voxel / 2
    return GridPlan(
        origin=origin, voxel=voxel, cells=(int(cells[0]), int(cells[1]), int(cells[2])), coarse_stride=stride
    )
