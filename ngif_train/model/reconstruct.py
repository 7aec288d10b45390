"""A posed mesh from a trained model: the grid box from the posed joints, the narrow-band SDF,
marching cubes, and vertex normals from f_norm."""

import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import torch
import trimesh

from ngif_train.model.checkpoint import ModelInfo
from ngif_train.model.meshing import SdfFn, coarse_stride, grid_for_box, marching_cubes, narrow_band_values
from ngif_train.model.neural_gif import NeuralGIF

WeightsFn = Callable[[np.ndarray], np.ndarray]  # points (K, 3) → blend weights (K, 24), replacing f_w
CHUNK = 65_536  # points per network call


@dataclass(frozen=True)
class Reconstruction:
    """A mesh and what it cost."""

    mesh: trimesh.Trimesh
    evaluated: int  # SDF queries
    seconds: float


def _tensors(pose: np.ndarray, betas: np.ndarray, transl: np.ndarray) -> tuple[torch.Tensor, ...]:
    return tuple(torch.as_tensor(np.asarray(a, dtype=np.float32)) for a in (pose, betas, transl))


def sdf_function(
    model: NeuralGIF,
    pose: np.ndarray,
    betas: np.ndarray,
    transl: np.ndarray,
    weights: WeightsFn | None = None,
) -> SdfFn:
    """The model's SDF of one posed frame as a NumPy function, evaluated in chunks without grad."""
    pose_t, betas_t, transl_t = _tensors(pose, betas, transl)

    @torch.inference_mode()
    def sdf(points: np.ndarray) -> np.ndarray:
        out = np.empty(len(points), dtype=np.float32)
        for start in range(0, len(points), CHUNK):
            chunk = points[start : start + CHUNK]
            w = None if weights is None else torch.from_numpy(weights(chunk))[None]
            q = model.query(
                torch.from_numpy(chunk)[None], pose_t[None], betas_t[None], transl_t[None], weights=w
            )
            out[start : start + len(chunk)] = q.sdf[0].numpy()
        return out

    return sdf


@torch.inference_mode()
def vertex_normals(
    model: NeuralGIF, vertices: np.ndarray, pose: np.ndarray, betas: np.ndarray, transl: np.ndarray
) -> np.ndarray:
    """f_norm's posed-space unit normals (V, 3) at mesh vertices."""
    pose_t, betas_t, transl_t = _tensors(pose, betas, transl)
    pts = torch.as_tensor(np.asarray(vertices, dtype=np.float32))
    return (
        np.concatenate(
            [
                model.sdf_and_normals(pts[s : s + CHUNK], pose_t, betas_t, transl_t)[1].numpy()
                for s in range(0, len(pts), CHUNK)
            ]
        )
        if len(pts)
        else np.zeros((0, 3))
    )


def reconstruct(
    model: NeuralGIF,
    info: ModelInfo,
    pose: np.ndarray,
    betas: np.ndarray,
    transl: np.ndarray,
    resolution: int = 256,
    *,
    weights: WeightsFn | None = None,
    band: float = 1.5,
) -> Reconstruction:
    """The mesh of one pose at `resolution` cells along the longest side of its box."""
    start = time.perf_counter()
    pose_t, betas_t, transl_t = _tensors(pose, betas, transl)
    with torch.inference_mode():
        joints, _ = model.skeleton(pose_t[None], betas_t[None], transl_t[None])
    low, high = info.posed_box(joints[0].numpy())
    stride = coarse_stride(resolution)
    grid = grid_for_box(low, high, resolution, stride)
    values, evaluated = narrow_band_values(
        sdf_function(model, pose, betas, transl, weights), grid, stride, band
    )
    mesh = marching_cubes(values, grid)
    if model.normal_net is not None and weights is None and len(mesh.vertices):
        mesh.vertex_normals = vertex_normals(model, mesh.vertices, pose, betas, transl)
    return Reconstruction(mesh=mesh, evaluated=evaluated, seconds=time.perf_counter() - start)
