"""The on-disk layout of a subject (docs/data.md), its readers and its atomic writers.

SUBJECT/
  subject.json          name, body, garment, provenance
  smpl_params.npz       frame_ids (F,), motions (F,), poses (F, 72), betas (F, 10), trans (F, 3)
  split.json            {"train": [motion, ...], "test": [...], "ood": [...]}  (whole motions)
  body.npz              the canonical body: vertices, faces, weights (V, 24), rest_joints,
                        joint_dirs, parents, betas
  scans/FRAME.ply       one watertight scan per frame, world coordinates, metres, y up
  samples/FRAME.npz     training samples of a frame (written by `ngif-data prepare`)
"""

import io
import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import trimesh

from ngif_serve.engine.atomic import atomic_write_bytes, atomic_write_text
from ngif_train.body.body_model import BodyModel
from ngif_train.body.skeleton import SkeletonData
from ngif_train.body.smpl_tree import NUM_BETAS, NUM_JOINTS, POSE_DIM
from ngif_train.errors import DataError


@dataclass(frozen=True)
class SubjectParams:
    """Per-frame SMPL parameters of a subject."""

    frame_ids: tuple[str, ...]
    motions: tuple[str, ...]
    poses: np.ndarray  # (F, 72) axis-angle, radians
    betas: np.ndarray  # (F, 10)
    trans: np.ndarray  # (F, 3) metres

    def __len__(self) -> int:
        return len(self.frame_ids)

    def index(self, frame_id: str) -> int:
        """Row of `frame_id`."""
        return self.frame_ids.index(frame_id)


@dataclass(frozen=True)
class Split:
    """Whole motions for training, for testing (unseen sequences of the trained kinds of motion)
    and out of distribution (motions beyond the training ranges, reported apart)."""

    train: tuple[str, ...]
    test: tuple[str, ...]
    ood: tuple[str, ...] = ()


def npz_bytes(arrays: dict[str, np.ndarray]) -> bytes:
    """An uncompressed .npz archive in memory (written atomically by the caller)."""
    buffer = io.BytesIO()
    np.savez(buffer, **arrays)
    return buffer.getvalue()


def read_npz(path: Path, required: tuple[str, ...]) -> dict[str, np.ndarray]:
    """Arrays of an .npz file, with `required` keys present; DataError otherwise."""
    if not path.is_file():
        raise DataError(f"{path}: file not found")
    try:
        with np.load(path, allow_pickle=False) as data:
            arrays = {k: data[k] for k in data.files}
    except Exception as exc:  # zipfile/pickle/format errors all mean the same thing here
        raise DataError(f"{path}: not a readable .npz archive ({exc})") from exc
    missing = [k for k in required if k not in arrays]
    if missing:
        raise DataError(f"{path}: missing arrays {', '.join(missing)}")
    return arrays


def check_params(params: SubjectParams, source: Path) -> None:
    """Shapes agree, values are finite, frame ids are unique; DataError naming `source` otherwise."""
    n = len(params.frame_ids)
    for name, arr, width in (
        ("poses", params.poses, POSE_DIM),
        ("betas", params.betas, NUM_BETAS),
        ("trans", params.trans, 3),
    ):
        if arr.ndim != 2 or arr.shape[1] != width:
            raise DataError(f"{source}: {name} must be (frames, {width}), got {arr.shape}")
        if arr.shape[0] != n:
            raise DataError(f"{source}: {name} has {arr.shape[0]} frames but there are {n} frame ids")
        if not np.all(np.isfinite(arr)):
            bad = int(np.nonzero(~np.isfinite(arr).all(1))[0][0])
            raise DataError(f"{source}: {name} of frame {params.frame_ids[bad]} is not finite")
    if len(params.motions) != n:
        raise DataError(f"{source}: {len(params.motions)} motion labels for {n} frames")
    if len(set(params.frame_ids)) != n:
        raise DataError(f"{source}: frame ids are not unique")
    if n == 0:
        raise DataError(f"{source}: no frames")


