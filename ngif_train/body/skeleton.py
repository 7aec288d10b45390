"""The SMPL skeleton: shape-dependent rest joints and forward kinematics (the tree: ``smpl_tree``).

Conventions (docs/conventions.md): 24 joints in SMPL order, pose = 72 axis-angle values in radians
(root orientation first, about the root joint), betas = 10, translation = 3, metres, y up.
"""

from dataclasses import dataclass

import numpy as np
import torch

from ngif_train.body.rotations import axis_angle_to_matrix
from ngif_train.body.smpl_tree import NUM_BETAS, NUM_JOINTS, PARENTS


@dataclass(frozen=True)
class SkeletonData:
    """Shape-dependent rest joints J(β) = rest_joints + joint_dirs @ β, with the SMPL tree."""

    rest_joints: np.ndarray  # (24, 3) metres, at β = 0, canonical (zero) pose
    joint_dirs: np.ndarray  # (24, 3, 10) metres per unit β
    parents: tuple[int, ...] = PARENTS

    def __post_init__(self) -> None:
        if self.rest_joints.shape != (NUM_JOINTS, 3):
            raise ValueError(f"rest_joints must be (24, 3), got {self.rest_joints.shape}")
        if self.joint_dirs.shape != (NUM_JOINTS, 3, NUM_BETAS):
            raise ValueError(f"joint_dirs must be (24, 3, 10), got {self.joint_dirs.shape}")


class Skeleton(torch.nn.Module):
    """Forward kinematics of the SMPL tree for batched (pose, betas, transl).

    Returns posed joints and the relative transforms Bᵢ = Gᵢ(θ)·Gᵢ(0)⁻¹ (world transform of joint i
    with its rest position removed), so that a canonical point x skinned to joint i lands at Bᵢ x.
    """

    def __init__(self, data: SkeletonData, dtype: torch.dtype = torch.float32) -> None:
        super().__init__()
        self.parents = tuple(int(p) for p in data.parents)
        self.register_buffer("rest_joints", torch.as_tensor(data.rest_joints, dtype=dtype))
        self.register_buffer("joint_dirs", torch.as_tensor(data.joint_dirs, dtype=dtype))

    def data(self) -> SkeletonData:
        """The rest joints, joint directions (float64) and tree this skeleton was built from."""
        return SkeletonData(
            rest_joints=self.rest_joints.double().numpy(),
            joint_dirs=self.joint_dirs.double().numpy(),
            parents=self.parents,
        )

    def joints_rest(self, betas: torch.Tensor) -> torch.Tensor:
        """Canonical joint positions (B, 24, 3) for betas (B, 10)."""
        return self.rest_joints + torch.einsum("jck,bk->bjc", self.joint_dirs, betas)

    def forward(
        self, pose: torch.Tensor, betas: torch.Tensor, transl: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """pose (B, 72), betas (B, 10), transl (B, 3) → posed joints (B, 24, 3), B_rel (B, 24, 4, 4)."""
        batch = pose.shape[0]
        rot = axis_angle_to_matrix(pose.reshape(batch, NUM_JOINTS, 3))
        rest = self.joints_rest(betas)
        world_rot: list[torch.Tensor] = []
        world_pos: list[torch.Tensor] = []
        for j, parent in enumerate(self.parents):
            if parent < 0:
                world_rot.append(rot[:, j])
                world_pos.append(rest[:, j] + transl)
            else:
                offset = (rest[:, j] - rest[:, parent])[..., None]
                world_rot.append(world_rot[parent] @ rot[:, j])
                world_pos.append(world_pos[parent] + (world_rot[parent] @ offset)[..., 0])
        rots = torch.stack(world_rot, 1)
        joints = torch.stack(world_pos, 1)
        trans = joints - (rots @ rest[..., None])[..., 0]
        return joints, affine(rots, trans)


def affine(rotation: torch.Tensor, translation: torch.Tensor) -> torch.Tensor:
    """Stack (..., 3, 3) and (..., 3) into homogeneous (..., 4, 4) transforms."""
    top = torch.cat([rotation, translation[..., None]], -1)
    bottom = torch.zeros_like(top[..., :1, :])
    bottom[..., 0, 3] = 1.0
    return torch.cat([top, bottom], -2)
