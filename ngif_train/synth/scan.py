"""A watertight "scan" of a posed subject: the boolean union of body parts and garment (manifold3d).

A real scan sees only the outer surface, so the union drops every surface inside another part
(the legs inside the dress, overlapping body parts at the joints). The mannequin's wooden parts
abut: where two only touch, or nearly, their union keeps a slit of zero width that runs centimetres
into the body (hips, crotch, knees), which no scanner sees and which puts sheets of near-zero
signed distance inside the solid. A `coat` grows every part along its vertex normals before the
union, so parts closer than twice the coat fuse, and the closed voids that fusing traps inside
are filled (docs/data.md, "The coat").
"""

import manifold3d
import numpy as np
import trimesh

from ngif_serve.engine.cavities import face_components, shell_volumes
from ngif_train.body.parts import part_vertex_normals
from ngif_train.errors import DataError

COAT = 0.0015  # metres: the default coat, which closes slits narrower than 3 mm


def coated_parts(vertices: np.ndarray, faces: np.ndarray, parts: list[np.ndarray], coat: float) -> np.ndarray:
    """`vertices` with each part's vertices moved `coat` metres along that part's own vertex normals."""
    return np.asarray(vertices, dtype=np.float64) + coat * part_vertex_normals(vertices, faces, parts)


def without_voids(mesh: trimesh.Trimesh) -> trimesh.Trimesh:
    """`mesh` without its closed inward shells (negative volume): the voids it encloses, filled."""
    labels = face_components(mesh.faces, len(mesh.vertices))
    keep = shell_volumes(mesh.vertices, mesh.faces, labels)[labels] > 0
    if keep.all():
        return mesh
    out = trimesh.Trimesh(mesh.vertices, mesh.faces[keep], process=False)
    out.remove_unreferenced_vertices()
    return out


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
    coat: float = COAT,
) -> trimesh.Trimesh:
    """The outer surface of the posed body (given as closed parts, each grown by `coat` metres)
    together with closed garments; with a coat, the voids the union encloses are filled."""
    if coat:
        body_vertices = coated_parts(body_vertices, body_faces, parts, coat)
    solids = [_manifold(body_vertices, body_faces[p]) for p in parts]
    solids += [_manifold(g.vertices, g.faces) for g in garments]
    for solid in solids:
        if solid.status() != manifold3d.Error.NoError:
            raise DataError(f"scan union: an input part is not a closed manifold ({solid.status()})")
    out = manifold3d.Manifold.batch_boolean(solids, manifold3d.OpType.Add).to_mesh()
    scan = trimesh.Trimesh(
        np.asarray(out.vert_properties[:, :3], np.float64), np.asarray(out.tri_verts, np.int64), process=False
    )
    return without_voids(scan) if coat else scan
