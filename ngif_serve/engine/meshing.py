"""Marching cubes on a sampled field, and unit-normal guarding."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from skimage.measure import marching_cubes

from ngif_serve.engine.grid import GridPlan


class EmptySurfaceError(Exception):
    """The zero level set does not cross the grid (e.g. a pose far outside training)."""


class MeshTooLargeError(Exception):
    """The mesh has more faces than the cap (e.g. a pose far outside training fills the box)."""


@dataclass(frozen=True)
class Mesh:
    vertices: np.ndarray  # float32 [V,3], world metres
    faces: np.ndarray  # uint32 [F,3], counter-clockwise seen from outside


def _cells_box(cell_mask: np.ndarray) -> tuple[slice, ...] | None:
    """The smallest box of nodes that holds every cell ``cell_mask`` marks (None: it marks none)."""
    box = []
    for axis in range(cell_mask.ndim):
        marked = np.flatnonzero(cell_mask.any(axis=tuple(a for a in range(cell_mask.ndim) if a != axis)))
        if not marked.size:
            return None
        box.append(slice(int(marked[0]) - 1, int(marked[-1]) + 1))  # a cell's mark is at its far corner
    return tuple(box)


def extract_mesh(plan: GridPlan, values: np.ndarray, cell_mask: np.ndarray | None) -> Mesh:
    """Zero level set of node ``values`` (NaN = not sampled) on the cells of ``cell_mask`` (None:
    every cell). Marching cubes runs on the box of those cells only: the same triangles, in the same
    order, without a pass over the nodes around it."""
    box = tuple(slice(0, n) for n in values.shape) if cell_mask is None else _cells_box(cell_mask)
    if box is None:
        raise EmptySurfaceError("no cell of the sampled band holds surface")
    volume = values[box]
    volume = np.where(np.isnan(volume), np.float32(1.0), volume)
    if not (volume.min() < 0 < volume.max()):
        raise EmptySurfaceError("the surface does not cross the sampling box")
    mask = None if cell_mask is None else np.ascontiguousarray(cell_mask[box])
    try:
        verts, faces, _, _ = marching_cubes(volume, level=0.0, mask=mask, allow_degenerate=False)
    except RuntimeError as exc:  # scikit-image: "No surface found at the given iso value."
        raise EmptySurfaceError("marching cubes found no surface") from exc
    if len(faces) == 0:
        raise EmptySurfaceError("marching cubes found no surface")
    corner = np.array([s.start for s in box], dtype=np.float64)
    vertices = (plan.origin + (verts.astype(np.float64) + corner) * plan.voxel).astype(np.float32)
    return Mesh(vertices, faces.astype(np.uint32))


def mesh_vertex_normals(mesh: Mesh) -> np.ndarray:
    """Vertex normals [V,3] of the mesh itself: each the sum of its faces' area-weighted normals (not
    normalised)."""
    v = mesh.vertices.astype(np.float64)
    f = mesh.faces.astype(np.int64)
    cross = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
    # each face's normal goes to its 3 corners (bincount: many times np.add.at's speed)
    corner = f.reshape(-1)
    return np.stack(
        [np.bincount(corner, np.repeat(cross[:, k], 3), minlength=len(v)) for k in range(3)], axis=1
    )


def unusable_rows(normals: np.ndarray) -> np.ndarray:
    """[V] bool: rows of ``normals`` that are non-finite or too short to normalise."""
    norm = np.linalg.norm(np.asarray(normals, dtype=np.float64), axis=1)
    return ~np.isfinite(norm) | (norm < 1e-8)


def unit_normals(candidate: np.ndarray, fallback: np.ndarray) -> np.ndarray:
    """Normalise ``candidate`` rows; rows that are non-finite or near zero take ``fallback``, then +y."""
    out = np.asarray(candidate, dtype=np.float64)
    for replacement in (fallback, np.array([0.0, 1.0, 0.0])):
        bad = unusable_rows(out)
        out = np.where(bad[:, None], np.broadcast_to(replacement, out.shape), out)
    norm = np.linalg.norm(out, axis=1, keepdims=True)
    return (out / norm).astype(np.float32)
