"""A skinned body: canonical mesh, 24-joint skinning weights and the skeleton, ready to pose."""

from dataclasses import dataclass

import numpy as np
import torch

from ngif_train.body.rotations import axis_angle_to_matrix
from ngif_train.body.skeleton import Skeleton, SkeletonData
from ngif_train.body.skinning import skin_points
from ngif_train.body.smpl_tree import NUM_BETAS, NUM_JOINTS, POSE_DIM


@dataclass(frozen=True)
class BodyModel:
    """One body shape in the canonical (zero) pose.

    `vertices` are the canonical surface for `betas`; `weights` (V, 24) sum to one; `pose_dirs`
    (V, 3, 207), when present (SMPL files), add pose-corrective offsets before skinning.
    """

    name: str
    betas: np.ndarray  # (10,)
    vertices: np.ndarray  # (V, 3) canonical surface at these betas
    faces: np.ndarray  # (F, 3) int
    weights: np.ndarray  # (V, 24)
    skeleton: SkeletonData
    pose_dirs: np.ndarray | None = None

    def pose(self, pose: np.ndarray, transl: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Posed vertices (N, V, 3) and joints (N, 24, 3) for poses (N, 72) (or one (72,)) in float64."""
        pose_t = torch.as_tensor(np.atleast_2d(pose), dtype=torch.float64)
        n = pose_t.shape[0]
        if pose_t.shape[1] != POSE_DIM:
            raise ValueError(f"pose must have {POSE_DIM} values per frame, got {pose_t.shape[1]}")
        transl_t = (
            torch.zeros(n, 3, dtype=torch.float64)
            if transl is None
            else torch.as_tensor(np.atleast_2d(transl), dtype=torch.float64)
        )
        betas_t = torch.as_tensor(self.betas, dtype=torch.float64).expand(n, NUM_BETAS)
        joints, transforms = Skeleton(self.skeleton, torch.float64)(pose_t, betas_t, transl_t)
        verts = torch.as_tensor(self.vertices, dtype=torch.float64).expand(n, -1, -1)
        if self.pose_dirs is not None:
            eye = torch.eye(3, dtype=torch.float64)
            feat = (axis_angle_to_matrix(pose_t.reshape(n, NUM_JOINTS, 3))[:, 1:] - eye).reshape(n, -1)
            verts = verts + torch.einsum("vck,nk->nvc", torch.as_tensor(self.pose_dirs), feat)
        weights = torch.as_tensor(self.weights, dtype=torch.float64).expand(n, -1, -1)
        posed = skin_points(verts, weights, transforms)
        return posed.numpy(), joints.numpy()

    def rest_joints(self) -> np.ndarray:
        """Canonical joint positions (24, 3) at this body's betas."""
        return self.skeleton.rest_joints + self.skeleton.joint_dirs @ self.betas
