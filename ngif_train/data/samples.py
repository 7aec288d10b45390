"""Training samples of one frame: the file `samples/FRAME.npz` that `ngif-data prepare` writes."""

from dataclasses import asdict, dataclass, fields
from pathlib import Path

import numpy as np

from ngif_serve.engine.atomic import atomic_write_bytes
from ngif_train.data.layout import npz_bytes, read_npz
from ngif_train.errors import DataError

SIGMAS = (0.01, 0.1)  # metres: the two displacement scales of near-surface samples


@dataclass(frozen=True)
class FrameSamples:
    """Samples of one posed frame, all in world coordinates (metres), float32.

    `points` are scan-surface points displaced along random directions by N(0, σ²) per axis, the
    first half with σ = SIGMAS[0], the second with SIGMAS[1]; `sdf` is their signed distance to the
    scan (negative inside, sign from a winding-number test) and `sdf_normals` the unit normal of the
    closest scan point. `body_points` lie on the body surface with their skinning `body_weights`.
    """

    pose: np.ndarray  # (72,)
    betas: np.ndarray  # (10,)
    transl: np.ndarray  # (3,)
    joints: np.ndarray  # (24, 3) posed joints
    transforms: np.ndarray  # (24, 4, 4) relative joint transforms B_i
    surface_points: np.ndarray  # (S, 3)
    surface_normals: np.ndarray  # (S, 3)
    points: np.ndarray  # (M, 3)
    sdf: np.ndarray  # (M,)
    sdf_normals: np.ndarray  # (M, 3)
    sigma: np.ndarray  # (M,) the σ each point was drawn with
    body_points: np.ndarray  # (B, 3)
    body_weights: np.ndarray  # (B, 24)

    def save(self, path: Path) -> None:
        """Write atomically as an uncompressed .npz."""
        atomic_write_bytes(
            path, npz_bytes({k: np.asarray(v, dtype=np.float32) for k, v in asdict(self).items()})
        )

    @classmethod
    def load(cls, path: Path) -> "FrameSamples":
        """Read and check shapes and finiteness; DataError naming the file otherwise."""
        names = tuple(f.name for f in fields(cls))
        a = read_npz(path, names)
        out = cls(**{k: np.asarray(a[k], dtype=np.float32) for k in names})
        m = out.points.shape[0]
        if out.sdf.shape != (m,) or out.sdf_normals.shape != (m, 3) or out.sigma.shape != (m,):
            raise DataError(f"{path}: points, sdf, sdf_normals and sigma disagree in length")
        if out.body_weights.shape != (out.body_points.shape[0], 24):
            raise DataError(f"{path}: body_weights must be (body points, 24)")
        for k in names:
            if not np.all(np.isfinite(getattr(out, k))):
                raise DataError(f"{path}: {k} has non-finite values")
        return out
