"""The paper's mesh metrics: Point2Surface (mm), Chamfer, volumetric IoU and F-score, plus ghost
surface (area far from the ground truth, detached components) (docs/metrics.md).

Surfaces are sampled area-uniformly; point-to-mesh distances are exact to the triangles (libigl's
AABB tree); inside tests use the fast generalised winding number (> 0.5 is inside), which stays
robust on meshes with small holes or self-intersections. Everything is deterministic given `seed`.
"""

from collections.abc import Sequence
from dataclasses import astuple, dataclass

import igl
import numpy as np
import trimesh

from ngif_serve.engine.cavities import face_components

GHOST_DISTANCE = 0.02  # metres: predicted surface farther than this from the ground truth is ghost
TOUCH_DISTANCE = 0.01  # metres: a predicted component with a point this close touches the ground truth


@dataclass(frozen=True)
class MeshMetrics:
    """Metrics of one predicted mesh against its ground truth.

    p2s_mm: mean distance, ground-truth samples -> predicted mesh; s2p_mm: predicted samples ->
    ground-truth mesh; chamfer_mm: their mean; iou: volumetric IoU in [0, 1]; fscore: in %;
    ghost_pct: % of the predicted area farther than `GHOST_DISTANCE` from the ground truth;
    ghost_components: predicted connected components that do not touch the ground truth (a count
    per frame; `mean` averages it).
    """

    p2s_mm: float
    s2p_mm: float
    chamfer_mm: float
    iou: float
    fscore: float
    ghost_pct: float
    ghost_components: float

    @classmethod
    def mean(cls, items: Sequence["MeshMetrics"]) -> "MeshMetrics":
        """Field-wise mean over `items` (an inf distance stays inf)."""
        if not items:
            raise ValueError("mean of no metrics")
        table = np.array([astuple(m) for m in items], dtype=np.float64)
        return cls(*(float(x) for x in table.mean(0)))


def _arrays(mesh: trimesh.Trimesh) -> tuple[np.ndarray, np.ndarray]:
    return np.ascontiguousarray(mesh.vertices, np.float64), np.ascontiguousarray(mesh.faces, np.int64)


def sample_surface(mesh: trimesh.Trimesh, n: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """`n` points (n, 3) drawn area-uniformly on the triangles of `mesh`, and their triangles (n,)."""
    points, faces = trimesh.sample.sample_surface(mesh, n, seed=rng)
    return np.asarray(points, dtype=np.float64), np.asarray(faces, dtype=np.int64)


def point_to_mesh_distance(points: np.ndarray, mesh: trimesh.Trimesh) -> np.ndarray:
    """Unsigned distance (metres) from each point (N, 3) to the nearest point on any triangle of `mesh`."""
    sq, _, _ = igl.point_mesh_squared_distance(np.ascontiguousarray(points, np.float64), *_arrays(mesh))
    return np.sqrt(sq)


def inside(mesh: trimesh.Trimesh, points: np.ndarray) -> np.ndarray:
    """Boolean (N,): generalised winding number of `mesh` at each point above one half."""
    return igl.fast_winding_number(*_arrays(mesh), np.ascontiguousarray(points, np.float64)) > 0.5


def volume_iou(pred: trimesh.Trimesh, gt: trimesh.Trimesh, n: int, rng: np.random.Generator) -> float:
    """Monte-Carlo IoU from `n` points uniform in the joint bounding box of both meshes."""
    lo = np.minimum(pred.bounds[0], gt.bounds[0])
    hi = np.maximum(pred.bounds[1], gt.bounds[1])
    points = rng.uniform(lo, hi, size=(n, 3))
    a, b = inside(pred, points), inside(gt, points)
    union = np.count_nonzero(a | b)
    return float(np.count_nonzero(a & b) / union) if union else 0.0


def fscore(pred_to_gt: np.ndarray, gt_to_pred: np.ndarray, threshold: float) -> float:
    """F-score in %: harmonic mean of precision (pred samples closer than `threshold` to the ground
    truth) and recall (ground-truth samples closer than `threshold` to the prediction)."""
    precision = float(np.mean(pred_to_gt < threshold))
    recall = float(np.mean(gt_to_pred < threshold))
    total = precision + recall
    return 100.0 * 2 * precision * recall / total if total else 0.0


def component_labels(mesh: trimesh.Trimesh) -> np.ndarray:
    """Connected-component label (F,) of each triangle: triangles sharing a vertex are connected,
    and vertices at the same position count as one."""
    unique, merged = np.unique(mesh.vertices, axis=0, return_inverse=True)
    return face_components(merged.reshape(-1)[mesh.faces], len(unique))


def ghost_components(
    pred: trimesh.Trimesh,
    gt: trimesh.Trimesh,
    sample_faces: np.ndarray,
    sample_to_gt: np.ndarray,
    touch: float = TOUCH_DISTANCE,
) -> int:
    """Components of `pred` that do not touch `gt`: none of their vertices, nor of their surface
    samples (on triangles `sample_faces`, at distances `sample_to_gt`), is within `touch` of it."""
    labels = component_labels(pred)
    faces = np.asarray(pred.faces, dtype=np.int64)
    vertex_to_gt = point_to_mesh_distance(pred.vertices, gt)
    near = (vertex_to_gt[faces] < touch).any(axis=1)
    near[sample_faces[sample_to_gt < touch]] = True
    return len(np.setdiff1d(labels, labels[near]))


def evaluate_meshes(
    pred: trimesh.Trimesh,
    gt: trimesh.Trimesh,
    *,
    n_surface: int = 100_000,
    n_volume: int = 500_000,
    fscore_threshold: float = 0.01,
    ghost_threshold: float = GHOST_DISTANCE,
    touch_threshold: float = TOUCH_DISTANCE,
    seed: int = 0,
) -> MeshMetrics:
    """All metrics of `pred` against `gt` (metres in, mm out), from `n_surface` samples on each
    surface and `n_volume` IoU samples. An empty prediction scores inf mm, IoU 0, F-score 0 and
    no ghost (0 %, 0 components): what is missing shows in P2S and recall, not as ghost."""
    if len(gt.faces) == 0 or gt.area <= 0:
        raise ValueError("the ground-truth mesh is empty")
    if len(pred.faces) == 0 or pred.area <= 0:
        return MeshMetrics(
            p2s_mm=np.inf,
            s2p_mm=np.inf,
            chamfer_mm=np.inf,
            iou=0.0,
            fscore=0.0,
            ghost_pct=0.0,
            ghost_components=0,
        )
    rng = np.random.default_rng(seed)
    gt_to_pred = point_to_mesh_distance(sample_surface(gt, n_surface, rng)[0], pred)
    pred_points, pred_faces = sample_surface(pred, n_surface, rng)
    pred_to_gt = point_to_mesh_distance(pred_points, gt)
    p2s, s2p = 1000.0 * float(gt_to_pred.mean()), 1000.0 * float(pred_to_gt.mean())
    return MeshMetrics(
        p2s_mm=p2s,
        s2p_mm=s2p,
        chamfer_mm=0.5 * (p2s + s2p),
        iou=volume_iou(pred, gt, n_volume, rng),
        fscore=fscore(pred_to_gt, gt_to_pred, fscore_threshold),
        ghost_pct=100.0 * float(np.mean(pred_to_gt > ghost_threshold)),
        ghost_components=ghost_components(pred, gt, pred_faces, pred_to_gt, touch_threshold),
    )
