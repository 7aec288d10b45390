"""The motion library: named, smooth, periodic SMPL motions within the joint limits.

Each motion is a function of the phase φ ∈ [0, 2π) giving joint rotations; `motion_frames`
samples it, then places the body on the floor (the lowest foot joint keeps its rest height,
plus a hop where the motion has one). The split holds out whole motions (docs/data.md).
"""

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import torch

from ngif_train.body.skeleton import JOINT_NAMES, NUM_BETAS, Skeleton, SkeletonData

_J = {name: i for i, name in enumerate(JOINT_NAMES)}
_FOOT_JOINTS = [_J[n] for n in ("left_ankle", "right_ankle", "left_foot", "right_foot")]
ARMS_DOWN = 1.25  # shoulder z rotation that lowers the arms from the T-pose to beside the body


@dataclass(frozen=True)
class Motion:
    """A periodic motion: rotations per joint as functions of phase, a hop height and a stride."""

    name: str
    rotations: Callable[[np.ndarray], dict[str, np.ndarray]]  # phase (N,) → joint → (N, 3)
    hop: Callable[[np.ndarray], np.ndarray] | None = None  # phase → height above the floor (m)
    stride: float = 0.0  # forward (+z) travel per cycle, metres


def _v(x: np.ndarray | float = 0.0, y: np.ndarray | float = 0.0, z: np.ndarray | float = 0.0) -> np.ndarray:
    x, y, z = np.broadcast_arrays(np.asarray(x, float), np.asarray(y, float), np.asarray(z, float))
    return np.stack([x, y, z], -1)


def _arms(phi: np.ndarray, swing: float, bend: float) -> dict[str, np.ndarray]:
    """Arms down beside the body, swinging in opposition to the legs, elbows bent by `bend`."""
    s = np.sin(phi)
    return {
        "left_shoulder": _v(0, -swing * s, -ARMS_DOWN),
        "right_shoulder": _v(0, -swing * s, ARMS_DOWN),
        "left_elbow": _v(0, -bend - 0.2 * bend * s, 0),
        "right_elbow": _v(0, bend - 0.2 * bend * s, 0),
    }


def _gait(phi: np.ndarray, hip: float, knee: float, swing: float, bend: float, lean: float) -> dict:
    s, c = np.sin(phi), np.cos(phi)
    return {
        "left_hip": _v(-hip * s - 0.1 * hip),
        "right_hip": _v(hip * s - 0.1 * hip),
        "left_knee": _v(knee * np.clip(-c, 0, None) + 0.05),
        "right_knee": _v(knee * np.clip(c, 0, None) + 0.05),
        "left_ankle": _v(0.15 * s),
        "right_ankle": _v(-0.15 * s),
        "pelvis": _v(lean, 0.1 * s),
        "spine2": _v(0.3 * lean, -0.08 * s),
        **_arms(phi, swing, bend),
    }


def _walk(phi: np.ndarray) -> dict:
    return _gait(phi, hip=0.45, knee=0.7, swing=0.35, bend=0.25, lean=0.03)


def _run(phi: np.ndarray) -> dict:
    return _gait(phi, hip=0.6, knee=1.4, swing=0.6, bend=1.4, lean=0.12)


def _march(phi: np.ndarray) -> dict:
    """High knees on the spot."""
    up_l, up_r = np.clip(np.sin(phi), 0, None), np.clip(-np.sin(phi), 0, None)
    return {
        "left_hip": _v(-1.2 * up_l),
        "right_hip": _v(-1.2 * up_r),
        "left_knee": _v(1.5 * up_l),
        "right_knee": _v(1.5 * up_r),
        **_arms(phi, 0.5, 1.0),
    }


