"""The training frames of one or more subjects in memory, and random batches drawn from them.

Each subject is one body shape (its own betas, canonical body and skinning weights); frames of all
subjects are pooled, and every batch frame carries its own betas. All subjects share one skeleton
(rest joints and their β directions), which the model is built on.

Per frame the SDF samples are split by σ into near (σ = 0.01) and far (σ = 0.1) sets, each
truncated to the smallest count over the frames so that frames stack into one tensor. To these
the loader adds "box" samples: points uniform in the box the mesher will query (posed joints'
box grown by the bounds margin) with their signed distance to the scan, so that free space far
from the surface, which the σ-samples hardly reach, is supervised too (no ghost surfaces).

Depending on the config, every point also carries the index of its nearest body vertex (the
blend weights of ablation a) and its diffused body weights (the target of the `skinning_free` loss).
While f_w is frozen, the query sets may also carry its blend weights (`weight_cache`).
"""

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from ngif_train.body.body_model import BodyModel
from ngif_train.body.skeleton import Skeleton
from ngif_train.data.layout import SubjectDir
from ngif_train.data.samples import SIGMAS, FrameSamples
from ngif_train.data.sdf import signed_distance
from ngif_train.errors import DataError
from ngif_train.model.config import ConfigError
from ngif_train.parallel import run_parallel
from ngif_train.training.config import RunConfig, TrainConfig
from ngif_train.training.diffused_weights import DiffusedBody
from ngif_train.training.nearest_weights import NearestBody

_FK_TOLERANCE = 1e-4  # m: stored joint transforms vs the body's forward kinematics
QUERY_SETS = ("near", "far", "surface", "box")  # the point sets whose points a step queries


@dataclass
class Batch:
    """One training step's data; `points` are the SDF samples followed by the surface points."""

    pose: torch.Tensor  # (B, 72)
    betas: torch.Tensor  # (B, 10)
    transl: torch.Tensor  # (B, 3)
    points: torch.Tensor  # (B, N, 3)
    sdf: torch.Tensor  # (B, N)
    normals: torch.Tensor  # (B, N, 3)
    nearest_weights: torch.Tensor | None  # (B, N, 24) nearest-body weights of `points`
    diffused_weights: torch.Tensor | None  # (B, N, 24) diffused body weights of `points`
    body_points: torch.Tensor  # (B, K, 3)
    body_weights: torch.Tensor  # (B, K, 24)
    cached_weights: torch.Tensor | None = None  # (B, N, 24) the frozen f_w's weights of `points`


POOL_FRAMES = 64  # fewer frames draw their box samples in this process (≈ 0.25 s each)


@dataclass(frozen=True)
class _BoxFrame:
    """One frame's box samples to draw: its subject, its random stream, the box, how many."""

    root: str
    frame_id: str
    stream: tuple[int, int]  # (seed, frame index)
    low: np.ndarray
    high: np.ndarray
    count: int


def _box_frame(item: _BoxFrame) -> tuple[int, np.ndarray, np.ndarray, np.ndarray]:
    """Its frame index, the points uniform in the box and the scan's SDF and normals there."""
    points = np.random.default_rng(list(item.stream)).uniform(item.low, item.high, size=(item.count, 3))
    sdf, normals = signed_distance(points, SubjectDir(item.root).read_scan(item.frame_id))
    return item.stream[1], points, sdf, normals


@dataclass
class _WeightLookups:
    """One frame's posed body for the per-point weight attributes: nearest vertex (its row in the
    pooled vertex table: the body's index + `offset`), diffused weights."""

    nearest: NearestBody | None
    diffused: DiffusedBody | None
    offset: int

    def arrays(self, points: np.ndarray) -> dict[str, np.ndarray]:
        out = {}
        if self.nearest is not None:
            out["vertex"] = self.nearest.indices(points) + np.int32(self.offset)
        if self.diffused is not None:
            out["diffused"] = self.diffused.weights(points).astype(np.float16)
        return out


class _PointSet:
    """Stacked per-frame point arrays (F, M, ...), each per-point attribute one array."""

    def __init__(self, arrays: dict[str, list[np.ndarray]]) -> None:
        count = min(len(a) for a in arrays["points"])
        self.count = count
        self.arrays = {k: torch.from_numpy(np.stack([a[:count] for a in v])) for k, v in arrays.items()}

    def take(self, frames: torch.Tensor, k: int, generator: torch.Generator) -> dict[str, torch.Tensor]:
        index = torch.randint(self.count, (len(frames), k), generator=generator)
        rows = frames[:, None]
        return {name: a[rows, index] for name, a in self.arrays.items()}


