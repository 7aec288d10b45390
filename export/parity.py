"""Parity of an exported graph with the torch model, on random points around the body in several poses."""

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import onnxruntime as ort
import torch

from ngif_export.graph import ServingGraph
from ngif_serve.engine.contract import INPUTS
from ngif_serve.engine.integrity import ANGLE_TOLERANCE_DEG, SDF_TOLERANCE, angle_deg
from ngif_train.body.skinning import blend_transforms
from ngif_train.errors import NgifError
from ngif_train.model.checkpoint import Checkpoint, CheckpointInfo

# Points whose blended transform Σ wᵢBᵢ is nearly singular (opposed rotations blended, as in extreme
# poses far from the body) are compared only for finiteness: there un-posing amplifies float32
# round-off so much that torch in float32 and in float64 differ by decimetres, whatever runs it.
MIN_ABS_DET = 0.05
# Where the cycle gate sets the SDF, the value is a distance between points that went through that
# inverse, with no network to smooth it: float32 error there is |δp̄| ≈ ε/|det| directly, so such
# points are compared only where the blend is ten times better conditioned. So are the points whose
# SDF the body fill sets: the fill brings points deep inside the body into the normal band below,
# where the network's normal of a badly conditioned blend (the random extreme pose) is compared
# although no served mesh has a vertex there that anyone sees.
MIN_ABS_DET_GATED = 0.5
# Normals are served at mesh vertices only, where the SDF is within a fraction of a grid cell of
# zero (a cell of the coarsest served grid, 32³ over a 1.6 m box, is 5 cm): they are compared there.
# Farther out, in the random extreme pose, a blend at |det| 0.075 has turned one normal 0.17° in
# float32 round-off alone; such points are checked for finite unit normals, as every point is.
NORMAL_BAND = 0.05  # metres


class ParityError(NgifError, ValueError):
    """The graph disagrees with the torch model; the message says where and by how much."""


@dataclass(frozen=True)
class ParityReport:
    """Largest disagreements over all poses and points."""

    poses: int
    points_per_pose: int
    max_sdf_error: float
    max_normal_angle_deg: float | None  # None for an SDF-only graph; over points within NORMAL_BAND
    normals_compared: int  # points within NORMAL_BAND of the surface, over all poses
    worst_pose: str
    ill_conditioned: dict[str, float]  # per pose: share of points with |det Σ wᵢBᵢ| < MIN_ABS_DET


def parity_poses(seed: int = 0) -> dict[str, np.ndarray]:
    """Named poses (72,): rest, everyday, lively, wide, extreme (every joint far), upside down."""
    rng = np.random.default_rng(seed)
    upside_down = np.zeros(72)
    upside_down[:3] = [np.pi * 0.97, 0.0, 0.0]
    return {
        "zero": np.zeros(72),
        "moderate": rng.normal(0, 0.25, 72),
        "lively": rng.normal(0, 0.4, 72),
        "wide": rng.normal(0, 0.6, 72),
        "extreme": rng.uniform(-np.pi, np.pi, 72),
        "upside_down": upside_down,
    }


def parity_betas(info: CheckpointInfo) -> list[tuple[str, np.ndarray]]:
    """Labelled betas (10,) float32 the poses take in turn: the default ones; for a multi-shape model
    also the low and the high corner of the trained range."""
    out = [("", np.asarray(info.betas, dtype=np.float32))]
    if info.multi_shape:
        low, high = np.asarray(info.betas_range, dtype=np.float32).T
        out += [(" (β low)", low), (" (β high)", high)]
    return out


def session(path: Path, threads: int = 2) -> ort.InferenceSession:
    """A CPU onnxruntime session on `path`."""
    options = ort.SessionOptions()
    options.intra_op_num_threads = threads
    return ort.InferenceSession(str(path), options, providers=["CPUExecutionProvider"])


