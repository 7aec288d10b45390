"""Interior cavities: closed shells of marching cubes that enclose outside space within the solid.

A clothed body has no voids, yet a learned SDF turns positive in small pockets deep inside it
(where skinning folds free space onto the body's interior: armpits, hip creases). Marching
cubes wraps each pocket in a closed shell that faces inwards: invisible from outside, but it
adds triangles, breaks the mesh's volume (physics, printing, booleans) and is surface far from
the truth. ``fill_cavities`` removes those shells, which fills the pockets. A shell is a cavity
when it is closed (no vertex on the grid's boundary) and its signed volume is negative (faces
oriented towards positive SDF enclose it from outside). Floating specks (closed, positive volume)
are kept: they are the model's errors, and a user should see them.
"""

from __future__ import annotations

import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import connected_components

from ngif_serve.engine.grid import GridPlan
from ngif_serve.engine.meshing import Mesh

_BOUNDARY_TOLERANCE = 1e-3  # cells: a vertex this close to the grid's outer faces lies on them


def face_components(faces: np.ndarray, vertex_count: int) -> np.ndarray:
    """Connected-component label (F,) of each triangle: triangles sharing a vertex are connected."""
    faces = np.asarray(faces, dtype=np.int64)
    edges = (faces[:, :2].reshape(-1), faces[:, 1:].reshape(-1))  # edges 0-1 and 1-2 join all three
    graph = csr_matrix((np.ones(len(edges[0]), np.int8), edges), shape=(vertex_count, vertex_count))
    _, labels = connected_components(graph, directed=True, connection="weak")
    return labels[faces[:, 0]]


def shell_volumes(vertices: np.ndarray, faces: np.ndarray, labels: np.ndarray) -> np.ndarray:
    """6 × the signed volume of each shell (``labels``: ``face_components``): negative for a shell
    whose faces face inwards, a void."""
    x, y, z = ((vertices[:, k] - vertices[:, k].mean())[faces] for k in range(3))
    # 6 × the signed volume of the tetrahedron each face spans with the centroid (triple product)
    tetra = (
        x[:, 0] * (y[:, 1] * z[:, 2] - z[:, 1] * y[:, 2])
        + y[:, 0] * (z[:, 1] * x[:, 2] - x[:, 1] * z[:, 2])
        + z[:, 0] * (x[:, 1] * y[:, 2] - y[:, 1] * x[:, 2])
    )
    return np.bincount(labels, weights=tetra, minlength=int(labels.max()) + 1)


def fill_cavities(mesh: Mesh, plan: GridPlan) -> Mesh:
    """``mesh`` without its interior cavities (the same object when it has none)."""
    labels = face_components(mesh.faces, len(mesh.vertices))
    count = int(labels.max()) + 1
    if count == 1:
        return mesh
    vertices = mesh.vertices.astype(np.float64)
    volume = shell_volumes(vertices, mesh.faces, labels)
    cells = (vertices - plan.origin) / plan.voxel
    on_boundary = (cells < _BOUNDARY_TOLERANCE) | (cells > np.asarray(plan.cells) - _BOUNDARY_TOLERANCE)
    open_face = on_boundary.any(axis=1)[mesh.faces].any(axis=1)
    is_open = np.bincount(labels, weights=open_face, minlength=count) > 0
    cavity = (volume < 0) & ~is_open
    if not cavity.any() or cavity.all():  # all: no enclosing surface was meshed, so nothing is inside
        return mesh
    faces = mesh.faces[~cavity[labels]]
    used = np.zeros(len(mesh.vertices), bool)
    used[faces] = True
    index = (np.cumsum(used) - 1).astype(np.uint32)
    return Mesh(mesh.vertices[used], index[faces])
