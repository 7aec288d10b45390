"""Ground-truth signed distance to a scan: libigl's distance with a fast-winding-number sign."""

import igl
import numpy as np
import trimesh


def signed_distance(points: np.ndarray, mesh: trimesh.Trimesh) -> tuple[np.ndarray, np.ndarray]:
    """Signed distance (N,) (negative inside) and the unit normal of the closest face (N, 3).

    The sign comes from the generalised winding number (robust to small holes and overlapping
    parts); the magnitude is the exact distance to the triangles.
    """
    vertices = np.ascontiguousarray(mesh.vertices, dtype=np.float64)
    faces = np.ascontiguousarray(mesh.faces, dtype=np.int64)
    dist, face, _closest, *_ = igl.signed_distance(
        np.ascontiguousarray(points, dtype=np.float64),
        vertices,
        faces,
        sign_type=igl.SIGNED_DISTANCE_TYPE_FAST_WINDING_NUMBER,
    )
    return dist, np.asarray(mesh.face_normals)[face]


def winding_number(points: np.ndarray, mesh: trimesh.Trimesh) -> np.ndarray:
    """Exact generalised winding number of `mesh` at points (≈ 1 inside, ≈ 0 outside)."""
    return igl.winding_number(
        np.ascontiguousarray(mesh.vertices, np.float64),
        np.ascontiguousarray(mesh.faces, np.int64),
        np.ascontiguousarray(points, np.float64),
    )
