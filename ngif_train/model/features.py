"""Per-point inputs of the networks: root-frame points, joint distances and the weighted pose w∘θ.

Per-point × per-joint features are written as matrix products with small per-pose matrices, not
as broadcasts over (N, 24, 3): onnxruntime runs such broadcasts several times slower than the
MLP layers around them (bench/bench_serve.py measures the served graph).
"""

import torch

from ngif_train.body.smpl_tree import NUM_JOINTS

DIST_EPS = 1e-12  # inside the square root: finite gradients where a distance is 0


def squared_distances(
    points: torch.Tensor,
    others: torch.Tensor,
    eps: float = 0.0,
    keys: tuple[torch.Tensor, torch.Tensor] | None = None,
) -> torch.Tensor:
    """‖p − q‖² + eps (B, N, M) of points (B, N, 3) to others (B, M, 3) as one matrix product of the
    augmented coordinates [p, ‖p‖², 1]·[−2q, 1, ‖q‖² + eps]: no (N, M, 3) broadcast (which
    onnxruntime runs several times slower) and no (N, M) sums after the product.
    Keep both sets near the origin (it cancels ≈ ‖p‖² · float epsilon). `keys` (B, N, K) and
    (B, M, K) ride along as more columns: each entry gains the dot product of its two keys."""
    left = torch.cat([points, (points * points).sum(-1, keepdim=True), torch.ones_like(points[..., :1])], -1)
    right = torch.cat(
        [-2 * others, torch.ones_like(others[..., :1]), (others * others).sum(-1, keepdim=True) + eps], -1
    )
    if keys is not None:
        left, right = torch.cat([left, keys[0]], -1), torch.cat([right, keys[1]], -1)
    return left @ right.transpose(1, 2)


def joint_distances(points: torch.Tensor, joints: torch.Tensor) -> torch.Tensor:
    """Euclidean distances (B, N, 24) from points (B, N, 3) to joints (B, 24, 3).

    ‖p − J‖² = ‖p‖² − 2 p·J + ‖J‖² with both relative to the first joint, so coordinates stay
    within the body's extent whatever the translation (float32 error ≈ 1e-7 m² there).
    """
    origin = joints[:, :1]
    p, j = points - origin, joints - origin
    return torch.sqrt(squared_distances(p, j, DIST_EPS).clamp_min(DIST_EPS))


def joint_frames(points: torch.Tensor, joints: torch.Tensor, transforms: torch.Tensor) -> torch.Tensor:
    """Posed points (B, N, 3) in every posed joint's frame, Rⱼᵀ(p − Jⱼ): (B, N, 24, 3).

    A body part is a fixed region of its bone's frame whatever the pose, so f_w can tell parts
    apart by these coordinates where distances alone blur the boundaries between rigid parts.
    """
    diff = points[:, :, None, :] - joints[:, None, :, :]  # (B, N, 24, 3)
    rot = transforms[:, None, :, :3, :3]  # (B, 1, 24, 3, 3): Bⱼ's rotation is joint j's world rotation
    return (diff[..., None, :] @ rot)[..., 0, :]


def l1_normalised(distances: torch.Tensor) -> torch.Tensor:
    """Distances divided by their sum over the joints (the paper's posed-joint feature)."""
    return distances / distances.sum(-1, keepdim=True)


def root_frame(points: torch.Tensor, joints: torch.Tensor, transforms: torch.Tensor) -> torch.Tensor:
    """Posed points (B, N, 3) in the frame of the posed root joint: R₀ᵀ(p − J₀).

    f_w then sees the same input whatever the global translation and orientation of the body.
    """
    rot = transforms[:, 0, :3, :3]  # B₀'s rotation is the root's world rotation
    return (points - joints[:, None, 0]) @ rot


def chain_matrix(parents: tuple[int, ...]) -> torch.Tensor:
    """(24, 24): row k has ones at joint k and at every ancestor of k (parents[root] = −1).

    weights @ chain_matrix gives each joint the point's weight on it *and on every joint below it*:
    a point on the shin then weighs the hip and the knee fully, so the weighted pose tells the
    canonical networks how the whole leg is posed, not only the joint the point moves with.
    """
    chain = torch.zeros(len(parents), len(parents))
    for k in range(len(parents)):
        j = k
        while j >= 0:
            chain[k, j] = 1.0
            j = parents[j]
    return chain


def weighted_pose(weights: torch.Tensor, pose: torch.Tensor) -> torch.Tensor:
    """w∘θ (B, N, 69): each non-root joint's axis-angle scaled by the point's weight for that joint.

    The root orientation is left out: turning the whole body must not change the canonical shape.
    """
    batch, joints = pose.shape[0], NUM_JOINTS - 1
    local = pose.reshape(batch, NUM_JOINTS, 3)[:, 1:]
    # (B, 23, 69) block diagonal: row j holds θⱼ in columns 3j…3j+2, so the product is exact.
    blocks = torch.eye(joints, dtype=pose.dtype, device=pose.device)[None, :, :, None] * local[:, None]
    return weights[..., 1:] @ blocks.reshape(batch, joints, 3 * joints)


def root_down(transforms: torch.Tensor) -> torch.Tensor:
    """Gravity's direction (B, 3) in the frame of the posed root joint: R₀ᵀ(0, −1, 0) for the
    root's world rotation R₀ (world y up). A turn about the vertical leaves it unchanged."""
    return -transforms[:, 0, 1, :3]
