"""`ngif-data prepare`: per-frame training samples (samples/FRAME.npz) from a subject's scans.

Per frame: points on the scan with normals; points displaced by σ = 0.01 and σ = 0.1 with their
ground-truth signed distance; points on the posed body surface with their skinning weights;
the frame's pose, joints and joint transforms. Parallel over frames, resumable (finished
frames are skipped), every file written atomically.
"""

import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
import trimesh

from ngif_train.body.body_model import BodyModel
from ngif_train.body.skeleton import Skeleton
from ngif_train.body.smpl_tree import NUM_BETAS
from ngif_train.data.layout import SubjectDir, read_mesh
from ngif_train.data.samples import SIGMAS, FrameSamples
from ngif_train.data.sdf import signed_distance
from ngif_train.errors import DataError
from ngif_train.parallel import complete_frames


@dataclass(frozen=True)
class SampleCounts:
    """How many samples of each kind a frame gets."""

    surface: int = 8_000
    near: int = 16_000  # displaced points, half per σ
    body: int = 4_000


@dataclass(frozen=True)
class PrepareReport:
    """What a prepare run did."""

    frames: int
    written: int
    seconds: float
    samples_per_frame: int


def _area_uniform(
    vertices: np.ndarray, faces: np.ndarray, n: int, rng: np.random.Generator
) -> tuple[np.ndarray, np.ndarray]:
    """n area-uniform surface samples as (face index (N,), barycentric coordinates (N, 3))."""
    tri = vertices[faces]
    area = 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
    face = rng.choice(len(area), size=n, p=area / area.sum())
    r1, r2 = rng.random(n), rng.random(n)
    s = np.sqrt(r1)
    return face, np.stack([1 - s, s * (1 - r2), s * r2], 1)


def surface_samples(mesh: trimesh.Trimesh, n: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """n area-uniform points on `mesh` (N, 3) and their face normals (N, 3)."""
    face, bary = _area_uniform(mesh.vertices, mesh.faces, n, rng)
    return np.einsum("nk,nkc->nc", bary, mesh.vertices[mesh.faces[face]]), np.asarray(mesh.face_normals)[face]


def body_samples(
    body: BodyModel, posed_vertices: np.ndarray, n: int, rng: np.random.Generator
) -> tuple[np.ndarray, np.ndarray]:
    """n points on the posed body surface (area-uniform in the canonical pose) with blended weights."""
    face, bary = _area_uniform(body.vertices, body.faces, n, rng)
    corners = body.faces[face]
    points = np.einsum("nk,nkc->nc", bary, posed_vertices[corners])
    weights = np.einsum("nk,nkj->nj", bary, body.weights[corners])
    return points, weights


def frame_samples(
    body: BodyModel,
    scan: trimesh.Trimesh,
    pose: np.ndarray,
    betas: np.ndarray,
    transl: np.ndarray,
    counts: SampleCounts,
    rng: np.random.Generator,
) -> FrameSamples:
    """All training samples of one frame."""
    if len(scan.faces) == 0 or scan.area <= 0:
        raise DataError("scan has no surface")
    surf, surf_n = surface_samples(scan, counts.surface, rng)
    half = counts.near // 2
    base, _ = surface_samples(scan, 2 * half, rng)
    sigma = np.repeat(np.asarray(SIGMAS), half)
    points = base + rng.normal(size=base.shape) * sigma[:, None]
    sdf, sdf_n = signed_distance(points, scan)
    posed, joints = body.pose(pose, transl)
    bpts, bw = body_samples(body, posed[0], counts.body, rng)
    fk = Skeleton(body.skeleton, torch.float64)
    _, transforms = fk(
        torch.as_tensor(pose[None]), torch.as_tensor(betas[None, :NUM_BETAS]), torch.as_tensor(transl[None])
    )
    return FrameSamples(
        pose=pose,
        betas=betas,
        transl=transl,
        joints=joints[0],
        transforms=transforms[0].numpy(),
        surface_points=surf,
        surface_normals=surf_n,
        points=points,
        sdf=sdf,
        sdf_normals=sdf_n,
        sigma=sigma,
        body_points=bpts,
        body_weights=bw,
    )


_WORKER: dict = {}


def _init_worker(root: str, counts: SampleCounts, seed: int) -> None:
    torch.set_num_threads(1)
    subject = SubjectDir(root)
    _WORKER.update(
        subject=subject, body=subject.read_body(), params=subject.read_params(), counts=counts, seed=seed
    )


def _prepare_one(frame_id: str) -> str:
    w = _WORKER
    subject: SubjectDir = w["subject"]
    i = w["params"].index(frame_id)
    scan = read_mesh(subject.scan_path(frame_id))
    # One generator per frame, seeded by (seed, frame index): the same frame gets the same samples
    # whichever worker and order it runs in.
    rng = np.random.default_rng([w["seed"], i])
    p = w["params"]
    try:
        samples = frame_samples(w["body"], scan, p.poses[i], p.betas[i], p.trans[i], w["counts"], rng)
    except DataError as exc:
        raise DataError(f"{subject.scan_path(frame_id)}: {exc}") from exc
    samples.save(subject.sample_path(frame_id))
    return frame_id


def prepare_subject(
    root: str | Path,
    *,
    counts: SampleCounts = SampleCounts(),
    seed: int = 0,
    workers: int = 2,
    progress: bool = True,
) -> PrepareReport:
    """Write samples/FRAME.npz for every frame of the subject that has none yet."""
    start = time.perf_counter()
    subject = SubjectDir(root)
    params = subject.read_params()
    subject.read_body()
    missing = [f for f in params.frame_ids if not subject.scan_path(f).is_file()]
    if missing:
        raise DataError(
            f"{subject.scan_path(missing[0])}: scan missing ({len(missing)} of {len(params)} "
            "frames in smpl_params.npz have no scan)"
        )
    written = complete_frames(
        _prepare_one,
        params.frame_ids,
        subject.sample_path,
        workers=workers,
        desc="prepare",
        initializer=_init_worker,
        initargs=(str(subject.root), counts, seed),
        progress=progress,
    )
    return PrepareReport(
        frames=len(params),
        written=written,
        seconds=time.perf_counter() - start,
        samples_per_frame=counts.surface + counts.near + counts.body,
    )
