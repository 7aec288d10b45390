"""Axis-angle → rotation matrix (Rodrigues), batched, differentiable and ONNX-traceable."""

import torch

_SMALL_ANGLE = 1e-4


def axis_angle_to_matrix(axis_angle: torch.Tensor) -> torch.Tensor:
    """Rotation matrices (..., 3, 3) from axis-angle vectors (..., 3) in radians.

    R = I + a·K + b·K² with K the skew matrix of the (unnormalised) vector, a = sin θ/θ and
    b = (1 − cos θ)/θ²; both switch to their Taylor series below 1e-4 rad, so θ = 0 is exact
    and has finite gradients. Only elementwise ops and matmuls: exportable to standard ONNX.
    """
    x, y, z = axis_angle.unbind(-1)
    theta2 = (axis_angle * axis_angle).sum(-1)
    small = theta2 < _SMALL_ANGLE**2
    theta = torch.sqrt(torch.where(small, torch.ones_like(theta2), theta2))
    a = torch.where(small, 1.0 - theta2 / 6.0, torch.sin(theta) / theta)
    b = torch.where(small, 0.5 - theta2 / 24.0, (1.0 - torch.cos(theta)) / (theta * theta))
    zero = torch.zeros_like(x)
    skew = torch.stack([zero, -z, y, z, zero, -x, -y, x, zero], -1).reshape(*axis_angle.shape[:-1], 3, 3)
    eye = torch.eye(3, dtype=axis_angle.dtype, device=axis_angle.device)
    return eye + a[..., None, None] * skew + b[..., None, None] * (skew @ skew)