def _jumping_jacks(phi: np.ndarray) -> dict:
    open_ = 0.5 - 0.5 * np.cos(phi)  # 0 closed, 1 open
    return {
        "left_hip": _v(0, 0, 0.35 * open_),
        "right_hip": _v(0, 0, -0.35 * open_),
        "left_shoulder": _v(0, 0, -ARMS_DOWN + 2.5 * open_ * 0.98),
        "right_shoulder": _v(0, 0, ARMS_DOWN - 2.5 * open_ * 0.98),
        "left_knee": _v(0.1 * open_),
        "right_knee": _v(0.1 * open_),
    }


def _squat(phi: np.ndarray) -> dict:
    d = 0.5 - 0.5 * np.cos(phi)  # depth 0..1
    return {
        "left_hip": _v(-1.3 * d, 0, 0.1 * d),
        "right_hip": _v(-1.3 * d, 0, -0.1 * d),
        "left_knee": _v(1.9 * d),
        "right_knee": _v(1.9 * d),
        "left_ankle": _v(-0.5 * d),
        "right_ankle": _v(-0.5 * d),
        "spine1": _v(0.3 * d),
        "left_shoulder": _v(0, -1.4 * d, -ARMS_DOWN * (1 - d)),
        "right_shoulder": _v(0, 1.4 * d, ARMS_DOWN * (1 - d)),
    }


def _arm_raises(phi: np.ndarray) -> dict:
    """Arms up over the head to the sides, then forward, in one cycle."""
    side = np.clip(np.sin(phi), 0, None)
    front = np.clip(-np.sin(phi), 0, None)
    return {
        "left_shoulder": _v(0, -1.4 * front, -ARMS_DOWN + 2.6 * side),
        "right_shoulder": _v(0, 1.4 * front, ARMS_DOWN - 2.6 * side),
        "spine3": _v(-0.1 * side),
    }


def _torso_twist(phi: np.ndarray) -> dict:
    t = np.sin(phi)
    return {
        "spine1": _v(0, 0.25 * t),
        "spine2": _v(0, 0.25 * t),
        "spine3": _v(0, 0.25 * t),
        "left_shoulder": _v(0, -0.2 * t, -0.6),
        "right_shoulder": _v(0, -0.2 * t, 0.6),
        "left_elbow": _v(0, -1.2),
        "right_elbow": _v(0, 1.2),
        "left_hip": _v(0, 0, 0.12),
        "right_hip": _v(0, 0, -0.12),
    }


def _kick(phi: np.ndarray) -> dict:
    """A front kick with the right leg: chamber, extend, return."""
    lift = np.clip(np.sin(phi), 0, None)
    chamber = np.clip(np.sin(2 * phi), 0, None) * (phi < np.pi)
    return {
        "right_hip": _v(-1.3 * lift),
        "right_knee": _v(1.2 * chamber + 0.05),
        "left_knee": _v(0.15 * lift),
        "pelvis": _v(-0.15 * lift),
        "spine2": _v(0.2 * lift),
        "left_shoulder": _v(0, -0.5 * lift, -ARMS_DOWN + 0.5 * lift),
        "right_shoulder": _v(0, 0.5 * lift, ARMS_DOWN - 0.5 * lift),
        "left_elbow": _v(0, -1.2 * lift),
        "right_elbow": _v(0, 1.2 * lift),
    }


def _bow(phi: np.ndarray) -> dict:
    d = 0.5 - 0.5 * np.cos(phi)
    return {
        "pelvis": _v(0.5 * d),
        "spine1": _v(0.15 * d),
        "spine2": _v(0.15 * d),
        "left_hip": _v(-0.1 * d),
        "right_hip": _v(-0.1 * d),
        "neck": _v(-0.3 * d),
        "left_shoulder": _v(0, -0.6 * d, -ARMS_DOWN),
        "right_shoulder": _v(0, 0.6 * d, ARMS_DOWN),
    }


def _lunge(phi: np.ndarray) -> dict:
    """Forward lunge with the left leg."""
    d = 0.5 - 0.5 * np.cos(phi)
    return {
        "left_hip": _v(-1.0 * d),
        "left_knee": _v(1.3 * d + 0.05),
        "right_hip": _v(0.45 * d),
        "right_knee": _v(0.9 * d + 0.05),
        "right_ankle": _v(0.3 * d),
        "left_ankle": _v(-0.3 * d),
        "left_shoulder": _v(0, 0, -ARMS_DOWN + 0.2 * d),
        "right_shoulder": _v(0, 0, ARMS_DOWN - 0.2 * d),
    }


