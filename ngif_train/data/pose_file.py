"""Pose files: `poses (N, 72)` with optional `trans (N, 3)` and `betas`, AMASS-style names accepted."""

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ngif_train.body.smpl_tree import NUM_BETAS, POSE_DIM
from ngif_train.data.layout import read_npz
from ngif_train.errors import DataError

_BODY = 66  # root + 21 body joints; SMPL's two hand joints follow


@dataclass(frozen=True)
class PoseFile:
    """A pose sequence: name (the file stem), poses (N, 72), trans (N, 3), betas (10,) or None."""

    name: str
    poses: np.ndarray
    trans: np.ndarray
    betas: np.ndarray | None


def read_pose_file(path: Path) -> PoseFile:
    """Read a pose file; DataError naming it on any problem.

    Accepted: `poses` (N, 72) SMPL, or (N, 156 / 165) AMASS SMPL-H / SMPL-X, of which the root and
    21 body joints are kept (SMPL's hand joints set to zero); or AMASS `root_orient` (N, 3) +
    `pose_body` (N, 63). `trans` (N, 3) defaults to zeros; `betas` (≥ 10,) keeps the first 10.
    """
    a = read_npz(path, ())
    if "poses" in a:
        poses = np.asarray(a["poses"], dtype=np.float64)
    elif "root_orient" in a and "pose_body" in a:
        poses = np.concatenate([np.asarray(a["root_orient"], float), np.asarray(a["pose_body"], float)], -1)
    else:
        raise DataError(f"{path}: no 'poses' (or 'root_orient' + 'pose_body') array")
    if poses.ndim != 2 or poses.shape[1] not in (_BODY, POSE_DIM, 156, 165) or len(poses) == 0:
        raise DataError(f"{path}: poses must be (frames, 72) (or AMASS 156/165 wide), got {poses.shape}")
    if poses.shape[1] != POSE_DIM:
        poses = np.concatenate([poses[:, :_BODY], np.zeros((len(poses), POSE_DIM - _BODY))], 1)
    trans = np.asarray(a["trans"], dtype=np.float64) if "trans" in a else np.zeros((len(poses), 3))
    if trans.shape != (len(poses), 3):
        raise DataError(f"{path}: trans must be ({len(poses)}, 3) to match poses, got {trans.shape}")
    betas = None
    if "betas" in a:
        raw = np.asarray(a["betas"], dtype=np.float64).reshape(-1)
        if raw.size < NUM_BETAS:
            raise DataError(f"{path}: betas must have at least {NUM_BETAS} values, got {raw.size}")
        betas = raw[:NUM_BETAS]
    for name, arr in (("poses", poses), ("trans", trans), ("betas", betas)):
        if arr is not None and not np.all(np.isfinite(arr)):
            raise DataError(f"{path}: {name} has non-finite values")
    return PoseFile(name=path.stem, poses=poses, trans=trans, betas=betas)
