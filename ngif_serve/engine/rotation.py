"""Axis-angle ↔ rotation matrix in numpy (the server has no scipy): Rodrigues one way, the unit
quaternion the other (Shepperd's pivot), which stays exact near 0 and π where arccos does not."""

from __future__ import annotations

import numpy as np


def matrices(axis_angles: np.ndarray) -> np.ndarray:
    """[N,3] axis-angle (radians) → [N,3,3] rotation matrices."""
    v = np.asarray(axis_angles, np.float64).reshape(-1, 3)
    angle = np.linalg.norm(v, axis=1)[:, None, None]
    x, y, z = (v / np.maximum(angle[:, :, 0], 1e-300)).T
    zero = np.zeros_like(x)
    k = np.stack([zero, -z, y, z, zero, -x, -y, x, zero], axis=1).reshape(-1, 3, 3)
    return np.eye(3) + np.sin(angle) * k + (1 - np.cos(angle)) * (k @ k)


def axis_angles(rotations: np.ndarray) -> np.ndarray:
    """[N,3,3] rotation matrices → [N,3] axis-angle with angles in [0, π]."""
    m = np.asarray(rotations, np.float64).reshape(-1, 3, 3)
    diagonal = np.diagonal(m, axis1=1, axis2=2)
    skew = np.stack([m[:, 2, 1] - m[:, 1, 2], m[:, 0, 2] - m[:, 2, 0], m[:, 1, 0] - m[:, 0, 1]], 1)
    sym = np.stack([m[:, 1, 2] + m[:, 2, 1], m[:, 0, 2] + m[:, 2, 0], m[:, 0, 1] + m[:, 1, 0]], 1)
    pivot = np.argmax(np.concatenate([diagonal.sum(1, keepdims=True), diagonal], 1), axis=1)
    quats = np.empty((len(m), 4))  # (w, x, y, z), from the largest of the four components
    for case in range(4):
        rows = pivot == case
        d, s, k = diagonal[rows], sym[rows], skew[rows]
        if case == 0:
            w = np.sqrt(1 + d.sum(1)) / 2
            quats[rows] = np.column_stack([w, k / (4 * w[:, None])])
            continue
        i = case - 1
        big = np.sqrt(np.maximum(1 + 2 * d[:, i] - d.sum(1), 0)) / 2
        q = np.empty((len(d), 4))
        q[:, 0] = k[:, i] / (4 * big)
        q[:, 1 + i] = big
        for j in {0, 1, 2} - {i}:
            q[:, 1 + j] = s[:, 3 - i - j] / (4 * big)  # m[i,j] + m[j,i] is sym's entry for the third axis
        quats[rows] = q
    quats[quats[:, 0] < 0] *= -1  # the angle in [0, π]
    w, xyz = quats[:, 0], quats[:, 1:]
    sin_half = np.linalg.norm(xyz, axis=1)
    angle = 2 * np.arctan2(sin_half, w)
    scale = np.where(sin_half > 1e-12, angle / np.maximum(sin_half, 1e-300), 2 / np.maximum(w, 1e-300))
    return xyz * scale[:, None]
