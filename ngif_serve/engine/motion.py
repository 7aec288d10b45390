"""A motion: SMPL poses at a frame rate, with per-frame translation and one body shape; checked."""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Literal, get_args

import numpy as np

from ngif_serve.engine.limits import BETA_LIMIT, POSE_LIMIT, TRANSL_LIMIT
from ngif_serve.engine.runtime import Body

MAX_FPS = 1000.0
UpAxis = Literal["y", "z"]  # the model's world is y-up; AMASS's is z-up (``up_axis``)
UP_AXES: tuple[str, ...] = get_args(UpAxis)


class MotionError(ValueError):
    """A motion file or pose list that cannot be animated; the message says why, in one line."""


def _checked(name: str, values: np.ndarray, shape: tuple[int, ...], limit: float) -> np.ndarray:
    """``values`` as float32 of ``shape`` (-1: any length ≥ 1), finite and within ±``limit``."""
    fits = values.ndim == len(shape) and all(
        want in (-1, got) for want, got in zip(shape, values.shape, strict=True)
    )
    if not fits:
        wanted = " × ".join("N" if n == -1 else str(n) for n in shape)
        raise MotionError(f"{name} has shape {tuple(values.shape)}, expected ({wanted})")
    if values.size == 0:
        raise MotionError(f"{name} is empty")
    if not np.isfinite(values).all():
        raise MotionError(f"{name} has NaN or infinite values")
    if np.abs(values).max() > limit:
        raise MotionError(f"{name} has values beyond ±{limit:g}")
    return values.astype(np.float32)


def _padded_betas(betas: np.ndarray) -> np.ndarray:
    if len(betas) > 10:
        raise MotionError(f"betas has {len(betas)} values, at most 10 are used")
    padded = np.zeros(10, np.float32)
    if len(betas):
        padded[: len(betas)] = _checked("betas", betas, (-1,), BETA_LIMIT)
    return padded


@dataclass(frozen=True)
class Motion:
    """``poses`` [N,72] SMPL axis-angle (radians), ``trans`` [N,3] metres, ``betas`` [10] (None:
    the model's subject's), ``fps``, and the world's ``up`` axis the poses are given in."""

    poses: np.ndarray
    trans: np.ndarray
    betas: np.ndarray | None
    fps: float
    up: UpAxis = "y"

    @classmethod
    def checked(
        cls, poses: object, trans: object | None, betas: object | None, fps: object, up: object = "y"
    ) -> Motion:
        """A motion from array-likes, or ``MotionError``: exact shapes, finite values within the
        limits of ``POST /animate``; no ``trans``: zeros; ``betas``: up to 10, zero-padded; ``up``
        one of ``UP_AXES``."""
        try:
            pose_array = np.asarray(poses, dtype=np.float64)
            trans_array = None if trans is None else np.asarray(trans, dtype=np.float64)
            beta_array = None if betas is None else np.asarray(betas, dtype=np.float64).reshape(-1)
            rate = float(fps)  # type: ignore[arg-type]
        except (TypeError, ValueError) as exc:
            raise MotionError(f"not regular arrays of numbers: {str(exc).splitlines()[0]}") from None
        checked_poses = _checked("poses", pose_array, (-1, 72), POSE_LIMIT)
        count = len(checked_poses)
        if trans_array is None:
            trans_array = np.zeros((count, 3))
        checked_trans = _checked("trans", trans_array, (count, 3), TRANSL_LIMIT)
        checked_betas = None if beta_array is None else _padded_betas(beta_array)
        if not 0 < rate <= MAX_FPS:
            raise MotionError(f"frame rate {rate:g} is not in (0, {MAX_FPS:g}]")
        if up not in UP_AXES:
            raise MotionError(f"up must be {' or '.join(map(repr, UP_AXES))}, got {up!r}")
        return cls(checked_poses, checked_trans, checked_betas, rate, up)  # type: ignore[arg-type]

    def __len__(self) -> int:
        return len(self.poses)

    def body(self, frame: int, default_betas: list[float]) -> Body:
        """The model conditioning of one frame; ``default_betas`` when the motion has none."""
        betas = np.asarray(default_betas, np.float32) if self.betas is None else self.betas
        return Body(self.poses[frame], betas, self.trans[frame])

    def selected(self, start: int = 0, stop: int | None = None, every: int = 1) -> Motion:
        """Frames ``start:stop:every`` at ``fps / every``; ``MotionError`` when none is left."""
        if every < 1:
            raise MotionError(f"every must be ≥ 1, got {every}")
        picked = slice(start, stop, every)
        poses = self.poses[picked]
        if not len(poses):
            raise MotionError(f"no frames in {start}:{'' if stop is None else stop} of {len(self)}")
        return replace(self, poses=poses, trans=self.trans[picked], fps=self.fps / every)


def frame_range(text: str) -> tuple[int, int | None]:
    """``A:B`` (either side may be empty) → (start, stop): frames A … B-1, counted from 0."""
    start, sep, stop = text.partition(":")
    if not sep or not all(part.isdigit() for part in (start, stop) if part):
        raise MotionError(f"frames: expected A:B with whole numbers (e.g. 0:120), got {text!r}")
    return int(start or 0), int(stop) if stop else None
