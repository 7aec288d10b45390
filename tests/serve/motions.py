"""Hand-made motions for the tests: poses that bend the fake body visibly, as JSON or AMASS .npz."""

from __future__ import annotations

import io
import json

import numpy as np
from fake_model import JOINT_NAMES

L_SHOULDER, R_ELBOW = JOINT_NAMES.index("left_shoulder"), JOINT_NAMES.index("right_elbow")


def arm_raise(frames: int) -> np.ndarray:
    """[frames, 72] SMPL poses: the left arm rising, the right elbow bending, one step a frame."""
    poses = np.zeros((frames, 72))
    poses[:, 3 * L_SHOULDER + 2] = np.linspace(0.0, 1.2, frames)
    poses[:, 3 * R_ELBOW + 1] = np.linspace(0.0, 1.0, frames)
    return poses


def json_motion(poses: np.ndarray, fps: float, **extra: object) -> bytes:
    return json.dumps({"fps": fps, "poses": poses.tolist(), **extra}).encode()


def npz_motion(**arrays: object) -> bytes:
    out = io.BytesIO()
    np.savez(out, **arrays)
    return out.getvalue()