class SubjectDir:
    """Paths, readers and writers of one subject directory."""

    def __init__(self, root: str | Path) -> None:
        self.root = Path(root)

    @property
    def meta_path(self) -> Path:
        return self.root / "subject.json"

    @property
    def params_path(self) -> Path:
        return self.root / "smpl_params.npz"

    @property
    def split_path(self) -> Path:
        return self.root / "split.json"

    @property
    def body_path(self) -> Path:
        return self.root / "body.npz"

    def scan_path(self, frame_id: str) -> Path:
        return self.root / "scans" / f"{frame_id}.ply"

    def sample_path(self, frame_id: str) -> Path:
        return self.root / "samples" / f"{frame_id}.npz"

    # -- parameters -------------------------------------------------------------------------
    def write_params(self, params: SubjectParams) -> None:
        check_params(params, self.params_path)
        atomic_write_bytes(
            self.params_path,
            npz_bytes(
                {
                    "frame_ids": np.asarray(params.frame_ids, dtype=str),
                    "motions": np.asarray(params.motions, dtype=str),
                    "poses": params.poses.astype(np.float64),
                    "betas": params.betas.astype(np.float64),
                    "trans": params.trans.astype(np.float64),
                }
            ),
        )

    def read_params(self) -> SubjectParams:
        a = read_npz(self.params_path, ("frame_ids", "motions", "poses", "betas", "trans"))
        params = SubjectParams(
            frame_ids=tuple(str(x) for x in a["frame_ids"]),
            motions=tuple(str(x) for x in a["motions"]),
            poses=np.asarray(a["poses"], dtype=np.float64),
            betas=np.asarray(a["betas"], dtype=np.float64),
            trans=np.asarray(a["trans"], dtype=np.float64),
        )
        check_params(params, self.params_path)
        return params

    # -- split ------------------------------------------------------------------------------
    def write_split(self, split: Split) -> None:
        atomic_write_text(
            self.split_path,
            json.dumps(
                {"train": list(split.train), "test": list(split.test), "ood": list(split.ood)}, indent=2
            )
            + "\n",
        )

    def read_split(self) -> Split:
        try:
            raw = json.loads(self.split_path.read_text())
            return Split(train=tuple(raw["train"]), test=tuple(raw["test"]), ood=tuple(raw.get("ood", ())))
        except (OSError, ValueError, KeyError, TypeError) as exc:
            raise DataError(
                f"{self.split_path}: not a split file with 'train' and 'test' lists ({exc})"
            ) from exc

    def frames(self, part: str | None = None) -> tuple[str, ...]:
        """Frame ids of the whole subject, or of the motions of split part 'train' / 'test' / 'ood'."""
        params = self.read_params()
        if part is None:
            return params.frame_ids
        motions = set(getattr(self.read_split(), part))
        return tuple(f for f, m in zip(params.frame_ids, params.motions, strict=True) if m in motions)

    # -- meta -------------------------------------------------------------------------------
    def write_meta(self, meta: dict) -> None:
        atomic_write_text(self.meta_path, json.dumps(meta, indent=2, sort_keys=True) + "\n")

    def read_meta(self) -> dict:
        try:
            return json.loads(self.meta_path.read_text())
        except (OSError, ValueError) as exc:
            raise DataError(f"{self.meta_path}: not readable JSON ({exc})") from exc

    # -- body -------------------------------------------------------------------------------
    def write_body(self, body: BodyModel) -> None:
        atomic_write_bytes(self.body_path, npz_bytes(body_arrays(body)))

    def read_body(self) -> BodyModel:
        return body_from_arrays(read_npz(self.body_path, _BODY_KEYS), self.body_path)

    # -- scans ------------------------------------------------------------------------------
    def write_scan(self, frame_id: str, mesh: trimesh.Trimesh) -> None:
        atomic_write_bytes(self.scan_path(frame_id), mesh.export(file_type="ply"))

    def read_scan(self, frame_id: str) -> trimesh.Trimesh:
        return read_mesh(self.scan_path(frame_id))


_BODY_KEYS = ("name", "betas", "vertices", "faces", "weights", "rest_joints", "joint_dirs", "parents")


def body_arrays(body: BodyModel) -> dict[str, np.ndarray]:
    """A body model as plain arrays (for body.npz and checkpoints)."""
    arrays = {
        "name": np.asarray(body.name),
        "betas": body.betas,
        "vertices": body.vertices,
        "faces": body.faces,
        "weights": body.weights,
        "rest_joints": body.skeleton.rest_joints,
        "joint_dirs": body.skeleton.joint_dirs,
        "parents": np.asarray(body.skeleton.parents),
    }
    if body.pose_dirs is not None:
        arrays["pose_dirs"] = body.pose_dirs
    return arrays


def body_from_arrays(a: dict[str, np.ndarray], source: Path) -> BodyModel:
    """Inverse of `body_arrays`, validated."""
    try:
        body = BodyModel(
            name=str(a["name"]),
            betas=np.asarray(a["betas"], dtype=np.float64),
            vertices=np.asarray(a["vertices"], dtype=np.float64),
            faces=np.asarray(a["faces"], dtype=np.int64),
            weights=np.asarray(a["weights"], dtype=np.float64),
            skeleton=SkeletonData(
                rest_joints=np.asarray(a["rest_joints"], dtype=np.float64),
                joint_dirs=np.asarray(a["joint_dirs"], dtype=np.float64),
                parents=tuple(int(p) for p in a["parents"]),
            ),
            pose_dirs=np.asarray(a["pose_dirs"], dtype=np.float64) if "pose_dirs" in a else None,
        )
    except (KeyError, ValueError) as exc:
        raise DataError(f"{source}: not a body model ({exc})") from exc
    if body.weights.shape != (body.vertices.shape[0], NUM_JOINTS):
        raise DataError(f"{source}: weights must be (vertices, 24), got {body.weights.shape}")
    return body


def read_mesh(path: Path) -> trimesh.Trimesh:
    """A triangle mesh from disk, or DataError if it is missing, unreadable, empty or not finite."""
    if not path.is_file():
        raise DataError(f"{path}: mesh file not found")
    try:
        mesh = trimesh.load(path, force="mesh", process=False)
    except Exception as exc:  # trimesh raises many types for broken files
        raise DataError(f"{path}: not a readable mesh ({exc})") from exc
    if not isinstance(mesh, trimesh.Trimesh) or len(mesh.faces) == 0:
        raise DataError(f"{path}: mesh has no triangles")
    if not np.all(np.isfinite(mesh.vertices)):
        raise DataError(f"{path}: mesh has non-finite vertex coordinates")
    return mesh
