"""A posed mesh from a trained model, made by the server's own mesher (`ngif_serve.engine.pipeline.extract`):
the grid box from the posed joints, the narrow-band SDF, marching cubes, f_norm's vertex normals;
and a scan's own signed distance meshed the same way, the ceiling of every metric at that resolution.
Only the SDF and normals callables are torch."""

import time
from collections.abc import Callable
from dataclasses import dataclass
from functools import partial

import numpy as np
import torch
import trimesh

from ngif_serve.engine.extraction import BAND_LIPSCHITZ, FINE_BAND_LIPSCHITZ, SdfFn
from ngif_serve.engine.grid import GridPlan, plan_grid
from ngif_serve.engine.meshing import EmptySurfaceError
from ngif_serve.engine.pipeline import NormalsFn, extract
from ngif_train.data.sdf import signed_distance
from ngif_train.model.checkpoint import CheckpointInfo
from ngif_train.model.neural_gif import NeuralGIF

WeightsFn = Callable[[np.ndarray], np.ndarray]  # points (K, 3) → blend weights (K, 24), replacing f_w
CHUNK = 65_536  # points per network call


@dataclass(frozen=True)
class Reconstruction:
    """A mesh (empty where the server finds no surface) and what it cost."""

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
    """The model's SDF of one posed frame as a NumPy function (float32 [M,3] → float32 [M]),
    evaluated in chunks without grad."""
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
    """f_norm's posed-space unit normals (V, 3) at mesh vertices (V ≥ 1)."""
    pose_t, betas_t, transl_t = _tensors(pose, betas, transl)
    pts = torch.as_tensor(np.asarray(vertices, dtype=np.float32))
    chunks = (pts[s : s + CHUNK] for s in range(0, len(pts), CHUNK))
    return np.concatenate([model.sdf_and_normals(c, pose_t, betas_t, transl_t)[1].numpy() for c in chunks])


@torch.inference_mode()
def posed_joints(model: NeuralGIF, pose: np.ndarray, betas: np.ndarray, transl: np.ndarray) -> np.ndarray:
    """The posed joints (24, 3) float32, world metres."""
    pose_t, betas_t, transl_t = _tensors(pose, betas, transl)
    return model.skeleton(pose_t[None], betas_t[None], transl_t[None])[0][0].numpy()


def frame_plan(
    model: NeuralGIF,
    info: CheckpointInfo,
    pose: np.ndarray,
    betas: np.ndarray,
    transl: np.ndarray,
    resolution: int,
) -> GridPlan:
    """The server's grid for one pose: the posed joints' box padded by the model's margin."""
    return plan_grid(posed_joints(model, pose, betas, transl), info.bounds_margin, resolution)


def _extract(
    plan: GridPlan, sdf: SdfFn, normals: NormalsFn | None, lipschitz: float, fine_lipschitz: float
) -> Reconstruction:
    """The server's mesh of `sdf` on `plan`, its SDF queries and time; empty on `EmptySurfaceError`."""
    start = time.perf_counter()
    evaluated = 0

    def counted(points: np.ndarray) -> np.ndarray:
        nonlocal evaluated
        evaluated += len(points)
        return sdf(points)

    try:
        surface = extract(plan, counted, normals, lipschitz, fine_lipschitz)
        mesh = trimesh.Trimesh(surface.mesh.vertices, surface.mesh.faces, process=False)
        mesh.vertex_normals = surface.normals
    except EmptySurfaceError:
        mesh = trimesh.Trimesh(np.zeros((0, 3)), np.zeros((0, 3), dtype=np.int64), process=False)
    return Reconstruction(mesh=mesh, evaluated=evaluated, seconds=time.perf_counter() - start)


def reconstruct(
    model: NeuralGIF,
    info: CheckpointInfo,
    pose: np.ndarray,
    betas: np.ndarray,
    transl: np.ndarray,
    resolution: int = 256,
    *,
    weights: WeightsFn | None = None,
    lipschitz: float = BAND_LIPSCHITZ,
    fine_lipschitz: float = FINE_BAND_LIPSCHITZ,
) -> Reconstruction:
    """The mesh of one pose at `resolution` cells along the longest side of its box, as the server
    makes it (network normals when the model has f_norm and its own f_w, else the mesh's own vertex
    normals); an empty mesh where the server answers `EmptySurfaceError`."""
    plan = frame_plan(model, info, pose, betas, transl, resolution)
    network = model.normal_net is not None and weights is None
    normals = partial(vertex_normals, model, pose=pose, betas=betas, transl=transl) if network else None
    return _extract(
        plan, sdf_function(model, pose, betas, transl, weights), normals, lipschitz, fine_lipschitz
    )


def reconstruct_scan(
    scan: trimesh.Trimesh,
    plan: GridPlan,
    *,
    lipschitz: float = BAND_LIPSCHITZ,
    fine_lipschitz: float = FINE_BAND_LIPSCHITZ,
) -> Reconstruction:
    """The scan's own signed distance meshed on `plan` exactly as `reconstruct` meshes a model (give
    it the model's `frame_plan`): the best mesh any model can give there, the metrics' ceiling."""

    def sdf(points: np.ndarray) -> np.ndarray:
        return signed_distance(points, scan)[0].astype(np.float32)

    return _extract(plan, sdf, None, lipschitz, fine_lipschitz)
