"""Evaluate trained models on held-out frames: mesh each frame, score it against its scan, tabulate.

Meshes come from `reconstruct`, which runs the server's own mesher (`ngif_serve.engine.pipeline.extract`:
the posed joints' grid at `resolution` cells along its longest side, the narrow band with the
server's default bounds, marching cubes at level 0) on the torch model; a frame without surface
scores as an empty mesh. Metrics from `ngif_train.evaluation.metrics`.
Ablation (a) models (no f_w) take nearest-body weights from the subject's body. The ceiling
meshes each scan's own signed distance in the model's box: what a perfect model would score.
"""

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from tqdm import tqdm

from ngif_serve.engine.atomic import atomic_write_bytes
from ngif_serve.engine.extraction import BAND_LIPSCHITZ, FINE_BAND_LIPSCHITZ
from ngif_train.data.layout import SubjectDir
from ngif_train.evaluation.metrics import MeshMetrics, evaluate_meshes
from ngif_train.evaluation.reconstruct import (
    Reconstruction,
    frame_plan,
    reconstruct,
    reconstruct_scan,
)
from ngif_train.model.checkpoint import Checkpoint
from ngif_train.training.nearest_weights import NearestBody


@dataclass(frozen=True)
class FrameResult:
    """One frame of one model."""

    frame_id: str
    motion: str
    metrics: MeshMetrics
    evaluated: int  # SDF queries of the narrow-band grid
    seconds: float  # meshing time


@dataclass(frozen=True)
class EvalSettings:
    """How meshes are made and scored."""

    resolution: int = 256
    lipschitz: float = BAND_LIPSCHITZ  # the server's narrow-band bounds (ngif_serve.engine.extraction)
    fine_lipschitz: float = FINE_BAND_LIPSCHITZ
    fscore_threshold: float = 0.01
    n_surface: int = 100_000
    n_volume: int = 500_000
    seed: int = 0


def mesh_frame(
    checkpoint: Checkpoint,
    subject: SubjectDir,
    pose: np.ndarray,
    betas: np.ndarray,
    transl: np.ndarray,
    settings: EvalSettings,
) -> Reconstruction:
    """The model's mesh of one pose (nearest-body weights for models without f_w)."""
    model = checkpoint.model
    weights = None
    if model.skinning is None:
        weights = NearestBody(subject.read_body(), pose, transl).weights
    return reconstruct(
        model,
        checkpoint.info,
        pose,
        betas,
        transl,
        settings.resolution,
        weights=weights,
        lipschitz=settings.lipschitz,
        fine_lipschitz=settings.fine_lipschitz,
    )


def evaluate_frames(
    checkpoint: Checkpoint,
    subject: SubjectDir,
    frame_ids: Sequence[str],
    settings: EvalSettings,
    mesh_dir: Path | None = None,
    progress: bool = True,
    desc: str = "eval",
    ceiling: bool = False,
) -> list[FrameResult]:
    """Mesh and score each frame against its ground-truth scan; meshes saved to `mesh_dir` as PLY.
    `ceiling`: mesh the scan's own signed distance in the model's box instead of the model."""
    params = subject.read_params()
    results = []
    for frame_id in tqdm(frame_ids, desc=desc, disable=not progress, dynamic_ncols=True):
        i = params.index(frame_id)
        pose, betas, transl = params.poses[i], params.betas[i], params.trans[i]
        scan = subject.read_scan(frame_id)
        if ceiling:
            plan = frame_plan(checkpoint.model, checkpoint.info, pose, betas, transl, settings.resolution)
            rec = reconstruct_scan(
                scan, plan, lipschitz=settings.lipschitz, fine_lipschitz=settings.fine_lipschitz
            )
        else:
            rec = mesh_frame(checkpoint, subject, pose, betas, transl, settings)
        if mesh_dir is not None:
            atomic_write_bytes(mesh_dir / f"{frame_id}.ply", rec.mesh.export(file_type="ply"))
        metrics = evaluate_meshes(
            rec.mesh,
            scan,
            n_surface=settings.n_surface,
            n_volume=settings.n_volume,
            fscore_threshold=settings.fscore_threshold,
            seed=settings.seed,
        )
        results.append(FrameResult(frame_id, params.motions[i], metrics, rec.evaluated, rec.seconds))
    return results


def results_csv(results: Sequence[FrameResult]) -> str:
    """Per-frame metrics as CSV text."""
    fields = list(MeshMetrics.__dataclass_fields__)
    lines = [",".join(["frame", "motion", *fields, "evaluated", "seconds"])]
    for r in results:
        values = [f"{getattr(r.metrics, f):.6g}" for f in fields]
        lines.append(",".join([r.frame_id, r.motion, *values, str(r.evaluated), f"{r.seconds:.2f}"]))
    return "\n".join(lines) + "\n"
