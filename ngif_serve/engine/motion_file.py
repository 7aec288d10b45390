"""Motion files: AMASS-style ``.npz`` (SMPL, SMPL-H, SMPL-X poses) and JSON pose lists → ``Motion``.

AMASS ``poses`` rows are axis-angle per joint, root first. The first 22 joints (pelvis … wrists)
are the same in SMPL, SMPL-H and SMPL-X and are taken as they are. SMPL's joints 22 and 23 (left
and right hand) are the one rigid hand past each wrist; SMPL-H and SMPL-X have 15 finger joints per
hand instead, and SMPL's hand joint takes the first of them, index finger 1 (SMPL-H joints 22 and
37, SMPL-X joints 25 and 40), so a fist curls the hand. The other finger joints and SMPL-X's jaw
and eyes (joints 22–24) are dropped.

The up axis: an ``.npz`` is z-up (AMASS's world), a JSON motion y-up (the model's and
``POST /animate``'s) unless its ``up`` key says otherwise; ``up`` given to the readers overrides both.
"""

from __future__ import annotations

import io
import json
import zipfile
from pathlib import Path
from typing import Any

import numpy as np

from ngif_serve.engine.motion import Motion, MotionError, UpAxis

# poses row width → (name, the source joint of each of SMPL's 24 joints)
LAYOUTS: dict[int, tuple[str, tuple[int, ...]]] = {
    72: ("SMPL", tuple(range(24))),
    156: ("SMPL-H", (*range(22), 22, 37)),
    165: ("SMPL-X", (*range(22), 25, 40)),
}
FRAME_RATE_KEYS = ("mocap_framerate", "mocap_frame_rate")  # SMPL-H AMASS, SMPL-X AMASS
NPZ_MAGIC = b"PK\x03\x04"  # a zip archive's first bytes


def smpl_poses(poses: np.ndarray) -> np.ndarray:
    """[N,72] SMPL poses from [N,72|156|165] rows (see the module docstring), or ``MotionError``."""
    if poses.ndim != 2:
        raise MotionError(f"poses has shape {tuple(poses.shape)}, expected (N × 72, 156 or 165)")
    layout = LAYOUTS.get(poses.shape[1])
    if layout is None:
        widths = ", ".join(f"{w} ({name})" for w, (name, _) in LAYOUTS.items())
        raise MotionError(f"unknown pose layout: rows of {poses.shape[1]} values, expected {widths}")
    joints = poses.reshape(len(poses), poses.shape[1] // 3, 3)[:, list(layout[1])]
    return joints.reshape(len(poses), 72)


def _npz_fields(data: bytes) -> dict[str, Any]:
    try:
        with np.load(io.BytesIO(data), allow_pickle=False) as archive:
            return {key: archive[key] for key in archive.files}
    except (ValueError, OSError, zipfile.BadZipFile, EOFError) as exc:
        raise MotionError(f"not a readable .npz: {str(exc).splitlines()[0]}") from None


def _frame_rate(fields: dict[str, Any]) -> object:
    for key in FRAME_RATE_KEYS:
        if key in fields:
            rate = np.asarray(fields[key])
            if rate.size != 1:
                raise MotionError(f"{key} is not one number (shape {rate.shape})")
            return rate.reshape(-1)[0]
    raise MotionError(f"no frame rate: the .npz has none of {', '.join(FRAME_RATE_KEYS)}")


def read_npz(data: bytes, up: UpAxis | None = None) -> Motion:
    """An AMASS-style ``.npz``: ``poses``, optional ``trans`` and ``betas`` (first 10 used), a frame
    rate; z-up unless ``up``."""
    fields = _npz_fields(data)
    if "poses" not in fields:
        raise MotionError(f"no 'poses' array in the .npz (it has: {', '.join(sorted(fields)) or 'nothing'})")
    poses = np.asarray(fields["poses"])
    if not np.issubdtype(poses.dtype, np.number):
        raise MotionError(f"poses is not numeric ({poses.dtype})")
    betas = fields.get("betas")
    betas = None if betas is None else np.asarray(betas).reshape(-1)[:10]
    return Motion.checked(
        smpl_poses(poses.astype(np.float64)), fields.get("trans"), betas, _frame_rate(fields), up or "z"
    )


def read_json(data: bytes, up: UpAxis | None = None) -> Motion:
    """``{"fps": 30, "poses": [[72 numbers], …], "trans": [[x, y, z], …]?, "betas": [≤ 10]?,
    "up": "y" | "z"?}``; ``up`` overrides the file's (default y)."""
    try:
        doc = json.loads(data)
    except (ValueError, UnicodeDecodeError) as exc:
        raise MotionError(f"not valid JSON: {exc}") from None
    if not isinstance(doc, dict):
        raise MotionError('a JSON motion is an object: {"fps": …, "poses": [[72 numbers], …]}')
    unknown = sorted(set(doc) - {"fps", "poses", "trans", "betas", "up"})
    if unknown:
        raise MotionError(f"unknown keys in the JSON motion: {', '.join(unknown)}")
    for key in ("fps", "poses"):
        if key not in doc:
            raise MotionError(f"the JSON motion has no '{key}'")
    if isinstance(doc["fps"], bool) or not isinstance(doc["fps"], int | float):
        raise MotionError("fps is not a number")
    up_axis = up or doc.get("up", "y")
    return Motion.checked(doc["poses"], doc.get("trans"), doc.get("betas"), doc["fps"], up_axis)


def read_motion(data: bytes, up: UpAxis | None = None) -> Motion:
    """A ``.npz`` (a zip archive) or a JSON motion, told apart by their first bytes; ``up``
    overrides the file's up axis."""
    return read_npz(data, up) if data.startswith(NPZ_MAGIC) else read_json(data, up)


def load_motion(
    path: Path, frames: tuple[int, int | None] = (0, None), every: int = 1, up: UpAxis | None = None
) -> Motion:
    """The motion file at ``path``, frames ``A:B`` then every K-th (``Motion.selected``)."""
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise MotionError(f"cannot read {path}: {exc.strerror}") from None
    return read_motion(data, up).selected(*frames, every)
