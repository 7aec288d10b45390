"""Meshes from an SDF: a coarse-to-fine narrow-band grid, then marching cubes at level 0.

The grid is evaluated at stride S (8 by default), then each level halves the stride and
evaluates the new points only in cells near the surface: a cell is refined when its corners
change sign or the smallest |sdf| at its corners is below `band` × its diagonal. Every other new
point gets the trilinear interpolation of its coarse cell, which keeps that cell's sign and a
magnitude above the threshold, so it can never create a surface. For an SDF that is `band`-
Lipschitz this gives exactly the dense grid's mesh (tests/test_model_meshing.py checks it) for a
fraction of the queries (REFERENCE §2: ~0.5 M instead of 17 M at 256³).
"""

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import trimesh
from skimage import measure

SdfFn = Callable[[np.ndarray], np.ndarray]  # points (K, 3) float32 → signed distances (K,)


@dataclass(frozen=True)
class Grid:
    """A regular grid of `shape` points, `spacing` metres apart, first point at `origin`."""

    origin: np.ndarray  # (3,)
    spacing: float
    shape: tuple[int, int, int]

    def points(self, index: np.ndarray) -> np.ndarray:
        """World coordinates (K, 3) float32 of integer grid indices (K, 3)."""
        return (self.origin + index * self.spacing).astype(np.float32)


def grid_for_box(low: np.ndarray, high: np.ndarray, resolution: int, stride: int = 8) -> Grid:
    """A grid with cubic cells over the box: `resolution` cells along its longest side, the other
    sides rounded up to whole multiples of `stride` cells, centred on the box."""
    low, high = np.asarray(low, dtype=np.float64), np.asarray(high, dtype=np.float64)
    extent = high - low
    spacing = float(extent.max()) / resolution
    cells = np.maximum(np.ceil(extent / spacing / stride).astype(int), 1) * stride
    cells[int(np.argmax(extent))] = resolution
    origin = (low + high) / 2 - cells * spacing / 2
    return Grid(origin=origin, spacing=spacing, shape=tuple(int(c) + 1 for c in cells))


def coarse_stride(resolution: int, largest: int = 8) -> int:
    """The largest power of two ≤ `largest` that divides `resolution`."""
    stride = 1
    while stride * 2 <= largest and resolution % (stride * 2) == 0:
        stride *= 2
    return stride


def _evaluate(sdf: SdfFn, grid: Grid, index: np.ndarray) -> np.ndarray:
    return np.asarray(sdf(grid.points(index)), dtype=np.float32).reshape(len(index))


def dense_values(sdf: SdfFn, grid: Grid) -> np.ndarray:
    """The SDF at every grid point, shape `grid.shape`."""
    index = np.stack(np.meshgrid(*(np.arange(n) for n in grid.shape), indexing="ij"), -1).reshape(-1, 3)
    return _evaluate(sdf, grid, index).reshape(grid.shape)


def _upsample2(coarse: np.ndarray) -> np.ndarray:
    """Trilinear refinement of a lattice by 2 along every axis: (a, b, c) → (2a−1, 2b−1, 2c−1)."""
    out = coarse
    for axis in range(3):
        n = out.shape[axis]
        shape = list(out.shape)
        shape[axis] = 2 * n - 1
        fine = np.empty(shape, dtype=out.dtype)
        take = [slice(None)] * 3
        take[axis] = slice(0, None, 2)
        fine[tuple(take)] = out
        take[axis] = slice(1, None, 2)
        lo = [slice(None)] * 3
        hi = [slice(None)] * 3
        lo[axis], hi[axis] = slice(0, n - 1), slice(1, n)
        fine[tuple(take)] = 0.5 * (out[tuple(lo)] + out[tuple(hi)])
        out = fine
    return out


def _active_cells(lattice: np.ndarray, threshold: float) -> np.ndarray:
    """Cells (a−1, b−1, c−1) of a point lattice whose corners change sign or come within `threshold`."""
    corners = [
        lattice[i : lattice.shape[0] - 1 + i, j : lattice.shape[1] - 1 + j, k : lattice.shape[2] - 1 + k]
        for i in (0, 1)
        for j in (0, 1)
        for k in (0, 1)
    ]
    low = np.minimum.reduce(corners)
    high = np.maximum.reduce(corners)
    near = np.minimum.reduce([np.abs(c) for c in corners]) < threshold
    return near | ((low <= 0) & (high >= 0))


def _cell_closure(cells: np.ndarray) -> np.ndarray:
    """Points of the twice-finer lattice that lie in (the closure of) any marked cell."""
    a, b, c = cells.shape
    mark = np.zeros((2 * a + 1, 2 * b + 1, 2 * c + 1), dtype=bool)
    for i in range(3):
        for j in range(3):
            for k in range(3):
                mark[i : i + 2 * a : 2, j : j + 2 * b : 2, k : k + 2 * c : 2] |= cells
    return mark


def narrow_band_values(sdf: SdfFn, grid: Grid, stride: int = 8, band: float = 2.0) -> tuple[np.ndarray, int]:
    """The SDF on `grid` by coarse-to-fine refinement near the surface (see the module docstring);
    returns the values (`grid.shape`) and how many points were evaluated. Every grid dimension − 1
    must be a multiple of `stride` (a power of two)."""
    if stride & (stride - 1) or any((n - 1) % stride for n in grid.shape):
        raise ValueError(f"grid of {grid.shape} points does not refine from stride {stride}")
    axes = [np.arange(0, n, stride) for n in grid.shape]
    index = np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, 3)
    lattice = _evaluate(sdf, grid, index).reshape([len(a) for a in axes])
    evaluated = len(index)
    while stride > 1:
        threshold = band * stride * grid.spacing * math.sqrt(3.0)
        todo = _cell_closure(_active_cells(lattice, threshold))
        todo[::2, ::2, ::2] = False  # the coarse points are known
        fine = _upsample2(lattice)
        stride //= 2
        index = np.argwhere(todo)
        fine[todo] = _evaluate(sdf, grid, index * stride)
        evaluated += len(index)
        lattice = fine
    return lattice, evaluated


def marching_cubes(values: np.ndarray, grid: Grid) -> trimesh.Trimesh:
    """The level-0 surface of grid values in world coordinates, outward-facing (sdf < 0 inside);
    an empty mesh when the values do not cross 0."""
    if not (values.min() < 0.0 < values.max()):
        return trimesh.Trimesh(np.zeros((0, 3)), np.zeros((0, 3), dtype=np.int64), process=False)
    verts, faces, _, _ = measure.marching_cubes(values, level=0.0, spacing=(grid.spacing,) * 3)
    return trimesh.Trimesh(verts + grid.origin, faces, process=False)
