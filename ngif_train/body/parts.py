"""The closed parts of a body mesh (the mannequin's wooden pieces): its connected components."""

import numpy as np
import trimesh


def body_parts(faces: np.ndarray) -> list[np.ndarray]:
    """Face index sets of the body mesh's connected components (each a closed part)."""
    labels = trimesh.graph.connected_component_labels(trimesh.graph.face_adjacency(faces), len(faces))
    return [np.nonzero(labels == k)[0] for k in range(labels.max() + 1)]