class TrainingData:
    """All training frames of one or more subjects (the motions of each split's "train" part)."""

    def __init__(
        self,
        subjects: Sequence[SubjectDir],
        frame_ids: Sequence[tuple[str, ...]],
        bodies: Sequence[BodyModel],
        nearest: bool,
        diffused: bool,
        train: TrainConfig,
        workers: int = 1,
    ) -> None:
        self.subjects = tuple(subjects)
        self.bodies = tuple(bodies)
        self.frame_ids = tuple(f for ids in frame_ids for f in ids)
        self.frame_subject = tuple(i for i, ids in enumerate(frame_ids) for _ in ids)
        self.nearest = nearest
        self.diffused = diffused
        self.vertex_offsets = np.cumsum([0] + [len(b.vertices) for b in self.bodies[:-1]])
        groups: dict[str, dict[str, list[np.ndarray]]] = {g: {} for g in ("near", "far", "surface", "body")}
        pose, betas, transl, joints, transforms = [], [], [], [], []
        for frame_id, index in zip(self.frame_ids, self.frame_subject, strict=True):
            s = FrameSamples.load(self.subjects[index].sample_path(frame_id))
            near = np.isclose(s.sigma, SIGMAS[0])
            sets = {
                "near": (s.points[near], s.sdf[near], s.sdf_normals[near]),
                "far": (s.points[~near], s.sdf[~near], s.sdf_normals[~near]),
                "surface": (s.surface_points, np.zeros(len(s.surface_points), np.float32), s.surface_normals),
            }
            lookups = self._lookups(index, s.pose, s.transl)
            for name, (p, d, n) in sets.items():
                _append(groups[name], points=p, sdf=d, normals=n, **lookups.arrays(p))
            body_points, body_weights = s.body_points, s.body_weights
            if train.garment_unposing:
                body_points, body_weights = self._with_garment(index, s, lookups, train)
            _append(groups["body"], points=body_points, weights=body_weights)
            pose.append(s.pose), betas.append(s.betas), transl.append(s.transl)
            joints.append(s.joints), transforms.append(s.transforms)
        for name, group in groups.items():
            if min(len(a) for a in group["points"]) == 0:
                raise DataError(f"{self._roots()}: a training frame has no {name} samples")
        self.sets = {name: _PointSet(group) for name, group in groups.items()}
        self.pose = torch.from_numpy(np.stack(pose))
        self.betas = torch.from_numpy(np.stack(betas))
        self.transl = torch.from_numpy(np.stack(transl))
        self.joints = torch.from_numpy(np.stack(joints))
        self.transforms = torch.from_numpy(np.stack(transforms))
        self.vertex_weights = torch.from_numpy(
            np.concatenate([b.weights for b in self.bodies]).astype(np.float32)
        )
        self.bounds_margin = self._surface_excursion() + train.bounds_pad
        if train.box_samples:
            self.sets["box"] = self._box_samples(train.box_samples, train.seed, workers)
        self.weights_key: str | None = None  # the mapping whose weights the query sets carry

    @property
    def query_points(self) -> int:
        """How many points the query sets hold (what filling the weight cache evaluates)."""
        return sum(len(self.frame_ids) * self.sets[n].count for n in QUERY_SETS if n in self.sets)

    def drop_weights(self) -> None:
        """Forget the cached blend weights (`weight_cache`)."""
        for name in QUERY_SETS:
            if name in self.sets:
                self.sets[name].arrays.pop("weights", None)
        self.weights_key = None

    def _roots(self) -> str:
        return ", ".join(str(s.root) for s in self.subjects)

    def _surface_excursion(self) -> float:
        """Largest distance (m) by which a training surface point leaves its frame's joint box."""
        surface = self.sets["surface"].arrays["points"]
        low, high = self.joints.amin(1, keepdim=True), self.joints.amax(1, keepdim=True)
        return float(torch.maximum(low - surface, surface - high).amax().clamp_min(0.0))

    def _with_garment(
        self, subject: int, s: FrameSamples, lookups: _WeightLookups, train: TrainConfig
    ) -> tuple[np.ndarray, np.ndarray]:
        """The frame's body points and weights followed by as many of its scan-surface points (only
        those within `train.garment_reach` of the posed body, repeated in turn to the count), each
        with the weights of its nearest posed body vertex or the diffused body weights
        (`train.garment_weights`); `lookups`: the frame's posed body where the look-ups made it."""
        body = self.bodies[subject]
        diffused = None
        if train.garment_weights == "diffused":
            diffused = lookups.diffused or DiffusedBody(body, s.pose, s.transl)
        nearest = lookups.nearest or (diffused.nearest if diffused else NearestBody(body, s.pose, s.transl))
        garment = s.surface_points
        if train.garment_reach is not None:
            garment = garment[nearest.query(garment)[0] <= train.garment_reach]
            if not len(garment):
                raise DataError(f"{self._roots()}: no scan-surface point within garment_reach of the body")
        garment = np.resize(garment, (len(s.body_points), 3))
        weights = (diffused or nearest).weights(garment)
        return np.concatenate([s.body_points, garment]), np.concatenate([s.body_weights, weights])

    def _lookups(self, subject: int, pose: np.ndarray, transl: np.ndarray) -> _WeightLookups:
        """Subject `subject`'s body posed for one frame, ready for the weight look-ups the config needs."""
        body = self.bodies[subject]
        return _WeightLookups(
            NearestBody(body, pose, transl) if self.nearest else None,
            DiffusedBody(body, pose, transl) if self.diffused else None,
            int(self.vertex_offsets[subject]),
        )

    def _box_samples(self, count: int, seed: int, workers: int) -> _PointSet:
        """`count` points per frame uniform in the meshing box, with the scan's SDF and normals (the
        scans' distances, most of the loading time, on `workers` processes)."""
        items = [
            _BoxFrame(
                str(self.subjects[index].root),
                frame_id,
                (seed, i),
                self.joints[i].amin(0).numpy() - self.bounds_margin,
                self.joints[i].amax(0).numpy() + self.bounds_margin,
                count,
            )
            for i, (frame_id, index) in enumerate(zip(self.frame_ids, self.frame_subject, strict=True))
        ]
        pool = workers if len(items) >= POOL_FRAMES else 1  # starting workers costs seconds
        done = run_parallel(_box_frame, items, workers=pool, desc="box samples", progress=False)
        group: dict[str, list[np.ndarray]] = {}
        for i, points, sdf, normals in sorted(done, key=lambda r: r[0]):
            index = self.frame_subject[i]
            lookups = self._lookups(index, self.pose[i].double().numpy(), self.transl[i].double().numpy())
            _append(
                group,
                points=points.astype(np.float32),
                sdf=sdf.astype(np.float32),
                normals=normals.astype(np.float32),
                **lookups.arrays(points),
            )
        return _PointSet(group)

    @classmethod
    def load(cls, roots: Path | Sequence[Path], config: RunConfig, workers: int = 1) -> "TrainingData":
        """Read the subject(s) at `roots` (one directory per body shape), the box samples' distances
        on `workers` processes; DataError/ConfigError (one line) when they cannot serve `config`."""
        roots = (roots,) if isinstance(roots, str | Path) else tuple(roots)
        resolved = [Path(r).resolve() for r in roots]
        if not roots or len(set(resolved)) != len(resolved):
            raise DataError("give each subject directory once (at least one)")
        subjects = [SubjectDir(r) for r in roots]
        frame_ids = train_frames(subjects, config.train.exclude_motions)
        nearest = config.model.skinning is None
        diffused = any(s.losses.skinning_free for s in config.train.stages)
        bodies = [s.read_body() for s in subjects]
        if len(bodies) > 1 and not config.model.betas_input:
            raise ConfigError(
                f"{len(bodies)} subjects (body shapes) need a multi-shape model: set model.betas_input"
            )
        data = cls(subjects, frame_ids, bodies, nearest, diffused, config.train, workers)
        data.check(config)
        return data

    @property
    def betas_range(self) -> tuple[tuple[float, float], ...]:
        """Per-component (min, max) of the subjects' betas."""
        betas = np.stack([b.betas for b in self.bodies])
        return tuple((float(lo), float(hi)) for lo, hi in zip(betas.min(0), betas.max(0), strict=True))

    def check(self, config: RunConfig) -> None:
        """ConfigError if `config` asks for more than the data holds; DataError if the stored joint
        transforms disagree with the body's kinematics."""
        t = config.train
        near = round(t.points_per_frame * t.near_fraction)
        asks = (
            ("frames_per_step", t.frames_per_step, len(self.frame_ids), "training frames"),
            ("points_per_frame·near_fraction", near, self.sets["near"].count, "σ=0.01 samples per frame"),
            (
                "points_per_frame·(1−near_fraction)",
                t.points_per_frame - near,
                self.sets["far"].count,
                "σ=0.1 samples per frame",
            ),
            (
                "surface_points_per_frame",
                t.surface_points_per_frame,
                self.sets["surface"].count,
                "surface points per frame",
            ),
            (
                "body_points_per_frame",
                t.body_points_per_frame,
                self.sets["body"].count,
                "body points per frame",
            ),
            ("box_points_per_frame", t.box_points_per_frame, t.box_samples, "box samples per frame"),
        )
        for name, want, have, what in asks:
            if want > have:
                raise ConfigError(f"train.{name} = {want} but the data has only {have} {what}")
        first = self.bodies[0].skeleton
        for subject, body in zip(self.subjects, self.bodies, strict=True):
            skeleton = body.skeleton
            if not (
                skeleton.parents == first.parents
                and np.allclose(skeleton.rest_joints, first.rest_joints, atol=1e-6)
                and np.allclose(skeleton.joint_dirs, first.joint_dirs, atol=1e-6)
            ):
                raise DataError(f"{subject.root}: its skeleton differs from {self.subjects[0].root}'s")
        joints, transforms = Skeleton(first)(self.pose, self.betas, self.transl)
        for i, subject in enumerate(self.subjects):
            mine = torch.as_tensor(np.equal(self.frame_subject, i))
            error = float(
                torch.maximum(
                    (joints - self.joints)[mine].abs().amax(),
                    (transforms - self.transforms)[mine].abs().amax(),
                )
            )
            if error > _FK_TOLERANCE:
                raise DataError(
                    f"{subject.root}: stored joint transforms differ from the body's kinematics "
                    f"by {error:.2g} (samples prepared for another body?)"
                )

    def sample(self, config: RunConfig, generator: torch.Generator) -> Batch:
        """A random batch: `frames_per_step` distinct frames, points drawn with replacement."""
        t = config.train
        frames = torch.randperm(len(self.frame_ids), generator=generator)[: t.frames_per_step]
        near_k = round(t.points_per_frame * t.near_fraction)
        parts = [
            self.sets["near"].take(frames, near_k, generator),
            self.sets["far"].take(frames, t.points_per_frame - near_k, generator),
            self.sets["surface"].take(frames, t.surface_points_per_frame, generator),
        ]
        if t.box_points_per_frame:
            parts.append(self.sets["box"].take(frames, t.box_points_per_frame, generator))
        body = self.sets["body"].take(frames, t.body_points_per_frame, generator)

        def cat(key: str) -> torch.Tensor:
            return torch.cat([p[key] for p in parts], 1)

        return Batch(
            pose=self.pose[frames],
            betas=self.betas[frames],
            transl=self.transl[frames],
            points=cat("points"),
            sdf=cat("sdf"),
            normals=cat("normals"),
            nearest_weights=self.vertex_weights[cat("vertex").long()] if self.nearest else None,
            diffused_weights=cat("diffused").float() if self.diffused else None,
            cached_weights=cat("weights") if self.weights_key is not None else None,
            body_points=body["points"],
            body_weights=body["weights"],
        )