def _side_step(phi: np.ndarray) -> dict:
    """Stepping the legs apart and together with arms swinging out to the sides."""
    o = np.clip(np.sin(phi), 0, None)
    return {
        "left_hip": _v(-0.1 * o, 0, 0.45 * o),
        "right_hip": _v(-0.1 * o, 0, -0.25 * o),
        "left_knee": _v(0.3 * o + 0.05),
        "right_knee": _v(0.2 * o + 0.05),
        "pelvis": _v(0, 0, -0.08 * o),
        "left_shoulder": _v(0, 0, -ARMS_DOWN + 0.9 * o),
        "right_shoulder": _v(0, 0, ARMS_DOWN - 0.9 * o),
    }


def _hop(height: float) -> Callable[[np.ndarray], np.ndarray]:
    return lambda phi: height * np.clip(np.sin(phi), 0, None) ** 2


MOTIONS: dict[str, Motion] = {
    m.name: m
    for m in (
        Motion("walk", _walk, stride=1.2),
        Motion("run", _run, hop=lambda phi: 0.06 * np.abs(np.sin(phi)), stride=2.2),
        Motion("march", _march),
        Motion("jumping_jacks", _jumping_jacks, hop=_hop(0.12)),
        Motion("squat", _squat),
        Motion("arm_raises", _arm_raises),
        Motion("torso_twist", _torso_twist),
        Motion("kick", _kick),
        Motion("bow", _bow),
        Motion("lunge", _lunge),
        Motion("side_step", _side_step),
    )
}
TEST_MOTIONS: tuple[str, ...] = ("run", "kick")  # held out whole, as the paper holds out 2 sequences
TRAIN_MOTIONS: tuple[str, ...] = tuple(n for n in MOTIONS if n not in TEST_MOTIONS)


def motion_poses(name: str, n_frames: int) -> np.ndarray:
    """Poses (n_frames, 72) of one cycle of motion `name`, phase k·2π/n_frames."""
    if name not in MOTIONS:
        raise KeyError(f"unknown motion {name!r}; known: {', '.join(MOTIONS)}")
    phi = np.arange(n_frames) * (2 * np.pi / n_frames)
    poses = np.zeros((n_frames, 24, 3))
    for joint, rotvec in MOTIONS[name].rotations(phi).items():
        poses[:, _J[joint]] = np.broadcast_to(rotvec, (n_frames, 3))
    return poses.reshape(n_frames, 72)


def motion_frames(
    name: str, n_frames: int, skeleton: SkeletonData, betas: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Poses (N, 72) and translations (N, 3): the motion placed on the floor and moving forward."""
    poses = motion_poses(name, n_frames)
    motion = MOTIONS[name]
    b = torch.zeros(n_frames, NUM_BETAS, dtype=torch.float64)
    if betas is not None:
        b[:] = torch.as_tensor(betas, dtype=torch.float64)
    fk = Skeleton(skeleton, torch.float64)
    zero = torch.zeros(n_frames, 3, dtype=torch.float64)
    joints, _ = fk(torch.as_tensor(poses), b, zero)
    rest, _ = fk(torch.zeros(1, 72, dtype=torch.float64), b[:1], zero[:1])
    floor = rest[0, _FOOT_JOINTS, 1].min().item()
    lowest = joints[:, _FOOT_JOINTS, 1].min(1).values.numpy()
    phi = np.arange(n_frames) * (2 * np.pi / n_frames)
    trans = np.zeros((n_frames, 3))
    trans[:, 1] = floor - lowest + (motion.hop(phi) if motion.hop else 0.0)
    trans[:, 2] = motion.stride * phi / (2 * np.pi)
    return poses, trans