def _comparable(graph: ServingGraph, feeds: dict[str, np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """Per point: whether its un-posing is well enough conditioned to compare — |det| of the blended
    3×3 Σ wᵢRᵢ (from the torch model's own weights) ≥ MIN_ABS_DET, or ≥ MIN_ABS_DET_GATED where
    a query-time bound (the cycle gate, the body fill) sets the SDF — and whether it is
    ill-conditioned (|det| < MIN_ABS_DET)."""
    pts, pose, betas, transl = (torch.as_tensor(feeds[k])[None] for k in INPUTS)
    _, transforms = graph.model.skeleton(pose, betas, transl)
    query = graph.model.query(pts, pose, betas, transl)
    det = np.abs(torch.linalg.det(blend_transforms(query.weights, transforms)[0, :, :3, :3]).numpy())
    bounded = (query.sdf != graph.model.query(pts, pose, betas, transl, gate=False).sdf)[0].numpy()
    return np.where(bounded, det >= MIN_ABS_DET_GATED, det >= MIN_ABS_DET), det < MIN_ABS_DET


def check_parity(
    path: Path, checkpoint: Checkpoint, *, points_per_pose: int = 10_000, seed: int = 0
) -> ParityReport:
    """Compare the graph at `path` with the torch model; ParityError past the tolerances."""
    sess = session(path)
    outputs = [o.name for o in sess.get_outputs()]
    graph = ServingGraph(checkpoint.model.float().eval(), normals="normals" in outputs)
    shapes = parity_betas(checkpoint.info)
    rng = np.random.default_rng(seed)
    max_sdf, max_angle, worst, worst_score, ill, compared = 0.0, 0.0, "", -1.0, {}, 0
    for i, (pose_name, pose) in enumerate(parity_poses(seed).items()):
        label, betas = shapes[i % len(shapes)]
        name = pose_name + label
        pose32 = pose.astype(np.float32)
        transl = rng.normal(0, 0.5, 3).astype(np.float32)
        with torch.no_grad():
            tensors = [torch.as_tensor(x)[None] for x in (pose32, betas, transl)]
            joints = graph.model.skeleton(*tensors)[0][0].numpy()
        low, high = checkpoint.info.posed_box(joints)
        points = rng.uniform(low, high, (points_per_pose, 3)).astype(np.float32)
        feeds = {"points": points, "pose": pose32, "betas": betas, "transl": transl}
        got = dict(zip(outputs, sess.run(outputs, feeds), strict=True))
        with torch.no_grad():
            ref = dict(
                zip(outputs, (t.numpy() for t in graph(*map(torch.as_tensor, feeds.values()))), strict=True)
            )
            good, ill_conditioned = _comparable(graph, feeds)
        ill[name] = float(ill_conditioned.mean())
        sdf_err = float(np.abs(got["sdf"] - ref["sdf"])[good].max(initial=0.0))
        angle = 0.0
        if "normals" in got:
            served = good & (np.abs(ref["sdf"]) < NORMAL_BAND)
            compared += int(served.sum())
            angle = float(angle_deg(got["normals"], ref["normals"])[served].max(initial=0.0))
        finite = all(np.isfinite(v).all() for v in got.values())
        unit = "normals" not in got or np.allclose(np.linalg.norm(got["normals"], axis=-1), 1.0, atol=1e-4)
        if not (finite and unit and np.abs(got["joints"] - ref["joints"]).max() <= 1e-4):
            raise ParityError(f"{path}: pose {name!r}: non-finite outputs, non-unit normals or wrong joints")
        max_sdf, max_angle = max(max_sdf, sdf_err), max(max_angle, angle)
        score = sdf_err / SDF_TOLERANCE + angle / ANGLE_TOLERANCE_DEG
        if score > worst_score:
            worst, worst_score = name, score
    report = ParityReport(
        poses=len(parity_poses(seed)),
        points_per_pose=points_per_pose,
        max_sdf_error=max_sdf,
        max_normal_angle_deg=max_angle if "normals" in outputs else None,
        normals_compared=compared,
        worst_pose=worst,
        ill_conditioned=ill,
    )
    if report.max_sdf_error > SDF_TOLERANCE or (report.max_normal_angle_deg or 0.0) > ANGLE_TOLERANCE_DEG:
        raise ParityError(
            f"{path}: graph disagrees with the torch model (max |Δsdf| {report.max_sdf_error:.2e} m, "
            f"max normal angle {report.max_normal_angle_deg or 0:.3f}°, worst pose {report.worst_pose!r})"
        )
    return report
