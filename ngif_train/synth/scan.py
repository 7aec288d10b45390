"""A watertight "scan" of a posed subject: the boolean union of body parts and garment (manifold3d).

A real scan sees only the outer surface, so the union drops every surface inside another part
(the legs inside the dress, overlapping body parts at the joints).
"""

import manifold3d
import numpy as np
import trimesh

from ngif_train.errors import DataError


def body_parts(faces: np.ndarray) -> list[np.ndarray]:
    """Face index sets of the body mesh's connected components (each a closed part)."""
    labels = trimesh.graph.connected_component_labels(trimesh.graph.face_adjacency(faces), len(faces))
    return [np.nonzero(labels == k)[0] for k in range(labels.max() + 1)]


def _manifold(vertices: np.ndarray, faces: np.ndarray) -> manifold3d.Manifold:
    used, inverse = np.unique(faces, return_inverse=True)
    mesh = manifold3d.Mesh(
        vert_properties=np.ascontiguousarray(vertices[used], dtype=np.float32),
        tri_verts=np.ascontiguousarray(inverse.reshape(-1, 3), dtype=np.uint32),
    )
    return manifold3d.Manifold(mesh)


def union_scan(
    body_vertices: np.ndarray,
    body_faces: np.ndarray,
    parts: list[np.ndarray],
    garments: list[trimesh.Trimesh],
) -> trimesh.Trimesh:
    """The outer surface of the posed body (given as closed parts) together with closed garments."""
    solids = [_manifold(body_vertices, body_faces[p]) for p in parts]
    solids += [_manifold(g.vertices, g.faces) for g in garments]
    for solid in solids:
        if solid.status() != manifold3d.Error.NoError:
            raise DataError(f"scan union: an input part is not a closed manifold ({solid.status()})")
    out = manifold3d.Manifold.batch_boolean(solids, manifold3d.OpType.Add).to_mesh()
    return trimesh.Trimesh(
        np.asarray(out.vert_properties[:, :3], np.float64), np.asarray(out.tri_verts, np.int64), process=False
    )