def train_frames(subjects: Sequence[SubjectDir], exclude: Sequence[str]) -> list[tuple[str, ...]]:
    """The ids of each subject's training frames but those of the motions `exclude`; DataError
    unless every excluded motion is a training motion of some subject and every frame kept has
    prepared samples."""
    for subject in subjects:
        if not subject.root.is_dir():
            raise DataError(f"{subject.root}: data directory not found")
    splits = [s.read_split() for s in subjects]
    unknown = [m for m in exclude if not any(m in split.train for split in splits)]
    if unknown:
        raise DataError(
            f"train.exclude_motions: {unknown[0]!r} is not a training motion of the data "
            "(drop it from the config)"
        )
    out = []
    for subject, split in zip(subjects, splits, strict=True):
        params = subject.read_params()
        train = set(split.train) - set(exclude)
        frame_ids = tuple(f for f, m in zip(params.frame_ids, params.motions, strict=True) if m in train)
        if not frame_ids:
            raise DataError(f"{subject.split_path}: the train motions have no frames")
        missing = [f for f in frame_ids if not subject.sample_path(f).is_file()]
        if missing:
            raise DataError(
                f"{subject.sample_path(missing[0])}: samples of {len(missing)} training frame(s) "
                f"missing (run `ngif-data prepare {subject.root}`)"
            )
        out.append(frame_ids)
    return out


def _append(group: dict[str, list[np.ndarray]], **arrays: np.ndarray) -> None:
    for key, value in arrays.items():
        group.setdefault(key, []).append(value)
