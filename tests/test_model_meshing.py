"""Coarse-to-fine narrow-band meshing equals dense meshing, with far fewer queries."""

import numpy as np
import pytest

from ngif_train.model.meshing import (
    coarse_stride,
    dense_values,
    grid_for_box,
    marching_cubes,
    narrow_band_values,
)


def _capsule(p: np.ndarray, a: np.ndarray, b: np.ndarray, r: float) -> np.ndarray:
    ab = b - a
    t = np.clip(((p - a) @ ab) / (ab @ ab), 0.0, 1.0)
    return np.linalg.norm(p - (a + t[:, None] * ab), axis=1) - r


def _figure(p: np.ndarray) -> np.ndarray:
    """An exact SDF: a body-like union of a sphere, a trunk and a thin arm (thinner than a coarse cell)."""
    head = np.linalg.norm(p - np.array([0.0, 0.7, 0.0]), axis=1) - 0.12
    trunk = _capsule(p, np.array([0.0, -0.6, 0.0]), np.array([0.0, 0.45, 0.0]), 0.18)
    arm = _capsule(p, np.array([0.15, 0.4, 0.0]), np.array([0.75, 0.1, 0.05]), 0.025)
    return np.minimum(np.minimum(head, trunk), arm).astype(np.float32)


@pytest.mark.parametrize("resolution", [64, 128])
def test_narrow_band_mesh_equals_dense_mesh(resolution: int) -> None:
    grid = grid_for_box(np.array([-0.5, -0.9, -0.4]), np.array([0.9, 0.95, 0.4]), resolution)
    dense = dense_values(_figure, grid)
    band, evaluated = narrow_band_values(_figure, grid, stride=coarse_stride(resolution), band=1.0)
    a, b = marching_cubes(dense, grid), marching_cubes(band, grid)
    assert len(a.faces) > 1000
    assert np.array_equal(a.faces, b.faces)
    assert np.allclose(a.vertices, b.vertices, atol=1e-7)
    assert evaluated < 0.35 * dense.size
    # wherever the narrow band did not evaluate, it kept the sign of the dense field
    assert np.array_equal(np.sign(band), np.sign(dense))


def test_mesh_is_outward_and_metric() -> None:
    grid = grid_for_box(np.array([-1.0, -1.0, -1.0]), np.array([1.0, 1.0, 1.0]), 96)
    values, _ = narrow_band_values(lambda p: np.linalg.norm(p, axis=1) - 0.5, grid)
    mesh = marching_cubes(values, grid)
    assert mesh.volume == pytest.approx(4 / 3 * np.pi * 0.125, rel=0.01)
    assert np.abs(np.linalg.norm(mesh.vertices, axis=1) - 0.5).max() < 1e-3


def test_no_surface_gives_an_empty_mesh() -> None:
    grid = grid_for_box(np.zeros(3), np.ones(3), 16)
    values, evaluated = narrow_band_values(lambda p: np.full(len(p), 5.0), grid)
    assert evaluated == 27 and len(marching_cubes(values, grid).faces) == 0


def test_grid_has_cubic_cells_and_refinable_shape() -> None:
    grid = grid_for_box(np.array([0.0, 0.0, 0.0]), np.array([1.0, 2.0, 0.3]), 256)
    assert grid.shape[1] == 257 and all((n - 1) % 8 == 0 for n in grid.shape)
    assert grid.spacing == pytest.approx(2.0 / 256)
    assert coarse_stride(256) == 8 and coarse_stride(100) == 4 and coarse_stride(33) == 1
    with pytest.raises(ValueError, match="does not refine"):
        narrow_band_values(lambda p: p[:, 0], grid_for_box(np.zeros(3), np.ones(3), 12, stride=4), stride=8)
