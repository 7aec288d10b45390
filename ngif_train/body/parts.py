"""The closed parts of a body mesh (the mannequin's wooden pieces): its connected components, and
each vertex's normal within its own part."""

import numpy as np
import trimesh


def body_parts(faces: np.ndarray) -> list[np.ndarray]:
    """Face index sets of the body mesh's connected components (each a closed part)."""
    labels = trimesh.graph.connected_component_labels(trimesh.graph.face_adjacency(faces), len(faces))
    return [np.nonzero(labels == k)[0] for k in range(labels.max() + 1)]


def part_vertex_normals(vertices: np.ndarray, faces: np.ndarray, parts: list[np.ndarray]) -> np.ndarray:
    """Every vertex's outward unit normal (V, 3) within its own closed part (`body_parts`); zero
    for a vertex no face uses."""
    normals = np.zeros_like(vertices, dtype=np.float64)
    for part in parts:
        used = np.unique(faces[part])
        normals[used] = trimesh.Trimesh(vertices, faces[part], process=False).vertex_normals[used]
    return normals
